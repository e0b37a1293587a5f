"""Sweeps on Dask: a real `dask scheduler` with two `dask worker` processes on 127.0.0.1 (one of
them killed mid-sweep) and the default local cluster give the serial run's table bit for bit."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _sweep_files import small_sweep
from cycle_runner.cli import main

BIN = Path(sys.executable).parent
DASK = [str(BIN / "dask")] if (BIN / "dask").is_file() else [sys.executable, "-m", "dask"]
CLI = [str(BIN / "cycle-runner")] if (BIN / "cycle-runner").is_file() else [sys.executable, "-m", "cycle_runner.cli"]


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The sweep file and its table, run in this process (--workers 0)."""
    tmp = tmp_path_factory.mktemp("sweep")
    path = small_sweep(tmp)
    out = tmp / "serial"
    assert main(["sweep", str(path), "--workers", "0", "--out", str(out)]) == 0
    return path, out


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two one-thread workers (no nanny: a killed worker stays dead), as
    separate processes; stopped whatever happens."""
    tmp = tmp_path_factory.mktemp("cluster")
    info = tmp / "scheduler.json"
    procs: list[subprocess.Popen] = []
    try:
        procs.append(subprocess.Popen([*DASK, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(info)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not info.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        for k in range(2):
            procs.append(subprocess.Popen([*DASK, "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                                           "--no-nanny", "--no-dashboard", "--name", f"w{k}"],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield address, procs
    finally:
        _stop(procs)


def _same_table(a: Path, b: Path) -> None:
    import pyarrow.parquet as pq
    assert (a / "table.csv").read_bytes() == (b / "table.csv").read_bytes()
    ta, tb = pq.read_table(a / "table.parquet"), pq.read_table(b / "table.parquet")
    assert ta.equals(tb) and ta.num_rows == 16          # 8 runs x 2 cycles


def _sweep(path: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "sweep", str(path), "--out", str(out), *extra], capture_output=True,
                          text=True, timeout=300)


def test_local_cluster_gives_the_serial_table_bit_for_bit(serial):
    path, ref = serial
    out = path.parent / "local"
    r = _sweep(path, out, "--workers", "2")
    assert r.returncode == 0, r.stderr
    _same_table(ref, out)
    assert len({json.loads(p.read_text())["worker"] for p in (out / "runs").glob("*.json")}) == 2


def test_separate_scheduler_gives_the_serial_table_with_a_worker_killed_mid_sweep(serial, cluster):
    """Through --scheduler: one of the two workers is killed once the first run is in; the
    other finishes the sweep, every run once, and the table is the serial one."""
    path, ref = serial
    address, procs = cluster
    out = path.parent / "killed"
    runs = out / "runs"
    p = subprocess.Popen([*CLI, "sweep", str(path), "--out", str(out), "--scheduler", address],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list(runs.glob("*.json")) and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.02)
        done_at_kill = len(list(runs.glob("*.json")))
        procs[1].send_signal(signal.SIGKILL)
        stdout, stderr = p.communicate(timeout=180)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert 1 <= done_at_kill < 8
    assert p.returncode == 0, stderr
    _same_table(ref, out)
    ids = [line.split(",")[1] for line in (out / "table.csv").read_text().splitlines()[1::2]]
    assert len(ids) == len(set(ids)) == 8              # every run once
    assert "8/8 runs done, 0 failed" in stderr
    workers = {json.loads(q.read_text())["worker"] for q in runs.glob("*.json")}
    assert 1 <= len(workers) <= 2
