"""Step cost against the number of joints (a benchmark, not a test).

    python benchmarks/dof_cost.py [--steps 500] [--repeats 15] [--dofs 2 4 6 7]

For generic n-joint DH arms (n = 2, 4, 6, 7 by default; see generic_arm) in a
joint-space scenario (every joint follows q0 + A sin(2 pi t / T + phase), the SMC
law, 1 ms communication steps, the plant's 4 RK4 substeps), prints microseconds per
step, best of `repeats` runs of `steps` steps each, for the elastic and the rigid plant.
Times are this process's CPU time: other processes' time slices do not count, but a
loaded machine still slows it through shared cores and caches, so compare figures
measured in one quiet period (or one run) only.

- master: the fmpy master's Gauss-Seidel macro-step (CoSimulation.run), which is
  both doSteps plus the master's get/set calls;
- plant: the plant's fmi2DoStep alone, each run from its start state, its inputs
  held at the values the run left;
- ctrl: the controller's fmi2DoStep alone, likewise;
- evals: dynamics evaluations per plant step (4 per internal RK4 step), read from
  the internal step bound the plant logs at initialisation;
- max|q-q_ref|: the largest tracking error of the run (rad), a check that the loop
  is the intended one (an arm that does not follow is an error).

- floor: the master's eight ctypes calls a macro-step (four get/set each side, the two
  doSteps among them) made as fmi2GetReal calls of no variable: the cost of the calls
  alone, so master - plant - ctrl - floor is the master's own Python work;

and, per column, the per-joint slope (us per joint per step): the least-squares
line through the figures of every n measured. With --callgrind, the macro-step and each
doStep alone are also counted in instructions (valgrind's callgrind, runs of 200 and 400 steps
from the start state, their difference per step, so without a run's setup; the Python loop and
ctypes calls included, as timed): a figure the machine's load does not move. "Alone" figures are a Python loop
calling the raw ctypes prototype the master uses, so they include the ~0.1 us of
one ctypes call. The process is pinned to one CPU (--no-pin to leave it free).

Measured by `python benchmarks/dof_cost.py` on a quiet 2-core machine (load average 1.5):
elastic master 13.2 / 18.3 / 22.8 / 25.6 us at 2 / 4 / 6 / 7 joints (slope 2.45 us a joint),
plant doStep 5.95 / 9.40 / 13.65 / 15.44 us (slope 1.93), controller slope 0.33, the ctypes floor
4.8-4.9 us; rigid master slope 2.67. The run before it (same command, one 6-joint figure
disturbed: 39 us) gave the baseline 24b0f46, before the articulated-body algorithm, a master
slope of 11.75 us a joint (this / baseline 0.34).

Measured by `python benchmarks/dof_cost.py --callgrind --baseline 69fb993` on a shared 2-core
machine carrying a nice-19 background study and other users (load average 6.6, 5-minute 12.0;
times inflated, so compare within one run): elastic master 12.9 / 17.4 / 21.7 / 26.1 us at
2 / 4 / 6 / 7 joints (slope 2.52 us a joint; 69fb993, before the composite-rigid-body mass
matrix and the unrolled forward dynamics, 3.26 in the same run), plant doStep 5.7 / 9.4 / 13.1 /
16.5 us (slope 2.08; 69fb993 2.64), controller slope 0.33 us a joint (0.47); instructions a
macro-step 108 877 / 160 860 / 215 221 / 242 372 (slope 26 733 a joint; 69fb993 34 928), the
plant doStep's slope 21 181 (26 955), the controller's 3 278 (5 351).
"""
from __future__ import annotations

import argparse
import os
import re
import time
from dataclasses import dataclass

import numpy as np

from cycle_runner.cosim import CoSimulation, FMUInstance
from cycle_runner.fmu_parameters import controller_parameters, plant_parameters
from cycle_runner.fmus import build_fmu
from cycle_runner.robot import ArmModel
from cycle_runner.variables import LAWS

H = 1e-3
SUBSTEPS = 4
AMPLITUDE = 0.3      # rad, of every joint's reference
PERIOD = 2.0         # s
# CPU time of this process, not wall time: on a shared machine the wall clock also counts
# the time other processes hold the CPU, and the figures would measure the load.
CLOCK = time.process_time
SMC_GAINS = {"smc_k": 8.0, "smc_phi": 0.005, "lambda": 5.0}
# The commit before the plant's articulated-body algorithm (mass matrix + Cholesky per evaluation).
BASELINE = "24b0f46"


def _box(m: float, lx: float, ly: float, lz: float) -> list[float]:
    """Uniform box about its centre (Ixx Iyy Izz Ixy Ixz Iyz), kg m^2."""
    return [m * (ly**2 + lz**2) / 12, m * (lx**2 + lz**2) / 12, m * (lx**2 + ly**2) / 12, 0.0, 0.0, 0.0]


def generic_arm(n: int, rigid: bool) -> ArmModel:
    """An n-joint spatial arm: standard DH rows (a_i, alpha_i, d_i, 0) with
    a_i = 0.3 * 0.8^i m, alpha_i = +-pi/2 alternating (every joint axis at right
    angles to the last), d_i = 0.05 m; link i a 3 * 0.75^i kg box along its link,
    centre of mass mid-link and slightly off-axis so no inertia term vanishes.
    Joint springs K_i = 2000 * 0.7^i N m/rad, motors B_i = 0.05 * 0.7^i kg m^2:
    stiff enough to be a realistic elastic joint, soft enough that the plant keeps
    its 0.25 ms internal step (the fastest mode stays below 4000 1/s)."""
    i = np.arange(n)
    a = 0.3 * 0.8**i
    dh = np.column_stack([a, np.where(i % 2 == 0, np.pi / 2, -np.pi / 2), np.full(n, 0.05), np.zeros(n)])
    mass = 3.0 * 0.75**i
    com = np.column_stack([-a / 2, np.full(n, 0.01), np.full(n, 0.005)])
    inertia = np.array([_box(m, l, 0.06, 0.06) for m, l in zip(mass, a)])
    return ArmModel(
        dh=dh, mass=mass, com=com, inertia=inertia, gravity=np.array([0.0, 0.0, -9.81]),
        tool_point=np.zeros(3), stiffness=2000.0 * 0.7**i, spring_damping=np.full(n, 0.5),
        motor_inertia=0.05 * 0.7**i, motor_viscous=np.full(n, 0.05), motor_coulomb=np.full(n, 0.05),
        link_viscous=np.zeros(n), link_coulomb=np.zeros(n), tau_max=np.full(n, 1e3),
        joint_limits=np.tile([-np.pi, np.pi], (n, 1)), rigid=rigid, name=f"generic_{n}dof")


def joint_reference(n: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """q0 (n,) and rows [q_ref, dq_ref, ddq_ref] (steps, 3n) at t_k = k h:
    q_ref = q0 + A sin(w t + phi_i), phi_i = i pi / n, w = 2 pi / T."""
    q0 = 0.4 * np.cos(np.arange(n))
    w, phase = 2 * np.pi / PERIOD, np.pi * np.arange(n) / n
    arg = w * (np.arange(steps) * H)[:, None] + phase
    q = q0 - AMPLITUDE * np.sin(phase) + AMPLITUDE * np.sin(arg)  # q_ref(0) = q0
    return q0, np.hstack([q, AMPLITUDE * w * np.cos(arg), -AMPLITUDE * w**2 * np.sin(arg)])


def parameters(arm: ArmModel, q0: np.ndarray) -> tuple[dict[str, object], dict[str, object]]:
    """(plant, controller) parameters of the benchmark's loop, every parameter it relies on
    set (as fmu_parameters.scenario_parameters does for runs): the FMUs' start values are a
    working arm's (the 4-joint one the paper's arm with its push observer on), which this
    generic arm must not inherit. The plant: the arm at rest at q0, no disturbance, the
    0.25 ms internal step bound; the controller: SMC with SMC_GAINS, every other gain at its
    declared default, the push observer off (its declared defaults)."""
    n = arm.ndof
    plant = plant_parameters(arm, q0, substeps=SUBSTEPS, torque_error_amplitude=0.0)
    plant.update({"max_internal_step": H / SUBSTEPS, "torque_error_phase": 0.0})
    try:
        from cycle_runner.fmu_parameters import generic_gains
        from cycle_runner.variables import push_observer_variables
    except ImportError:  # a baseline tree from before working arms: its start values are these
        return plant, controller_parameters(arm, LAWS["smc"], SMC_GAINS)
    push = {v.name: (v.scalar_starts() if v.shape else v.start) for v in push_observer_variables(n)
            if v.name != "stiffness"}
    push.update({"contact_link": plant["contact_link"], "contact_point": plant["contact_point"]})
    ctrl = controller_parameters(arm, LAWS["smc"], {**generic_gains(n), **SMC_GAINS}, push)
    return plant, ctrl


def known(inst: FMUInstance, values: dict[str, object]) -> dict[str, object]:
    """The values of `values` that name a variable of inst's FMU (a baseline tree's plant
    may lack one the benchmark sets)."""
    names = {v.name for v in inst.built.model.variables}
    return {k: v for k, v in values.items() if k in names}


@dataclass
class Row:
    ndof: int
    rigid: bool
    master: float     # us per macro-step
    plant: float      # us per plant doStep
    ctrl: float       # us per controller doStep
    floor: float      # us for the macro-step's eight ctypes calls doing nothing
    evals: int        # dynamics evaluations per plant step
    error: float      # max |q - q_ref| over the run, rad


def best(fn, repeats: int) -> float:
    return min(fn() for _ in range(repeats))


def time_do_step(inst: FMUInstance, state, steps: int, repeats: int) -> float:
    """Seconds per fmi2DoStep, best of `repeats` runs of `steps` steps from FMU state
    `state` at t = 0 (inputs as they are)."""
    comp, step = inst.component, inst.c_do_step

    def once() -> float:
        inst.set_state(state)
        t0 = CLOCK()
        for k in range(steps):
            step(comp, k * H, H, 1)
        return (CLOCK() - t0) / steps
    return best(once, repeats)


def time_call_floor(inst: FMUInstance, steps: int, repeats: int) -> float:
    """Seconds for eight ctypes calls (fmi2GetReal of no variable): a macro-step's calls."""
    comp, get = inst.component, inst.c_get_real
    buf = np.zeros(1)
    vr = np.zeros(1, np.uint32)
    a, b = vr.ctypes.data, buf.ctypes.data

    def once() -> float:
        t0 = CLOCK()
        for _ in range(steps):
            get(comp, a, 0, b); get(comp, a, 0, b); get(comp, a, 0, b); get(comp, a, 0, b)
            get(comp, a, 0, b); get(comp, a, 0, b); get(comp, a, 0, b); get(comp, a, 0, b)
        return (CLOCK() - t0) / steps
    return best(once, repeats)


def internal_step(plant: FMUInstance) -> float:
    """The internal RK4 step bound the plant logged at initialisation (s)."""
    for _status, _category, text in plant.log.messages:
        found = re.search(r"internal RK4 steps <= ([0-9.eE+-]+) s", text)
        if found:
            return float(found.group(1))
    raise RuntimeError("the plant did not log its internal step bound")


def measure(n: int, rigid: bool, steps: int, repeats: int) -> Row:
    arm = generic_arm(n, rigid)
    q0, ref = joint_reference(n, steps)
    plant = FMUInstance(build_fmu("plant", n), f"plant{n}")
    ctrl = FMUInstance(build_fmu("controller", n), f"ctrl{n}")
    plant.slave.setDebugLogging(True, [])
    p_params, c_params = parameters(arm, q0)
    plant.set_parameters(known(plant, p_params))
    ctrl.set_parameters(known(ctrl, c_params))
    sim = CoSimulation(ctrl, plant, H)
    sim.initialize(ref[0])
    plant.slave.setDebugLogging(False, [])
    internal = max(SUBSTEPS, int(np.ceil(H / internal_step(plant) - 1e-9)))
    pb, cb = sim.allocate(steps)
    force = np.zeros((steps, 3))

    start = sim.save_state()

    def once() -> float:
        sim.restore_state(start)
        t0 = CLOCK()
        sim.run(ref, force, pb, cb, restore_plant=False)
        return (CLOCK() - t0) / steps
    t_master = best(once, repeats)
    # The loop must be the intended one: the motors follow their references.
    error = float(np.abs(pb[1:, sim.plant_columns["q"]] - ref[:, :n]).max())
    if not error < 0.2:
        raise RuntimeError(f"{n} joints: the arm did not follow its reference (max error {error} rad)")
    # Alone, from the start state, with the inputs the run left held
    t_plant = time_do_step(plant, start[1], steps, repeats)
    t_ctrl = time_do_step(ctrl, start[0], steps, repeats)
    t_floor = time_call_floor(plant, steps, repeats)
    sim.free()
    us = 1e6
    return Row(n, rigid, t_master * us, t_plant * us, t_ctrl * us, t_floor * us, 4 * internal, error)


# callgrind's client requests: counts zeroed before the loop, dumped after it
MARKS = ("#include <valgrind/callgrind.h>\nvoid dof_cost_loop_start(void) { CALLGRIND_ZERO_STATS; }\n"
         "void dof_cost_loop_end(void) { CALLGRIND_DUMP_STATS; }\n")


def loop_only(n: int, steps: int, marks: str) -> None:
    """The --callgrind inner run: from the start state, the master's loop, then the plant's and
    the controller's doStep alone (as time_do_step runs them), each for `steps` and for
    2 `steps` steps. The two functions of the library `marks` (MARKS), called through ctypes
    just before and after each, zero callgrind's counts and dump them: six dumps, whose
    differences are the per-step counts without the fixed cost of a run's setup."""
    import ctypes
    lib = ctypes.CDLL(marks)
    arm = generic_arm(n, False)
    q0, ref = joint_reference(n, 2 * steps)
    p_params, c_params = parameters(arm, q0)
    plant = FMUInstance(build_fmu("plant", n), f"plant{n}")
    plant.set_parameters(known(plant, p_params))
    ctrl = FMUInstance(build_fmu("controller", n), f"ctrl{n}")
    ctrl.set_parameters(known(ctrl, c_params))
    sim = CoSimulation(ctrl, plant, H)
    sim.initialize(ref[0])
    pb, cb = sim.allocate(2 * steps)
    force = np.zeros((2 * steps, 3))
    start = sim.save_state()
    for k in (steps, 2 * steps):
        sim.restore_state(start)
        lib.dof_cost_loop_start()
        sim.run(ref[:k], force[:k], pb, cb, restore_plant=False)
        lib.dof_cost_loop_end()
    for inst, state in ((plant, start[1]), (ctrl, start[0])):
        comp, step = inst.component, inst.c_do_step
        for k in (steps, 2 * steps):
            inst.set_state(state)
            lib.dof_cost_loop_start()
            for j in range(k):
                step(comp, j * H, H, 1)
            lib.dof_cost_loop_end()
    sim.free()


@dataclass
class Counts:
    """Instructions per step (callgrind): the master's macro-step, the plant's and the
    controller's doStep alone (each with its Python loop and ctypes call, as timed)."""
    master: float
    plant: float
    ctrl: float


def callgrind_instructions(n: int, steps: int, tree: str | None) -> Counts:
    """Instructions per step with n elastic joints, counted by callgrind (loop_only), the
    cycle_runner of `tree` (None: this one)."""
    import subprocess
    import sys
    import tempfile
    env = dict(os.environ)
    if tree:
        env["PYTHONPATH"] = tree
    # built outside valgrind
    subprocess.run([sys.executable, __file__, "--build-only", str(n)], check=True, env=env,
                   cwd=tree or None, capture_output=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "cg.out")
        marks = os.path.join(tmp, "marks.so")
        subprocess.run(["cc", "-shared", "-fPIC", "-O0", "-x", "c", "-", "-o", marks], input=MARKS.encode(),
                       check=True)
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
                        __file__, "--loop-only", str(n), "--marks", marks, "--steps", str(steps)],
                       check=True, capture_output=True, env=env, cwd=tree or None)
        counts = []
        for k in range(1, 7):
            text = open(f"{out}.{k}").read()
            counts.append(int(re.search(r"^summary:\s+(\d+)", text, re.M).group(1)))
    per_step = [(counts[2 * j + 1] - counts[2 * j]) / steps for j in range(3)]
    return Counts(*per_step)


def baseline_tree(rev: str, tmp: str) -> str:
    """The repository at `rev` (git archive) unpacked in tmp: its cycle_runner and fmu/."""
    import subprocess
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    archive = subprocess.run(["git", "-C", root, "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
    return tmp


def measure_in(tree: str, n: int, steps: int, repeats: int) -> Row:
    """measure(n, elastic) run with the cycle_runner (and FMU sources) of `tree`, in a
    subprocess pinned as this one is."""
    import json
    import subprocess
    import sys
    out = subprocess.run([sys.executable, __file__, "--row", str(n), "--steps", str(steps),
                          "--repeats", str(repeats)], check=True, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": tree}, cwd=tree).stdout
    return Row(**json.loads(out.strip().splitlines()[-1]))


def slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of y against x."""
    return float(np.polyfit(x, y, 1)[0])


def print_rows(title: str, rows: list[Row], dofs: list[int]) -> tuple[float, float, float]:
    """The table of one plant variant; returns the slopes (master, plant, ctrl), us a joint."""
    print(f"\n{title}")
    print(f"{'n':>3} {'master':>9} {'plant':>9} {'ctrl':>9} {'floor':>9} {'own':>9} {'evals':>6} "
          f"{'max|q-q_ref|':>13}")
    for r in rows:
        own = r.master - r.plant - r.ctrl - r.floor
        print(f"{r.ndof:>3} {r.master:>9.2f} {r.plant:>9.2f} {r.ctrl:>9.2f} {r.floor:>9.2f} {own:>9.2f} "
              f"{r.evals:>6} {r.error:>13.4f}")
    x = np.array(dofs, float)
    slopes = tuple(slope(x, np.array([getattr(r, k) for r in rows])) for k in ("master", "plant", "ctrl"))
    if len(rows) > 1:
        print(f"{'us/joint':>9}{slopes[0]:>7.2f}{slopes[1]:>10.2f}{slopes[2]:>10.2f}"
              f"   (least-squares slope, n = {dofs[0]}..{dofs[-1]})")
    return slopes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=500, help="steps per timed run (1 ms each)")
    ap.add_argument("--repeats", type=int, default=15, help="timed runs; the best is printed")
    ap.add_argument("--dofs", type=int, nargs="+", default=[2, 4, 6, 7], help="numbers of joints")
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    ap.add_argument("--baseline", default=BASELINE,
                    help=f"git revision whose plant and controller are measured beside these (elastic; "
                         f"default {BASELINE}, the commit before the articulated-body algorithm; "
                         f"'none': skip)")
    ap.add_argument("--callgrind", action="store_true",
                    help="also count instructions per macro-step under valgrind (slow: ~1 min a DOF)")
    ap.add_argument("--loop-only", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--build-only", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--marks", help=argparse.SUPPRESS)
    ap.add_argument("--row", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.loop_only:
        loop_only(args.loop_only, args.steps, args.marks)
        return
    if args.build_only:
        build_fmu("plant", args.build_only), build_fmu("controller", args.build_only)
        return
    if not args.no_pin:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    if args.row:
        import json
        from dataclasses import asdict
        print(json.dumps(asdict(measure(args.row, False, args.steps, args.repeats))))
        return
    import tempfile
    dofs = sorted(set(args.dofs))
    print(f"joint-space SMC scenario, h = 1 ms, {SUBSTEPS} substeps, {args.steps} steps, "
          f"best of {args.repeats}: microseconds per step (CPU time); load average "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    with tempfile.TemporaryDirectory() as tmp:
        tree = baseline_tree(args.baseline, tmp) if args.baseline != "none" else None
        # this tree's elastic rows and the baseline's alternate, n by n, so that both see the
        # same load
        rows, base = [], []
        for n in dofs:
            rows.append(measure(n, False, args.steps, args.repeats))
            if tree:
                base.append(measure_in(tree, n, args.steps, args.repeats))
        s_new = print_rows("elastic joints", rows, dofs)
        if tree:
            s_old = print_rows(f"elastic joints, baseline {args.baseline}", base, dofs)
            print(f"per-joint slope, this / baseline: master {s_new[0] / s_old[0]:.2f}, "
                  f"plant {s_new[1] / s_old[1]:.2f}, ctrl {s_new[2] / s_old[2]:.2f}")
        print_rows("rigid joints", [measure(n, True, args.steps, args.repeats) for n in dofs], dofs)
        if args.callgrind:
            cg_steps = 200
            x = np.array(dofs, float)
            for name, root in (("this tree", None), (f"baseline {args.baseline}", tree)):
                if name != "this tree" and not tree:
                    continue
                counts = [callgrind_instructions(n, cg_steps, root) for n in dofs]
                print(f"\ninstructions per macro-step, elastic joints, {name} (callgrind, {cg_steps} steps)")
                print(f"{'n':>3} {'master':>10} {'plant':>10} {'ctrl':>10} {'own':>10}")
                for n, c in zip(dofs, counts):
                    print(f"{n:>3} {c.master:>10,.0f} {c.plant:>10,.0f} {c.ctrl:>10,.0f} "
                          f"{c.master - c.plant - c.ctrl:>10,.0f}")
                print(f"{'slope':>5}" + "".join(f"{slope(x, np.array([getattr(c, k) for c in counts])):>11,.0f}"
                                        for k in ("master", "plant", "ctrl")) + "   a joint")


if __name__ == "__main__":
    main()
