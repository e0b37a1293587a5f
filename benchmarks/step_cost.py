"""Cost of one co-simulation step of the 2-link cycle (a benchmark, not a test).

    python benchmarks/step_cost.py [--steps 5000] [--repeats 3]

Prints microseconds per 1 ms communication step, best of `repeats` runs of
`steps` steps each (the machine is shared: the minimum is the figure least
disturbed by other load):

- per law (every law of cycle_runner.laws): the fmpy master (CoSimulation) in
  Gauss-Seidel and in Jacobi coupling; the controller's fmi2DoStep alone;
  libcosim with the reference fed from Python every step (override + step(1))
  and libcosim stepping alone (one step(N) call, inputs held) -- libcosimpy is a
  test extra (`pip install -e '.[test]'`): without it these two columns print
  "n/a" and the rest is measured as usual;
- the plant's fmi2DoStep alone (the same for every law), and the floor of a
  ctypes call into an FMU (fmi2GetReal of 0 values) from a Python loop;
- the peer: the same closed loop written in plain numpy (closed-form rigid
  2-link dynamics, the SMC law as the controller FMU computes it, the plant's
  torque error, RK4 with the plant's 4 substeps per 1 ms step, Gauss-Seidel
  like the master), as us/step and as a ratio to the master's SMC step. Its
  trajectory is checked against the master's (printed max |dq|).

"Alone" figures are a Python loop calling the raw ctypes prototype the
master uses, inputs held: what the master pays per call, loop included.

The process is pinned to one CPU (--no-pin to leave it free). libcosim steps
its FMUs on a worker pool of hardware_concurrency - 1 threads; on this shared
2-core machine, with another process busy, the hand-off to that one worker
made its macro-step cost swing between 11 and 100 us from run to run. Pinned,
libcosim has no worker and steps both FMUs inline on the calling thread, as
the fmpy master does: the figures then compare engines, not the scheduler.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import time

import numpy as np

from cycle_runner.cosim import CoSimulation, FMUInstance
from cycle_runner.fmu_parameters import controller_parameters, plant_parameters
from cycle_runner.fmus import build_fmu
from cycle_runner.libcosim_runner import LibcosimSystem
from cycle_runner.robot import two_link_arm
from cycle_runner.laws import LAW_NAMES
from cycle_runner.variables import LAWS

H = 1e-3
Q0 = [0.5, 0.5]
GAINS = {"lambda": 5.0}
TORQUE_ERROR = dict(torque_error_amplitude=0.2, torque_error_shape=2)


def reference(steps: int) -> np.ndarray:
    t = np.arange(steps) * H
    return np.column_stack([np.cos(0.5 * t), 2 * np.sin(0.5 * t),
                            -0.5 * np.sin(0.5 * t), np.cos(0.5 * t),
                            -0.25 * np.cos(0.5 * t), -0.5 * np.sin(0.5 * t)])


def best(fn, repeats: int) -> float:
    return min(fn() for _ in range(repeats))


def master(bp, bc, pp, cp, coupling):
    p, c = FMUInstance(bp, "plant"), FMUInstance(bc, "controller")
    p.set_parameters(pp)
    c.set_parameters(cp)
    sim = CoSimulation(c, p, H, coupling=coupling)
    sim.initialize()
    return sim


def time_master(sim, ref, repeats):
    n = ref.shape[0]
    pb, cb = sim.allocate(n)
    force = np.zeros((n, 3))

    def once():
        t0 = time.perf_counter()
        sim.run(ref, force, pb, cb)
        return (time.perf_counter() - t0) / n
    return best(once, repeats), pb


def time_do_step(inst: FMUInstance, steps, repeats, t_start):
    comp, step = inst.component, inst.c_do_step
    clock = [t_start]

    def once():
        t = clock[0]
        t0 = time.perf_counter()
        for k in range(steps):
            step(comp, t + k * H, H, 1)
        dt = time.perf_counter() - t0
        clock[0] = t + steps * H
        return dt / steps
    return best(once, repeats)


def time_call_floor(inst: FMUInstance, steps, repeats):
    comp, get = inst.component, inst.c_get_real
    buf = np.zeros(1)
    vr = np.zeros(1, dtype=np.uint32)
    a, b = vr.ctypes.data, buf.ctypes.data

    def once():
        t0 = time.perf_counter()
        for _ in range(steps):
            get(comp, a, 0, b)
        return (time.perf_counter() - t0) / steps
    return best(once, repeats)


def time_libcosim(bp, bc, pp, cp, ref, repeats):
    n = ref.shape[0]
    fed, alone = [], []
    for _ in range(repeats):
        system = LibcosimSystem(bc, bp, cp, pp, buffer_steps=n)
        fed.append(system.run(ref).wall_time / n)
        system = LibcosimSystem(bc, bp, cp, pp, buffer_steps=n)
        system.set_inputs(ref[0])
        system.step_only(1)  # libcosim initialises on its first step: keep that out
        alone.append(system.step_only(n) / n)
    return min(fed), min(alone)


# ---------------------------------------------------------------- the numpy peer

class NumpyTwoLink:
    """Rigid 2-link arm of robot.two_link_arm() + the SMC law, in numpy.

    Links: 1 kg, 1 m, centre of mass mid-link, I = 1/12 kg.m2 about z; gravity
    -9.81 along base y. The controller's nominal model is the true one.
    """

    def __init__(self, smc_k=8.0, smc_phi=0.005, lam=5.0, psi=1.0, amplitude=0.2,
                 period=2.0, width=0.5, substeps=4):
        self.m1 = self.m2 = 1.0
        self.l1 = 1.0
        self.c1 = self.c2 = 0.5
        self.i1 = self.i2 = 1.0 / 12
        self.g = 9.81
        self.k, self.phi, self.lam, self.psi = smc_k, smc_phi, lam, psi
        self.amplitude, self.period, self.width = amplitude, period, width
        self.substeps = substeps

    def mass(self, q):
        m2, l1, c2 = self.m2, self.l1, self.c2
        cq2 = np.cos(q[1])
        m11 = self.i1 + self.i2 + self.m1 * self.c1 ** 2 + m2 * (l1 ** 2 + c2 ** 2 + 2 * l1 * c2 * cq2)
        m12 = self.i2 + m2 * (c2 ** 2 + l1 * c2 * cq2)
        m22 = self.i2 + m2 * c2 ** 2
        return np.array([[m11, m12], [m12, m22]])

    def bias(self, q, dq):
        """C(q, dq) dq + G(q)."""
        hh = self.m2 * self.l1 * self.c2 * np.sin(q[1])
        c = np.array([-hh * (2 * dq[0] * dq[1] + dq[1] ** 2), hh * dq[0] ** 2])
        g1 = (self.m1 * self.c1 + self.m2 * self.l1) * self.g * np.cos(q[0])
        g12 = self.m2 * self.c2 * self.g * np.cos(q[0] + q[1])
        return c + np.array([g1 + g12, g12])

    def control(self, q, dq, r):
        e, de = q - r[0:2], dq - r[2:4]
        sigma = self.psi * (de + self.lam * e)
        v = -self.k * np.clip(sigma / self.phi, -1.0, 1.0)
        acc = r[4:6] - self.lam * de + v / self.psi
        return self.mass(q) @ acc + self.bias(q, dq)

    def profile(self, t):
        phase = np.fmod(t, self.period)
        if phase >= self.width:
            return 0.0
        return np.sin(np.pi * phase / self.width) ** 2

    def deriv(self, x, u):
        q, dq = x[:2], x[2:]
        return np.concatenate([dq, np.linalg.solve(self.mass(q), u - self.bias(q, dq))])

    def run(self, q0, ref):
        n = ref.shape[0]
        x = np.concatenate([np.asarray(q0, float), np.zeros(2)])
        out = np.empty((n + 1, 2))
        out[0] = x[:2]
        hs = H / self.substeps
        for k in range(n):
            tau = self.control(x[:2], x[2:], ref[k])
            u = tau * (1.0 + self.amplitude * self.profile(k * H))
            for _ in range(self.substeps):
                k1 = self.deriv(x, u)
                k2 = self.deriv(x + 0.5 * hs * k1, u)
                k3 = self.deriv(x + 0.5 * hs * k2, u)
                k4 = self.deriv(x + hs * k3, u)
                x = x + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[k + 1] = x[:2]
        return out


def _us(seconds: float) -> str:
    """A per-step time in microseconds, or n/a for one not measured."""
    return "n/a" if seconds != seconds else f"{seconds * 1e6:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per timed run (1 ms each)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs; the best is printed")
    ap.add_argument("--peer-steps", type=int, default=2000, help="steps of the numpy peer")
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    args = ap.parse_args()
    steps, repeats = args.steps, args.repeats
    # libcosimpy comes with the test extra only; after a plain install its columns are skipped.
    has_libcosim = importlib.util.find_spec("libcosimpy") is not None
    if not args.no_pin:
        # Before libcosimc is loaded and any execution (and its worker pool) exists.
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

    arm = two_link_arm()
    bp, bc = build_fmu("plant", 2), build_fmu("controller", 2)
    pp = plant_parameters(arm, Q0, **TORQUE_ERROR)
    ref = reference(steps)
    us = 1e6

    print(f"2-link cycle, h = 1 ms, {steps} steps, best of {repeats}: microseconds per step")
    print(f"{'law':<8} {'master GS':>10} {'master J':>10} {'ctrl doStep':>12} "
          f"{'libcosim fed':>13} {'libcosim alone':>15}")
    master_smc = None
    for name in LAW_NAMES:
        cp = controller_parameters(arm, LAWS[name], GAINS)
        gs = master(bp, bc, pp, cp, "gauss-seidel")
        t_gs, _ = time_master(gs, ref, repeats)
        jac = master(bp, bc, pp, cp, "jacobi")
        t_j, _ = time_master(jac, ref, repeats)
        t_ctrl = time_do_step(gs.controller, steps, repeats, gs.controller_time)
        t_fed, t_alone = (time_libcosim(bp, bc, pp, cp, ref, repeats) if has_libcosim
                          else (float("nan"), float("nan")))
        if name == "smc":
            master_smc = (t_gs, gs)
        else:
            gs.free()
        jac.free()
        print(f"{name:<8} {t_gs * us:>10.2f} {t_j * us:>10.2f} {t_ctrl * us:>12.2f} "
              f"{_us(t_fed):>13} {_us(t_alone):>15}")

    t_smc, gs = master_smc
    # The plant alone: from its initial state (time 0), its inputs held at their last values.
    gs.plant.set_state(gs._plant_start_state)
    t_plant = time_do_step(gs.plant, steps, repeats, 0.0)
    t_floor = time_call_floor(gs.plant, steps, repeats)
    gs.free()

    peer_steps = min(args.peer_steps, steps)
    peer = NumpyTwoLink()
    t0 = time.perf_counter()
    q_peer = peer.run(Q0, ref[:peer_steps])
    t_peer = (time.perf_counter() - t0) / peer_steps
    # The same run in the master, both FMUs fresh: the peer must compute the same loop.
    fresh = master(bp, bc, pp, controller_parameters(arm, LAWS["smc"], GAINS), "gauss-seidel")
    _, pb = time_master(fresh, ref[:peer_steps], 1)
    dq_peer = np.abs(q_peer - pb[:peer_steps + 1, fresh.plant_columns["q"]]).max()
    fresh.free()

    if not has_libcosim:
        print("libcosim columns: n/a (libcosimpy is not installed; it comes with pip install -e '.[test]')")
    print(f"plant doStep alone {t_plant * us:8.2f}   ctypes call floor {t_floor * us:6.2f}")
    print(f"numpy peer (smc)   {t_peer * us:8.2f}   = {t_peer / t_smc:5.1f} x the master's smc "
          f"step   (peer vs master max |dq| = {dq_peer:.1e} rad over {peer_steps} steps)")


if __name__ == "__main__":
    main()
