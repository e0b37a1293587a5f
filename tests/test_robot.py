"""Kinematics and link dynamics of cycle_runner.robot against finite differences,
a closed-form Lagrangian (2-link arm) and pinocchio (4-DOF arm)."""
from __future__ import annotations

import numpy as np
import pytest

from cycle_runner.robot import (
    angular_jacobian, gravity_torque, inverse_dynamics, link_transforms, mass_matrix,
    paper_4dof_arm, point_jacobian, tool_pitch, tool_pitch_jacobian, tool_position, two_link_arm,
)

ARM = paper_4dof_arm()
Q = np.array([0.3, 0.4, -1.2, -0.7])


def test_tool_position_known_pose():
    # Stretched horizontally: tool at 0.15 + 0.15 + 0.05 m from the column, 0.25 m up.
    np.testing.assert_allclose(tool_position(ARM, np.zeros(4)), [0.35, 0.0, 0.25], atol=1e-15)
    # Links 2-4 straight up: tool at 0.25 + 0.35 m.
    np.testing.assert_allclose(tool_position(ARM, [0.7, np.pi / 2, 0, 0]), [0, 0, 0.60], atol=1e-15)
    # Pose Q, by planar trigonometry in the arm plane rotated by q1.
    th = np.cumsum(Q[1:])
    r = 0.15 * np.cos(th[0]) + 0.15 * np.cos(th[1]) + 0.05 * np.cos(th[2])
    h = 0.25 + 0.15 * np.sin(th[0]) + 0.15 * np.sin(th[1]) + 0.05 * np.sin(th[2])
    np.testing.assert_allclose(tool_position(ARM, Q), [r * np.cos(0.3), r * np.sin(0.3), h], atol=1e-15)


def test_transforms_are_rigid_and_batched():
    qs = np.random.default_rng(1).uniform(-2, 2, (7, 4))
    T = link_transforms(ARM, qs)
    assert T.shape == (7, 4, 4, 4)
    R = T[..., :3, :3]
    err = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max()
    assert err < 1e-14
    np.testing.assert_allclose(T[3], link_transforms(ARM, qs[3]), atol=0)


@pytest.mark.parametrize("link,point", [(None, None), (2, np.array([0.01, 0.02, -0.03])),
                                        (4, np.array([0.0, 0.0, 0.02]))])
def test_point_jacobian_matches_finite_differences(link, point):
    J = point_jacobian(ARM, Q, link, point)
    lk = 4 if link is None else link
    p = ARM.tool_point if point is None else point
    from cycle_runner.robot import point_position
    eps = 1e-6
    Jfd = np.stack([(point_position(ARM, Q + eps * e, lk, p) - point_position(ARM, Q - eps * e, lk, p))
                    / (2 * eps) for e in np.eye(4)], axis=1)
    assert np.abs(J - Jfd).max() < 1e-9
    assert np.all(J[:, lk:] == 0)


def test_tool_pitch_and_its_jacobian():
    assert tool_pitch(ARM, Q) == pytest.approx(-(0.4 - 1.2 - 0.7), abs=1e-14)   # 1.5 rad
    assert tool_pitch(ARM, [0.2, 0.5, -1.0, -1.0708]) == pytest.approx(1.5708, abs=1e-12)
    np.testing.assert_allclose(tool_pitch_jacobian(ARM, Q), [0, -1, -1, -1], atol=1e-15)
    eps = 1e-6
    fd = [(tool_pitch(ARM, Q + eps * e) - tool_pitch(ARM, Q - eps * e)) / (2 * eps) for e in np.eye(4)]
    np.testing.assert_allclose(fd, [0, -1, -1, -1], atol=1e-9)


def test_angular_jacobian_matches_rotation_rate():
    # omega^ = R' R^T by central differences along a joint rate dq.
    dq = np.array([0.3, -0.5, 0.8, 1.1])
    eps = 1e-6
    R = lambda q: link_transforms(ARM, q)[-1, :3, :3]
    W = (R(Q + eps * dq) - R(Q - eps * dq)) / (2 * eps) @ R(Q).T
    omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(angular_jacobian(ARM, Q) @ dq, omega, atol=1e-9)


def _two_link_lagrange(q, dq, ddq, g=9.81):
    """Closed-form M q'' + C q' + G of a vertical 2-link arm of uniform 1 kg, 1 m rods."""
    m, l, lc, I = 1.0, 1.0, 0.5, 1.0 / 12
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array([[m * lc**2 + I + m * (l**2 + lc**2 + 2 * l * lc * c2) + I, m * (lc**2 + l * lc * c2) + I],
                  [m * (lc**2 + l * lc * c2) + I, m * lc**2 + I]])
    h = m * l * lc * s2
    Cdq = np.array([-h * (2 * dq[0] * dq[1] + dq[1] ** 2), h * dq[0] ** 2])
    G = np.array([(m * lc + m * l) * g * np.cos(q[0]) + m * lc * g * np.cos(q[0] + q[1]),
                  m * lc * g * np.cos(q[0] + q[1])])
    return M @ ddq + Cdq + G


def test_rnea_two_link_matches_lagrangian():
    arm = two_link_arm()
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, dq, ddq = rng.uniform(-2, 2, (3, 2))
        np.testing.assert_allclose(inverse_dynamics(arm, q, dq, ddq), _two_link_lagrange(q, dq, ddq),
                                   rtol=0, atol=1e-12)
    # One pose in numbers: at rest, stretched horizontally, G = [(0.5 + 1 + 1.5) 9.81, 0.5 9.81].
    np.testing.assert_allclose(gravity_torque(arm, [0.0, 0.0]), [2.0 * 9.81, 0.5 * 9.81], atol=1e-12)
    # Mass matrix at q2 = 0: M11 = 1/4 + 1/12 + (1 + 1/4 + 1) + 1/12 = 2.6667, M12 = 0.8333, M22 = 0.3333.
    np.testing.assert_allclose(mass_matrix(arm, [0.3, 0.0]), [[8 / 3, 5 / 6], [5 / 6, 1 / 3]], atol=1e-12)


def test_rnea_path_variant_equals_pointwise():
    rng = np.random.default_rng(3)
    q, dq, ddq = rng.uniform(-1, 1, (3, 50, 4))
    tau = inverse_dynamics(ARM, q, dq, ddq)
    assert tau.shape == (50, 4)
    tau_pt = np.array([inverse_dynamics(ARM, q[k], dq[k], ddq[k]) for k in range(50)])
    assert np.abs(tau - tau_pt).max() < 1e-15


def _pinocchio_model(arm):
    pin = pytest.importorskip("pinocchio")

    def fixed(i):
        a, alpha, d, off = arm.dh[i]
        Rz = pin.utils.rotate("z", off)
        Rx = pin.utils.rotate("x", alpha)
        return pin.SE3(Rz @ Rx, Rz @ np.array([a, 0.0, d]))

    model = pin.Model()
    parent = 0
    place = pin.SE3.Identity()
    for i in range(arm.ndof):
        jid = model.addJoint(parent, pin.JointModelRZ(), place, f"j{i + 1}")
        ixx, iyy, izz, ixy, ixz, iyz = arm.inertia[i]
        Ic = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        body = pin.Inertia(arm.mass[i], arm.com[i], Ic)
        model.appendBodyToJoint(jid, fixed(i).act(body), pin.SE3.Identity())
        parent, place = jid, fixed(i)
    model.gravity = pin.Motion(np.asarray(arm.gravity, float), np.zeros(3))
    return pin, model


def test_rnea_four_dof_matches_pinocchio():
    pin, model = _pinocchio_model(ARM)
    data = model.createData()
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(10):
        q, dq, ddq = rng.uniform(-2, 2, (3, 4))
        ref = pin.rnea(model, data, q, dq, ddq)
        worst = max(worst, np.abs(inverse_dynamics(ARM, q, dq, ddq) - ref).max())
        Mref = pin.crba(model, data, q)
        Mref = np.triu(Mref) + np.triu(Mref, 1).T
        worst = max(worst, np.abs(mass_matrix(ARM, q) - Mref).max())
        worst = max(worst, np.abs(gravity_torque(ARM, q) - pin.computeGeneralizedGravity(model, data, q)).max())
    assert worst < 1e-12


def test_paper_arm_defaults():
    assert ARM.ndof == 4
    np.testing.assert_allclose(ARM.mass, [0.45, 0.30, 0.50, 0.10])
    np.testing.assert_allclose(ARM.tau_max, [6.0, 8.4, 6.0, 6.0])
    # Static load at the ellipse start pose (tool down over (0.15, 0, 0.12)) is well below stall.
    from cycle_runner.trajectory import inverse_kinematics
    q = inverse_kinematics(ARM, np.array([[0.15, 0.0, 0.12]]), np.pi / 2)[0]
    G = gravity_torque(ARM, q)
    assert np.all(np.abs(G) < 0.5 * ARM.tau_max)
    assert abs(G[0]) < 1e-12
