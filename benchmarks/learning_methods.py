"""Every learning method on the closed-curve cycle: the README's table of the methods
(a benchmark, not a test).

    python benchmarks/learning_methods.py [--scenario FILE ...] [--methods none,online,...]
                                          [--iterations 10] [--jobs 1] [--force-sensor-noise N]

Runs each scenario (default scenarios/closed_curve.yaml and closed_curve_random_phase.yaml)
once per learning method of cycle_runner/learning.py (default all eight: 16 runs of 10
cycles), logs off, as `cycle-runner SCENARIO --learning METHOD --no-log` does, and prints per
method:

- `c1 mm`, `c1 %u`: cycle 1's tool RMS error, and it as % of the uncorrected cycle 1 (cycle 1
  of the scenario's `--learning none` run, stated above the table; run for one cycle when
  `none` is not among --methods);
- `med %u`, `max %u`: the median and the largest tool RMS of cycles 3-N as % of it;
- `med %c1`, `max %c1`: the same as % of the method's own cycle 1;
- `max gap mm`: the largest closure gap |x(T) - x(0)| of cycles 3-N;
- `TV x`: the commanded torque's total variation (sum over joints and steps of |tau_k+1 - tau_k|),
  median of cycles 3-N, relative to `stiffness+ilc`'s (run as the reference when not among
  --methods);
- `s`: the run's wall time (the FMUs are built before the first run is timed);
- `needs`: the sensors beyond encoders and torque the method needs (LearnerSpec.sensors).

Cycles 1 and 2 are left out of the medians and maxima: a between-cycle method has nothing to
correct with in cycle 1 and one cycle's learning in cycle 2. --force-sensor-noise sets
cycle.force_sensor_noise (N per sample and axis; the scenario's is 0) for the `sensor` methods,
the only ones that read the force sensor.

Measured in one run (`python benchmarks/learning_methods.py --scenario
scenarios/closed_curve.yaml`, --jobs 1, the FMUs already built, a shared 2-core machine at
load average 15; the scenario's force-sensor noise, 0):

    closed_curve: uncorrected cycle 1 (--learning none) 1.652 mm; %u: of it, %c1: of the method's own cycle 1; cycles 3-10; TV x: of stiffness+ilc's
    method         needs                      c1 mm  c1 %u    med 3-10 %u  max %u  med %c1  max %c1  max gap mm   TV x     s
    ------------------------------------------------------------------------------------------------------------------------
    none           -                          1.652  100.0           99.9   104.8     99.9    104.8       2.707   1.01     9
    stiffness      -                          1.652  100.0           20.0    29.9     20.0     29.9       0.440   1.00    10
    ilc            tool position              1.652  100.0            8.7    15.8      8.7     15.8       0.411   0.99     9
    stiffness+ilc  tool position              1.652  100.0            8.7    15.9      8.7     15.9       0.409   1.00     9
    online         -                          0.331   20.0           20.0    20.8     99.9    104.0       0.120   1.00     8
    online+ilc     tool position              0.331   20.0            1.8     3.1      8.8     15.6       0.014   1.00     8
    sensor         force                      0.121    7.3            7.3     7.7     99.9    104.8       0.019   1.01     8
    sensor+ilc     tool position, force       0.121    7.3            1.1     1.8     15.1     24.0       0.003   0.99     8

    8 runs in 69 s wall (stderr)
"""
from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from cycle_runner.cycle import AssemblyRun
from cycle_runner.fmus import build_fmu
from cycle_runner.learning import LEARNERS, LEARNING_METHODS
from cycle_runner.metrics import CycleFigures
from cycle_runner.scenario import Scenario, ScenarioError, load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = (ROOT / "scenarios" / "closed_curve.yaml", ROOT / "scenarios" / "closed_curve_random_phase.yaml")
FIRST = 3            # the first cycle of the medians and maxima
UNCORRECTED = "none"
TV_REFERENCE = "stiffness+ilc"


@dataclass(frozen=True)
class MethodRun:
    """One method's run: its cycles' figures, and the error that stopped it (None: all ran)."""

    method: str
    figures: tuple[CycleFigures, ...]
    error: str | None = None
    seconds: float = 0.0


@dataclass(frozen=True)
class MethodRow:
    """A row of the table (lengths in m; percentages in %; tv_ratio a plain ratio)."""

    method: str
    needs: str
    cycle1: float
    median_of_uncorrected: float
    max_of_uncorrected: float
    median_of_own: float
    max_of_own: float
    max_gap: float
    tv_ratio: float


def window(figures: Sequence[CycleFigures], first: int = FIRST) -> list[CycleFigures]:
    """The cycles numbered `first` and later."""
    return [f for f in figures if f.cycle >= first]


def median_torque_variation(figures: Sequence[CycleFigures], first: int = FIRST) -> float:
    """Median over cycles >= first of the cycle's torque total variation TV = sum_k |tau_k+1 - tau_k|
    (N m, summed over joints)."""
    return float(np.median([f.torque_variation for f in window(figures, first)]))


def method_row(method: str, figures: Sequence[CycleFigures], uncorrected: float, tv_reference: float,
               first: int = FIRST) -> MethodRow:
    """The row of one method: e_k its cycle k's tool RMS (m), e_u the uncorrected cycle 1's.

        median_of_uncorrected = 100 median_{k >= first} e_k / e_u    max_of_uncorrected likewise
        median_of_own         = 100 median_{k >= first} e_k / e_1    max_of_own likewise
        max_gap = max_{k >= first} |x_k(T) - x_k(0)|                 tv_ratio = TV / TV_reference
    """
    w = window(figures, first)
    if not w:
        raise ValueError(f"{method}: no cycle from {first} on (ran {len(figures)})")
    e = np.array([f.tool_rms for f in w])
    e1 = figures[0].tool_rms
    return MethodRow(method=method, needs=", ".join(LEARNERS[method].sensors) or "-", cycle1=e1,
                     median_of_uncorrected=100 * float(np.median(e)) / uncorrected,
                     max_of_uncorrected=100 * float(e.max()) / uncorrected,
                     median_of_own=100 * float(np.median(e)) / e1, max_of_own=100 * float(e.max()) / e1,
                     max_gap=max(f.closure_gap for f in w),
                     tv_ratio=median_torque_variation(figures, first) / tv_reference)


def method_scenario(scenario: Scenario, method: str, iterations: int | None,
                    force_sensor_noise: float | None) -> Scenario:
    """The scenario with `method` and `iterations`, and the force sensor's noise for the methods
    that read it."""
    s = with_overrides(scenario, iterations=iterations, learning=method)
    if force_sensor_noise is not None and LEARNERS[method].needs_force_sensor:
        s = replace(s, cycle=replace(s.cycle, force_sensor_noise=force_sensor_noise))
    return s


def run_method(scenario: Scenario, method: str) -> MethodRun:
    """Every cycle of the scenario's run, logs off."""
    t0 = time.perf_counter()
    run = AssemblyRun(scenario, None, log=False)
    figures, error = [], None
    try:
        for result in run.cycles():
            if result.error is not None:
                error = result.error
                break
            figures.append(result.figures)
    finally:
        run.free()
    return MethodRun(method, tuple(figures), error, time.perf_counter() - t0)


def _run_job(job: tuple[Scenario, str]) -> MethodRun:
    return run_method(*job)


def _methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(",") if m.strip()]
    unknown = [m for m in methods if m not in LEARNERS]
    if unknown or not methods:
        raise argparse.ArgumentTypeError(f"unknown learning method {', '.join(unknown) or '(none)'}; "
                                         f"allowed: {', '.join(LEARNING_METHODS)}")
    return methods


def _print_table(name: str, rows: list[MethodRow], uncorrected: float, runs: dict[str, MethodRun],
                 first: int, last: int) -> None:
    span = f"{first}-{last}"
    print(f"\n{name}: uncorrected cycle 1 (--learning {UNCORRECTED}) {1e3 * uncorrected:.3f} mm; "
          f"%u: of it, %c1: of the method's own cycle 1; cycles {span}; TV x: of {TV_REFERENCE}'s")
    head = (f"{'method':<15}{'needs':<25}{'c1 mm':>7}{'c1 %u':>7}{f'med {span} %u':>15}{'max %u':>8}"
            f"{'med %c1':>9}{'max %c1':>9}{'max gap mm':>12}{'TV x':>7}{'s':>6}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r.method:<15}{r.needs:<25}{1e3 * r.cycle1:>7.3f}{100 * r.cycle1 / uncorrected:>7.1f}"
              f"{r.median_of_uncorrected:>15.1f}{r.max_of_uncorrected:>8.1f}{r.median_of_own:>9.1f}"
              f"{r.max_of_own:>9.1f}{1e3 * r.max_gap:>12.3f}{r.tv_ratio:>7.2f}{runs[r.method].seconds:>6.0f}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", type=Path, action="append", default=None,
                    help="a scenario file (repeat for several; default closed_curve.yaml and "
                         "closed_curve_random_phase.yaml)")
    ap.add_argument("--methods", type=_methods, default=list(LEARNING_METHODS),
                    help=f"comma-separated learning methods (default all: {','.join(LEARNING_METHODS)})")
    ap.add_argument("--iterations", type=int, default=None,
                    help=f"cycles a run (default the scenario's; at least {FIRST})")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once, each in its own process (default 1)")
    ap.add_argument("--force-sensor-noise", type=float, default=None,
                    help="cycle.force_sensor_noise, N, for the sensor methods (default the scenario's)")
    args = ap.parse_args(argv)
    if args.iterations is not None and args.iterations < FIRST:
        ap.error(f"--iterations {args.iterations}: at least {FIRST} (the figures are of cycles {FIRST} on)")
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: at least 1")
    try:
        scenarios = [load_scenario(p) for p in (args.scenario or SCENARIOS)]
        plans = []     # (scenario name, the methods shown, the jobs run)
        for sc in scenarios:
            jobs = {m: method_scenario(sc, m, args.iterations, args.force_sensor_noise) for m in args.methods}
            if UNCORRECTED not in jobs:     # its cycle 1 is all that is needed
                jobs[UNCORRECTED] = method_scenario(sc, UNCORRECTED, 1, None)
            if TV_REFERENCE not in jobs:
                jobs[TV_REFERENCE] = method_scenario(sc, TV_REFERENCE, args.iterations, None)
            plans.append((sc.name, args.methods, jobs))
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    work = [(name, m, s) for name, _, jobs in plans for m, s in jobs.items()]
    # Built (or taken from the cache) before the clock starts: the wall times are the runs'.
    for ndof in sorted({sc.robot.ndof for sc in scenarios}):
        for kind in ("plant", "controller"):
            build_fmu(kind, ndof)
    print(f"{len(work)} runs ({args.jobs} at a time), logs off", file=sys.stderr)
    t0 = time.perf_counter()
    if args.jobs == 1:
        done = [run_method(s, m) for _, m, s in work]
    else:
        with ProcessPoolExecutor(args.jobs) as pool:
            done = list(pool.map(_run_job, [(s, m) for _, m, s in work]))
    by_scenario: dict[str, dict[str, MethodRun]] = {}
    for (name, m, _), r in zip(work, done):
        by_scenario.setdefault(name, {})[m] = r
    status = 0
    for name, methods, jobs in plans:
        runs = by_scenario[name]
        for m, r in runs.items():
            if r.error is not None:
                print(f"{name} {m}: stopped after {len(r.figures)} cycles: {r.error}", file=sys.stderr)
                status = 1
        if runs[UNCORRECTED].error is not None or runs[TV_REFERENCE].error is not None:
            continue
        uncorrected = runs[UNCORRECTED].figures[0].tool_rms
        tv_reference = median_torque_variation(runs[TV_REFERENCE].figures)
        rows = [method_row(m, runs[m].figures, uncorrected, tv_reference) for m in methods
                if runs[m].error is None]
        last = max(len(runs[m].figures) for m in methods)
        _print_table(name, rows, uncorrected, runs, FIRST, last)
    print(f"\n{len(work)} runs in {time.perf_counter() - t0:.0f} s wall", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
