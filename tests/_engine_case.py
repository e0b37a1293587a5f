"""The 2-link case the engine comparisons share (tests/test_second_engine.py, libcosim;
tests/test_third_engine.py, Ecos): FMUs, parameters, reference, the fmpy master and a
plain fmpy Jacobi loop on a given time grid."""
from __future__ import annotations

import numpy as np

from cycle_runner.cosim import CoSimulation, FMUInstance
from cycle_runner.fmu_parameters import controller_parameters, plant_parameters
from cycle_runner.fmus import build_fmu
from cycle_runner.robot import two_link_arm
from cycle_runner.laws import LAW_NAMES, LAWS as LAW_REGISTRY
from cycle_runner.learning import LEARNERS as LEARNER_REGISTRY
from cycle_runner.variables import LAWS

H = 1e-3
STEPS = 20_000
H_DYADIC = 1_953_125e-9  # 2^-9 s, a whole number of nanoseconds
Q0 = [0.5, 0.5]
GAINS = {"lambda": 5.0}
# final |q - q_d| after 20 s at 1 ms, measured smc 1.5e-5, stsmc 4.1e-6, fastsmc 1.3e-6 rad;
# a law without a figure here must at least hold the arm near the reference
TRACKING = {"smc": 3e-5, "stsmc": 3e-5, "fastsmc": 3e-5}
TRACKING_DEFAULT = 0.1


def carries(law: str, h: float) -> bool:
    """Whether the law's update carries steps of h at the case's gains (else its FMU refuses)."""
    return LAW_REGISTRY[law].allows_step(h, GAINS)


def reference(steps: int, h: float) -> np.ndarray:
    t = np.arange(steps) * h
    return np.column_stack([np.cos(0.5 * t), 2 * np.sin(0.5 * t),
                            -0.5 * np.sin(0.5 * t), np.cos(0.5 * t),
                            -0.25 * np.cos(0.5 * t), -0.5 * np.sin(0.5 * t)])


def make_case():
    arm = two_link_arm()
    return {
        "plant": build_fmu("plant", 2), "controller": build_fmu("controller", 2),
        "pp": plant_parameters(arm, Q0, torque_error_amplitude=0.2, torque_error_shape=2),
        "cp": {name: controller_parameters(arm, law, GAINS) for name, law in LAWS.items()},
    }


def master(case, law: str, coupling: str, steps: int, h: float):
    p, c = FMUInstance(case["plant"], "plant"), FMUInstance(case["controller"], "controller")
    try:
        p.set_parameters(case["pp"])
        c.set_parameters(case["cp"][law])
        sim = CoSimulation(c, p, h, coupling=coupling)
        ref = reference(steps, h)
        sim.initialize(ref[0])
        held = c.get_real("tau")
        pb, cb = sim.allocate(steps)
        sim.run(ref, np.zeros((steps, 3)), pb, cb)
        return {"q": pb[:, sim.plant_columns["q"]].copy(), "dq": pb[:, sim.plant_columns["dq"]].copy(),
                "tau": cb[:, sim.controller_columns["tau"]].copy(), "tau_init": held}
    finally:
        p.free()
        c.free()


def jacobi_loop(case, law: str, t: np.ndarray, h: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """A plain fmpy Jacobi loop on a given time grid (t_k, h_k): the plant's q at t_0..t_N."""
    p, c = FMUInstance(case["plant"], "plant"), FMUInstance(case["controller"], "controller")
    try:
        p.set_parameters(case["pp"])
        c.set_parameters(case["cp"][law])
        p.initialize()
        sp, sc = p.slave, c.slave
        # as both masters do: the controller's inputs at the start pose before it leaves
        # initialisation, so its first tau is the one for the start pose
        sc.setupExperiment(startTime=0.0)
        sc.enterInitializationMode()
        c.set_parameters({"q": p.get_real("q"), "dq": p.get_real("dq"), "q_ref": ref[0, :2],
                          "dq_ref": ref[0, 2:4], "ddq_ref": ref[0, 4:]})
        sc.exitInitializationMode()
        vr_meas, vr_in = p.vrs("q") + p.vrs("dq"), c.vrs("q") + c.vrs("dq")
        vr_ref = c.vrs("q_ref") + c.vrs("dq_ref") + c.vrs("ddq_ref")
        vr_tau_c, vr_tau_p, vr_q = c.vrs("tau"), p.vrs("tau"), p.vrs("q")
        held = sc.getReal(vr_tau_c)
        out = [sp.getReal(vr_q)]
        for k in range(len(t)):
            sc.setReal(vr_in, sp.getReal(vr_meas))
            sc.setReal(vr_ref, list(ref[k]))
            sp.setReal(vr_tau_p, held)
            sc.doStep(float(t[k]), float(h[k]))
            sp.doStep(float(t[k]), float(h[k]))
            held = sc.getReal(vr_tau_c)
            out.append(sp.getReal(vr_q))
        return np.array(out)
    finally:
        p.free()
        c.free()


# ---- the push compensated inside the cycle (cycle_runner.learning: every method that sets the
# controller's push_compensation), on the 4-DOF closed curve through the push's ramp on

PUSH_STEPS = 6000   # 6 s at 1 ms: the push ramps on over 4.8-5.2 s
PUSH_METHODS = tuple(name for name, spec in LEARNER_REGISTRY.items()
                     if spec.controller_parameters.get("push_compensation", 0))


def push_case(method: str):
    """FMUs, parameters, reference and push of closed_curve.yaml run with `method` (0.1 N of
    force-sensor noise, so that the sensor's generator is exercised too)."""
    from dataclasses import replace
    from pathlib import Path

    from cycle_runner.cycle import AssemblyRun
    from cycle_runner.fmu_parameters import scenario_parameters
    from cycle_runner.scenario import load_scenario, with_overrides
    path = Path(__file__).resolve().parent.parent / "scenarios" / "closed_curve.yaml"
    s = with_overrides(load_scenario(path), iterations=1, learning=method)
    s = replace(s, cycle=replace(s.cycle, force_sensor_noise=0.1))
    run = AssemblyRun(s, None, log=False)
    try:
        pp, cp = scenario_parameters(s, run.true_arm, run.reference.q[0])
        p = run.predeflected
        ref = np.hstack([p.q, p.dq, p.ddq])[:PUSH_STEPS]
        force = (run.force_shape * run.pushes[0])[:PUSH_STEPS]
        return {"plant": run.fmus["plant"], "controller": run.fmus["controller"], "pp": pp, "cp": cp,
                "ref": ref, "force": force}
    finally:
        run.free()


def push_master(case, coupling: str = "jacobi", **controller):
    """The fmpy master's run of a push_case (controller parameters overridden by `controller`):
    q, tau and the controller's F_hat."""
    p, c = FMUInstance(case["plant"], "plant"), FMUInstance(case["controller"], "controller")
    try:
        p.set_parameters(case["pp"])
        c.set_parameters({**case["cp"], **controller})
        sim = CoSimulation(c, p, H, coupling=coupling)
        ref = case["ref"]
        sim.initialize(ref[0])
        pb, cb = sim.allocate(len(ref))
        sim.run(ref, case["force"], pb, cb)
        return {"q": pb[:, sim.plant_columns["q"]].copy(), "tau": cb[:, sim.controller_columns["tau"]].copy(),
                "F_hat": cb[:, sim.controller_columns["F_hat"]].copy()}
    finally:
        p.free()
        c.free()
