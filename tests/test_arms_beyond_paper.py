"""The 6- and 7-joint closed-curve scenarios (UR5e, standard DH; Franka Panda, modified DH)
run end to end through both FMUs built for 6 and 7 joints, and stiffness+ILC learns the
push away as it does on the paper's arm: all 10 cycles of each scenario, against the 10
cycles of scenarios/closed_curve.yaml under the same learning."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cycle_runner.cycle import AssemblyRun
from cycle_runner.scenario import load_scenario, with_overrides

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
ITERATIONS = 10
# scenario file -> its number of joints
ARMS = {"ur5e_closed_curve": 6, "panda_closed_curve": 7}


def run(name: str, iterations: int = ITERATIONS):
    s = with_overrides(load_scenario(SCENARIOS / f"{name}.yaml"), iterations=iterations,
                       learning="stiffness+ilc")
    r = AssemblyRun(s, None, log=False)
    try:
        results = list(r.cycles())
    finally:
        r.free()
    assert all(x.error is None for x in results)
    return s, [x.figures for x in results]


@pytest.fixture(scope="module")
def runs():
    """Each scenario's ten stiffness+ILC cycles, run once for every test of the module."""
    return {name: run(name) for name in ("closed_curve", *ARMS)}


def fractions(figures) -> np.ndarray:
    return np.array([f.tool_rms for f in figures]) / figures[0].tool_rms


@pytest.mark.parametrize("name", list(ARMS))
def test_closed_curve_learns_on_the_bigger_arms(runs, name):
    s, figures = runs[name]
    assert s.ndof == ARMS[name] and len(figures) == ITERATIONS
    first = figures[0]
    # the 20 N push bends the tool 0.2-2 mm off in the uncorrected cycle (stiff joints)
    assert 0.2e-3 <= first.tool_rms <= 2e-3
    frac = fractions(figures)
    assert frac[2] <= 0.20                      # after one ILC update
    assert max(f.closure_gap for f in figures[1:]) <= 0.2e-3


@pytest.mark.parametrize("name", list(ARMS))
def test_bigger_arms_learn_within_one_and_a_half_times_the_paper_arm(runs, name):
    """The median tool RMS of cycles 3-10 as a fraction of cycle 1 on the 6- or 7-joint arm
    is at most 1.5 times closed_curve.yaml's (4 joints) under stiffness+ILC."""
    reached = float(np.median(fractions(runs[name][1])[2:]))
    paper = float(np.median(fractions(runs["closed_curve"][1])[2:]))
    assert 0.0 < paper <= 0.10                  # the paper arm's own target (test_assembly_cycle)
    assert reached <= 1.5 * paper, (name, reached, paper)


@pytest.mark.parametrize("modified", [1, 0], ids=["as-given", "read-as-standard"])
def test_plant_fmu_reads_the_modified_table(tmp_path, modified):
    """The 7-joint plant FMU with the Panda's parameters reports its true tool where robot.py's
    Craig chain puts it; the same numbers with dh_modified = 0 are another arm."""
    fmpy = pytest.importorskip("fmpy")
    from fmpy.fmi2 import FMU2Slave

    from cycle_runner import robot
    from cycle_runner.fmu_parameters import plant_parameters
    from cycle_runner.fmus import build_fmu, model_variables

    arm = load_scenario(SCENARIOS / "panda_closed_curve.yaml").robot
    q0 = arm.rest + np.array([0.2, 0.1, -0.3, 0.2, 0.4, -0.2, 0.3])
    built = build_fmu("plant", 7, build_dir=tmp_path / "fmus")
    md = fmpy.read_model_description(str(built.path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(built.path), unzipdir=str(tmp_path / "x")),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    values = plant_parameters(arm, q0, torque_error_amplitude=0.0)
    values["dh_modified"] = modified
    for sv, v in model_variables("plant", 7).assignments(values):
        {"Real": s.setReal, "Integer": s.setInteger, "Boolean": s.setBoolean}[sv.type]([sv.vr], [v])
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    tool = np.array(s.getReal([vr[f"tool[{k}]"] for k in (1, 2, 3)]))
    q_link = np.array(s.getReal([vr[f"q_link[{k}]"] for k in range(1, 8)]))
    s.terminate()
    s.freeInstance()
    craig = robot.tool_position(arm, q_link)
    if modified:
        np.testing.assert_allclose(tool, craig, atol=1e-12)
    else:
        assert np.linalg.norm(tool - craig) > 0.1
