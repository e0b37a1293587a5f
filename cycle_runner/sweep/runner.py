"""Running a sweep's runs: in this process, on a local Dask cluster, or on an existing one.

Each finished run's outcome is kept as ``runs/<run_id>.json`` in the output folder as soon as it
arrives, so an interrupted sweep loses only the runs in flight and a sweep run again skips the
runs it has (a run's identity is the hash of its scenario). A run whose worker failed (lost,
killed) is not kept: Dask tries it again on another worker, and if that fails too it is in
the table as failed this time and tried again on the next sweep run.
"""
from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, TextIO

from .execute import RunTask, execute_run, warm_fmus
from .spec import RunSpec, Sweep

RUNS_FOLDER = "runs"


class ClusterError(RuntimeError):
    """The scheduler could not be reached or the local cluster not started (one line)."""


class ResultStore:
    """runs/<run_id>.json: one finished run's outcome each, written atomically."""

    def __init__(self, out: Path):
        self.folder = out / RUNS_FOLDER
        self.folder.mkdir(parents=True, exist_ok=True)

    def load(self, run_ids: set[str]) -> dict[str, dict]:
        done = {}
        for run_id in run_ids:
            p = self.folder / f"{run_id}.json"
            if p.is_file():
                try:
                    done[run_id] = json.loads(p.read_text())
                except (OSError, ValueError):
                    continue            # a damaged file: the run is made again
        return done

    def save(self, outcome: dict) -> None:
        p = self.folder / f"{outcome['run_id']}.json"
        tmp = p.with_name(p.name + ".part")
        tmp.write_text(json.dumps(outcome, indent=1, sort_keys=True) + "\n")
        tmp.replace(p)


class Progress:
    """runs done / total, failed, estimated time left: one line redrawn on a terminal, a line
    every 5 % (or 30 s) otherwise."""

    def __init__(self, total: int, skipped: int, stream: TextIO = sys.stderr, label: str = "sweep"):
        self.total, self.done, self.failed = total, skipped, 0
        self.skipped = skipped
        self.stream, self.label = stream, label
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.started = time.perf_counter()
        self._last_print, self._last_done = 0.0, -1

    def restart(self) -> None:
        self.started = time.perf_counter()

    def eta(self) -> str:
        new = self.done - self.skipped
        left = self.total - self.done
        if new <= 0 or left <= 0:
            return "--" if left else "0s"
        s = (time.perf_counter() - self.started) / new * left
        return f"{int(s // 3600)}h{int(s % 3600 // 60):02d}m" if s >= 3600 else f"{int(s // 60)}m{int(s % 60):02d}s"

    def line(self) -> str:
        width = 24
        filled = int(width * self.done / self.total) if self.total else width
        return (f"{self.label} [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs done, "
                f"{self.failed} failed, ETA {self.eta()}")

    def update(self, done: int = 0, failed: int = 0, force: bool = False) -> None:
        self.done += done
        self.failed += failed
        now = time.perf_counter()
        if self.tty:
            self.stream.write("\r" + self.line() + " " * 4)
            self.stream.flush()
            return
        step = max(1, self.total // 20)
        if force or self.done == self.total or self.done - self._last_done >= step or now - self._last_print > 30:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            self._last_print, self._last_done = now, self.done

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class SweepOutcome:
    outcomes: dict[str, dict]           # run_id -> outcome, the runs with one
    skipped: int                        # already done before this sweep run
    interrupted: bool = False
    infrastructure: dict[str, str] = field(default_factory=dict)   # run_id -> why its worker failed
    seconds: float = 0.0


def tasks_for(sweep: Sweep, runs: list[RunSpec], log_root: Optional[Path]) -> list[RunTask]:
    return [RunTask(r.index, r.run_id, str(sweep.scenario_path), r.text,
                    str(log_root / r.run_id) if log_root is not None else None) for r in runs]


# The local cluster's housekeeping, slowed to what a sweep of runs of seconds needs. Each
# server (scheduler, nanny, worker) otherwise wakes every 20 ms to check its event loop, every
# 100 ms to read its memory and every 500 ms to sample the system: ~12 % of a core on an idle
# 2-worker cluster, and each wake-up in a worker takes the GIL from the run (which gives it up
# at every FMU call). No statistical profiler in the workers either: it samples the running
# task's stack every 10 ms for a dashboard that is not started.
QUIET_CLUSTER = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",           # a blocked loop is still reported after 3 s
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


def _dask_cluster(scheduler: Optional[str], workers: Optional[int]):
    """(client, cluster or None): the given scheduler, else a local cluster of `workers`
    worker processes (one per core by default) of one thread each."""
    import logging
    import dask
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except Exception as e:     # OSError, TimeoutError, ValueError (a malformed address), ...
            raise ClusterError(f"cannot reach the Dask scheduler at {scheduler}: "
                               f"{' '.join(f'{type(e).__name__}: {e}'.split())}") from None
    n = workers or os.cpu_count() or 1
    # Started with SIGINT ignored, which the worker processes inherit: Ctrl-C at the terminal
    # reaches the whole process group, and it is this process that cancels the runs and
    # closes the cluster.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with dask.config.set(QUIET_CLUSTER):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


def run_sweep(sweep: Sweep, out: Path, scheduler: Optional[str] = None, workers: Optional[int] = None,
              logs: bool = False, stream: TextIO = sys.stderr,
              on_outcome: Callable[[dict], None] | None = None) -> SweepOutcome:
    """Run the sweep's runs not yet in `out`; workers == 0 runs them here, one after another.
    Returns every run's outcome there is (KeyboardInterrupt: the runs in flight cancelled,
    interrupted=True)."""
    started = time.perf_counter()
    store = ResultStore(out)
    ids = {r.run_id for r in sweep.runs}
    have = store.load(ids)
    pending = [r for r in sweep.runs if r.run_id not in have]
    result = SweepOutcome(dict(have), len(have))
    progress = Progress(len(sweep.runs), len(have), stream, label=sweep.name)
    progress.update(force=True)
    tasks = tasks_for(sweep, pending, out / "logs" if logs else None)

    def finished(outcome: dict) -> None:
        store.save(outcome)
        result.outcomes[outcome["run_id"]] = outcome
        progress.update(done=1, failed=int(outcome["status"] == "failed"))
        if on_outcome is not None:
            on_outcome(outcome)

    try:
        if not tasks:
            pass
        elif workers == 0:
            warm_fmus((sweep.base.ndof,))
            for task in tasks:
                finished(execute_run(task))
        else:
            _run_on_dask(sweep, tasks, scheduler, workers, finished, result, progress)
    except KeyboardInterrupt:
        result.interrupted = True
    finally:
        progress.close()
    result.seconds = time.perf_counter() - started
    return result


def _run_on_dask(sweep: Sweep, tasks: list[RunTask], scheduler: Optional[str], workers: Optional[int],
                 finished: Callable[[dict], None], result: SweepOutcome, progress: Progress) -> None:
    from distributed import as_completed
    from .plugin import WarmFMUs
    client, cluster = _dask_cluster(scheduler, workers)
    futures = []
    try:
        client.register_plugin(WarmFMUs((sweep.base.ndof,)), name=WarmFMUs.name)
        progress.restart()              # the estimate counts from when the workers are ready
        # One task a run; pure=False: a key of its own per submission, so a run of another
        # sweep on a shared scheduler is never mistaken for this one.
        futures = [client.submit(execute_run, t, key=f"cycle-runner-run-{t.run_id}-{os.getpid()}-{time.time_ns()}",
                                 pure=False) for t in tasks]
        by_key = {f.key: t for f, t in zip(futures, tasks)}
        for fut in as_completed(futures):
            task = by_key[fut.key]
            try:
                outcome = fut.result()
            except Exception as e:   # the worker, not the run: not kept, tried again next time
                why = " ".join(f"{type(e).__name__}: {e}".split())
                result.infrastructure[task.run_id] = why
                result.outcomes[task.run_id] = {"run_id": task.run_id, "index": task.index, "status": "failed",
                                                "reason": f"worker failure: {why}", "cycles": [],
                                                "worker": None, "seconds": math.nan}
                progress.update(done=1, failed=1)
                continue
            finished(outcome)
            fut.release()
    except KeyboardInterrupt:
        client.cancel(futures, force=True)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
