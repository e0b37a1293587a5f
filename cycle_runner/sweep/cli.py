"""`cycle-runner sweep SWEEP.yaml`: run a sweep file's runs on Dask and write its table and report."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

DESCRIPTION = """\
Run many variants of one scenario: a sweep file names a base scenario and axes over its fields
(lists, ranges, seeded random draws; a grid or zipped). Every generated scenario is validated
before anything runs; then each run is one task on Dask's distributed scheduler: a local cluster
of worker processes (one per core, one thread each) or, with --scheduler, an existing one.

  cycle-runner sweep sweeps/robustness.yaml --workers 2
  cycle-runner sweep sweeps/gains.yaml --scheduler tcp://10.0.0.5:8786

Results in --out (default logs/sweeps/<name>/): table.csv and table.parquet (a row per run and
cycle, the run's overrides as columns), report.md with box plots, runs/<id>.json per finished
run and runs/<id>.yaml, its scenario (runnable on its own). Running the same sweep again skips
the runs already done (a run's identity is the hash of its scenario); Ctrl-C cancels the runs
in flight and keeps the finished ones. The same sweep gives the same table, byte for byte,
whether it runs here (--workers 0), on the local cluster or on a separate scheduler.
"""
EPILOG = """\
Exit codes: 0 every run finished (a run that lost control is a result); 1 some runs failed
or stopped (their reasons in table.csv and report.md); 2 bad sweep file, scenario or arguments;
3 the FMUs could not be built; 130 interrupted.

A cluster of your own: 'dask scheduler' on one machine, 'dask worker tcp://HOST:8786 --nthreads 1'
on each machine with cycle-runner installed (one per core), then --scheduler tcp://HOST:8786.
The sweep file's format: cycle_runner/sweep/spec.py and sweeps/*.yaml.
"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        print(f"error: {self.prog}: {' '.join(message.split())} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 0 or n > 4096:
        raise argparse.ArgumentTypeError(f"{n} is out of range [0, 4096]")
    return n


def _positive(text: str) -> int:
    n = _count(text)
    if n < 1:
        raise argparse.ArgumentTypeError("must be at least 1")
    return n


def _nonempty(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return Path(text)


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="cycle-runner sweep", description=DESCRIPTION, epilog=EPILOG,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", type=_nonempty, help="sweep YAML file (see sweeps/)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: a local cluster)")
    p.add_argument("--workers", type=_count, metavar="N",
                   help="worker processes of the local cluster (default: one per core); 0 runs the "
                        "runs in this process, one after another")
    p.add_argument("--out", type=_nonempty, metavar="DIR", help="output folder (default logs/sweeps/<name>)")
    p.add_argument("--logs", action="store_true",
                   help="write each run's MCAP logs, in DIR/logs/<run id>/ (on the worker's machine); "
                        "runs done before are not run again for their logs")
    p.add_argument("--draws", type=_positive, metavar="K",
                   help="take only the first K draws of each random axis (a prefix of the study)")
    return p


def main(argv: Sequence[str]) -> int:
    from ..fmus import BuildError
    from ..scenario import ScenarioError
    from . import report, table
    from .runner import RUNS_FOLDER, ClusterError, run_sweep
    from .spec import load_sweep, preflight, preflight_sample, validate_runs

    args = parser().parse_args(list(argv))
    if args.scheduler is not None and args.workers is not None:
        print("error: cycle-runner sweep: --workers is for the local cluster; an existing scheduler "
              "has its own workers (leave --workers out)", file=sys.stderr)
        return 2
    try:
        sweep = load_sweep(args.sweep, draws=args.draws)
        if len(sweep.runs) > 50:
            print(f"{sweep.name}: validating {len(sweep.runs)} scenarios", flush=True)
        scenarios = validate_runs(sweep)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = args.out if args.out is not None else Path("logs") / "sweeps" / sweep.name
    try:
        (out / RUNS_FOLDER).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        print(f"error: cannot create the output folder {out}: {e}", file=sys.stderr)
        return 2
    pending = [r for r in sweep.runs if not (out / RUNS_FOLDER / f"{r.run_id}.json").is_file()]
    print(f"{sweep.name}: {len(sweep.runs)} runs of {sweep.base.name} ({sweep.combine} of "
          f"{' x '.join(str(len(a.points)) for a in sweep.axes)}), every scenario valid; "
          f"{len(sweep.runs) - len(pending)} done before, {len(pending)} to run; results in {out}", flush=True)
    if pending:
        sample = preflight_sample(sweep)
        try:
            preflight(sweep, scenarios, sample)
        except ScenarioError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        except BuildError as e:
            print(f"error: {e}", file=sys.stderr)
            return 3
        print(f"pre-run check passed on {len(sample)} of {len(sweep.runs)} runs"
              + ("" if len(sample) == len(sweep.runs) else " (every listed value and each drawn field's extremes)"),
              flush=True)
    (out / "sweep.json").write_text(json.dumps(
        {"name": sweep.name, "sweep": str(sweep.path), "scenario": str(sweep.scenario_path),
         "fields": list(sweep.fields),
         "runs": [{"run": r.index, "run_id": r.run_id, "overrides": dict(r.overrides)} for r in sweep.runs]},
        indent=1) + "\n")
    for r in pending:
        (out / RUNS_FOLDER / f"{r.run_id}.yaml").write_text(r.text)
    where = ("in this process" if args.workers == 0 else f"on {args.scheduler}" if args.scheduler
             else f"on a local cluster of {args.workers or 'one per core'} worker process(es)")
    if pending:
        print(f"running {len(pending)} run(s) {where}", flush=True)
    try:
        result = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers, logs=args.logs)
    except ClusterError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    cols = table.columns(sweep.fields)
    rows = table.rows(sweep.runs, sweep.fields, result.outcomes)
    csv_path, pq_path = table.write_table(out, rows, cols)
    rep = report.write_report(sweep, result.outcomes, out, interrupted=result.interrupted)
    for line in report.summary_lines(sweep, result.outcomes):
        print(line)
    bad = [o for o in result.outcomes.values() if o["status"] in ("failed", "stopped")]
    print(f"{len(result.outcomes)} of {len(sweep.runs)} runs in {csv_path} and {pq_path.name}, "
          f"report {rep}; {len(bad)} failed or stopped; {result.seconds:.1f} s", flush=True)
    if result.interrupted:
        print(f"interrupted: {len(sweep.runs) - len(result.outcomes)} run(s) not done; the same "
              f"command continues the sweep", file=sys.stderr)
        return 130
    return 1 if bad else 0
