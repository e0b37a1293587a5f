"""Wall time of the default run and how it splits (a benchmark, not a test).

    python benchmarks/run_time.py [--scenario scenarios/closed_curve.yaml] [--iterations 10]
                                  [--pairs 8] [--command-pairs 2]

Runs the scenario as `cycle-runner` does (logs into a temporary folder set after the run is
built, run.mcap through the log writer process, no summary files) and prints the time spent
building and initialising the FMUs, holding the start pose, in the co-simulation step loop, in
learning between cycles and in the MCAP logs (the writer process's time, beside the next
cycle, and what the run waited for it), per cycle and in total, with the step loop's cost per
step and the logging cost per message, and the bytes of each cycle's file and of run.mcap. A
second run without logs (as `--no-log`) gives the floor the logs add to: the logs' cost is the
ratio of the two wall times, measured in this one run (bare and logged runs alternate, --pairs
of them). Then the command itself, `cycle-runner SCENARIO` against `--no-log` (--command-pairs
of them): the interpreter's start and the summary files (summary.png) included.
benchmarks/log_cost.py splits one cycle's log by topic.

Measured on a 2-core virtual machine whose bare run varies from 2.3 to 4.5 s between
consecutive runs (read the median pair and the best of each), three runs: `--pairs 8`
median pair 1.18x, best of each 1.19x (pairs 1.10-1.22x); `--pairs 10` median 1.26x, best
of each 1.20x (1.06-1.66x); `--pairs 16` median 1.25x, best of each 1.20x (1.02-1.94x).
1.84 MB a cycle (1.79-1.87), run.mcap 1.02 MB; co-simulation 20-24 us a step; the writer
process 2.0-2.1 s for 10 cycles (0.15-0.27 s a cycle, 6.0-6.4 us a message) beside 2.1-2.4 s
of co-simulation, the run waiting 0.33-0.39 s for it, 0.2 s of that the last cycle's file and
run.mcap, which nothing runs beside. The command: 5.99-6.28 s against 4.06-4.31 s with
--no-log (median pair 1.46x): summary.png, drawn after the last cycle, takes 1.2 s of it
(matplotlib's import 0.8 s). Before this revision: the command line wrote every cycle log
in-process after its cycle (the writer process started only for a folder given at
construction) and rewrote run.mcap in the run's process, 7.4-8.6 s against 4.2-4.4 s; the
benchmark, which gave its folder at construction and left run.mcap out, measured 1.32x (median
of 8 pairs) for a writer of 0.32 s a cycle.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cycle_runner.cli import _add_to_run_log, _open_run_log   # what the command line does
from cycle_runner.cycle import AssemblyRun
from cycle_runner.logbook import read_topic_counts
from cycle_runner.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]


def timed_run(scenario, run_dir: Path | None) -> tuple[float, AssemblyRun, list]:
    """One run as the command line makes it: with a run folder, the cycle logs and run.mcap
    (the writer process), without the summary files; without, the bare run (--no-log)."""
    t0 = time.perf_counter()
    run = AssemblyRun(scenario, None, log=run_dir is not None)
    results = []
    if run_dir is not None:
        run.run_dir = run_dir                # set after construction, as the command line does
        run_log = _open_run_log(run, scenario, run_dir, None)
        pending = None
        for result in run.cycles():
            results.append(result)
            if pending is not None:
                pending.wait()
            pending = _add_to_run_log(run_log, run, scenario, [{"figures": r.figures} for r in results])
        if pending is not None:
            pending.wait()
    else:
        results = list(run.cycles())
    run.free()
    return time.perf_counter() - t0, run, results


def timed_command(scenario_path: Path, out: Path | None) -> tuple[float, str]:
    """`cycle-runner SCENARIO --out OUT` (logs, run.mcap and the summary files) or, out None,
    `--no-log`: its wall time from process start, and its own "wall time" line."""
    args = [sys.executable, "-m", "cycle_runner.cli", str(scenario_path)]
    args += ["--out", str(out)] if out is not None else ["--no-log"]
    t0 = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, check=True)
    took = time.perf_counter() - t0
    line = next((ln for ln in done.stdout.splitlines() if ln.startswith("wall time")), "")
    return took, line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "closed_curve.yaml")
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--pairs", type=int, default=8,
                    help="bare and logged runs, alternating (default 8: the machine's load drifts)")
    ap.add_argument("--command-pairs", type=int, default=2,
                    help="cycle-runner commands with and without --no-log, alternating (default 2; 0: none)")
    args = ap.parse_args()
    scenario = with_overrides(load_scenario(args.scenario), iterations=args.iterations)

    timed_run(with_overrides(scenario, iterations=1), None)  # FMUs built and cached first
    # Bare and logged runs alternate (the machine's load drifts): the logs' cost is each
    # pair's ratio, and the ratio of the sums.
    bares, fulls = [], []
    for _ in range(args.pairs):
        bare_total, bare, _ = timed_run(scenario, None)
        bares.append(bare_total)
        with tempfile.TemporaryDirectory() as tmp:
            total, run, results = timed_run(scenario, Path(tmp))
            messages = sum(sum(read_topic_counts(r.log_path).values()) for r in results)
            sizes = [r.log_path.stat().st_size for r in results]
            run_log_size = (Path(tmp) / "run.mcap").stat().st_size
        fulls.append(total)
    t = run.times
    steps = run.steps * len(results)
    other = total - (t.setup + t.hold + t.cosim + t.learning + t.logging)
    print(f"{scenario.name}: {len(results)} cycles of {run.steps} steps, law {scenario.controller.law}, "
          f"learning {scenario.cycle.learning}")
    print(f"{'part':<22}{'seconds':>9}{'share':>8}")
    for name, sec in (("setup (FMUs, reference)", t.setup), ("hold", t.hold), ("co-simulation", t.cosim),
                      ("learning", t.learning), ("logging (MCAP)", t.logging), ("other", other)):
        print(f"{name:<22}{sec:>9.2f}{100 * sec / total:>7.1f}%")
    print(f"{'total':<22}{total:>9.2f}")
    print(f"co-simulation: {1e6 * t.cosim / steps:.1f} us per step")
    print(f"logging: {messages} messages; the writer process {t.log_writer:.2f} s "
          f"({1e6 * t.log_writer / messages:.1f} us a message, {t.log_writer / max(t.cosim, 1e-9):.2f}x the "
          f"co-simulation, beside the next cycle); on the run's critical path {t.logging:.2f} s")
    print(f"bytes per cycle: {sum(sizes) / len(sizes) / 1e6:.2f} MB (min {min(sizes) / 1e6:.2f}, "
          f"max {max(sizes) / 1e6:.2f}), {sum(sizes) / messages:.0f} bytes a message; run.mcap "
          f"{run_log_size / 1e6:.2f} MB")
    print(f"without logs: {bare_total:.2f} s, co-simulation {bare.times.cosim:.2f} s")
    print("logs cost (full / --no-log, each pair): "
          + ", ".join(f"{f:.2f}/{b:.2f} s = {f / b:.2f}x" for f, b in zip(fulls, bares))
          + f"; all pairs {sum(fulls) / sum(bares):.2f}x the bare run, median pair "
          + f"{float(np.median(np.array(fulls) / np.array(bares))):.2f}x, best of each "
          + f"{min(fulls) / min(bares):.2f}x")
    print("per cycle (s): " + ", ".join(
        f"{r.figures.cycle}: sim {r.seconds['cosim']:.2f} log {r.seconds.get('log_writer', 0):.2f} "
        f"(waited {r.seconds.get('logging', 0):.2f})"
        for r in results))
    if args.command_pairs:
        # What the user waits for: the whole command, the interpreter's start and the summary
        # files (summary.png, drawn after the last cycle) included.
        cmd_full, cmd_bare = [], []
        for _ in range(args.command_pairs):
            took, bare_line = timed_command(args.scenario, None)
            cmd_bare.append(took)
            with tempfile.TemporaryDirectory() as tmp:
                took, full_line = timed_command(args.scenario, Path(tmp))
            cmd_full.append(took)
        ratios = np.array(cmd_full) / np.array(cmd_bare)
        print("the command (cycle-runner SCENARIO, with its summary files, against --no-log): "
              + ", ".join(f"{f:.2f}/{b:.2f} s = {f / b:.2f}x" for f, b in zip(cmd_full, cmd_bare))
              + f"; median pair {float(np.median(ratios)):.2f}x")
        print(f"  its own split, logged: {re.sub(r'^wall time ', '', full_line)}")
        print(f"  its own split, --no-log: {re.sub(r'^wall time ', '', bare_line)}")


if __name__ == "__main__":
    main()
