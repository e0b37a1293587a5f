"""Table 2 in the manner of the paper, measured inside the controller FMU.

- Instructions per control step: callgrind (valgrind) counts the instructions inside
  fmi2DoStep of the controller FMU's own binary, driven by step_driver.c with the 2-link
  case's parameters and inputs held at its start state; two runs of different lengths, so
  instantiation and initialisation cancel: (I(N2) - I(N1)) / (N2 - N1). Deterministic.
  Without valgrind (or under --quick) it is "not measured".
- Time per control step (us): the controller's fmi2DoStep called from a Python loop as the
  master calls it (best of 3), with the floor of a ctypes call into the FMU beside it.
- Whole run (s): the 2-link case's co-simulation, mean of `repeats` runs (10 in the full
  mode), as the paper's "tested ten times, the calculation time taken as their average".
Wall times vary from run to run: they go to timings.json / timing.md, never to report.md.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Optional

import numpy as np

from ..cosim import FMUInstance
from ..fmu_parameters import scenario_parameters
from ..fmus import build_fmu
from ..scenario import Scenario, with_overrides
from ..uncertainty import perturbed_arm

DRIVER_SOURCE = Path(__file__).with_name("step_driver.c")
CALLGRIND_STEPS = (200, 1200)


def valgrind_available() -> bool:
    return shutil.which("valgrind") is not None and shutil.which(os.environ.get("CC", "gcc")) is not None


def _controller_assignments(s: Scenario, law: str) -> tuple[object, list[tuple[str, int, float]]]:
    """The controller FMU and its (type, vr, value) assignments for `law` on scenario s:
    parameters, then the inputs at the start state (q = initial q, reference at t = 0)."""
    s = with_overrides(s, law=law)
    _, params = scenario_parameters(s, perturbed_arm(s.robot, s.uncertainty.inertial, s.uncertainty.seed),
                                    np.asarray(s.trajectory.initial_q, float))
    built = build_fmu("controller", s.robot.ndof)
    from ..cycle import build_reference
    ref = build_reference(s, s.robot)
    q0 = np.asarray(s.trajectory.initial_q, float)
    inputs = {"q": q0, "dq": np.zeros_like(q0), "q_ref": ref.q[0], "dq_ref": ref.dq[0], "ddq_ref": ref.ddq[0]}
    out = []
    for scalar, value in built.model.assignments({**params, **inputs}):
        kind = {"Real": "R", "Integer": "I", "Boolean": "I"}[scalar.type]
        out.append((kind, scalar.vr, float(value)))
    return built, out


def instructions_per_step(s: Scenario, laws: tuple[str, ...], work: Path) -> dict[str, float]:
    """Instructions of one controller fmi2DoStep by law (callgrind), in the module docstring's way."""
    work.mkdir(parents=True, exist_ok=True)
    driver = work / "step_driver"
    cc = os.environ.get("CC", "gcc")
    subprocess.run([cc, "-O2", "-o", str(driver), str(DRIVER_SOURCE), "-ldl"], check=True,
                   capture_output=True)
    out: dict[str, float] = {}
    for law in laws:
        built, assignments = _controller_assignments(s, law)
        unzip = work / f"fmu-{law}"
        with zipfile.ZipFile(built.path) as z:
            z.extractall(unzip)
        so = next((unzip / "binaries" / "linux64").glob("*.so"))
        values = work / f"{law}.txt"
        values.write_text("".join(f"{k} {vr} {v!r}\n" for k, vr, v in assignments))
        counts = []
        for steps in CALLGRIND_STEPS:
            cg = work / f"callgrind-{law}-{steps}.out"
            subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}",
                            "--toggle-collect=fmi2DoStep", str(driver), str(so), built.guid,
                            str(values), str(steps), repr(s.cosim.step)],
                           check=True, capture_output=True)
            counts.append(_callgrind_total(cg))
        out[law] = (counts[1] - counts[0]) / (CALLGRIND_STEPS[1] - CALLGRIND_STEPS[0])
    return out


def _callgrind_total(path: Path) -> int:
    for line in path.read_text().splitlines():
        if line.startswith("totals:") or line.startswith("summary:"):
            return int(line.split()[1])
    raise RuntimeError(f"{path}: no totals line")


def step_times(s: Scenario, laws: tuple[str, ...], steps: int = 2000, repeats: int = 3) -> dict[str, float]:
    """Microseconds per controller fmi2DoStep from a Python loop, ctypes floor subtracted."""
    out = {}
    for law in laws:
        built, _ = _controller_assignments(s, law)
        ss = with_overrides(s, law=law)
        _, params = scenario_parameters(ss, ss.robot, np.asarray(ss.trajectory.initial_q, float))
        inst = FMUInstance(built, "controller")
        try:
            inst.set_parameters(params)
            inst.initialize()
            comp, step, get = inst.component, inst.c_do_step, inst.c_get_real
            h = ss.cosim.step
            buf = np.zeros(1)
            vr = np.zeros(1, dtype=np.uint32)
            best, floor = np.inf, np.inf
            for r in range(repeats):
                t0 = time.perf_counter()
                for k in range(steps):
                    step(comp, (r * steps + k) * h, h, 1)
                best = min(best, (time.perf_counter() - t0) / steps)
                t0 = time.perf_counter()
                for _ in range(steps):
                    get(comp, vr.ctypes.data, 0, buf.ctypes.data)
                floor = min(floor, (time.perf_counter() - t0) / steps)
            # The floor (a ctypes call doing nothing) is reported beside, not subtracted: on a
            # 2-joint arm the step itself is of the same order as the call.
            out[law] = best * 1e6
            out["ctypes_floor"] = min(out.get("ctypes_floor", np.inf), floor * 1e6)
        finally:
            inst.free()
    return out


def run_times(s: Scenario, laws: tuple[str, ...], repeats: int) -> dict[str, float]:
    """Mean wall time (s) of the whole 2-link co-simulation by law over `repeats` runs."""
    from ..cycle import AssemblyRun
    out = {}
    for law in laws:
        ss = with_overrides(s, law=law)
        times = []
        for _ in range(repeats):
            run = AssemblyRun(ss, None, log=False)
            try:
                t0 = time.perf_counter()
                list(run.cycles())
                times.append(time.perf_counter() - t0)
            finally:
                run.free()
        out[law] = float(np.mean(times))
    return out


def measure(s: Scenario, laws: tuple[str, ...], quick: bool, work: Optional[Path] = None) -> dict:
    """Table 2's figures: {"instructions": {law: n} or None, "why_not": str, "step_us": {...},
    "run_s": {...}, "repeats": k}."""
    instructions, why = None, ""
    if quick:
        why = "not measured under --quick"
    elif not valgrind_available():
        why = "not measured: valgrind (or a C compiler) is not installed"
    else:
        tmp = Path(work) if work is not None else Path(tempfile.mkdtemp(prefix="cycle-runner-callgrind-"))
        try:
            instructions = instructions_per_step(s, laws, tmp)
        finally:
            if work is None:
                shutil.rmtree(tmp, ignore_errors=True)
    repeats = 1 if quick else 10
    return {"instructions": instructions, "why_not": why,
            "step_us": step_times(s, laws, steps=500 if quick else 5000, repeats=1 if quick else 3),
            "run_s": run_times(s, laws, repeats), "repeats": repeats}
