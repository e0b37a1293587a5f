"""The cycle logs written beside the simulation: one writer process on the other core.

A run hands each finished cycle's record to :class:`LogWriter` and goes on with the next
cycle while the writer process encodes and writes the file
(:func:`cycle_runner.logbook.write_cycle_file`, crash-safe: ``<path>.part`` renamed when
whole). The run reports a cycle done only after :meth:`PendingLog.wait` returned, so every
reported cycle is on disk. The process is one for the whole run (the logbook keeps the last
cycle's block of numeric records there, and imports once), ``python -m
cycle_runner.log_writer`` fed pickled requests on its stdin (it imports the logbook only, not
the caller's main module), answering each on its stdout, in order. It also keeps the run's
``run.mcap`` (:meth:`LogWriter.open_run_log`, :meth:`LogWriter.add_to_run_log`): each cycle's
series come from the record its log was written from, so the run's process does no Python work
for them beside its co-simulation, whose step loop needs the interpreter at every FMU call. It

- dies with the run: a killed run takes its writer with it (Linux ``PR_SET_PDEATHSIG``),
  leaving at most a ``.part`` of the cycle being written, never a ``.mcap`` the run did not
  report;
- runs in its own session and ignores SIGINT: Ctrl-C is the run's to handle (the writes it
  waits for complete); closing its stdin ends it after the writes asked for.

Measured by ``benchmarks/run_time.py``: a default cycle's log takes a little less than the next
cycle's co-simulation (0.15-0.2 s of CPU time against 0.2 s on a 2-core machine), so the run
waits for the whole of the last cycle's log only.
"""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from . import child_process

NICENESS = 10          # the writer process's nice value above the run's


@dataclass
class PendingLog:
    """One cycle's log being written: ``wait()`` returns when the file is on disk."""

    path: Path
    writer: "LogWriter"
    number: int                           # the request's place in the writer's queue
    writer_s: float = 0.0                 # the writer process's wall time for this file
    stats: Any = None                     # its CycleLogStats

    def wait(self) -> Path:
        """Block until the file is whole and renamed; re-raises the writer's exception
        (e.g. OSError: disk full)."""
        if self.stats is None:
            self.stats, self.writer_s = self.writer._answer(self.number)
        return self.path


@dataclass
class LogWriter:
    """A writer process for a run's cycle logs (see the module's docstring)."""

    _proc: subprocess.Popen = field(init=False)

    def __post_init__(self) -> None:
        self._proc = child_process.start("cycle_runner.log_writer")
        self._send_lock = threading.Lock()
        self._read_lock = threading.Lock()
        self._sent = 0
        self._answers: dict[int, tuple] = {}
        self._read = 0
        self._unwaited: list[int] = []        # requests whose answers nobody waits for

    @property
    def pid(self) -> int:
        return self._proc.pid

    def submit(self, path: Path, record, arm, cycle_index: int, log_time_origin_ns: int,
               metadata: Mapping[str, Mapping[str, str]] | None = None,
               attachments: Iterable[tuple[str, bytes, str]] = (), **options) -> PendingLog:
        """Write cycle ``cycle_index``'s log to ``path`` in the writer process (the record is
        copied there: the caller may go on). Blocks while the writer is busy with the
        previous file (the pipe holds one request)."""
        request = ("cycle", str(path), record, arm, cycle_index, int(log_time_origin_ns),
                   {k: dict(v) for k, v in (metadata or {}).items()}, list(attachments), dict(options))
        return PendingLog(Path(path), self, self._request(request))

    def open_run_log(self, run_dir: Path, origin_ns: int, closed: bool, ndof: int,
                     metadata: Mapping[str, Mapping[str, str]], resumed_after: int | None = None) -> None:
        """Keep ``run_dir``'s run.mcap (cycle_runner.run_log.RunLog) in the writer process: from
        now on it keeps the record of each cycle written there until add_to_run_log takes its
        series. resumed_after: the cycles a resumed run takes back from the run.mcap there."""
        request = ("run_log_open", str(run_dir), int(origin_ns), bool(closed), int(ndof),
                   {k: dict(v) for k, v in metadata.items()}, resumed_after)
        self._unwaited.append(self._request(request))

    def add_to_run_log(self, run_dir: Path, cycle: int, figures_message: tuple[int, str, bytes]) -> PendingLog:
        """Cycle ``cycle``'s series (from the record of its log, written before) and its
        /run/figures message into ``run_dir``'s run.mcap, rewritten in the writer process;
        ``wait()`` returns when the file is whole."""
        number = self._request(("run_log_add", str(run_dir), int(cycle), figures_message))
        return PendingLog(Path(run_dir) / "run.mcap", self, number)

    def _request(self, request: tuple) -> int:
        with self._send_lock:
            number = self._sent
            child_process.send(self._proc.stdin, request)
            self._sent += 1
        return number

    def warm_up(self, arm, ndof: int) -> None:
        """Have the writer process write a 3-row cycle of ``arm`` to a file of its own, removed
        after: its imports and first calls then happen beside the run's set-up and first
        cycle, not in the first cycle's log (which took 0.05-0.1 s longer than the next)."""
        from .record import CycleRecord
        rec = CycleRecord.allocate(3, ndof)          # zeros
        rec.t[:] = np.arange(3) * 1e-3
        rec.rows = 3
        self._unwaited.append(self._request(("warm_up", rec, arm)))

    def _answer(self, number: int) -> tuple[Any, float]:
        with self._read_lock:
            while number not in self._answers:
                got = child_process.receive(self._proc.stdout)
                if got is None:
                    raise RuntimeError(f"the log writer process ended (exit code {self._proc.wait()})")
                self._answers[self._read] = got
                self._read += 1
            ok, value, seconds = self._answers.pop(number)
            for k in [k for k in self._unwaited if k in self._answers]:
                self._unwaited.remove(k)
                unwaited_ok, error, _ = self._answers.pop(k)
                if not unwaited_ok and ok:   # e.g. run.mcap unreadable on resume
                    raise error
        if not ok:
            raise value
        return value, seconds

    def close(self) -> None:
        """Finish the writes submitted (their files complete) and end the process. Where every
        request was answered (all files whole), the process ends on its own, without the
        caller waiting for its interpreter's exit (some 40 ms)."""
        if self._proc.stdin and not self._proc.stdin.closed:
            try:
                self._proc.stdin.close()
            except BrokenPipeError:
                pass
        if self._read < self._sent:
            self._proc.wait()
        if self._proc.stdout:
            self._proc.stdout.close()


def _serve(parent_pid: int) -> int:
    """The writer process: requests from stdin, answers to stdout, until stdin closes. Below
    the run's priority: on a machine with no core to spare the co-simulation keeps its core
    (the writer's threads take what it leaves), and the writer still has the whole CPU while
    the run waits for it."""
    streams = child_process.serve_setup(parent_pid, NICENESS)
    if streams is None:
        return 0 if os.getppid() == parent_pid else 1
    stdin, stdout = streams
    from .logbook import write_cycle_file
    run_logs: dict[str, Any] = {}            # run folder -> its RunLog
    kept: dict[tuple[str, int], Any] = {}    # (run folder, cycle) -> the record, for its series
    while (data := child_process.receive_bytes(stdin)) is not None:
        t0 = time.perf_counter()
        try:
            request = pickle.loads(data)
            del data
            kind, args = request[0], request[1:]
            if kind == "cycle":
                path, record, arm, cycle_index, origin, metadata, attachments, options = args
                stats = write_cycle_file(path, record, arm, cycle_index, origin, metadata=metadata,
                                         attachments=attachments, **options)
                folder = str(Path(path).parent)
                if folder in run_logs:
                    kept[(folder, cycle_index)] = record
                del record
            elif kind == "warm_up":            # a file of its own, removed after
                record, arm = args
                with tempfile.TemporaryDirectory(prefix="cycle-runner-warm-up-") as tmp:
                    stats = write_cycle_file(Path(tmp) / "warm-up.mcap", record, arm, 1, 0)
            elif kind == "run_log_open":
                from .run_log import RunLog
                folder, origin, closed, ndof, metadata, resumed_after = args
                run_log = RunLog(Path(folder), origin, closed, ndof, metadata)
                if resumed_after:
                    run_log.resume(resumed_after)
                run_logs[str(Path(folder))] = run_log
                stats = None
            elif kind == "run_log_add":
                folder, cycle, figures_message = args
                folder = str(Path(folder))
                run_logs[folder].add_cycle(kept.pop((folder, cycle)), cycle, figures_message)
                stats = run_logs[folder].write()
            else:
                raise ValueError(f"unknown log writer request {kind!r}")
            answer = (True, stats, time.perf_counter() - t0)
        except Exception as e:               # the run re-raises it where it waits
            answer = (False, e, time.perf_counter() - t0)
        child_process.send(stdout, answer)
    return 0


if __name__ == "__main__":
    sys.exit(_serve(int(sys.argv[1])))
