"""The plant FMU (fmu/plant) through fmpy: energy conservation, static
equilibrium, static deflection under a contact force, and its parameter checks."""
from __future__ import annotations

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from _armlib import CArm, build, paper_arm  # noqa: E402

N = 4
Q0 = [0.3, 0.6, -0.9, 0.4]
STIFFNESS = [300.0, 420.0, 300.0, 300.0]
MOTOR_INERTIA = [0.02, 0.03, 0.02, 0.02]
H = 1e-3


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    from cycle_runner.fmus import build_fmu
    built = build_fmu("plant", N, build_dir=tmp_path_factory.mktemp("fmus"), starts={})  # the generic starts
    md = read_model_description(str(built.path))
    return md, extract(str(built.path), unzipdir=str(tmp_path_factory.mktemp("plant")))


@pytest.fixture(scope="module")
def carm(tmp_path_factory):
    return CArm(build(tmp_path_factory.mktemp("arm"), N), paper_arm())


class Plant:
    """One FMU2Slave instance of the plant with the 4-DOF arm's DH and inertials."""

    def __init__(self, plant_fmu, reals=None, integers=None, booleans=None):
        md, unzipdir = plant_fmu
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        spec = paper_arm()
        r = {}
        for i in range(N):
            r[f"dh_a[{i + 1}]"], r[f"dh_alpha[{i + 1}]"], r[f"dh_d[{i + 1}]"] = spec.a[i], spec.alpha[i], spec.d[i]
            r[f"mass[{i + 1}]"] = spec.mass[i]
            for k in range(3):
                r[f"com[{i + 1},{k + 1}]"] = spec.com[i][k]
            for k in range(6):
                r[f"inertia[{i + 1},{k + 1}]"] = spec.inertia[i][k]
            r[f"stiffness[{i + 1}]"] = STIFFNESS[i]
            r[f"motor_inertia[{i + 1}]"] = MOTOR_INERTIA[i]
            r[f"spring_damping[{i + 1}]"] = 0.0
            r[f"q0[{i + 1}]"] = Q0[i]
        r["torque_error_amplitude"] = 0.0
        r.update(reals or {})
        ints = {"torque_error_shape": 0, "substeps": 8}
        ints.update(integers or {})
        self.s.setReal([self.vr[k] for k in r], [float(x) for x in r.values()])
        self.s.setInteger([self.vr[k] for k in ints], [int(x) for x in ints.values()])
        if booleans:
            self.s.setBoolean([self.vr[k] for k in booleans], [bool(x) for x in booleans.values()])
        self.t = 0.0

    def initialize(self):
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()

    def get(self, base: str, size: int = N) -> np.ndarray:
        names = [base] if size == 0 else [f"{base}[{k + 1}]" for k in range(size)]
        return np.array(self.s.getReal([self.vr[n] for n in names]))

    def set(self, base: str, values) -> None:
        self.s.setReal([self.vr[f"{base}[{k + 1}]"] for k in range(len(values))], [float(v) for v in values])

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.s.doStep(self.t, H)
            self.t += H

    def close(self) -> None:
        self.s.terminate()
        self.s.freeInstance()


@pytest.mark.parametrize("rigid", [False, True], ids=["elastic", "rigid"])
def test_energy_conserved_without_torque_and_losses(plant_fmu, carm, rigid):
    """Torque-free, frictionless, undamped, starting away from equilibrium: the
    FMU's `energy` output drifts < 1e-6 relative over 5 s; and it equals the
    sum of the link, motor and spring energies recomputed from the outputs."""
    p = Plant(plant_fmu, booleans={"rigid": rigid})
    p.initialize()
    e0 = p.get("energy", 0)[0]
    energies, kinetic_peak, worst_sum = [], 0.0, 0.0
    for k in range(5000):
        p.step()
        e = p.get("energy", 0)[0]
        energies.append(e)
        if k % 250 == 0:
            ql, dql, qm, dqm = p.get("q_link"), p.get("dq_link"), p.get("q"), p.get("dq")
            ek = carm.kinetic_energy(ql, dql) + 0.5 * np.dot(MOTOR_INERTIA, dqm ** 2)
            es = 0.0 if rigid else 0.5 * np.dot(STIFFNESS, (qm - ql) ** 2)
            worst_sum = max(worst_sum, abs(ek + carm.potential_energy(ql) + es - e) / abs(e0))
            kinetic_peak = max(kinetic_peak, ek)
    p.close()
    drift = np.abs(np.array(energies) - e0).max() / abs(e0)
    print(f"rigid={rigid}: E0 = {e0:.6f} J, peak kinetic {kinetic_peak:.4f} J, drift {drift:.3e}")
    assert kinetic_peak > 0.05 * abs(e0)  # the arm really moves
    assert drift < 1e-6, drift
    assert worst_sum < 1e-12, worst_sum


def test_initial_state_is_static_equilibrium(plant_fmu, carm):
    """q_m(0) = q0 + K^-1 G(q0); holding tau = G(q0) keeps the arm at rest."""
    p = Plant(plant_fmu, reals={f"spring_damping[{i + 1}]": 0.2 for i in range(N)})
    p.initialize()
    G = carm.gravity(Q0)
    qm0 = p.get("q")
    assert np.abs(qm0 - (np.array(Q0) + G / np.array(STIFFNESS))).max() < 1e-14
    p.set("tau", G)
    p.step(1000)
    drift = np.abs(p.get("q_link") - Q0).max()
    speed = np.abs(p.get("dq_link")).max()
    p.close()
    assert drift < 1e-12, drift
    assert speed < 1e-10, speed


def test_static_deflection_matches_compliance(plant_fmu, carm):
    """A 20 N push at the tool, motors held by a huge motor inertia, joint
    motion damped: the tool deflects by J K^-1 J^T F within 2%, and settles on
    the exact static equilibrium K (q_m - q_l) = G(q_l) - J(q_l)^T F (the
    first-order formula leaves out the gravity and geometric stiffness)."""
    from scipy.optimize import fsolve
    reals = {f"motor_inertia[{i + 1}]": 1e7 for i in range(N)}
    # about critical damping 2 sqrt(K I) per joint; more would make RK4 unstable
    reals.update({f"spring_damping[{i + 1}]": d for i, d in enumerate([1.0, 1.0, 0.5, 0.1])})
    p = Plant(plant_fmu, reals=reals)
    p.initialize()
    p.set("tau", carm.gravity(Q0))  # the motors hold the static pose
    tool0, qm0 = p.get("tool", 3), p.get("q")
    F = 20.0 * np.array([-0.6, -0.8, 0.0])
    p.set("F_contact", F)
    p.step(1500)
    deflection = p.get("tool", 3) - tool0
    qm1 = p.get("q")
    p.close()
    K = np.array(STIFFNESS)
    J = carm.jacobian(Q0, N, np.zeros(3))
    expected = J @ np.diag(1.0 / K) @ J.T @ F
    err = np.linalg.norm(deflection - expected) / np.linalg.norm(expected)

    def residual(ql):
        return K * (qm1 - ql) - carm.gravity(ql) + carm.jacobian(ql, N, np.zeros(3)).T @ F
    ql = fsolve(residual, np.array(Q0), xtol=1e-14)
    exact = carm.point(ql, N, np.zeros(3)) - tool0
    err_exact = np.linalg.norm(deflection - exact) / np.linalg.norm(exact)
    print(f"deflection {deflection * 1e3} mm, J K^-1 J^T F {expected * 1e3} mm, rel err {err:.3e}, "
          f"vs exact equilibrium {err_exact:.3e}, motor drift {np.abs(qm1 - qm0).max():.2e} rad")
    assert np.linalg.norm(expected) > 1e-3  # millimetres, not numerical noise
    assert err < 0.02, err
    assert err_exact < 1e-4, err_exact


@pytest.mark.parametrize("name,value", [
    ("stiffness[2]", 0.0), ("mass[3]", -1.0), ("tau_max[1]", 0.0), ("motor_inertia[4]", 0.0),
    ("coulomb_velocity", 0.0), ("inertia[2,1]", -1e-3),
])
def test_bad_real_parameter_is_refused(plant_fmu, name, value):
    p = Plant(plant_fmu, reals={name: value})
    with pytest.raises(FMICallException):
        p.initialize()
    p.s.freeInstance()


@pytest.mark.parametrize("name,value", [("substeps", 0), ("contact_link", 5), ("contact_link", 0),
                                        ("torque_error_shape", 3), ("encoder_counts", -1)])
def test_bad_integer_parameter_is_refused(plant_fmu, name, value):
    p = Plant(plant_fmu, integers={name: value})
    with pytest.raises(FMICallException):
        p.initialize()
    p.s.freeInstance()


def test_saturation_and_sin2_pulse_torque_error(plant_fmu):
    """sat(tau), the saturated flags and tau_d = 0.2 sat(tau) p(t), p a sin^2
    pulse of 0.5 s every 2 s evaluated at the start of each step (held)."""
    tau_max = [6.0, 8.4, 6.0, 6.0]
    reals = {f"tau_max[{i + 1}]": v for i, v in enumerate(tau_max)}
    reals.update({"torque_error_amplitude": 0.2, "torque_error_period": 2.0, "torque_error_width": 0.5})
    p = Plant(plant_fmu, reals=reals, integers={"torque_error_shape": 2})
    p.initialize()
    tau = np.array([10.0, -2.0, 0.5, -7.0])
    sat = np.clip(tau, -np.array(tau_max), tau_max)
    worst = 0.0
    for k in range(2600):
        t = p.t
        p.set("tau", tau)
        p.step()
        phase = t % 2.0
        pulse = np.sin(np.pi * phase / 0.5) ** 2 if phase < 0.5 else 0.0
        worst = max(worst, np.abs(p.get("tau_error") - 0.2 * sat * pulse).max())
        if k == 0:
            assert np.array_equal(p.get("tau_applied"), sat)
            assert np.array_equal(p.get("saturated"), [1.0, 0.0, 0.0, 1.0])
    p.close()
    assert worst < 1e-12, worst


def test_encoder_quantizes_motor_angle(plant_fmu):
    counts = 4096
    lsb = 2 * np.pi / counts
    exact, quantized = Plant(plant_fmu), Plant(plant_fmu, integers={"encoder_counts": counts})
    for p in (exact, quantized):
        p.initialize()
        p.step(200)
    q, qe = quantized.get("q"), exact.get("q")
    exact.close()
    quantized.close()
    assert np.abs(q / lsb - np.round(q / lsb)).max() < 1e-9
    assert np.abs(q - qe).max() <= 0.5 * lsb + 1e-15


def test_torque_noise_is_seeded_and_has_its_deviation(plant_fmu):
    def run(seed):
        p = Plant(plant_fmu, reals={"torque_noise": 0.1}, integers={"noise_seed": seed})
        p.initialize()
        errs = []
        for _ in range(2000):
            p.step()
            errs.append(p.get("tau_error"))
        p.close()
        return np.array(errs)
    a, b, c = run(7), run(7), run(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert abs(a.std() / 0.1 - 1.0) < 0.05, a.std()
    assert abs(a.mean()) < 0.01, a.mean()


def test_fmu_state_restore_repeats_the_run(plant_fmu):
    """ModelData is plain data: a restored FMU state replays bit for bit,
    torque noise included."""
    p = Plant(plant_fmu, reals={"torque_noise": 0.05, "torque_error_amplitude": 0.2},
              integers={"torque_error_shape": 1})
    p.initialize()
    p.set("tau", [0.5, 1.0, -0.5, 0.1])
    p.step(50)
    state, t0 = p.s.getFMUstate(), p.t
    p.step(300)
    first = np.concatenate([p.get("q_link"), p.get("dq"), p.get("tau_error"), p.get("energy", 0)])
    p.s.setFMUstate(state)
    p.t = t0
    p.step(300)
    second = np.concatenate([p.get("q_link"), p.get("dq"), p.get("tau_error"), p.get("energy", 0)])
    p.s.freeFMUstate(state)
    p.close()
    assert np.abs(first).max() > 0.0
    assert np.array_equal(first, second)
