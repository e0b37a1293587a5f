"""The cycle logs written beside the simulation: one writer process on the other core.

A run hands each finished cycle's record to :class:`LogWriter` and goes on with the next
cycle while the writer process encodes and writes the file
(:func:`cycle_runner.logbook.write_cycle_file`, crash-safe: ``<path>.part`` renamed when
whole). The run reports a cycle done only after :meth:`PendingLog.wait` returned, so every
reported cycle is on disk. The process is one for the whole run (the logbook keeps the last
cycle's block of numeric records there, and imports once), started with "spawn" (no fork of
a process holding FMUs and threads), and

- dies with the run: a killed run takes its writer with it (Linux ``PR_SET_PDEATHSIG``),
  leaving at most a ``.part`` of the cycle being written, never a ``.mcap`` the run did not
  report;
- ignores SIGINT: Ctrl-C reaches the whole process group, and the run itself decides what
  is finished (the writes it waits for complete).

Measured by ``benchmarks/run_time.py``: the log of a cycle takes less wall time than the next
cycle's co-simulation, so all of it but the last cycle's is off the critical path.
"""
from __future__ import annotations

import ctypes
import os
import pickle
import signal
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

_PR_SET_PDEATHSIG = 1


def _child_init(parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):        # not Linux: the writer may outlive a killed run
        pass
    if os.getppid() != parent_pid:           # the run died before prctl took effect
        os._exit(1)
    from . import logbook  # noqa: F401  imported once, while the run sets up


def _ready() -> int:
    return os.getpid()


def _write(payload: bytes) -> tuple[Any, float]:
    from .logbook import write_cycle_file
    path, record, arm, cycle_index, origin, metadata, attachments, options = pickle.loads(payload)
    t0 = time.perf_counter()
    stats = write_cycle_file(path, record, arm, cycle_index, origin, metadata=metadata,
                             attachments=attachments, **options)
    return stats, time.perf_counter() - t0


@dataclass
class PendingLog:
    """One cycle's log being written: ``wait()`` returns when the file is on disk."""

    path: Path
    future: Future
    submitted: float                      # perf_counter at submit
    writer_s: float = 0.0                 # the writer process's wall time for this file
    stats: Any = None                     # its CycleLogStats

    def wait(self) -> Path:
        """Block until the file is whole and renamed; re-raises the writer's exception
        (e.g. OSError: disk full)."""
        if self.stats is None:
            self.stats, self.writer_s = self.future.result()
        return self.path


class LogWriter:
    """A writer process for a run's cycle logs (see the module's docstring)."""

    def __init__(self) -> None:
        import multiprocessing
        self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_child_init, initargs=(os.getpid(),))
        self._ready = self._pool.submit(_ready)          # start it now, during the set-up

    def submit(self, path: Path, record, arm, cycle_index: int, log_time_origin_ns: int,
               metadata: Mapping[str, Mapping[str, str]] | None = None,
               attachments: Iterable[tuple[str, bytes, str]] = (), **options) -> PendingLog:
        """Write cycle ``cycle_index``'s log to ``path`` in the writer process (the record is
        copied there: the caller may go on)."""
        # pickled here, not in the pool's feeder thread: the caller's arrays may change next
        payload = pickle.dumps((str(path), record, arm, cycle_index, int(log_time_origin_ns),
                                {k: dict(v) for k, v in (metadata or {}).items()}, list(attachments),
                                dict(options)), protocol=pickle.HIGHEST_PROTOCOL)
        fut = self._pool.submit(_write, payload)
        return PendingLog(Path(path), fut, time.perf_counter())

    def close(self) -> None:
        """Finish the writes submitted (their files complete) and end the process."""
        self._pool.shutdown(wait=True)
