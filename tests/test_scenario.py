"""Scenario loading: the shipped scenarios, and one exact one-line message per kind of mistake."""
from __future__ import annotations

import math
import re
from dataclasses import FrozenInstanceError, fields
from pathlib import Path

import numpy as np
import pytest

from cycle_runner.laws import LAW_NAMES
from cycle_runner.robot import paper_4dof_arm, point_position, two_link_arm
from cycle_runner.scenario import (
    ClosedCurve, JointTrajectory, ScenarioError, gain_names, load_scenario, with_overrides,
)
from cycle_runner.variables import LAWS, controller_variables

ROOT = Path(__file__).resolve().parents[1]
CLOSED_CURVE = ROOT / "scenarios" / "closed_curve.yaml"
TWO_LINK = ROOT / "scenarios" / "two_link.yaml"


def _same_arm(a, b) -> None:
    for f in fields(b):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(y, np.ndarray):
            assert x.shape == y.shape, f.name
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-15, err_msg=f.name)
        else:
            assert x == y, f.name


# ------------------------------------------------------------------------------------------
# The shipped scenarios


def test_closed_curve_loads_with_design_defaults():
    s = load_scenario(CLOSED_CURVE)
    assert s.name == "closed_curve" and s.ndof == 4
    assert s.text == CLOSED_CURVE.read_text()
    # The robot lives in its own file; both are kept for the log attachment.
    assert [src.path.name for src in s.sources] == ["closed_curve.yaml", "paper_4dof.yaml"]
    _same_arm(s.robot, paper_4dof_arm())
    # docs/defaults.md#robot: the column's centre of mass is 0.15 m up, links 2-4's at 0.075/0.090/0.030 m out.
    q0 = np.zeros(4)
    assert point_position(s.robot, q0, 1, s.robot.com[0]) == pytest.approx([0, 0, 0.15], abs=1e-12)
    for link, x in ((2, 0.075), (3, 0.15 + 0.090), (4, 0.30 + 0.030)):
        assert point_position(s.robot, q0, link, s.robot.com[link - 1]) == pytest.approx([x, 0, 0.25], abs=1e-12)

    c = s.trajectory
    assert isinstance(c, ClosedCurve)
    assert (c.shape, c.center, c.semi_axes, c.start) == ("ellipse", (0.2, 0.0, 0.12), (0.05, 0.04), (0.15, 0.0, 0.12))
    assert (c.direction, c.elbow, c.timing, c.duration, c.dwell, s.period) == ("ccw", "up", "quintic", 8.0, 2.0, 10.0)
    assert c.tool_pitch == pytest.approx(-math.pi / 2) and c.tool_pitch_down == pytest.approx(math.pi / 2)
    assert c.start_angle == pytest.approx(math.pi)

    d = s.disturbances
    assert (d.torque_error.amplitude, d.torque_error.shape, d.torque_error.period) == (0.2, "sine", 2.0)
    assert d.torque_error.shape_code == 1
    assert d.contact is not None
    assert (d.contact.magnitude, d.contact.variation, d.contact.link) == (20.0, 2.0, 4)
    assert d.contact.direction == pytest.approx((-0.6, -0.8, 0.0))
    assert d.contact.point == (0.0, 0.0, 0.0)
    assert (d.contact.ramp_on, d.contact.ramp_off) == ((4.8, 5.2), (8.2, 8.6))
    assert (s.uncertainty.inertial, s.cosim.hold, s.cosim.step, s.cosim.substeps) == (0.15, 2.0, 0.001, 4)
    assert (s.cycle.iterations, s.cycle.learning) == (10, "online")
    assert (s.cycle.ilc.gain, s.cycle.ilc.lead, s.cycle.ilc.q_cutoff) == (0.9, 0.01, 3.0)

    ctl = s.controller
    assert ctl.law == "fastsmc" and ctl.law_code == LAWS["fastsmc"]
    assert ctl.gains == {"lambda": 20.0, "eps_phi": 3e-3, "eps": 450.0, "L_max": 2000.0}
    assert ctl.for_law("smc").gains == {"lambda": 150.0, "smc_k": 200.0, "smc_phi": 0.4}
    assert ctl.for_law("stsmc").gains == {"lambda": 20.0, "stsmc_omega0": 600.0}
    # Unnamed gains fall back to the controller FMU's start values.
    assert ctl.all_gains(4)["beta0"] == 1.99 and ctl.all_gains(4)["lambda"] == 20.0


def test_two_link_loads_as_documented():
    s = load_scenario(TWO_LINK)
    assert s.name == "two_link" and s.ndof == 2 and s.robot.rigid
    _same_arm(s.robot, two_link_arm())
    t = s.trajectory
    assert isinstance(t, JointTrajectory)
    assert t.q == ("cos(0.5*t)", "2*sin(0.5*t)") and t.initial_q == (0.5, 0.5) and t.duration == 20.0
    te = s.disturbances.torque_error
    assert (te.amplitude, te.shape, te.period, te.width, te.shape_code) == (0.2, "sin2_pulse", 2.0, 0.5, 2)
    assert s.disturbances.contact is None
    assert (s.cycle.iterations, s.cycle.learning, s.cosim.hold, s.uncertainty.inertial) == (1, "none", 0.0, 0.15)
    fast = s.controller.gains
    assert fast["eps_phi"] == 3e-4 and fast["fuzzy_delta"] == 500.0 and fast["L_max"] == 50.0
    assert s.controller.for_law("stsmc").gains == {"lambda": 5.0, "stsmc_omega0": 40.0}
    assert s.controller.for_law("smc").gains == {"lambda": 5.0, "smc_k": 8.0, "smc_phi": 0.005}
    # The 2-link gains are the FMU's start values (docs/defaults.md#controller-fmu): the file states
    # them, it does not change them.
    cv = controller_variables(2)
    assert all(cv.variable(k).start == v for k, v in fast.items())


def test_scenario_is_frozen_and_knows_where_fields_are():
    s = load_scenario(TWO_LINK)
    with pytest.raises(FrozenInstanceError):
        s.name = "x"  # type: ignore[misc]
    lines = TWO_LINK.read_text().splitlines()
    where = s.where("controller.gains_by_law.smc.smc_k")
    assert lines[int(where.rsplit(":", 1)[1]) - 1].strip().startswith("smc_k:")
    assert str(s.error("trajectory.q[2]", "bad", "good")).startswith(f"{TWO_LINK}:")


def test_overrides():
    s = load_scenario(CLOSED_CURVE)
    o = with_overrides(s, iterations=3, learning="ilc", law="smc", out="/tmp/x")
    assert (o.cycle.iterations, o.cycle.learning, o.controller.law, str(o.logging.dir)) == (3, "ilc", "smc", "/tmp/x")
    assert o.controller.gains == {"lambda": 150.0, "smc_k": 200.0, "smc_phi": 0.4}
    assert s.cycle.iterations == 10  # the original is untouched
    with pytest.raises(ScenarioError, match=r"controller\.law \(--law\): unknown law 'fast' \(did you mean 'fastsmc'\?\); "
                                            rf"allowed: {', '.join(LAW_NAMES)}$"):
        with_overrides(s, law="fast")
    with pytest.raises(ScenarioError, match=r"cycle\.iterations \(--iterations\): 0 is out of range"):
        with_overrides(s, iterations=0)


def test_gain_keys_are_the_controller_tuning_parameters():
    names = gain_names(4)
    assert {"lambda", "psi", "beta", "eps_phi", "smc_k", "stsmc_omega0", "L_max", "fuzzy_delta"} <= set(names)
    assert not {"tau_max", "mass", "coulomb_velocity", "law", "mpc_kp", "q_ref"} & set(names)


# ------------------------------------------------------------------------------------------
# Mistakes: each is one line, file:line: field: what; allowed: what


BASE = """\
name: t
robot:
  dh:
    - [1.0, 0.0, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
  links:
    - {mass: 1.0, com: [-0.5, 0, 0], inertia: [0, 1/12, 1/12, 0, 0, 0]}
    - {mass: 1.0, com: [-0.5, 0, 0], inertia: [0, 1/12, 1/12, 0, 0, 0]}
  stiffness: [300, 300]
  motor_inertia: [0.02, 0.02]
  tau_max: [10, 10]
trajectory:
  kind: joint
  q: ["cos(t)", "sin(t)"]
  dq: ["-sin(t)", "cos(t)"]
  ddq: ["-cos(t)", "-sin(t)"]
  duration: 2.0
controller:
  law: fastsmc
  gains: {lambda: 5}
cycle:
  iterations: 3
  learning: none
"""
ROBOT_KEYS = ("name, dh, links, gravity, tool_point, joint_model, stiffness, spring_damping, motor_inertia, "
              "motor_viscous, motor_coulomb, link_viscous, link_coulomb, tau_max, coulomb_velocity, joint_limits, "
              "dh_convention, tool_axis, rest_pose")


def _edit(text: str, line: int, new: str | None) -> str:
    """Replace (or, with None, delete) 1-based line `line`."""
    rows = text.splitlines()
    assert 1 <= line <= len(rows)
    rows[line - 1:line] = [] if new is None else new.splitlines()
    return "\n".join(rows) + "\n"


def _error(tmp_path: Path, text: str, name: str = "s.yaml") -> tuple[str, str]:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    msg = str(info.value)
    assert "\n" not in msg
    assert re.fullmatch(r".+?:\d+: \S.*?: .+; allowed: .+", msg), msg
    return msg, str(p)


def test_base_is_valid(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(BASE)
    s = load_scenario(p)
    assert s.ndof == 2 and s.controller.gains == {"lambda": 5.0} and s.cycle.iterations == 3
    assert s.disturbances.contact is None and s.logging.dir == Path("logs")


def test_wrong_type(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 8, "    - {mass: heavy, com: [-0.5, 0, 0], inertia: [0, 1, 1, 0, 0, 0]}"))
    assert msg == f"{f}:8: robot.links[2].mass: expected a number, got string 'heavy'; allowed: a number > 0 (kg)"


def test_unknown_key_suggests_the_closest(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 9, "  stifness: [300, 300]"))
    assert msg == f"{f}:9: robot.stifness: unknown key (did you mean 'stiffness'?); allowed: {ROBOT_KEYS}"


def test_missing_required_field_points_at_its_section(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 11, None))
    assert msg == (f"{f}:2: robot.tau_max: missing required field; "
                   f"allowed: a list of 2 numbers > 0 (N m), one per joint")


def test_per_joint_length(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 9, "  stiffness: [300, 300, 300]"))
    assert msg == (f"{f}:9: robot.stiffness: has 3 entries, expected 2 (one per joint); "
                   f"allowed: a list of 2 numbers > 0 (N m/rad), one per joint")


def test_unknown_law(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 19, "  law: fast_smc"))
    assert msg == f"{f}:19: controller.law: unknown law 'fast_smc' (did you mean 'fastsmc'?); allowed: {', '.join(LAW_NAMES)}"


def test_yaml_syntax_error_has_its_line(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 11, "  tau_max: [10, 10]]"))
    assert msg == f"{f}:11: (yaml): expected <block end>, but found ']' (column 20); allowed: valid YAML"


def test_unknown_learning_method(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 23, "  learning: stiffness+ILC"))
    assert msg == (f"{f}:23: cycle.learning: unknown learning method 'stiffness+ILC' (did you mean 'stiffness+ilc'?); "
                   f"allowed: none, stiffness, ilc, stiffness+ilc, online, online+ilc, sensor, sensor+ilc")


CURVE = """\
trajectory:
  kind: closed_curve
  shape: ellipse
  center: [0.2, 0.0, 0.12]
  semi_axes: [0.05, 0.04]
  start: [0.15, 0.0, 0.12]
  duration: 8.0
  dwell: 2.0
"""


def _with_curve(curve: str) -> str:
    rows = BASE.splitlines()
    return "\n".join(rows[:11]) + "\n" + curve + "\n".join(rows[17:]) + "\n"   # curve starts at line 12


def test_closed_curve_variants(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(_with_curve(CURVE))
    assert load_scenario(p).trajectory.start_angle == pytest.approx(math.pi)

    msg, f = _error(tmp_path, _with_curve(_edit(CURVE, 3, "  shape: elipse")))
    assert msg == (f"{f}:14: trajectory.shape: unknown curve shape 'elipse' (did you mean 'ellipse'?); "
                   f"allowed: circle, ellipse, rounded_rectangle, figure_eight, spline")
    msg, f = _error(tmp_path, _with_curve(_edit(CURVE, 5, "  radius: 0.05")))
    assert msg == (f"{f}:16: trajectory.radius: not used by shape 'ellipse' (it takes center, semi_axes, direction); "
                   f"allowed: kind, shape, plane, start, tool_pitch, elbow, duration, dwell, timing, center, "
                   f"semi_axes, direction")
    msg, f = _error(tmp_path, _with_curve(_edit(CURVE, 6, "  start: [0.16, 0.0, 0.12]")))
    assert msg == f"{f}:17: trajectory.start: is 8 mm off the ellipse; allowed: a point on the ellipse"
    msg, f = _error(tmp_path, _with_curve(_edit(CURVE, 7, "  duration: 8.0005")))
    assert msg == f"{f}:18: trajectory.duration: 8.0005 s is not a whole number of cosim.step (0.001 s); allowed: a multiple of 0.001 s"


def test_unknown_and_reserved_gains(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 20, "  gains: {lamda: 5}"))
    assert msg.startswith(f"{f}:20: controller.gains.lamda: unknown key (did you mean 'lambda'?); allowed: lambda, psi, ")
    msg, f = _error(tmp_path, _edit(BASE, 20, "  gains: {tau_max: 5}"))
    assert msg.startswith(f"{f}:20: controller.gains.tau_max: is part of the arm description (set it under robot); ")
    msg, f = _error(tmp_path, _edit(BASE, 20, "  gains_by_law: {fastsmc: {mu: 0.6}}"))
    assert msg == (f"{f}:20: controller.gains_by_law.fastsmc.mu: 0 < mu < 1/beta0 does not hold for law fastsmc "
                   f"(mu = 0.6, beta0 = 1.99); allowed: 0 < mu < 1/beta0")


def test_out_of_range_and_duplicates(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 22, "  iterations: 0"))
    assert msg == f"{f}:22: cycle.iterations: 0 is out of range; allowed: an integer in [1, 10000]"
    msg, f = _error(tmp_path, _edit(BASE, 22, "  iterations: 3\n  iterations: 4"))
    assert msg == f"{f}:23: cycle.iterations: duplicate key (first at line 22); allowed: each key once"


def test_derivative_expression_is_checked(tmp_path):
    msg, f = _error(tmp_path, _edit(BASE, 15, '  dq: ["-sin(t)", "-cos(t)"]'))
    assert re.fullmatch(re.escape(f"{f}:15: trajectory.dq[2]: is not the time derivative of q[2] (off by 2 at t = 0 s); ")
                        + r"allowed: d/dt of trajectory\.q\[2\]", msg), msg
    msg, f = _error(tmp_path, _edit(BASE, 14, '  q: ["cos(t)", "sin(tt)"]'))
    assert msg.startswith(f"{f}:14: trajectory.q[2]: q[2] 'sin(tt)': unknown name 'tt' (did you mean 't'?); allowed: a list of 2 expressions")


def test_numbers_expressions_and_yaml12_floats(tmp_path):
    text = _edit(BASE, 20, "  gains: {eps_phi: 3e-4, lambda: 2*pi}")
    text = _edit(text, 4, "    - [1.0, -pi/2, 0.0, 0.0]")
    p = tmp_path / "s.yaml"
    p.write_text(text)
    s = load_scenario(p)
    assert s.controller.gains == {"eps_phi": 3e-4, "lambda": pytest.approx(2 * math.pi)}
    assert s.robot.dh[0, 1] == pytest.approx(-math.pi / 2)


def test_robot_file_errors_name_the_robot_file(tmp_path):
    rows = BASE.splitlines()
    robot = "\n".join(r[2:] for r in rows[2:11]) + "\n"      # the robot mapping, dedented
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.yaml").write_text(_edit(robot, 7, "stiffness: [300]"))
    msg, _ = _error(tmp_path, "\n".join([rows[0], "robot: robots/arm.yaml"] + rows[11:]) + "\n")
    rf = tmp_path / "robots" / "arm.yaml"
    assert msg == (f"{rf}:7: robot.stiffness: has 1 entries, expected 2 (one per joint); "
                   f"allowed: a list of 2 numbers > 0 (N m/rad), one per joint")
    msg, f = _error(tmp_path, "\n".join([rows[0], "robot: robots/nope.yaml"] + rows[11:]) + "\n")
    assert msg.startswith(f"{f}:2: robot: cannot read robot file ")


def test_contact_checks(tmp_path):
    contact = ("disturbances:\n  contact:\n    direction: [3, 4, 0]\n"
               "    ramp_on: [0.5, 0.7]\n    ramp_off: [1.0, 1.2]\n")
    p = tmp_path / "s.yaml"
    p.write_text(BASE + contact)
    c = load_scenario(p).disturbances.contact
    assert c.direction == pytest.approx((0.6, 0.8, 0.0)) and (c.magnitude, c.variation, c.link) == (20.0, 2.0, 2)
    msg, f = _error(tmp_path, BASE + contact.replace("[1.0, 1.2]", "[1.0, 2.5]"))
    assert msg == f"{f}:28: disturbances.contact.ramp_off: ends at 2.5 s, after the cycle (2 s); allowed: times within [0, 2] s"


def test_empty_file(tmp_path):
    msg, f = _error(tmp_path, "# nothing\n")
    assert msg.startswith(f"{f}:1: (top level): the file is empty; allowed: a mapping with keys name, description, robot")


def test_a_step_the_laws_update_cannot_carry_is_refused_at_the_gain(tmp_path):
    # SMC at h = 1 ms needs h smc_k / smc_phi <= 1.6: k = 8, phi = 0.004 gives 2
    text = BASE.replace("  law: fastsmc\n  gains: {lambda: 5}\n",
                        "  law: smc\n  gains: {lambda: 5, smc_k: 8, smc_phi: 0.004}\ncosim: {step: 0.001}\n")
    msg, f = _error(tmp_path, text)
    assert msg == (f"{f}:20: controller.gains.smc_k: cosim.step 0.001 s is more than law smc's update carries "
                   "at these gains: h <= 0.0008 s; allowed: gains with h smc_k / smc_phi <= 1.6, "
                   "or a smaller cosim.step")
    # FASTSMC's explicit L/r update needs (r0 + r_max) h <= 2: at the FMU defaults h <= 2/503 s
    msg, f = _error(tmp_path, BASE.replace("  gains: {lambda: 5}\n", "  gains: {lambda: 5}\ncosim: {step: 0.005}\n"))
    assert msg == (f"{f}:18: controller: cosim.step 0.005 s is more than law fastsmc's update carries at "
                   "these gains: h <= 0.00397614 s; allowed: gains with (r0 + r_max) h <= 2, or a smaller cosim.step")
    ok = tmp_path / "ok.yaml"
    ok.write_text(BASE.replace("  gains: {lambda: 5}\n", "  gains: {lambda: 5, r_max: 100}\ncosim: {step: 0.005}\n"))
    assert load_scenario(ok).cosim.step == 0.005
    # --law: the chosen law is checked against the step too (SMC defaults: h <= 1 ms)
    with pytest.raises(ScenarioError, match=r"controller\.law \(--law\): law smc's update does not carry "
                                            r"cosim\.step 0\.005 s"):
        with_overrides(load_scenario(ok), law="smc")
