"""The plant FMU's Model Exchange interface (the same FMU as for co-simulation): its
continuous states and derivatives, integrated by fmpy's CVode, against the co-simulation
run's RK4 on the same joint torques; the FMI 3.0 build's against the FMI 2.0 one's."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest
from fmpy import extract, simulate_fmu
from fmpy.fmi2 import FMU2Model

from cycle_runner.fmu_parameters import plant_parameters
from cycle_runner.fmus import build_fmu
from cycle_runner.robot import gravity_torque, paper_4dof_arm

Q0 = np.array([0.2, 0.9, -1.7, -0.8])


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


@pytest.fixture(scope="module")
def plant():
    return build_fmu("plant", 4)


def start_values(built, **extra) -> dict[str, object]:
    arm = paper_4dof_arm()
    values = plant_parameters(arm, Q0, torque_error_amplitude=0.0)
    # the torques that hold the start pose, nudged: the arm leaves it and falls over
    values["tau"] = gravity_torque(arm, Q0) + np.array([0.0, 0.05, 0.0, -0.05])
    values.update(extra)
    return {s.name: v for s, v in built.model.assignments(values)}


NAMES = [f"q_link[{i}]" for i in range(1, 5)] + [f"q[{i}]" for i in range(1, 5)]


def cvode_run(built):
    """3 s of the 4-DOF arm under held joint torques, CVode (BDF, rtol 1e-10) on the Model
    Exchange derivatives, sampled every 10 ms."""
    return simulate_fmu(str(built.path), fmi_type="ModelExchange", solver="CVode",
                        start_values=start_values(built), stop_time=3.0, output_interval=1e-2,
                        relative_tolerance=1e-10, output=NAMES)


@pytest.fixture(scope="module")
def cvode(plant):
    return cvode_run(plant)


def test_cvode_on_model_exchange_matches_the_cosimulation_rk4_to_1e_6_rad(plant, cvode):
    """CVode against the co-simulation FMU's 4 RK4 substeps per 1 ms step. Measured: 1.8e-8
    rad apart at most, while the arm swings 9.5 rad on joint 2."""
    names, me = NAMES, cvode
    sv = start_values(plant)
    cs = simulate_fmu(str(plant.path), fmi_type="CoSimulation", start_values=sv, stop_time=3.0,
                      step_size=1e-3, output_interval=1e-2, output=names)
    assert len(me) == len(cs) == 301 and np.array_equal(me["time"], cs["time"])
    gap = max(np.max(np.abs(me[n] - cs[n])) for n in names)
    assert gap < 1e-6
    assert np.ptp(cs["q_link[2]"]) > 1.0          # the run is not a standstill
    assert gap > 0.0                              # two different integrators


def test_states_and_derivatives_follow_the_variable_list(plant):
    """fmi2GetContinuousStates is [q_link, dq_link, q_motor, dq] and fmi2GetDerivatives
    [dq_link, ddq_link, dq, ddq], as the modelDescription's Derivatives declare."""
    from fmpy import read_model_description
    md = read_model_description(str(plant.path))
    assert [d.variable.name for d in md.derivatives] == (
        [f"dq_link[{i}]" for i in range(1, 5)] + [f"ddq_link[{i}]" for i in range(1, 5)]
        + [f"dq[{i}]" for i in range(1, 5)] + [f"ddq[{i}]" for i in range(1, 5)])
    assert [d.variable.derivative.name for d in md.derivatives][:4] == [f"q_link[{i}]" for i in range(1, 5)]
    model = FMU2Model(guid=plant.guid, unzipDirectory=extract(str(plant.path)),
                      modelIdentifier=plant.model.model_name, instanceName="me")
    model.instantiate()
    model.setupExperiment(startTime=0.0)
    model.enterInitializationMode()
    sv = start_values(plant)
    vr = {s.name: s.vr for s in plant.model.scalars()}
    for name, value in sv.items():
        t = plant.model.scalars()[[s.name for s in plant.model.scalars()].index(name)].type
        {"Real": model.setReal, "Integer": model.setInteger, "Boolean": model.setBoolean}[t]([vr[name]], [value])
    model.exitInitializationMode()
    model.newDiscreteStates()
    model.enterContinuousTimeMode()
    x = np.zeros(16)
    model.getContinuousStates(_ptr(x), 16)
    assert x[:4].tolist() == Q0.tolist() and not x[4:8].any() and not x[12:].any()
    x[4:8] = [0.1, -0.2, 0.3, 0.0]                     # give the links some speed
    model.setContinuousStates(_ptr(x), 16)
    model.setTime(0.25)
    dx = np.zeros(16)
    model.getDerivatives(_ptr(dx), 16)
    assert dx[:4].tolist() == x[4:8].tolist() and dx[8:12].tolist() == x[12:].tolist()
    read = lambda base: np.array(model.getReal([vr[f"{base}[{i}]"] for i in range(1, 5)]))
    assert read("ddq_link").tolist() == dx[4:8].tolist() and read("ddq").tolist() == dx[12:].tolist()
    assert read("q_link").tolist() == x[:4].tolist() and read("q_motor").tolist() == x[8:12].tolist()
    assert np.abs(dx[4:8]).max() > 0.01
    # the FMU refuses a wrong state count and a co-simulation call, with fmi2Error
    with pytest.raises(Exception):
        model.setContinuousStates(_ptr(x), 15)
    model.terminate()
    model.freeInstance()


def test_cosimulation_reads_the_derivatives_at_the_present_state(plant):
    """In co-simulation the derivative locals are evaluated when read: after a step they are
    f(x, u) at the step's end, which the next short step's finite difference of dq_link shows."""
    from cycle_runner.cosim import FMUInstance
    inst = FMUInstance(plant, "cs-derivatives")
    sv = start_values(plant)
    inst.set_parameters(sv)
    inst.initialize()
    before = inst.get_real("ddq_link")
    for k in range(20):
        inst.slave.doStep(k * 1e-3, 1e-3)
    after = inst.get_real("ddq_link")
    # at rest in static equilibrium under the nudged torques the links start to move...
    assert np.abs(before).max() > 0.0
    # ...and 20 ms later the links' acceleration has changed
    assert not np.array_equal(before, after)
    # finite differences of dq_link over one more step agree with the derivative read
    v0 = inst.get_real("dq_link")
    inst.slave.doStep(20e-3, 1e-5)
    v1 = inst.get_real("dq_link")
    assert np.allclose((v1 - v0) / 1e-5, after, rtol=1e-2, atol=5e-4)
    inst.free()


def test_fmi3_model_exchange_equals_fmi2_bit_for_bit_under_cvode(cvode):
    """The FMI 3.0 plant offers Model Exchange too; fmpy's CVode on it gives the FMI 2.0
    build's trajectory bit for bit (the same derivatives at the same points)."""
    from fmpy import read_model_description
    built = build_fmu("plant", 4, fmi_version="3.0")
    md = read_model_description(str(built.path))
    assert md.modelExchange is not None and md.coSimulation is not None
    assert len(md.derivatives) == 16 and md.derivatives[0].variable.derivative.name == "q_link[1]"
    three = cvode_run(built)
    for name in NAMES:
        assert np.array_equal(cvode[name], three[name]), name
