"""One run of a sweep, as a worker runs it: scenario text in, figures per cycle (or why not) out.

A task carries everything it needs (the generated scenario's text, its robot written in), so a
worker needs only the project installed. What a run does wrong is its result (status and a
one-line reason), never an exception: an exception out of a task means the worker failed, and
the run is tried again elsewhere (or on the next sweep run).
"""
from __future__ import annotations

import ctypes
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

# The table's per-cycle columns (metrics.CycleFigures without its per-corner tuple).
FIGURE_COLUMNS = ("tool_rms", "tool_max", "closure_gap", "closure_to_reference", "joint_rms",
                  "encoder_error_at_tool", "torque_rms", "torque_variation", "saturation_time",
                  "correction_rms", "push", "corner_settling_max", "completed")
STATUSES = ("completed", "lost control", "stopped", "failed")


@dataclass(frozen=True)
class RunTask:
    index: int
    run_id: str
    scenario_path: str          # names the scenario in errors (the base scenario's path)
    text: str                   # the generated scenario, YAML
    log_dir: Optional[str]      # this run's MCAP folder, None: no logs
    epoch: Optional[float] = None


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def execute_run(task: RunTask) -> dict[str, Any]:
    """Run the task's scenario; returns {run_id, index, status, reason, cycles: [per cycle:
    the FIGURE_COLUMNS, flags, kept_previous, error], seconds, cpu_seconds, worker}. status: completed,
    lost control (a cycle flagged), stopped (a cycle stopped: FMU error or divergence) or
    failed (the run could not start)."""
    from ..cosim import CosimError
    from ..cycle import AssemblyRun, RunStopped
    from ..fmus import BuildError
    from ..scenario import ScenarioError, load_scenario

    t0, cpu0 = time.perf_counter(), time.process_time()
    out: dict[str, Any] = {"run_id": task.run_id, "index": task.index, "status": "failed",
                           "reason": None, "cycles": [],
                           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    run = None
    try:
        scenario = load_scenario(Path(task.scenario_path), task.text)
        run_dir = None
        if task.log_dir is not None:
            run_dir = Path(task.log_dir)
            run_dir.mkdir(parents=True, exist_ok=True)
        run = AssemblyRun(scenario, run_dir, log=task.log_dir is not None, epoch=task.epoch)
        lost = False
        for result in run.cycles():
            f = result.figures.as_dict()
            row = {k: f[k] for k in FIGURE_COLUMNS}
            row["cycle"] = f["cycle"]
            row["flags"] = "; ".join(result.flags)
            row["kept_previous"] = bool(result.kept_previous)
            row["error"] = _one_line(result.error) if result.error else None
            out["cycles"].append(row)
            lost = lost or bool(result.flags)
            if result.error:
                out["status"], out["reason"] = "stopped", f"cycle {f['cycle']} stopped: {row['error']}"
                break
        else:
            out["status"] = "lost control" if lost else "completed"
            if lost:
                cycles = [c["cycle"] for c in out["cycles"] if c["flags"]]
                out["reason"] = f"control lost in cycle(s) {', '.join(map(str, cycles))}"
    except RunStopped as e:
        out["status"], out["reason"] = "stopped", _one_line(e)
    except ScenarioError as e:
        out["reason"] = _one_line(e)
    except BuildError as e:
        out["reason"] = "the FMUs could not be built: " + _one_line(e)
    except CosimError as e:
        out["reason"] = "initialising the FMUs failed: " + _one_line(e)
    except (ValueError, ArithmeticError, OSError, RuntimeError) as e:
        out["reason"] = f"{type(e).__name__}: {_one_line(e)}"
    finally:
        if run is not None:
            run.free()
    out["seconds"] = time.perf_counter() - t0              # wall and CPU time: not in the table
    out["cpu_seconds"] = time.process_time() - cpu0
    return out


# glibc mallopt parameters (malloc.h) and the largest mmap threshold its dynamic rule reaches on
# 64-bit (DEFAULT_MMAP_THRESHOLD_MAX), with the trim threshold that rule pairs it with (twice).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD_MAX = 32 << 20


def heap_like_a_plain_process() -> bool:
    """Undo MALLOC_TRIM_THRESHOLD_ in this (worker) process; True if it was set and undone.

    Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which also freezes glibc's
    mmap threshold at 128 kB: every per-cycle block (10 s of steps is ~1.6 MB) is then a fresh
    mmap, zero-filled page by page and unmapped when freed, ~1800 page faults per simulated
    second where a plain process has almost none (benchmarks/sweep_throughput.py prints both).
    The thresholds set here are those glibc's dynamic rule settles on after the first large
    free. Memory use is unchanged in effect: a run's blocks are freed at its end and reused by
    the next run."""
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        return bool(libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX)
                    and libc.mallopt(_M_TRIM_THRESHOLD, 2 * _MMAP_THRESHOLD_MAX))
    except (OSError, AttributeError):          # not glibc: the variable means nothing there
        return False


def warm_fmus(ndofs: tuple[int, ...]) -> list[str]:
    """Build (or take from the cache) both FMUs for each number of joints, once per worker
    before its first run, so runs do not race to compile them."""
    from ..fmus import build_fmu
    return [str(build_fmu(kind, n).path) for n in ndofs for kind in ("controller", "plant")]
