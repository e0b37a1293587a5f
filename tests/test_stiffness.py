"""The stiffness identification model (eq. 34) against the kinematics it linearises."""
from __future__ import annotations

import numpy as np
import pytest

from cycle_runner.disturbances import contact_force_profile
from cycle_runner.robot import gravity_torque, paper_4dof_arm, point_jacobian, tool_position, two_link_arm
from cycle_runner.stiffness import (
    compliance, estimate_contact_force, gravity_predeflection, joint_deflection, predeflected_reference,
    stiffness_correction, tool_deflection, torque_residual_disturbance,
)
from cycle_runner.trajectory import cartesian_reference, inverse_kinematics, make_curve

ARM = paper_4dof_arm()
F_PUSH = 20.0 * np.array([-0.6, -0.8, 0.0])


@pytest.fixture(scope="module")
def ref():
    curve = make_curve("ellipse", centre=(0.2, 0, 0.12), semi_axes=(0.05, 0.04), start_angle=np.pi)
    return cartesian_reference(ARM, curve, 8.0, 2.0, 1e-3)


def test_static_deflection_matches_kinematics_within_2_percent():
    q = inverse_kinematics(ARM, np.array([[0.15, 0.0, 0.12]]), np.pi / 2)[0]   # the ellipse's start pose
    J = point_jacobian(ARM, q)
    e = joint_deflection(J, ARM.stiffness, F_PUSH)
    # K^-1 J^T F in numbers: tau = J^T F = (-2.4, -1.56, -2.389, -0.6) N m.
    np.testing.assert_allclose(e * ARM.stiffness, [-2.4, -1.56, -2.38862, -0.6], atol=1e-4)
    dx = tool_deflection(J, ARM.stiffness, F_PUSH)
    np.testing.assert_allclose(dx, [-2.1677e-3, -1.2e-3, -0.6912e-3], atol=1e-6)
    moved = tool_position(ARM, q + e) - tool_position(ARM, q)
    assert np.linalg.norm(moved - dx) / np.linalg.norm(dx) < 0.02          # measured 0.9 %
    # The nonlinear static equilibrium q_l = q_m + K^-1 J(q_l)^T F agrees as closely.
    ql = q.copy()
    for _ in range(30):
        ql = q + joint_deflection(point_jacobian(ARM, ql), ARM.stiffness, F_PUSH)
    exact = tool_position(ARM, ql) - tool_position(ARM, q)
    assert np.linalg.norm(exact - dx) / np.linalg.norm(dx) < 0.02
    # The compliance is symmetric positive semi-definite: the tool gives way along the push.
    C = compliance(J, ARM.stiffness)
    assert np.abs(C - C.T).max() < 1e-18 and dx @ F_PUSH > 0


def test_force_estimate_recovers_a_known_push(ref):
    J = point_jacobian(ARM, ref.q)
    F = contact_force_profile(ref.t, 20.0, (-0.6, -0.8, 0.0))
    d = np.einsum("kin,ki->kn", J, F)
    F_hat = estimate_contact_force(J, d)
    assert np.abs(F_hat - F).max() < 1e-9
    # A joint disturbance orthogonal to every J^T F (the null space of J^T's pseudo-inverse) is ignored.
    rng = np.random.default_rng(2)
    noise = rng.normal(0, 0.1, d.shape)
    proj = np.einsum("kni,kim->knm", np.swapaxes(J, 1, 2), np.linalg.pinv(np.swapaxes(J, 1, 2)))
    ortho = noise - np.einsum("knm,km->kn", proj, noise)
    assert np.abs(estimate_contact_force(J, d + ortho) - F).max() < 1e-9
    # Smoothing at 5 Hz is zero-phase: the ramps are not delayed, the error stays below 1 %
    # of the push (measured 0.62 %), and is symmetric about the middle of each ramp.
    F_s = estimate_contact_force(J, d, step=ref.step, cutoff=5.0)
    assert np.abs(F_s - F).max() < 0.01 * 20.0
    assert np.linalg.norm(F_s[5000]) == pytest.approx(10.0, abs=1e-9)     # t = 5.0 s, mid-ramp: half


def test_stiffness_correction_cancels_the_deflection(ref):
    J = point_jacobian(ARM, ref.q)
    F = contact_force_profile(ref.t, 20.0, (-0.6, -0.8, 0.0))
    off = stiffness_correction(ARM, ref, F, cutoff=5.0)
    # Links at q_ref + K^-1 J^T F: with the correction they are back on the curve.
    ql = ref.q + off.q + joint_deflection(J, ARM.stiffness, F)
    err = np.linalg.norm(tool_position(ARM, ql) - ref.x, axis=1)
    uncorrected = np.linalg.norm(tool_position(ARM, ref.q + joint_deflection(J, ARM.stiffness, F)) - ref.x, axis=1)
    assert uncorrected.max() == pytest.approx(3.378e-3, abs=1e-6)
    # Left: the 5 Hz smoothing of the ramps and the linearisation, measured 0.82 %.
    assert err.max() < 0.015 * uncorrected.max()
    # Consistent, periodic derivatives.
    fd = (np.roll(off.q, -1, 0) - np.roll(off.q, 1, 0)) / (2 * ref.step)
    assert np.abs(off.dq).max() == pytest.approx(0.0423, abs=1e-4)
    assert np.abs(fd - off.dq).max() < 1e-6      # O(h^2) of the central difference, measured 7.4e-7
    assert np.abs(stiffness_correction(two_link_arm(), _two_link_ref(), np.ones((100, 3))).q).max() == 0


def _two_link_ref():
    from cycle_runner.trajectory import joint_expression_reference
    return joint_expression_reference(["sin(t)", "0"], ["cos(t)", "0"], ["-sin(t)", "0"], 0.1, 1e-3)


def test_gravity_predeflection(ref):
    pre = gravity_predeflection(ARM, ref.q, np.zeros_like(ref.q), np.zeros_like(ref.q))
    np.testing.assert_allclose(pre * ARM.stiffness, gravity_torque(ARM, ref.q), atol=1e-15)
    # At the start pose joint 2 carries about 1.05 N m: 2.5 mrad of wind-up at 420 N m/rad.
    assert pre[0, 1] == pytest.approx(2.490e-3, abs=2e-6)
    r = predeflected_reference(ARM, ref)
    full = gravity_predeflection(ARM, ref.q, ref.dq, ref.ddq)
    np.testing.assert_allclose(r.q - ref.q, full, atol=1e-15)
    fd = (np.roll(r.q, -1, 0) - np.roll(r.q, 1, 0)) / (2 * ref.step)
    assert np.abs(fd - r.dq).max() < 2e-6
    assert np.abs(gravity_predeflection(two_link_arm(), np.ones((3, 2)), 0, 0)).max() == 0


def test_torque_residual_recovers_the_load(ref):
    # A rigid arm tracking q_c exactly with tau = model - J^T F: the residual is J^T F.
    from cycle_runner.robot import inverse_dynamics
    J = point_jacobian(ARM, ref.q)
    F = contact_force_profile(ref.t, 20.0, (-0.6, -0.8, 0.0))
    tau = inverse_dynamics(ARM, ref.q, ref.dq, ref.ddq) + ARM.motor_inertia * ref.ddq \
        + ARM.motor_viscous * ref.dq + ARM.motor_coulomb * np.tanh(ref.dq / ARM.coulomb_velocity) \
        - np.einsum("kin,ki->kn", J, F)
    d = torque_residual_disturbance(ARM, ref.step, ref.q, tau, cutoff=None)
    F_hat = estimate_contact_force(J, d)
    assert np.abs(F_hat - F).max() < 0.05       # N; spline derivatives of q_c, measured ~1e-2
