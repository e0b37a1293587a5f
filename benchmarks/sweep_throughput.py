"""Sweep throughput on a local Dask cluster against the same runs one after another, and the
scheduler's cost per run.

    python benchmarks/sweep_throughput.py [--runs 16] [--cycles 10] [--workers 2]

The sweep: `--runs` Monte-Carlo draws (plant and push seeds) of closed_curve.yaml cut to 1 s
cycles (tests/_short_scenarios.py), `--cycles` cycles each, with stiffness+ILC. Printed:
  - serial: the runs in this process (what `--workers 0` does), wall time and runs/s;
  - cluster: the same runs on a local cluster of `--workers` one-thread worker processes,
    wall time from submitting the first run to the last result (the cluster started and the
    FMUs warm before), and with the cluster's start-up; throughput against serial;
  - the scheduler's cost per run: 200 empty tasks through the same cluster (submit to result,
    per task), and the cluster's wall time x workers less the runs' own time, per run.
Both tables are compared bit for bit. The machine may be shared: the ratio is measured in one
run of this script, so read it with the load average and the share of a core each run got
(CPU time over wall time), which it prints; on cores that are busy with other work, more
workers cannot add throughput. Ten cycles a run by default, as in the shipped studies: with
fewer, the fixed cost of a run (the task's transfer, the worker's own housekeeping, the idle tail
of the last runs) weighs more against each run's own time.

Measured on a quiet 2-core machine (load average 1.9 before, the local cluster with the quieter
housekeeping and the heap of a plain process, runner.QUIET_CLUSTER and
execute.heap_like_a_plain_process): 16 runs of 10 cycles, serial 6.62 s (0.413 s a run),
cluster 3.48 s on 2 workers (0.418 s a run, 98 % of a core): 1.90x serial (2.42 s more for the
cluster's start-up); 2.42 ms a task for 200 empty tasks, 16.6 ms a run outside the runs' own
time. With --cycles 3 (0.187 s a run): 1.64x, 13.2 ms a run outside the runs. The revision before the two
changes, --cycles 3: 1.34x, the workers' runs 0.424 s CPU against 0.319 s
in-process. Tables bit for bit equal in every run.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))


def _noop(x: int) -> int:
    return x


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    from _short_scenarios import short_closed_curve
    from cycle_runner.sweep import table
    from cycle_runner.sweep.execute import execute_run, warm_fmus
    from cycle_runner.sweep.runner import _dask_cluster, tasks_for
    from cycle_runner.sweep.plugin import WarmFMUs
    from cycle_runner.sweep.spec import load_sweep, validate_runs

    tmp = Path(tempfile.mkdtemp(prefix="sweep-bench-"))
    short_closed_curve(tmp)
    (tmp / "bench.yaml").write_text(f"""\
scenario: short_cycle.yaml
set: {{cycle.iterations: {args.cycles}, cycle.learning: stiffness+ilc}}
axes:
  - zip:
      - {{field: uncertainty.seed, draws: {args.runs}, seed: 1, integers: [1, 1000000]}}
      - {{field: disturbances.contact.seed, draws: {args.runs}, seed: 2, integers: [1, 1000000]}}
""")
    sweep = load_sweep(tmp / "bench.yaml")
    validate_runs(sweep)
    tasks = tasks_for(sweep, list(sweep.runs), None)
    print(f"{len(tasks)} runs of {args.cycles} cycles of 1 s (closed curve, stiffness+ilc); "
          f"{os.cpu_count()} cores; load average before: {os.getloadavg()[0]:.2f}")

    warm_fmus((sweep.base.ndof,))
    execute_run(tasks[0])                     # imports and caches warm, as on a worker
    t0 = time.perf_counter()
    serial = {t.run_id: execute_run(t) for t in tasks}
    t_serial = time.perf_counter() - t0
    own = sum(o["seconds"] for o in serial.values())
    cpu = sum(o["cpu_seconds"] for o in serial.values())
    print(f"serial:  {t_serial:7.2f} s, {len(tasks) / t_serial:.3f} runs/s ({own / len(tasks):.3f} s a run, "
          f"{cpu / len(tasks):.3f} s CPU: {100 * cpu / own:.0f} % of a core)")

    from distributed import wait
    t_start = time.perf_counter()
    client, cluster = _dask_cluster(None, args.workers)
    try:
        client.register_plugin(WarmFMUs((sweep.base.ndof,)), name=WarmFMUs.name)
        client.run(execute_run, tasks[0])     # each worker's imports warm, as after its first run
        t_ready = time.perf_counter() - t_start
        t0 = time.perf_counter()
        futures = [client.submit(execute_run, t, pure=False) for t in tasks]
        results = client.gather(futures)
        t_cluster = time.perf_counter() - t0
        outcomes = {o["run_id"]: o for o in results}
        worker_own = sum(o["seconds"] for o in results)
        worker_cpu = sum(o["cpu_seconds"] for o in results)
        print(f"cluster: {t_cluster:7.2f} s, {len(tasks) / t_cluster:.3f} runs/s on {args.workers} workers "
              f"(start-up {t_ready:.2f} s; with it {t_cluster + t_ready:.2f} s; {worker_own / len(tasks):.3f} s "
              f"a run, {worker_cpu / len(tasks):.3f} s CPU: {100 * worker_cpu / worker_own:.0f} % of a core)")
        print(f"throughput: {t_serial / t_cluster:.2f}x serial (target >= 1.8x on 2 cores); "
              f"with the cluster's start-up {t_serial / (t_cluster + t_ready):.2f}x")
        t0 = time.perf_counter()
        empties = [client.submit(_noop, i, pure=False) for i in range(200)]
        wait(empties)
        t_empty = time.perf_counter() - t0
        print(f"scheduler: {1e3 * t_empty / 200:.2f} ms a task for 200 empty tasks; "
              f"{1e3 * (t_cluster * args.workers - worker_own) / len(tasks):.1f} ms a run of the cluster's wall "
              f"time x workers outside the runs (scheduling, transfer, idle tail)")
    finally:
        client.close()
        cluster.close()
    cols = table.columns(sweep.fields)
    same = table.csv_text(table.rows(sweep.runs, sweep.fields, serial), cols) == \
        table.csv_text(table.rows(sweep.runs, sweep.fields, outcomes), cols)
    print(f"tables bit for bit equal: {same}; load average after: {os.getloadavg()[0]:.2f}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
