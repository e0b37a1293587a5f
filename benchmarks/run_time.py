"""Wall time of the default run and how it splits (a benchmark, not a test).

    python benchmarks/run_time.py [--scenario scenarios/closed_curve.yaml] [--iterations 10]

Runs the scenario as `cycle-runner` does (logs into a temporary folder) and prints
the time spent building and initialising the FMUs, holding the start pose, in the
co-simulation step loop, in learning between cycles and in the MCAP logs (the writer
process's time, beside the next cycle, and what the run waited for it), per cycle and in total, with the step loop's cost per step and the logging cost per
message, and the bytes of each cycle's file. A second run without logs (as `--no-log`) gives
the floor the logs add to: the logs' cost is the ratio of the two wall times, measured in this
one run (bare and logged runs alternate, --pairs of them). benchmarks/log_cost.py splits one
cycle's log by topic.

Measured on a shared 2-core machine under a load average of 6-7 (a background study at nice
19), this version and the one before it (zstd level 1, every /contact/force message) one after
the other: logs cost 1.83x and 1.98x the bare run, all pairs 1.90x (before: 1.56x and 1.40x,
1.48x); the writer process 6.55 s for 10 cycles beside 5.45 s of co-simulation (before: 4.46 s
beside 5.05 s), the run waiting 1.39 s for it (before 0.75 s). With the co-simulation this fast
the writer, not the step loop, sets the pace, and zstd's lazy2 search (0.16 s of CPU time a
cycle, level 1 0.03 s) shows in the ratio. 2.16 MB a cycle (before: 3.02 MB). Under a
load of 10-13, with the co-simulation 18.6 s for 10 cycles, the version before measured 0.88x
and 1.17x: the ratio depends on how fast the co-simulation runs beside the writer.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cycle_runner.cycle import AssemblyRun
from cycle_runner.logbook import read_topic_counts
from cycle_runner.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]


def timed_run(scenario, run_dir: Path | None) -> tuple[float, AssemblyRun, list]:
    t0 = time.perf_counter()
    run = AssemblyRun(scenario, run_dir, log=run_dir is not None)
    results = list(run.cycles())
    run.free()
    return time.perf_counter() - t0, run, results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "closed_curve.yaml")
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--pairs", type=int, default=2, help="bare and logged runs, alternating (default 2)")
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
          f"max {max(sizes) / 1e6:.2f}), {sum(sizes) / messages:.0f} bytes a message")
    print(f"without logs: {bare_total:.2f} s, co-simulation {bare.times.cosim:.2f} s")
    print("logs cost (full / --no-log, each pair): "
          + ", ".join(f"{f:.2f}/{b:.2f} s = {f / b:.2f}x" for f, b in zip(fulls, bares))
          + f"; all pairs {sum(fulls) / sum(bares):.2f}x the bare run")
    print("per cycle (s): " + ", ".join(
        f"{r.figures.cycle}: sim {r.seconds['cosim']:.2f} log {r.seconds.get('log_writer', 0):.2f} "
        f"(waited {r.seconds.get('logging', 0):.2f})"
        for r in results))


if __name__ == "__main__":
    main()
