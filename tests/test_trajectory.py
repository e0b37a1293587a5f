"""Closed curves, timing, inverse kinematics, the periodic joint reference and the push profile."""
from __future__ import annotations

import numpy as np
import pytest

from cycle_runner.disturbances import contact_force_profile, cycle_push_magnitudes, push_window
from cycle_runner.robot import paper_4dof_arm, tool_pitch, tool_position, two_link_arm
from cycle_runner.trajectory import (
    TrajectoryError, cartesian_reference, circle, ellipse, figure_eight, inverse_kinematics,
    joint_expression_reference, make_curve, periodic_derivatives, quintic_timing, rounded_rectangle,
    spline_curve,
)

ARM = paper_4dof_arm()
CENTRE = (0.20, 0.0, 0.12)
ELLIPSE = make_curve("ellipse", centre=CENTRE, semi_axes=(0.05, 0.04), start_angle=np.pi)


@pytest.fixture(scope="module")
def ellipse_ref():
    return cartesian_reference(ARM, ELLIPSE, duration=8.0, dwell=2.0, step=1e-3)


CURVES = [
    lambda s: circle(s, CENTRE, 0.04),
    lambda s: ellipse(s, CENTRE, (0.05, 0.04), np.pi, ccw=False),
    lambda s: rounded_rectangle(s, CENTRE, (0.10, 0.06), 0.005),
    lambda s: figure_eight(s, CENTRE, (0.05, 0.03)),
    lambda s: spline_curve(s, [(0.15, 0, 0.12), (0.2, -0.04, 0.12), (0.25, 0, 0.13), (0.2, 0.04, 0.12)]),
]


@pytest.mark.parametrize("curve", CURVES)
def test_curves_close_and_are_continuous(curve):
    s = np.linspace(0, 1, 20001)
    x = curve(s)
    assert np.linalg.norm(x[-1] - x[0]) < 1e-12
    # No jumps: consecutive samples within 2x the mean spacing.
    steps = np.linalg.norm(np.diff(x, axis=0), axis=1)
    assert steps.max() < 2.0 * steps.mean()


def test_ellipse_starts_left_and_runs_counter_clockwise():
    x = ELLIPSE(np.array([0.0, 0.25, 0.5]))
    np.testing.assert_allclose(x, [[0.15, 0, 0.12], [0.20, -0.04, 0.12], [0.25, 0, 0.12]], atol=1e-15)


def test_rounded_rectangle_geometry():
    W, H, r = 0.10, 0.06, 0.005
    s = np.linspace(0, 1, 200001)
    x = rounded_rectangle(s, (0, 0, 0), (W, H), r)
    length = np.linalg.norm(np.diff(x, axis=0), axis=1).sum()
    assert length == pytest.approx(2 * (W - 2 * r) + 2 * (H - 2 * r) + 2 * np.pi * r, rel=1e-8)
    np.testing.assert_allclose(np.abs(x[:, :2]).max(axis=0), [W / 2, H / 2], atol=1e-12)
    np.testing.assert_allclose(x[0], [-W / 2, 0, 0], atol=1e-15)


def test_quintic_timing_rest_to_rest():
    t = np.array([0.0, 4.0, 8.0 - 1e-12, 8.0, 9.0])
    s, ds, dds = quintic_timing(t, 8.0, 2.0)
    np.testing.assert_allclose(s, [0, 0.5, 1, 0, 0], atol=1e-10)
    np.testing.assert_allclose(ds[[0, 2, 3, 4]], 0, atol=1e-10)
    assert ds[1] == pytest.approx(30 / 16 / 8)            # peak rate 15 / (8 D)
    np.testing.assert_allclose(dds, 0, atol=1e-10)        # zero at the ends and at mid-stroke
    tt = np.linspace(0.1, 7.9, 50)
    e = 1e-6
    s_p, s_m = quintic_timing(tt + e, 8.0)[0], quintic_timing(tt - e, 8.0)[0]
    assert np.abs((s_p - s_m) / (2 * e) - quintic_timing(tt, 8.0)[1]).max() < 1e-8


def test_reference_closes_with_continuous_derivatives(ellipse_ref):
    r = ellipse_ref
    h = r.step
    assert len(r.t) == 10000 and r.period == pytest.approx(10.0)
    np.testing.assert_allclose(r.x[0], [0.15, 0, 0.12], atol=1e-15)
    # Across the boundary (sample N-1 -> sample 0 of the next cycle) the jump is no
    # bigger than between neighbouring samples inside the cycle.
    for y in (r.q, r.dq, r.ddq):
        inner = np.abs(np.diff(y, axis=0)).max()
        assert np.abs(y[0] - y[-1]).max() <= inner + 1e-15
    # At rest at the start (dwell): dq = ddq = 0 there.
    assert np.abs(r.dq[0]).max() < 1e-9 and np.abs(r.ddq[0]).max() < 1e-6
    # The derivatives are those of q: central differences, wrap-around included.
    fd = (np.roll(r.q, -1, 0) - np.roll(r.q, 1, 0)) / (2 * h)
    assert np.abs(fd - r.dq).max() < 2e-6
    fd2 = (np.roll(r.dq, -1, 0) - np.roll(r.dq, 1, 0)) / (2 * h)
    assert np.abs(fd2 - r.ddq).max() < 1e-3
    # Joint path tracks the curve exactly at the samples.
    assert np.abs(tool_position(ARM, r.q) - r.x).max() < 1e-12
    np.testing.assert_allclose(tool_pitch(ARM, r.q), np.pi / 2, atol=1e-12)


def test_ik_round_trip():
    # Elbow-up poses -> (x, pitch) -> IK recovers the pose and the point.
    rng = np.random.default_rng(5)
    q0 = np.column_stack([rng.uniform(-1, 1, 200), rng.uniform(0.2, 1.2, 200),
                          rng.uniform(-2.2, -0.3, 200), rng.uniform(-1.0, 0.5, 200)])
    x, pitch = tool_position(ARM, q0), tool_pitch(ARM, q0)
    q = inverse_kinematics(ARM, x, pitch)
    assert np.abs(tool_position(ARM, q) - x).max() < 1e-9
    assert np.abs(tool_pitch(ARM, q) - pitch).max() < 1e-12
    assert np.abs(q - q0).max() < 1e-9


def test_ik_with_tool_offset_converges():
    from dataclasses import replace
    arm = replace(ARM, tool_point=np.array([0.01, 0.005, 0.008]))
    x = np.array([[0.2, 0.03, 0.1]])
    q = inverse_kinematics(arm, x, 1.4)
    assert np.abs(tool_position(arm, q) - x).max() < 1e-9


def test_unreachable_point_names_the_first_bad_one():
    big = make_curve("ellipse", centre=(0.2, 0, 0.12), semi_axes=(0.3, 0.04), start_angle=np.pi)
    with pytest.raises(TrajectoryError) as err:
        cartesian_reference(ARM, big, 8.0, 2.0, 1e-3)
    msg = str(err.value)
    # Find the first unreachable sample independently: wrist more than a2 + a3 from the shoulder.
    t = np.arange(10000) * 1e-3
    x = big(quintic_timing(t, 8.0, 2.0)[0])
    wrist = np.hypot(np.hypot(x[:, 0], x[:, 1]), x[:, 2] + 0.05 - 0.25)
    k = int(np.argmax(wrist > 0.30))
    assert k > 0
    assert msg.startswith(f"point {k} at t = {t[k]:.4f} s, x = (")
    assert "out of reach" in msg


def test_joint_limit_names_the_joint():
    from dataclasses import replace
    arm = replace(ARM, joint_limits=np.array([[-2.6, 2.6], [-2.6, 2.6], [-1.5, 2.6], [-2.6, 2.6]]))
    with pytest.raises(TrajectoryError, match=r"joint 3 = -1\.9\d+ rad outside its limits \[-1\.5000, 2\.6000\]"):
        cartesian_reference(arm, ELLIPSE, 8.0, 2.0, 1e-3)


def test_expression_reference_two_link():
    ref = joint_expression_reference(["cos(0.5*t)", "2*sin(0.5*t)"], ["-0.5*sin(0.5*t)", "cos(0.5*t)"],
                                     ["-0.25*cos(0.5*t)", "-0.5*sin(0.5*t)"], 20.0, 1e-3, arm=two_link_arm())
    assert ref.q.shape == (20000, 2)
    k = 12345
    np.testing.assert_allclose(ref.q[k], [np.cos(6.1725), 2 * np.sin(6.1725)], atol=1e-12)
    np.testing.assert_allclose(ref.ddq[k], [-0.25 * np.cos(6.1725), -0.5 * np.sin(6.1725)], atol=1e-12)
    np.testing.assert_allclose(ref.x[0], [2 * np.cos(1), 2 * np.sin(1), 0], atol=1e-12)


@pytest.mark.parametrize("expr,needle", [("cos(0.5*t", "syntax error"), ("os.system(1)", "unknown name 'os'"),
                                         ("().__class__", "only arithmetic"), ("log(t-1)", "not finite")])
def test_bad_expression_is_named(expr, needle):
    with pytest.raises(TrajectoryError) as err:
        joint_expression_reference([expr, "t"], ["0", "1"], ["0", "0"], 2.0, 1e-3, consistency_tol=1e9)
    assert str(err.value).startswith(f"q[1] {expr!r}:") and needle in str(err.value)


def test_inconsistent_derivative_expression_is_an_error():
    with pytest.raises(TrajectoryError, match=r"dq\[2\] 'cos\(t\)' is not the time derivative"):
        joint_expression_reference(["sin(t)", "2*sin(t)"], ["cos(t)", "cos(t)"], ["-sin(t)", "-sin(t)"], 5.0, 1e-3)


def test_periodic_derivatives_of_a_sine():
    h = 1e-3
    t = np.arange(10000) * h
    y = np.sin(2 * np.pi * 0.3 * t)
    dy, ddy = periodic_derivatives(y, h)
    w = 2 * np.pi * 0.3
    assert np.abs(dy - w * np.cos(w * t)).max() < 1e-8
    assert np.abs(ddy + w**2 * y).max() < 1e-5


def test_push_profile_is_smooth_and_shaped():
    h = 1e-3
    t = np.arange(10000) * h
    F = contact_force_profile(t, 20.0, (-0.6, -0.8, 0.0))
    assert np.abs(F).max() == pytest.approx(16.0)                  # 0.8 * 20 N
    np.testing.assert_allclose(F[6000], [-12.0, -16.0, 0.0], atol=1e-12)
    assert np.all(F[:4800] == 0) and np.all(F[8600:] == 0)
    w = push_window(t, (4.8, 5.2), (8.2, 8.6))
    dw = np.diff(w) / h
    ddw = np.diff(dw) / h
    # C2: the second difference stays bounded by the analytic peak 10 sqrt(3)/3 / 0.4^2 (~36.1 1/s^2).
    assert np.abs(dw).max() == pytest.approx(1.875 / 0.4, rel=1e-4)
    assert np.abs(ddw).max() < 36.1 * 1.001
    assert np.abs(np.diff(ddw)).max() < 1.0                       # no jump in the second derivative


def test_cycle_push_magnitudes_seeded_uniform():
    m = cycle_push_magnitudes(20.0, 2.0, 1000, seed=42)
    assert m.shape == (1000,) and m.min() >= 18.0 and m.max() <= 22.0
    assert m.mean() == pytest.approx(20.0, abs=0.15)
    np.testing.assert_array_equal(cycle_push_magnitudes(20, 2, 10, 42), m[:10])
    assert cycle_push_magnitudes(seed=1)[0] != cycle_push_magnitudes(seed=2)[0]
