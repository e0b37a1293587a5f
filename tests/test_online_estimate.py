"""The push estimated and compensated inside the cycle (fmu/controller/push_observer.c,
docs/learning.md#online): the controller FMU's observer and force estimate on a held arm,
the plant's force sensor, the parameters' bounds, the F_hat log topic and summary, and the
methods online, online+ilc, sensor, sensor+ilc against the targets on every shipped curve.

Figures are fractions of the uncorrected cycle 1's tool RMS error e_1 (what every
between-cycle method starts from: stiffness's cycle 1 is uncorrected)."""
from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cycle_runner.cosim import CoSimulation, CosimError, FMUInstance
from cycle_runner.cycle import AssemblyRun
from cycle_runner.fmu_parameters import controller_parameters, plant_parameters
from cycle_runner.fmus import build_fmu
from cycle_runner.learning import LEARNERS
from cycle_runner.robot import paper_4dof_arm, point_jacobian
from cycle_runner.scenario import load_scenario, with_overrides
from cycle_runner.variables import PUSH_COMPENSATION, controller_variables

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
CURVES = ("closed_curve", "rounded_rectangle", "figure_eight")
SENSOR_NOISE = 0.1   # N
Q0 = np.array([0.0, 0.6, -1.2, -0.8])   # a pose of the 4-DOF arm, the tool ahead and low


def run_figures(curve: str, learning: str, iterations: int = 10, **cycle):
    s = with_overrides(load_scenario(SCENARIOS / f"{curve}.yaml"), iterations=iterations, learning=learning)
    s = replace(s, cycle=replace(s.cycle, **cycle))
    run = AssemblyRun(s, None, log=False)
    try:
        results = list(run.cycles())
    finally:
        run.free()
    assert all(r.error is None and not r.flags for r in results)
    return [r.figures for r in results]


@pytest.fixture(scope="module", params=CURVES)
def curve(request):
    """Ten cycles of each method on one curve."""
    name = request.param
    runs = {m: run_figures(name, m) for m in ("stiffness", "online", "online+ilc")}
    runs["sensor+ilc"] = run_figures(name, "sensor+ilc", force_sensor_noise=SENSOR_NOISE)
    if name == "closed_curve":
        runs["stiffness+ilc"] = run_figures(name, "stiffness+ilc")
    return name, runs


def fractions(figures, e1):
    return np.array([f.tool_rms for f in figures]) / e1


def test_online_plus_ilc_reaches_past_the_push_variation_floor(curve):
    name, runs = curve
    e1 = runs["stiffness"][0].tool_rms
    frac = fractions(runs["online+ilc"], e1)
    # measured on closed_curve: median 1.6 %, max 2.8 %, gaps <= 0.009 mm from cycle 3
    assert np.median(frac[2:]) <= 0.03, (name, frac)
    assert frac[2:].max() <= 0.04, (name, frac)
    assert max(f.closure_gap for f in runs["online+ilc"][2:]) <= 0.05e-3


def test_sensor_plus_ilc_with_a_noisy_force_sensor(curve):
    name, runs = curve
    frac = fractions(runs["sensor+ilc"], runs["stiffness"][0].tool_rms)
    assert np.median(frac[2:]) <= 0.02, (name, frac)   # measured on closed_curve: 0.3 %


def test_online_alone_is_below_the_stiffness_methods_cycle_10(curve):
    """No tool sensor, no learning: every cycle below what the stiffness model reaches after
    nine corrections (measured on closed_curve: online <= 0.333 mm, stiffness cycle 10 0.369 mm)."""
    name, runs = curve
    online = [f.tool_rms for f in runs["online"]]
    assert max(online) < runs["stiffness"][-1].tool_rms, (name, online)


def test_the_compensation_keeps_the_laws_character(curve):
    """No excitation of the link modes: torque total variation within 1.5x of stiffness+ilc's
    (stiffness's on the other curves; measured: online 42-54, stiffness+ilc 44-56 N m on
    closed_curve); no saturation added (rounded_rectangle's corners saturate 12-13 ms a cycle
    under every method, closed_curve none)."""
    name, runs = curve
    reference = runs["stiffness+ilc" if "stiffness+ilc" in runs else "stiffness"]
    bound = 1.5 * max(f.torque_variation for f in reference)
    saturated = max(f.saturation_time for f in reference)
    for method in ("online", "online+ilc", "sensor+ilc"):
        assert max(f.torque_variation for f in runs[method]) <= bound, (name, method)
        assert max(f.saturation_time for f in runs[method]) <= saturated + 0.002, (name, method)


def test_f_hat_is_the_push_beside_it(curve):
    """The summary's F_hat: the sensor's within its noise, the observer's within 10 % (it
    reads the model and torque errors too)."""
    name, runs = curve
    for f in runs["sensor+ilc"]:
        assert abs(f.push_estimate - f.push) < 0.05
    for f in runs["online"]:
        assert abs(f.push_estimate - f.push) < 0.1 * f.push


# ---------------------------------------------------------------- the FMUs, on a held arm

def held_arm(push: np.ndarray, steps: int = 3000, compensation: int = 0, **plant):
    """The 4-DOF arm held at Q0 by FASTSMC (nominal = true arm, no torque error), pushed by a
    constant `push` from t = 0: the plant's and controller's outputs of every step."""
    arm = paper_4dof_arm()
    pfmu, cfmu = build_fmu("plant", 4), build_fmu("controller", 4)
    p, c = FMUInstance(pfmu, "plant"), FMUInstance(cfmu, "controller")
    try:
        p.set_parameters(plant_parameters(arm, Q0, **plant))
        c.set_parameters(controller_parameters(arm, 3, {"lambda": 20.0, "eps_phi": 3e-3, "eps": 450.0,
                                                        "L_max": 2000.0},
                                               {"push_compensation": compensation}))
        sim = CoSimulation(c, p, 1e-3)
        ref = np.zeros((steps, 12))
        ref[:, :4] = Q0
        sim.initialize(ref[0])
        pb, cb = sim.allocate(steps)
        sim.run(ref, np.tile(push, (steps, 1)), pb, cb)
        return ({k: pb[:, s] for k, s in sim.plant_columns.items()},
                {k: cb[:, s] for k, s in sim.controller_columns.items()})
    finally:
        p.free()
        c.free()


def test_the_observer_reads_a_held_push_as_the_push():
    F = np.array([-6.0, -8.0, 3.0])
    plant, ctrl = held_arm(F)
    # after the 3 s: within 2 % in every axis (measured 1.4 %: the nominal model is the true
    # arm, but it evaluates gravity at the motor angles, the push bends the links ~7 mrad off them)
    assert np.abs(ctrl["F_hat"][-1] - F).max() < 0.02 * np.linalg.norm(F)
    # no push: no force
    _, still = held_arm(np.zeros(3), steps=1000)
    assert np.abs(still["F_hat"][-1]).max() < 0.05


def test_the_compensation_puts_the_pushed_tool_back():
    """Pushed and held: without compensation the tool is off by J K^-1 J^T F (~1.5 mm);
    with it the links carry the push and the tool is back within 2 % of that."""
    F = np.array([-6.0, -8.0, 0.0])
    arm = paper_4dof_arm()
    free, _ = held_arm(np.zeros(3), steps=2500)
    off, _ = held_arm(F, steps=2500)
    on, _ = held_arm(F, steps=2500, compensation=PUSH_COMPENSATION["observer"])
    J = point_jacobian(arm, Q0[None])[0]
    deflection = J @ (J.T @ F / arm.stiffness)
    assert np.linalg.norm(off["tool"][-1] - free["tool"][-1] - deflection) < 0.05 * np.linalg.norm(deflection)
    assert np.linalg.norm(on["tool"][-1] - free["tool"][-1]) < 0.02 * np.linalg.norm(deflection)


def test_the_force_sensor_reads_force_bias_and_seeded_noise():
    F = np.array([-6.0, -8.0, 3.0])
    bias = np.array([0.5, 0.0, -0.25])
    a, _ = held_arm(F, steps=2000, force_sensor_noise=0.1, force_sensor_bias=bias, torque_noise=0.01)
    b, _ = held_arm(F, steps=2000, force_sensor_noise=0.1, force_sensor_bias=bias, torque_noise=0.01)
    quiet, _ = held_arm(F, steps=2000, torque_noise=0.01)
    reading = a["F_sensor"][1:]
    assert np.array_equal(reading, b["F_sensor"][1:])                # the same seed: the same noise
    assert np.abs(reading.mean(axis=0) - (F + bias)).max() < 0.01    # 2000 samples: 3 sigma 0.007 N
    assert np.abs(reading.std(axis=0) - 0.1).max() < 0.01
    assert np.array_equal(quiet["F_sensor"][1:], np.tile(F, (2000, 1)))
    # the sensor's noise has its own generator: the torque noise, and so the arm, are unchanged
    assert np.array_equal(a["q"], quiet["q"])


def test_sensor_compensation_follows_the_sensor_not_the_observer():
    F = np.array([-6.0, -8.0, 0.0])
    _, ctrl = held_arm(F, steps=1500, compensation=PUSH_COMPENSATION["sensor"], force_sensor_bias=[1.0, 0, 0])
    assert np.abs(ctrl["F_hat"][-1] - (F + [1.0, 0, 0])).max() < 1e-3


@pytest.mark.parametrize("name, value, allowed", [
    ("push_observer_bandwidth", 0.0, "[1, 10000]"), ("push_filter_bandwidth", 2e4, "[1, 10000]"),
    ("push_damping", -0.1, "[0, 1]"), ("push_compensation", 3, "[0, 2]"),
    ("push_direction", [2.0, 0.0, 0.0], "[-1, 1]"), ("stiffness", [0.0, 300, 300, 300], "[1, 1e+07]")])
def test_bad_observer_parameters_are_refused_by_the_fmu(name, value, allowed):
    arm = paper_4dof_arm()
    params = controller_parameters(arm, 3, {}, {name: value})
    problems = controller_variables(4).check(params)
    assert len(problems) == 1 and problems[0].endswith(f"allowed: {allowed}"), problems
    c = FMUInstance(build_fmu("controller", 4), "controller")
    try:
        with pytest.raises(CosimError, match=problems[0].split(" = ")[0].replace("[", r"\[")):
            c.set_parameters(params)
            c.initialize()
    finally:
        c.free()


# ---------------------------------------------------------------- registry, log and summary

def test_the_in_cycle_methods_set_the_controllers_compensation():
    expected = {"online": ("observer", True, False), "online+ilc": ("observer", True, True),
                "sensor": ("sensor", False, False), "sensor+ilc": ("sensor", False, True)}
    for name, (source, observer, ilc) in expected.items():
        spec = LEARNERS[name]
        assert spec.controller_parameters["push_compensation"] == PUSH_COMPENSATION[source]
        assert spec.needs_force_sensor == (not observer)
        assert spec.needs_tool_sensor == ilc
    for name in ("none", "stiffness", "ilc", "stiffness+ilc"):
        assert not LEARNERS[name].controller_parameters and not LEARNERS[name].needs_force_sensor


def test_f_hat_is_logged_beside_the_push(tmp_path):
    from test_logbook import make_arm, make_record, stub_link_transforms

    from cycle_runner.logbook import DECIMALS, read_messages, write_cycle_file
    arm = make_arm()
    rec = make_record(arm)
    rec.F_hat[:] = np.linspace(0.0, 1.0, rec.rows)[:, None] * [-6.0, -8.0, 0.0]
    path = tmp_path / "cycle-01.mcap"
    write_cycle_file(path, rec, arm, 1, 0, link_transforms=stub_link_transforms)
    got = [m["F_hat"] for topic, schema, _, m in read_messages(path, ["/controller"])]
    assert len(got) == rec.rows
    assert got[-1] == {"x": -6.0, "y": -8.0, "z": 0.0}
    assert got[150]["x"] == round(rec.F_hat[150, 0], DECIMALS["N"])      # the log's resolution


def test_the_summary_shows_f_hat_and_the_sensor_a_method_needs(capsys):
    from cycle_runner.cli import main
    assert main([str(SCENARIOS / "closed_curve.yaml"), "--iterations", "1", "--no-log", "--learning", "sensor"]) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.split()[:3] == ["cycle", "push", "N"])
    assert header.split()[3:5] == ["F_hat", "N"]
    row = next(line for line in out.splitlines() if line.split()[:1] == ["1"])
    push, f_hat = float(row.split()[1]), float(row.split()[2])
    assert push == 20.50 and abs(f_hat - push) < 0.05     # the sensor's reading, no noise
    assert "learning sensor: needs the force sensor" in out
    assert re.search(r"push 20\.50 N, sat 0\.000 s, F_hat 20\.[45]\d N", out)   # the progress line


@pytest.mark.parametrize("learning", ["online", "sensor"])
def test_the_per_cycle_layouts_fixed_ranges_hold_a_compensated_cycle(learning):
    """The per-cycle layout's joint-error plot shows 1e3 (q - q_ref) (mrad) against the master's
    q_ref, which a method compensating in the cycle pre-deflects further inside the controller
    (measured on closed_curve's cycle 1: up to 12.3 mrad, online); its fixed range holds that, and
    the tool-error and force ranges hold the cycle too (the render check covers an uncorrected
    cycle 1)."""
    import json
    layout = json.loads((SCENARIOS.parent / "layouts" / "cycle-runner.foxglove-layout.json").read_text())
    ranges = {pid: (cfg["minYValue"], cfg["maxYValue"]) for pid, cfg in layout["configById"].items()
              if pid in ("Plot!crjerr", "Plot!crtool", "Plot!crforce")}
    s = with_overrides(load_scenario(SCENARIOS / "closed_curve.yaml"), iterations=1, learning=learning)
    run = AssemblyRun(s, None, log=False)
    try:
        (result,) = list(run.cycles())
    finally:
        run.free()
    rec = result.record
    k = rec.rows
    joint = 1e3 * (rec.q[:k] - rec.q_ref[:k])
    tool = 1e3 * (rec.tool[:k] - rec.tool_ref[:k])
    force = rec.F_contact[:k]
    assert 5.0 < np.abs(joint).max(), np.abs(joint).max()      # the pre-deflection shows
    for pid, values in (("Plot!crjerr", joint), ("Plot!crtool", tool), ("Plot!crforce", force)):
        lo, hi = ranges[pid]
        assert lo <= values.min() and values.max() <= hi, (pid, values.min(), values.max())
    assert np.linalg.norm(tool, axis=1).max() <= ranges["Plot!crtool"][1]
    assert np.linalg.norm(force, axis=1).max() <= ranges["Plot!crforce"][1]
