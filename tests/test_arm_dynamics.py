"""fmu/arm/arm.c against pinocchio, an independent rigid-body implementation.

The pinocchio model is built from the same standard DH table: joint i is a
revolute-z joint in the frame of DH frame i-1, and link i's body (DH frame i)
sits at the constant part Rz(offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) of T_i in the
joint frame, with its inertia placed at the com given in frame i.
"""
from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from _armlib import ArmSpec, CArm, build, paper_arm, two_link  # noqa: E402

N_STATES = 120
RTOL = 1e-10


def dh_constant(spec: ArmSpec, i: int):
    """Rz(offset) Tz(d) Tx(a) Rx(alpha) of link i as a pinocchio SE3."""
    c, s = np.cos(spec.offset[i]), np.sin(spec.offset[i])
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    ca, sa = np.cos(spec.alpha[i]), np.sin(spec.alpha[i])
    Rx = np.array([[1.0, 0, 0], [0, ca, -sa], [0, sa, ca]])
    p = Rz @ np.array([spec.a[i], 0.0, spec.d[i]])
    return pin.SE3(Rz @ Rx, p)


def pinocchio_model(spec: ArmSpec):
    """Model plus one frame per DH frame i (named link<i>, i = 1..n)."""
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(spec.gravity, float), np.zeros(3))
    parent = 0
    placement = pin.SE3.Identity()
    for i in range(spec.n):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        X = dh_constant(spec, i)
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = spec.inertia[i]
        Ic = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
        body = pin.Inertia(float(spec.mass[i]), np.asarray(spec.com[i], float), Ic)
        model.appendBodyToJoint(jid, X.act(body), pin.SE3.Identity())
        model.addFrame(pin.Frame(f"link{i + 1}", jid, 0, X, pin.FrameType.OP_FRAME))
        parent, placement = jid, X
    return model


CASES = {"2link": two_link, "paper4": paper_arm}


@pytest.fixture(scope="module", params=sorted(CASES))
def arms(request, tmp_path_factory):
    spec = CASES[request.param]()
    lib = build(tmp_path_factory.mktemp(f"arm_{request.param}"), spec.n)
    model = pinocchio_model(spec)
    return spec, CArm(lib, spec), model, model.createData()


def random_states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(N_STATES):
        yield (rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-10, 10, n))


def rel_err(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300))


def test_forward_kinematics_matches_pinocchio(arms):
    spec, arm, model, data = arms
    worst = 0.0
    for q, _, _ in random_states(spec.n, 1):
        T = arm.fk(q)
        pin.framesForwardKinematics(model, data, q)
        for i in range(spec.n):
            ref = data.oMf[model.getFrameId(f"link{i + 1}")].homogeneous
            worst = max(worst, float(np.abs(T[i] - ref).max()))
    assert worst < 1e-12


def test_mass_matrix_matches_pinocchio(arms):
    spec, arm, model, data = arms
    worst = 0.0
    for q, _, _ in random_states(spec.n, 2):
        M = arm.mass_matrix(q)
        Mp = pin.crba(model, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        worst = max(worst, rel_err(M, Mp))
        assert np.array_equal(M, M.T)
    assert worst < RTOL, worst


def test_mass_matrix_equals_rnea_columns(arms):
    """M e_j = rnea(q, 0, e_j, 0): the Jacobian-sum M and the RNEA agree."""
    spec, arm, _, _ = arms
    worst = 0.0
    for q, _, _ in random_states(spec.n, 3):
        cols = np.column_stack([arm.rnea(q, np.zeros(spec.n), e, 0.0) for e in np.eye(spec.n)])
        worst = max(worst, rel_err(arm.mass_matrix(q), cols))
    assert worst < RTOL, worst


def test_gravity_and_coriolis_match_pinocchio(arms):
    spec, arm, model, data = arms
    worst_g = worst_c = 0.0
    for q, dq, _ in random_states(spec.n, 4):
        G = arm.gravity(q)
        Gp = pin.computeGeneralizedGravity(model, data, q)
        Cp = pin.nonLinearEffects(model, data, q, dq) - Gp
        worst_g = max(worst_g, rel_err(G, Gp))
        worst_c = max(worst_c, rel_err(arm.coriolis(q, dq), Cp))
    assert worst_g < RTOL, worst_g
    assert worst_c < RTOL, worst_c


def test_rnea_matches_pinocchio(arms):
    """Full inverse dynamics, and g_scale scales gravity only."""
    spec, arm, model, data = arms
    worst = worst_half = 0.0
    for q, dq, ddq in random_states(spec.n, 5):
        tau = arm.rnea(q, dq, ddq, 1.0)
        worst = max(worst, rel_err(tau, pin.rnea(model, data, q, dq, ddq)))
        half = arm.rnea(q, dq, ddq, 0.5)
        ref = arm.mass_matrix(q) @ ddq + arm.coriolis(q, dq) + 0.5 * arm.gravity(q)
        worst_half = max(worst_half, rel_err(half, ref))
    assert worst < RTOL, worst
    assert worst_half < RTOL, worst_half


def test_energies_match_pinocchio(arms):
    spec, arm, model, data = arms
    worst_k = worst_p = 0.0
    for q, dq, _ in random_states(spec.n, 6):
        ek = pin.computeKineticEnergy(model, data, q, dq)
        ep = pin.computePotentialEnergy(model, data, q)
        worst_k = max(worst_k, abs(arm.kinetic_energy(q, dq) - ek) / abs(ek))
        worst_p = max(worst_p, abs(arm.potential_energy(q) - ep) / max(abs(ep), 1.0))
    assert worst_k < RTOL, worst_k
    assert worst_p < RTOL, worst_p


def test_point_jacobian_finite_differences_and_pinocchio(arms):
    spec, arm, model, data = arms
    rng = np.random.default_rng(7)
    worst_fd = worst_pin = 0.0
    h = 1e-6
    for q, _, _ in random_states(spec.n, 8):
        link = int(rng.integers(1, spec.n + 1))
        p = rng.uniform(-0.2, 0.2, 3)
        J = arm.jacobian(q, link, p)
        # central differences of arm_point_position, O(h^2) ~ 1e-12 truncation
        Jfd = np.column_stack([(arm.point(q + h * e, link, p) - arm.point(q - h * e, link, p)) / (2 * h)
                               for e in np.eye(spec.n)])
        worst_fd = max(worst_fd, rel_err(J, Jfd))
        # pinocchio: a frame at p in DH frame `link`, linear part in world-aligned axes
        fid = model.getFrameId(f"link{link}")
        base = model.frames[fid]
        tmp = pin.Model(model)
        tid = tmp.addFrame(pin.Frame("p", base.parentJoint, fid, base.placement * pin.SE3(np.eye(3), p),
                                     pin.FrameType.OP_FRAME))
        tdata = tmp.createData()
        Jp = pin.computeFrameJacobian(tmp, tdata, q, tid, pin.LOCAL_WORLD_ALIGNED)[:3]
        worst_pin = max(worst_pin, rel_err(J, Jp))
        assert np.all(J[:, link:] == 0.0)
    assert worst_fd < 1e-8, worst_fd
    assert worst_pin < RTOL, worst_pin


def test_cholesky_factor_and_solve(arms):
    spec, arm, _, _ = arms
    worst = 0.0
    for q, _, ddq in random_states(spec.n, 9):
        M = arm.mass_matrix(q)
        rc, L = arm.cholesky(M)
        assert rc == 0
        x = arm.cholesky_solve(L, M @ ddq)
        worst = max(worst, rel_err(x, ddq), rel_err(L @ L.T, M))
    assert worst < 1e-9, worst
    A = -np.eye(spec.n)
    assert arm.cholesky(A)[0] == -1


@pytest.mark.parametrize("factory", ["paper_4dof_arm", "two_link_arm"])
def test_c_arm_matches_python_robot_model(factory, tmp_path):
    """The C model and cycle_runner.robot (used by IK and the stiffness model)
    agree on the project's own arms: tool position, Jacobian, RNEA, M."""
    from cycle_runner import robot
    model = getattr(robot, factory)()
    spec = ArmSpec(a=model.dh[:, 0], alpha=model.dh[:, 1], d=model.dh[:, 2], offset=model.dh[:, 3],
                   mass=model.mass, com=model.com, inertia=model.inertia, gravity=model.gravity)
    arm = CArm(build(tmp_path, spec.n), spec)
    worst = 0.0
    for q, dq, ddq in random_states(spec.n, 10):
        n = spec.n
        worst = max(worst,
                    rel_err(arm.point(q, n, model.tool_point), robot.tool_position(model, q)),
                    rel_err(arm.jacobian(q, n, model.tool_point), robot.point_jacobian(model, q)),
                    rel_err(arm.rnea(q, dq, ddq, 1.0), robot.inverse_dynamics(model, q, dq, ddq)),
                    rel_err(arm.mass_matrix(q), robot.mass_matrix(model, q)))
    assert worst < RTOL, worst
