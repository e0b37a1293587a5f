"""Between-cycle learning on static toy plants, and the Q filter's zero phase and periodicity."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from cycle_runner.disturbances import contact_force_profile
from cycle_runner.learning import (
    LEARNERS, LEARNING_METHODS, CycleObservation, IlcLearner, StiffnessLearner, StiffnessThenIlc,
    make_learner,
)
from cycle_runner.scenario import LEARNING, Cycle, load_scenario
from cycle_runner.robot import paper_4dof_arm, point_jacobian, tool_position
from cycle_runner.stiffness import joint_deflection
from cycle_runner.trajectory import cartesian_reference, make_curve, periodic_lowpass

ARM = paper_4dof_arm()
CLOSED = Path(__file__).resolve().parent.parent / "scenarios" / "closed_curve.yaml"


@pytest.fixture(scope="module")
def ref():
    curve = make_curve("ellipse", centre=(0.2, 0, 0.12), semi_axes=(0.05, 0.04), start_angle=np.pi)
    return cartesian_reference(ARM, curve, 8.0, 2.0, 1e-3)


def _rms(e):
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def _obs(ref, u, tool, disturbance=None):
    z = np.zeros_like(ref.q)
    return CycleObservation(ref.t, ref.q + u, ref.q + u, tool, ref.x,
                            z if disturbance is None else disturbance, z)


def _run_linear(ref, learner, d, cycles=10):
    """Static linear plant: tool = x_c + J(q_c) (u + d)."""
    J = point_jacobian(ARM, ref.q)
    u = np.zeros_like(ref.q)
    errs = []
    for _ in range(cycles):
        tool = ref.x + np.einsum("kin,kn->ki", J, u + d)
        errs.append(_rms(ref.x - tool))
        u = learner.update(_obs(ref, u, tool))
    return np.array(errs)


def test_ilc_converges_geometrically_on_a_linear_static_plant(ref):
    t = ref.t
    # Joint disturbance at 0.1-0.3 Hz (well inside Q's pass band), pitch included.
    d = np.column_stack([1e-3 * np.sin(2 * np.pi * 0.1 * t + k) + 5e-4 * np.cos(2 * np.pi * 0.1 * (k % 3 + 1) * t)
                         for k in range(4)])
    e = _run_linear(ref, IlcLearner(ARM, ref), d)
    ratio = e[1:] / e[:-1]
    # Each cycle keeps 1 - gain = 10 % of the error (the 10 ms lead costs 0.04 %).
    np.testing.assert_allclose(ratio[:3], 0.1, atol=0.002)
    # Down to the floor Q leaves: (1 - |H|^2) at <= 0.3 Hz, measured 2.7e-5 of the first cycle.
    assert e[-1] / e[0] < 4e-5
    assert e[-1] / e[0] > 1e-5


def test_ilc_on_the_push_deflection_leaves_the_q_floor(ref):
    J = point_jacobian(ARM, ref.q)
    d = joint_deflection(J, ARM.stiffness, contact_force_profile(ref.t, 20.0, (-0.6, -0.8, 0.0)))
    e = _run_linear(ref, IlcLearner(ARM, ref), d, cycles=6)
    assert e[0] == pytest.approx(1.637e-3, abs=0.001e-3)    # m, RMS over the cycle
    # The 0.4 s ramps have content above 3 Hz that Q removes: floor 1.5 %.
    assert e[-1] / e[0] == pytest.approx(0.0153, abs=0.001)


def test_q_filter_is_zero_phase(ref):
    t = ref.t
    learner = IlcLearner(ARM, ref)
    f = 1.0                                                   # Hz, below the 3 Hz cutoff
    y = learner.q_filter(np.sin(2 * np.pi * f * t)[:, None])[:, 0]
    s, c = np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)
    phase = np.arctan2(y @ c, y @ s)
    gain = np.hypot(y @ s, y @ c) / (s @ s)
    assert abs(phase) < 1e-6
    # |H|^2 of the 2nd-order Butterworth: 1 / (1 + (f / fc)^4) = 0.98780 (bilinear warping ~1e-5).
    assert gain == pytest.approx(1 / (1 + (1 / 3) ** 4), abs=1e-4)
    assert np.abs(y - gain * s).max() < 1e-12


def test_q_filter_is_periodic_without_edge_transient(ref):
    h = ref.step
    t = ref.t
    # A cycle signal that does not start at zero and has a sharp feature.
    y = np.cos(2 * np.pi * 0.1 * t) + contact_force_profile(t, 1.0, (1, 0, 0))[:, 0]
    out = periodic_lowpass(y, h, 3.0)
    sos = signal.butter(2, 3.0, fs=1 / h, output="sos")
    tiled = signal.sosfiltfilt(sos, np.tile(y, 5))[2 * len(y):3 * len(y)]
    assert np.abs(out - tiled).max() < 1e-9                  # filtfilt on the repeated cycle
    assert abs(out[0] - out[-1]) < 1e-4                      # continuous across the boundary
    # Whereas filtfilt on one cycle alone bends both ends.
    plain = signal.sosfiltfilt(sos, y)
    assert np.abs(plain - tiled)[:50].max() > 1e-4


def _elastic_plant(ref, u, F):
    """Static elastic plant: links at q_ref + K^-1 J^T F; the observer sees J^T F exactly."""
    J = point_jacobian(ARM, ref.q)
    tool = tool_position(ARM, ref.q + u + joint_deflection(J, ARM.stiffness, F))
    return tool, np.einsum("kin,ki->kn", J, F)


def test_stiffness_then_ilc(ref):
    push = [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    learner = StiffnessThenIlc(ARM, ref)
    u = np.zeros_like(ref.q)
    errs, u_s = [], None
    for k, m in enumerate(push):
        F = contact_force_profile(ref.t, m, (-0.6, -0.8, 0.0))
        tool, dist = _elastic_plant(ref, u, F)
        errs.append(_rms(ref.x - tool))
        u = learner.update(_obs(ref, u, tool, dist))
        if k == 0:
            u_s = u.copy()
    e = np.array(errs) / errs[0]
    assert errs[0] == pytest.approx(1.633e-3, abs=0.001e-3)   # nonlinear kinematics
    assert e[1] < 0.005                                     # S alone: measured 0.31 %
    assert e[-1] < 0.65 * e[1]                              # ILC on the residual: 0.17 %
    np.testing.assert_array_equal(learner._u_s, u_s)        # S computed once, from cycle 1


def test_updating_s_and_ilc_from_the_same_cycle_double_counts(ref):
    # Why StiffnessThenIlc waits: adding S and an ILC step from cycle 1 overcorrects.
    F = contact_force_profile(ref.t, 20.0, (-0.6, -0.8, 0.0))
    tool, dist = _elastic_plant(ref, np.zeros_like(ref.q), F)
    obs = _obs(ref, np.zeros_like(ref.q), tool, dist)
    both = StiffnessLearner(ARM, ref).update(obs) + IlcLearner(ARM, ref).update(obs)
    e_both = _rms(ref.x - _elastic_plant(ref, both, F)[0]) / _rms(ref.x - tool)
    e_seq = _rms(ref.x - _elastic_plant(ref, StiffnessThenIlc(ARM, ref).update(obs), F)[0]) / _rms(ref.x - tool)
    assert e_both > 0.85 and e_seq < 0.01


def test_stiffness_every_cycle_tracks_the_last_push(ref):
    learner = StiffnessLearner(ARM, ref)
    u = np.zeros_like(ref.q)
    errs = []
    for m in (20.0, 21.0, 19.0):
        F = contact_force_profile(ref.t, m, (-0.6, -0.8, 0.0))
        tool, dist = _elastic_plant(ref, u, F)
        errs.append(_rms(ref.x - tool))
        u = learner.update(_obs(ref, u, tool, dist))
    # What is left is the change of push: |F_k - F_k-1| / F of the first error (5 %, 10 %).
    assert errs[1] / errs[0] == pytest.approx(1 / 20, abs=0.01)
    assert errs[2] / errs[0] == pytest.approx(2 / 20, abs=0.01)


def test_make_learner_and_offsets(ref):
    assert np.all(make_learner("none", ARM, ref).update(None) == 0)
    assert make_learner("stiffness+ilc", ARM, ref, gain=0.5).ilc.gain == 0.5
    with pytest.raises(ValueError, match="unknown learning method 'pid'"):
        make_learner("pid", ARM, ref)
    u = 1e-3 * np.sin(2 * np.pi * 0.2 * ref.t)[:, None] * np.ones(4)
    off = IlcLearner.offset(u, ref.step)
    assert np.abs(off.dq - 2e-3 * np.pi * 0.2 * np.cos(2 * np.pi * 0.2 * ref.t)[:, None]).max() < 1e-10


# ----------------------------------------------------------------------------- the registry

@pytest.mark.parametrize("name", LEARNING_METHODS)
def test_every_registered_learner_builds_from_the_scenario_defaults(ref, name):
    spec = LEARNERS[name]
    assert spec.name == name and spec.summary and "\n" not in spec.summary
    cycle = Cycle(learning=name)
    keywords = spec.keywords(cycle)
    assert sorted(keywords) == sorted(spec.params)
    assert all(f.startswith("cycle.") for f in spec.scenario_fields)
    learner = make_learner(name, ARM, ref, **keywords)
    assert type(learner) is spec.cls and learner.name == name
    z = np.zeros_like(ref.q)
    u = learner.update(CycleObservation(ref.t, ref.q, ref.q, ref.x + 1e-4, ref.x, z + 0.1, z))
    assert u.shape == ref.q.shape and np.isfinite(u).all()


@pytest.mark.parametrize("name", LEARNING_METHODS)
def test_needs_tool_sensor_says_whether_the_tool_reading_matters(ref, name):
    """Two learners see the same cycles but for the tool reading: their second corrections
    differ exactly when the method declares it needs the tool sensor."""
    spec = LEARNERS[name]
    z = np.zeros_like(ref.q)
    disturbance = 0.2 * np.sin(2 * np.pi * 0.1 * ref.t)[:, None] * np.ones(ARM.ndof)
    corrections = []
    for tool_offset in (0.0, 1e-3):
        learner = make_learner(name, ARM, ref, **spec.keywords(Cycle(learning=name)))
        tool = ref.x + tool_offset * np.sin(2 * np.pi * 0.2 * ref.t)[:, None]
        obs = CycleObservation(ref.t, ref.q, ref.q, tool, ref.x, disturbance, z)
        learner.update(obs)
        corrections.append(learner.update(obs))
    moved = float(np.abs(corrections[1] - corrections[0]).max())
    if spec.needs_tool_sensor:
        assert moved > 1e-5
    else:
        assert moved == 0.0


def test_scenario_validation_allows_exactly_the_registered_learners():
    assert LEARNING == LEARNING_METHODS == tuple(LEARNERS)


@pytest.mark.parametrize("name", LEARNING_METHODS)
def test_a_scenario_file_may_name_every_registered_learner(tmp_path, name):
    text = CLOSED.read_text()
    assert "  learning: online\n" in text
    f = tmp_path / "closed_curve.yaml"
    f.write_text(text.replace("  learning: online\n", f"  learning: {name}\n"))
    (tmp_path / "robots").symlink_to(CLOSED.parent / "robots")
    assert load_scenario(f).cycle.learning == name


# ---------------------------------------------------------------- open references, bounds, saturation

def _open_reference(T: float = 4.0, h: float = 1e-3):
    """A 2-link joint reference of expressions, open (it does not return to its start)."""
    from cycle_runner.robot import two_link_arm
    from cycle_runner.trajectory import joint_expression_reference
    arm = two_link_arm()
    return arm, joint_expression_reference(["cos(0.5*t)", "2*sin(0.5*t)"], ["-0.5*sin(0.5*t)", "cos(0.5*t)"],
                                           ["-0.25*cos(0.5*t)", "-0.5*sin(0.5*t)"], T, h, arm=arm)


def test_open_lowpass_keeps_a_ramp_and_its_ends():
    from cycle_runner.trajectory import open_lowpass
    h = 1e-3
    t = np.arange(2000) * h
    y = (0.3 + 2.0 * t)[:, None]
    out = open_lowpass(y, h, 3.0)
    # Point reflection at the ends keeps a straight line exactly; the periodic filter
    # would pull both ends towards each other (a jump of 4 at the wrap).
    assert np.abs(out - y).max() < 1e-6        # the filter's start-up leaves 2e-7 of a 4 ramp
    assert np.abs(periodic_lowpass(y, h, 3.0) - y).max() > 0.5


def test_open_lowpass_is_zero_phase_with_the_butterworth_gain():
    from cycle_runner.trajectory import open_lowpass
    h = 1e-3
    t = np.arange(20000) * h
    y = open_lowpass(np.sin(2 * np.pi * 1.0 * t)[:, None], h, 3.0)[:, 0]
    mid = slice(5000, 15000)                                  # away from the edges
    s, c = np.sin(2 * np.pi * t[mid]), np.cos(2 * np.pi * t[mid])
    assert abs(np.arctan2(y[mid] @ c, y[mid] @ s)) < 1e-4
    assert np.hypot(y[mid] @ s, y[mid] @ c) / (s @ s) == pytest.approx(1 / (1 + (1 / 3) ** 4), abs=1e-3)


def test_open_shift_holds_the_end_instead_of_wrapping():
    from cycle_runner.trajectory import open_shift
    y = np.arange(10.0)
    assert open_shift(y, 0.003, 1e-3).tolist() == [3, 4, 5, 6, 7, 8, 9, 9, 9, 9]


def test_joint_offset_on_an_open_reference_has_the_spline_derivatives():
    from cycle_runner.trajectory import JointOffset
    h = 1e-3
    t = np.arange(3000) * h
    q = np.column_stack([t**2, np.sin(t)])                    # does not close: periodic would wrap
    off = JointOffset.from_samples(q, h, periodic=False)
    np.testing.assert_allclose(off.dq[:, 0], 2 * t, atol=1e-9)
    np.testing.assert_allclose(off.ddq[:, 0], 2.0, atol=1e-6)
    np.testing.assert_allclose(off.dq[:, 1], np.cos(t), atol=1e-8)
    periodic = JointOffset.from_samples(q, h)
    assert np.abs(periodic.dq[:, 0] - 2 * t).max() > 1.0


def test_damped_inverse_is_the_pseudoinverse_away_from_singular_poses_and_bounded_near_them():
    from cycle_runner.learning import damped_pseudoinverse
    arm, ref = _open_reference()
    J = point_jacobian(arm, ref.q)                            # q2 = 0 at t = 0: stretched, singular
    S = np.linalg.svd(J, compute_uv=False)
    assert S[0, -1] < 1e-12
    Jd = damped_pseudoinverse(J, 0.02)
    eps = 0.02 * S.max()
    gains = np.linalg.svd(Jd, compute_uv=False).max(axis=1)
    assert gains.max() <= 1 / eps * (1 + 1e-9)
    # 1 ms later (q2 = 1 mrad), 0.1 mm along the weak direction moves the joints by at most
    # 0.1 mm / eps = 2 mrad; the undamped inverse makes it 0.2 rad.
    U = np.linalg.svd(J[1])[0]
    e = 1e-4 * U[:, 1]
    assert np.abs(Jd[1] @ e).max() <= 1e-4 / eps
    assert np.abs(np.linalg.pinv(J[1]) @ e).max() > 0.1
    far = S[:, -1] > eps
    np.testing.assert_allclose(Jd[far], np.linalg.pinv(J[far]), atol=1e-9)


def test_ilc_on_an_open_reference_does_not_wrap_the_end_error_to_the_start():
    arm, ref = _open_reference()
    learner = IlcLearner(arm, ref, use_pitch=False, max_step=None)
    assert not ref.periodic
    e = np.zeros((len(ref.t), 3))
    e[-300:, 1] = 1e-3                                        # an error only in the last 0.3 s
    z = np.zeros_like(ref.q)
    u = learner.update(CycleObservation(ref.t, ref.q, ref.q, ref.x - e, ref.x, z, z))
    assert np.abs(u[:1000]).max() < 1e-9                      # the first second is untouched
    assert np.abs(u[-200:]).max() > 1e-4


def test_ilc_change_per_cycle_is_bounded():
    u_max = 0.02
    arm, ref = _open_reference()
    learner = IlcLearner(arm, ref, use_pitch=False, max_step=u_max)
    z = np.zeros_like(ref.q)
    tool = ref.x + np.array([0.0, 0.5, 0.0])                  # half a metre off all along
    u1 = learner.update(CycleObservation(ref.t, ref.q, ref.q, tool, ref.x, z, z))
    assert 0.5 * u_max < np.abs(u1).max() <= u_max * (1 + 1e-9)
    u2 = learner.update(CycleObservation(ref.t, ref.q, ref.q, tool, ref.x, z, z))
    assert np.abs(u2 - u1).max() <= u_max * (1 + 1e-9)


def test_samples_in_saturation_are_not_learned_from(ref):
    learner = IlcLearner(ARM, ref)
    z = np.zeros_like(ref.q)
    sat = np.zeros(len(ref.t), bool)
    sat[4000:6000] = True
    tool = ref.x.copy()
    tool[4000:6000, 0] += 2e-3                                 # the error is only where it saturated
    u = learner.update(CycleObservation(ref.t, ref.q, ref.q, tool, ref.x, z, z, saturated=sat))
    assert np.abs(u).max() < 1e-12
    u = IlcLearner(ARM, ref).update(CycleObservation(ref.t, ref.q, ref.q, tool, ref.x, z, z))
    assert np.abs(u).max() > 1e-3                              # without the mask it learns it


def test_stiffness_learner_bridges_saturated_samples(ref):
    from cycle_runner.learning import bridge_gaps
    y = np.column_stack([np.arange(10.0), np.zeros(10)])
    keep = np.ones(10, bool)
    keep[3:6] = False
    y_bad = y.copy()
    y_bad[3:6] = 1e6
    np.testing.assert_array_equal(bridge_gaps(y_bad, keep), y)


def test_learner_state_round_trips(ref):
    z = np.zeros_like(ref.q)
    tool = ref.x + 1e-3
    obs = CycleObservation(ref.t, ref.q, ref.q, tool, ref.x, z + 0.1, z)
    a = StiffnessThenIlc(ARM, ref)
    a.update(obs)
    a.update(obs)
    b = StiffnessThenIlc(ARM, ref)
    b.load_state(a.state())
    np.testing.assert_array_equal(a.update(obs), b.update(obs))


def test_stiffness_correction_change_per_cycle_is_bounded(ref):
    z = np.zeros_like(ref.q)
    huge = np.full_like(ref.q, 500.0)                        # 500 N m of "disturbance" everywhere
    obs = CycleObservation(ref.t, ref.q, ref.q, ref.x, ref.x, huge, z)
    s = StiffnessLearner(ARM, ref, max_step=0.05)
    u1 = s.update(obs)
    assert np.abs(u1).max() == pytest.approx(0.05)
    assert np.abs(s.update(obs) - u1).max() == pytest.approx(0.05)
    assert np.abs(StiffnessLearner(ARM, ref, max_step=None).update(obs)).max() > 0.1
