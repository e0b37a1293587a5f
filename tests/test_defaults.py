"""The FMUs' start values are a working arm, and `build --scenario` bakes a scenario in.

4 joints: the paper's 4-DOF arm with scenarios/closed_curve.yaml's gains at the curve's
start pose; 2 joints: scenarios/two_link.yaml's arm at its initial pose. Wired name for
name with their start values only, in a plain fmpy master (tests/_plain_fmpy.py, nothing
of cycle_runner in the loop) and in fmpy.simulate_fmu, they hold that pose.
"""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from _plain_fmpy import Plain
from _short_scenarios import short_closed_curve
from cycle_runner.cli import main
from cycle_runner.fmu_parameters import working_arms_source
from cycle_runner.fmus import build_fmu
from cycle_runner.variables import WORKING_ARMS

ROOT = Path(__file__).resolve().parent.parent

# 2 s at 1 ms from start values only; measured max |q - q_start|: 2 joints 9.2e-3 rad (the
# 20 % sin^2-pulse torque error on the 15.6 N m gravity torque, lambda = 5), 4 joints
# 7.4e-4 rad (20 % sine torque error); the tool within 1 mm / 0.1 mm of its start.
HOLD = {2: (2e-2, 1e-1), 4: (2e-3, 1e-3)}
# where the tool starts: 2 links of 1 m at q = (0.5, 0.5); the closed curve's start point
TOOL = {2: [np.cos(0.5) + np.cos(1.0), np.sin(0.5) + np.sin(1.0), 0.0], 4: [0.15, 0.0, 0.12]}


def _differences(stored, derived, path: str = "") -> list[str]:
    """Where two WORKING_ARMS trees differ: keys, types and non-float values exactly, floats to
    1e-12 relative (1e-15 absolute). The start poses come from the inverse kinematics, whose
    last bits vary with the machine's numpy kernels (seen: 7e-16 relative on q0)."""
    if isinstance(stored, dict) and isinstance(derived, dict):
        if stored.keys() != derived.keys():
            return [f"{path}: keys {sorted(stored)} != {sorted(derived)}"]
        return [d for k in stored for d in _differences(stored[k], derived[k], f"{path}.{k}")]
    if isinstance(stored, list) and isinstance(derived, list):
        if len(stored) != len(derived):
            return [f"{path}: {len(stored)} values != {len(derived)}"]
        return [d for i, (a, b) in enumerate(zip(stored, derived)) for d in _differences(a, b, f"{path}[{i}]")]
    if isinstance(stored, float) and isinstance(derived, float):
        return [] if np.isclose(stored, derived, rtol=1e-12, atol=1e-15) else [f"{path}: {stored!r} != {derived!r}"]
    return [] if (type(stored), stored) == (type(derived), derived) else [f"{path}: {stored!r} != {derived!r}"]


def test_working_arms_are_what_the_scenarios_give():
    derived: dict = {}
    exec(working_arms_source(ROOT / "scenarios"), derived)   # the block as it would be regenerated
    differences = _differences(WORKING_ARMS, derived["WORKING_ARMS"])
    assert not differences, "regenerate with: python -m cycle_runner.fmu_parameters\n" + "\n".join(differences)
    text = (ROOT / "cycle_runner" / "variables.py").read_text()
    block = re.search(r"# BEGIN WORKING_ARMS\n(.*)\n# END WORKING_ARMS", text, re.S).group(1)
    assert block.startswith("WORKING_ARMS: dict[int, dict[str, dict[str, object]]] = {")
    assert WORKING_ARMS[4]["controller"]["lambda"] == 20.0 and WORKING_ARMS[4]["controller"]["eps"] == 450.0
    assert WORKING_ARMS[4]["plant"]["dh_a"] == [0.0, 0.15, 0.15, 0.05]
    assert WORKING_ARMS[2]["plant"]["q0"] == [0.5, 0.5] and WORKING_ARMS[2]["plant"]["rigid"] is True


@pytest.mark.parametrize("n", [2, 4])
@pytest.mark.parametrize("kinds", [("plant", "controller"), ("player", "controller", "plant")])
def test_wired_with_start_values_only_they_hold_the_start_pose(n, kinds):
    system = Plain({k: str(build_fmu(k, n).path) for k in kinds})
    try:
        r = system.run(2000, 1_000_000, {"q": ("plant", "q"), "tool": ("plant", "tool"),
                                         "tau": ("controller", "tau")}, coupling="jacobi")
    finally:
        system.free()
    q_bound, tool_bound = HOLD[n]
    assert np.abs(r["q"] - r["q"][0]).max() < q_bound
    assert np.abs(r["tool"] - TOOL[n]).max() < tool_bound
    # the arm is real: the controller carries its weight (the old zero-length arm needed none)
    assert np.abs(r["tau"][-1]).max() > 1.0
    assert np.allclose(r["tau"][-1], _gravity(n), rtol=0.25, atol=0.1)


@pytest.mark.parametrize("n", [2, 4])
def test_the_controller_alone_in_simulate_fmu_carries_the_arms_weight(n):
    """simulate_fmu with no inputs and no start values set: the controller's measured and
    reference inputs start at the start pose, so its torque is the one holding the arm there."""
    path = build_fmu("controller", n).path
    result = simulate_fmu(str(path), stop_time=0.01, step_size=1e-3, output_interval=1e-3,
                          output=[f"tau[{k + 1}]" for k in range(n)])
    tau = np.column_stack([result[f"tau[{k + 1}]"] for k in range(n)])
    weight = _gravity(n)
    assert np.abs(weight).max() > 1.0
    # rigid 2 joints: the same to rounding; the elastic 4-DOF controller evaluates its model at
    # the motor angles, which the springs' wind-up puts off the links' (measured 2.5 % on joint 3)
    assert np.allclose(tau, weight, rtol=0.05, atol=1e-3)
    if n == 2:
        assert np.allclose(tau, weight, rtol=1e-9, atol=0)


def _gravity(n: int) -> np.ndarray:
    """The torque holding the working arm at its start pose (the nominal model's gravity)."""
    from cycle_runner.robot import gravity_torque
    from cycle_runner.scenario import load_scenario
    name = {2: "two_link.yaml", 4: "closed_curve.yaml"}[n]
    q0 = np.array(WORKING_ARMS[n]["plant"]["q0"])
    return gravity_torque(load_scenario(ROOT / "scenarios" / name).robot, q0[None, :])[0]


def _starts(fmu: Path) -> dict[str, str]:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return {sv.get("name"): sv[0].get("start") for sv in root.iter("ScalarVariable")
            if sv.get("causality") in ("parameter", "input")}


def test_build_scenario_bakes_the_scenarios_values_in(tmp_path):
    from cycle_runner.export.bake import bake_cycle
    from cycle_runner.scenario import load_scenario
    scenario = short_closed_curve(tmp_path)   # closed_curve.yaml, 1 s cycles
    assert main(["build", "--scenario", str(scenario), "--out", str(tmp_path / "baked")]) == 0
    assert main(["build", "--ndof", "4", "--out", str(tmp_path / "generic")]) == 0
    baked = bake_cycle(load_scenario(scenario))
    differ = 0
    for kind, name in (("plant", "CycleRunnerPlant.fmu"), ("controller", "CycleRunnerController.fmu")):
        got, generic = _starts(tmp_path / "baked" / name), _starts(tmp_path / "generic" / name)
        model = build_fmu(kind, 4).model
        want = {s.name: v for s, v in model.assignments(baked.starts[kind])}
        assert len(want) > 100
        for scalar, value in want.items():
            if isinstance(value, bool):
                assert got[scalar] == ("true" if value else "false"), scalar
            elif isinstance(value, str):
                assert got[scalar] == value, scalar
            else:
                assert float(got[scalar]) == value, scalar
        differ += sum(got[k] != generic[k] for k in got)
    # the true arm (15 % inertial uncertainty: masses, centres of mass, inertias), the hold's
    # warm state and the torque holding the true arm (measured: 39 scalars)
    assert differ >= 30
    plant, generic = _starts(tmp_path / "baked" / "CycleRunnerPlant.fmu"), _starts(tmp_path / "generic" / "CycleRunnerPlant.fmu")
    assert all(plant[f"mass[{k}]"] != generic[f"mass[{k}]"] for k in range(1, 5))
    assert _starts(tmp_path / "baked" / "CycleRunnerController.fmu")["warm_state"] == "warm_state.bin"
    with zipfile.ZipFile(tmp_path / "baked" / "CycleRunnerPlayer.fmu") as z:
        table = z.read("resources/reference.csv").decode().splitlines()
    assert len(table) == 1 + 1000     # 1 s at 1 ms


def test_build_scenario_refuses_a_bad_scenario_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nrobot: nowhere\n")
    assert main(["build", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {bad}:") and "\n" not in err
