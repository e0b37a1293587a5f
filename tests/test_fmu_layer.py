"""The FMI 2.0 layer shared by both FMUs: validation, archive contents, no
global state, independent instances, FMU state save/restore, call-order and
input checks returning FMI errors with a log message."""
from __future__ import annotations

import dataclasses
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cycle_runner.cosim import CoSimulation, CosimError, FMUInstance
from cycle_runner.fmu_parameters import controller_parameters, plant_parameters
from cycle_runner.fmus import build_fmu, validate
from cycle_runner.robot import paper_4dof_arm, two_link_arm
from cycle_runner.variables import LAWS

KINDS = ("plant", "controller")


@pytest.fixture(scope="module", params=[2, 4])
def built(request):
    return {k: build_fmu(k, request.param) for k in KINDS}


def two_link_system(coupling="gauss-seidel", law="fastsmc", name=""):
    arm = two_link_arm()
    plant = FMUInstance(build_fmu("plant", 2), f"plant{name}")
    ctrl = FMUInstance(build_fmu("controller", 2), f"controller{name}")
    plant.set_parameters(plant_parameters(arm, [0.5, 0.5], torque_error_amplitude=0.2,
                                          torque_error_shape=2))
    ctrl.set_parameters(controller_parameters(arm, LAWS[law], {"lambda": 5.0}))
    sim = CoSimulation(ctrl, plant, 1e-3, coupling)
    sim.initialize()
    return sim


def two_link_reference(steps, h=1e-3, t0=0.0):
    t = t0 + np.arange(steps) * h
    return np.column_stack([np.cos(0.5 * t), 2 * np.sin(0.5 * t), -0.5 * np.sin(0.5 * t),
                            np.cos(0.5 * t), -0.25 * np.cos(0.5 * t), -0.5 * np.sin(0.5 * t)])


def run(sim, steps, t0=0.0, restore=True):
    pb, cb = sim.allocate(steps)
    sim.run(two_link_reference(steps, t0=t0), np.zeros((steps, 3)), pb, cb, restore_plant=restore)
    return pb, cb


def test_fmpy_validate_finds_no_problems(built):
    for kind in KINDS:
        assert validate(built[kind].path) == []


def test_archive_holds_binary_sources_and_description(built):
    for kind in KINDS:
        with zipfile.ZipFile(built[kind].path) as z:
            names = set(z.namelist())
        model = built[kind].model.model_name
        assert {"modelDescription.xml", f"binaries/linux64/{model}.so", "sources/fmi2_layer.c",
                "sources/arm.c", "sources/model.c", "sources/variables.h",
                "sources/fmi2Functions.h"} <= names


def _library(tmp_path, built_fmu):
    with zipfile.ZipFile(built_fmu.path) as z:
        z.extractall(tmp_path)
    return tmp_path / "binaries" / "linux64" / f"{built_fmu.model.model_name}.so"


def test_binary_needs_only_libc_and_libm_and_holds_no_writable_globals(built, tmp_path):
    for kind in KINDS:
        lib = _library(tmp_path / kind, built[kind])
        dyn = subprocess.run(["readelf", "-d", str(lib)], capture_output=True, text=True).stdout
        needed = sorted(line.split("[")[1].rstrip("]") for line in dyn.splitlines() if "NEEDED" in line)
        assert set(needed) <= {"libc.so.6", "libm.so.6"}
        table = subprocess.run(["objdump", "-t", str(lib)], capture_output=True, text=True).stdout
        writable = [line.split()[-1] for line in table.splitlines()
                    if len(line.split()) >= 4 and line.split()[3] in (".data", ".bss")]
        # Only the C runtime's own bookkeeping symbols live in writable sections.
        assert set(writable) <= {"completed.0", "__dso_handle", "__TMC_END__"}, writable
        exported = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True,
                                  text=True).stdout
        names = {line.split()[-1] for line in exported.splitlines()}
        assert all(n.startswith("fmi2") or n.startswith("_") for n in names), names
        # the whole FMI 2.0 CS API, and the 10 Model Exchange functions where the model has states
        expected = 34 + (10 if built[kind].model.states else 0)
        assert len([n for n in names if n.startswith("fmi2")]) == expected


def test_two_instances_in_one_process_match_one_alone():
    alone = two_link_system(name="-alone")
    pa, ca = run(alone, 3000)
    alone.free()
    first, second = two_link_system(name="-a"), two_link_system(coupling="gauss-seidel", law="smc", name="-b")
    # Interleave the two systems step for step: state must not leak between instances.
    p1, c1 = first.allocate(3000)
    p2, c2 = second.allocate(3000)
    ref, f = two_link_reference(3000), np.zeros((3000, 3))
    for k in range(0, 3000, 500):
        first.run(ref[k:k + 500], f[k:k + 500], p1[k:], c1[k:], restore_plant=(k == 0))
        second.run(ref[k:k + 500], f[k:k + 500], p2[k:], c2[k:], restore_plant=(k == 0))
    # Plant time restarts at 0 with restore only; without it the plant goes on.
    assert np.array_equal(p1, pa)
    assert np.array_equal(c1, ca)
    assert not np.array_equal(c2, ca)  # the other instance ran another law
    first.free()
    second.free()


def test_saved_state_reproduces_the_continuation_exactly():
    sim = two_link_system(name="-state")
    run(sim, 1000)
    snapshot = sim.save_state()
    saved_plant = snapshot[1]
    pa, ca = run(sim, 1000, t0=1.0, restore=False)
    sim.restore_state(snapshot)
    pb, cb = run(sim, 1000, t0=1.0, restore=False)
    assert np.array_equal(pa, pb)
    assert np.array_equal(ca, cb)
    # Serialized and deserialized, the state is the same bytes.
    slave = sim.plant.slave
    raw = slave.serializeFMUstate(saved_plant)
    back = slave.deSerializeFMUstate(raw)
    assert bytes(slave.serializeFMUstate(back)) == bytes(raw)
    sim.free()


def test_nan_input_is_an_fmi_error_with_a_log_message():
    sim = two_link_system(name="-nan")
    steps = 50
    pb, cb = sim.allocate(steps)
    ref = two_link_reference(steps)
    ref[20, 0] = np.nan
    with pytest.raises(CosimError) as err:
        sim.run(ref, np.zeros((steps, 3)), pb, cb)
    assert err.value.fmu == "controller-nan"
    assert "q_ref[1] = nan is not a finite number" in str(err.value)
    assert err.value.time == pytest.approx(0.020)
    sim.free()


def test_wrong_call_order_and_bad_parameter_are_fmi_errors():
    inst = FMUInstance(build_fmu("controller", 2), "order")
    with pytest.raises(FMICallException):
        inst.slave.doStep(0.0, 1e-3)  # before initialisation
    assert "fmi2DoStep: not allowed in the current state" in inst.log.last_error()
    with pytest.raises(FMICallException):
        inst.slave.getReal([0])  # outputs are not readable before initialisation
    inst.set_parameters({"law": 9})
    with pytest.raises(CosimError) as err:
        inst.initialize()
    assert "law" in str(err.value)
    inst.slave.freeInstance()

    plant = FMUInstance(build_fmu("plant", 2), "bad-plant")
    plant.set_parameters(plant_parameters(two_link_arm(), [0.5, 0.5]))
    plant.set_parameters({"substeps": 0})
    with pytest.raises(CosimError) as err:
        plant.initialize()
    assert "substeps" in str(err.value)
    plant.slave.freeInstance()


def test_step_must_continue_from_the_last_communication_point():
    inst = FMUInstance(build_fmu("plant", 4), "jump")
    inst.set_parameters(plant_parameters(paper_4dof_arm(), [0.0, 0.8, -1.6, -0.8]))
    inst.initialize()
    inst.slave.doStep(0.0, 1e-3)
    with pytest.raises(FMICallException):
        inst.slave.doStep(0.5, 1e-3)
    assert "does not continue from 0.001" in inst.log.last_error()
    inst.free()


def test_log_messages_reach_the_instance_that_sent_them():
    quiet = FMUInstance(build_fmu("plant", 2), "quiet")
    loud = FMUInstance(build_fmu("plant", 2), "loud")
    with pytest.raises(FMICallException):
        loud.slave.doStep(0.0, 1e-3)
    assert quiet.log.messages == []
    assert len(loud.log.messages) == 1
    assert loud.log.messages[0][0] == 3
    quiet.slave.freeInstance()
    loud.slave.freeInstance()


def test_reset_returns_to_start_values_and_initialises_again():
    inst = FMUInstance(build_fmu("plant", 2), "reset")
    inst.set_parameters(plant_parameters(two_link_arm(), [0.5, 0.5]))
    inst.initialize()
    inst.slave.doStep(0.0, 1e-3)
    assert inst.get_real("q_link")[0] != 0.0
    inst.slave.reset()
    inst.set_parameters(plant_parameters(two_link_arm(), [0.2, -0.1]))
    inst.initialize()
    assert inst.get_real("q_link").tolist() == [0.2, -0.1]
    inst.free()


def test_sources_in_the_archive_rebuild_with_fmpys_builder(tmp_path):
    """An importer can compile the FMU from its sources/ alone (fmpy's CMake build)."""
    from fmpy import extract
    from fmpy.build import build_platform_binary

    built = build_fmu("controller", 2)
    unzipped = Path(extract(str(built.path), unzipdir=str(tmp_path / "fmu")))
    library = unzipped / "binaries" / "linux64" / "CycleRunnerController.so"
    library.unlink()
    build_platform_binary(str(unzipped.resolve()))
    assert library.is_file()
    # The rebuilt binary runs the same law to the same numbers.
    rebuilt = dataclasses.replace(built, path=tmp_path / "rebuilt.fmu")
    with zipfile.ZipFile(rebuilt.path, "w") as z:
        for p in unzipped.rglob("*"):
            if p.is_file():
                z.write(p, p.relative_to(unzipped).as_posix())
    results = []
    for fmu in (built, rebuilt):
        ctrl = FMUInstance(fmu, "rebuild")
        ctrl.set_parameters(controller_parameters(two_link_arm(), LAWS["fastsmc"], {"lambda": 5.0}))
        ctrl.initialize()
        ctrl.set_parameters({"q": [0.4, 0.6], "q_ref": [0.5, 0.5], "dq_ref": [0.1, -0.2]})
        ctrl.slave.doStep(0.0, 1e-3)
        results.append(ctrl.get_real("tau"))
        ctrl.free()
    assert np.allclose(results[0], results[1], rtol=1e-12, atol=0)


def test_tunable_noise_seed_reseeds_while_fixed_parameters_refuse_after_init():
    plant = FMUInstance(build_fmu("plant", 2), "tunable")
    plant.set_parameters(plant_parameters(two_link_arm(), [0.5, 0.5], torque_noise=0.1, noise_seed=5))
    plant.initialize()
    start = plant.get_state()

    def noise(seed):
        plant.set_state(start)
        plant.set_parameters({"noise_seed": seed})
        out = []
        for k in range(3):
            plant.slave.doStep(k * 1e-3, 1e-3)
            out.append(plant.get_real("tau_error")[0])
        return out

    assert noise(5) == noise(5)
    assert noise(6) != noise(5)
    with pytest.raises(CosimError) as err:
        plant.set_parameters({"substeps": 8})
    assert "substeps (fixed parameter) cannot be set in this state" in str(err.value)
    plant.free()


def test_outputs_can_be_read_in_initialization_mode():
    """FMI 2.0 initial unknowns: the outputs follow the parameters and inputs already in
    initialization mode, so a master can propagate them before the first step."""
    plant = FMUInstance(build_fmu("plant", 2), "init-outputs")
    plant.set_parameters(plant_parameters(two_link_arm(), [0.5, 0.5]))
    plant.slave.setupExperiment(startTime=0.0)
    plant.slave.enterInitializationMode()
    assert plant.get_real("q").tolist() == [0.5, 0.5]          # rigid: motor = link angle
    assert plant.get_real("tool")[0] == pytest.approx(np.cos(0.5) + np.cos(1.0))
    plant.slave.exitInitializationMode()
    ctrl = FMUInstance(build_fmu("controller", 2), "init-tau")
    ctrl.set_parameters(controller_parameters(two_link_arm(), LAWS["smc"], {}))
    ctrl.slave.setupExperiment(startTime=0.0)
    ctrl.slave.enterInitializationMode()
    ctrl.set_parameters({"q": [0.5, 0.5], "q_ref": [0.5, 0.5]})
    from cycle_runner.robot import gravity_torque
    # at rest on the reference, tau is the nominal gravity torque at q, for the q just set
    assert np.abs(ctrl.get_real("tau") - gravity_torque(two_link_arm(), np.array([0.5, 0.5]))).max() < 1e-9
    ctrl.set_parameters({"q": [0.2, -0.4], "q_ref": [0.2, -0.4]})
    assert np.abs(ctrl.get_real("tau") - gravity_torque(two_link_arm(), np.array([0.2, -0.4]))).max() < 1e-9
    ctrl.slave.exitInitializationMode()
    plant.free()
    ctrl.free()


def test_fmus_run_in_fmpys_own_simulate_fmu_from_their_start_values():
    """Another importer path (fmpy.simulate_fmu) with nothing but start values: both
    initialise and step; the plant's energy rises by exactly the motor's work."""
    from fmpy import simulate_fmu

    # the generic start values (a 2-joint build starts as the two-link arm holding its pose)
    plant = simulate_fmu(str(build_fmu("plant", 2, starts={}).path), stop_time=0.5, step_size=1e-3,
                         output_interval=1e-3,
                         start_values={"tau[1]": 0.1, "torque_error_amplitude": 0.0,
                                       "spring_damping[1]": 0.0, "spring_damping[2]": 0.0})
    work = 0.1 * (plant["q[1]"][-1] - plant["q[1]"][0])   # constant torque on joint 1
    gained = plant["energy"][-1] - plant["energy"][0]
    assert plant["q[1]"][-1] > 0.3
    assert abs(gained - work) < 1e-8 * work               # measured 3.4e-11 relative
    ctrl = simulate_fmu(str(build_fmu("controller", 2, starts={}).path), stop_time=0.1, step_size=1e-3,
                        output_interval=1e-3, start_values={"law": LAWS["smc"], "q_ref[1]": 0.01})
    # q = 0 below q_ref = 0.01: the SMC pushes joint 1 up, saturated switching k = 8
    assert ctrl["tau[1]"][-1] > 0 and np.isfinite(ctrl["tau[1]"]).all()
