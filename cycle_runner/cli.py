"""Command line: `cycle-runner SCENARIO` runs it; `build` and `validate` serve integrators.

Exit codes (EXIT_CODES): 0 done, 1 a cycle stopped (an FMU error or a diverging plant),
2 bad scenario or arguments, 3 the FMUs could not be built, 4 a cycle lost control (flagged),
130 interrupted.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence


from . import __version__
from .learning import LEARNING_METHODS, learning_methods_text
from .variables import LAWS

EXIT_LOST_CONTROL = 4
# When several things went wrong, the exit code names the gravest.
_GRAVITY = (0, EXIT_LOST_CONTROL, 1, 2, 3, 130)


def _graver(a: int, b: int) -> int:
    return max(a, b, key=lambda c: _GRAVITY.index(c) if c in _GRAVITY else len(_GRAVITY))


EXIT_CODES = ("Exit codes: 0 done; 1 a cycle stopped: an FMU error, or the plant diverged (outputs "
              "not finite, a joint more than 2 pi rad off, energy runaway, saturated for over half "
              "the cycle); 2 bad scenario or arguments; 3 FMU build failed; 4 a cycle lost "
              "control (tool RMS over 25% of the path's size, over 1 s of saturation, or the "
              "error grew under learning); 130 interrupted.")
# Commands that live in their own sub-package: name -> "module:function", the function taking
# the arguments after the command name and returning the exit code (its own parser, errors as
# one line, exit 2, like the others). Imported only when used, so `cycle-runner --help` stays fast.
SUBCOMMANDS: dict[str, str] = {
    "paper": ".paper.cli:main",     # the source paper's study: every law on every case, report.md
    "export": ".export.command:main",    # three FMUs and an SSP archive of one cycle
    "sweep": ".sweep.cli:main",        # many runs of a scenario on Dask (cycle_runner/sweep/)
}
COMMANDS = ("run", "build", "validate", *SUBCOMMANDS)

DESCRIPTION = """\
Co-simulate a robot-arm trajectory controller FMU against an elastic-joint arm FMU,
cycle after cycle: the push compensated within the cycle, the assembly cycle learned between cycles.

  cycle-runner scenarios/closed_curve.yaml          run the scenario (10 cycles by default)
  cycle-runner scenarios/two_link.yaml --law all    compare the control laws on the 2-link case
  cycle-runner build --ndof 4 --out fmus/           the three FMUs (controller, plant, player)
  cycle-runner export scenarios/closed_curve.yaml --out cycle/   FMUs + SSP archive of one cycle
  cycle-runner sweep sweeps/robustness.yaml         many runs on Dask, one table and report
  cycle-runner paper --out paper-report             the source paper's cases, every law, a verdict a claim
  cycle-runner validate scenarios/closed_curve.yaml check a scenario and its FMUs

Every cycle is logged to logs/<scenario>/<run-id>/cycle-NN.mcap (open it in Foxglove with the
cycle-runner.foxglove-layout.json there: the shipped layout, its 3D camera on the run's curve);
run.mcap there holds every cycle side by side (open it with layouts/learning.foxglove-layout.json
to compare cycles), with summary.json, summary.csv and summary.png. --law all puts a run folder per law in one comparison folder,
with comparison.csv and comparison.png.
"""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line, ``error: ...``, exit 2 (no usage block)."""

    def error(self, message: str):
        print(f"error: {self.prog}: {' '.join(message.split())} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def _directory(text: str) -> Path:
    """--out: a folder path; '' would silently mean the current folder."""
    if not text.strip():
        raise argparse.ArgumentTypeError("the log folder must not be empty")
    return Path(text)


def _scenario_file(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("the scenario path must not be empty")
    return Path(text)


def _limits_text() -> str:
    from .scenario import LIMITS
    return LIMITS.describe()


def _run_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="cycle-runner", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="learning methods (--learning, scenario: cycle.learning):\n" + learning_methods_text()
               + "\n\nOther commands: 'cycle-runner build --help', 'cycle-runner validate --help', "
               "'cycle-runner export --help', 'cycle-runner sweep --help', 'cycle-runner paper --help'.\n"
               + EXIT_CODES + "\n" + _limits_text())
    p.add_argument("scenario", type=_scenario_file, nargs="?",
                   help="scenario YAML file (see scenarios/); not needed with --resume")
    p.add_argument("--iterations", type=int, metavar="N",
                   help="number of assembly cycles (scenario: cycle.iterations; limits as in the file)")
    p.add_argument("--learning", choices=LEARNING_METHODS,
                   help="correction between cycles (scenario: cycle.learning); see below")
    p.add_argument("--law", choices=(*LAWS, "all"),
                   help="control law (scenario: controller.law); 'all' runs each law and compares them")
    p.add_argument("--out", type=_directory, metavar="DIR", help="log folder (scenario: logging.dir, default logs/)")
    p.add_argument("--no-log", action="store_true", help="run without writing MCAP logs or a summary")
    p.add_argument("--resume", type=Path, metavar="RUN_DIR",
                   help="continue an interrupted run from its last complete cycle, in its folder")
    p.add_argument("--epoch", type=float, metavar="SECONDS",
                   help="log time of every cycle's start, Unix seconds (default 1767225600, "
                        "2026-01-01T00:00:00Z, so that the same run gives the same log)")
    p.add_argument("--version", action="version", version=f"cycle-runner {__version__}")
    return p


def _build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="cycle-runner build",
        description="Build the controller, plant and reference-player FMUs (FMI 2.0 co-simulation, "
                    "linux64 binary and sources) and, with --out, copy them to a folder for another "
                    "tool. Their start values are a working arm (4 joints: the paper's arm with the "
                    "closed-curve gains; 2 joints: the two-link case); with --scenario, that "
                    "scenario's arm, gains, disturbances and first cycle (the player's table), so "
                    "each FMU alone is that arm. 'cycle-runner export' adds an SSP archive.")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--ndof", type=int, default=None, help="number of joints (default: 4)")
    g.add_argument("--scenario", type=Path,
                   help="bake this scenario's values in as the FMUs' start values (and its number of joints)")
    p.add_argument("--out", type=_directory, metavar="DIR", help="copy the .fmu files here")
    return p


def _validate_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="cycle-runner validate",
        description="Check scenario files as a run would before its first step: the file itself "
                    "(every error as file:line: field), the reference over the whole path (inverse "
                    "kinematics, reach, joint limits), the limits below, and both FMUs initialised "
                    "with the scenario's parameters; then fmpy's validation of those FMUs. .fmu "
                    "files given directly get fmpy's validation. A scenario this refuses, a run "
                    "refuses with the same line (exit 2).",
        epilog=_limits_text())
    p.add_argument("paths", type=_scenario_file, nargs="+", help="scenario .yaml or .fmu files")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from .scenario import ScenarioError
    argv = list(sys.argv[1:] if argv is None else argv)
    _LOADED.clear()
    try:
        if argv and argv[0] == "build":
            return cmd_build(_build_parser().parse_args(argv[1:]))
        if argv and argv[0] == "validate":
            return cmd_validate(_validate_parser().parse_args(argv[1:]))
        if argv and argv[0] in SUBCOMMANDS:
            import importlib
            module, function = SUBCOMMANDS[argv[0]].split(":")
            return getattr(importlib.import_module(module, __package__), function)(argv[1:])
        if argv and argv[0] == "run":
            argv = argv[1:]
        return cmd_run(_run_parser().parse_args(argv))
    except SystemExit as e:  # argparse: --help, --version, or its one-line error
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        _LOADED.clear()


# Scenarios read during one main() call, by path: the pre-run check and the run share one read.
_LOADED: dict = {}


def _load(path: Path):
    """The scenario at `path`, or None after printing its one-line error."""
    from .scenario import ScenarioError, load_scenario
    key = str(path)
    if key in _LOADED:
        return _LOADED[key]
    try:
        scenario = load_scenario(path)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return None
    _LOADED[key] = scenario
    return scenario


def _check(scenario) -> int:
    """preflight.check_runnable as an exit code (0 runnable, 2 refused, 3 no FMUs), printing the
    one-line error. The one check both `run` (before it starts) and `validate` make."""
    from .fmus import BuildError
    from .preflight import check_runnable
    from .scenario import ScenarioError
    try:
        check_runnable(scenario)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BuildError as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    return 0


def _refuse_run(args) -> int:
    """0 if the run the arguments ask for can start, else its exit code (error printed): the
    scenario with the command line's overrides, for each law it runs."""
    from .scenario import ScenarioError, with_overrides
    scenario = _load(args.scenario)
    if scenario is None:
        return 2
    laws = list(LAWS) if args.law == "all" else [args.law]
    for law in laws:
        try:
            s = with_overrides(scenario, iterations=args.iterations, learning=args.learning, law=law,
                               out=args.out)
        except ScenarioError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        code = _check(s)
        if code:
            return code
    return 0


def cmd_build(args) -> int:
    from .fmus import KINDS, BuildError, build_fmu
    ndof = args.ndof
    if args.scenario is not None:
        s = _load(args.scenario)
        if s is None:
            return 2
        return _build_scenario(s, args.out)
    ndof = 4 if ndof is None else ndof
    if ndof < 1:
        print("error: --ndof must be at least 1", file=sys.stderr)
        return 2
    try:
        built = [build_fmu(k, ndof) for k in KINDS]
        paths = _deliver(built, args.out) if args.out else [b.path for b in built]
    except BuildError as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    for p in paths:
        print(p)
    return 0


def _deliver(built: list, out: Path) -> list[Path]:
    """Copy built FMUs into `out`, each with its reference results (documentation/cross-check/)."""
    from .export.crosscheck import add_cross_check
    out.mkdir(parents=True, exist_ok=True)
    return [add_cross_check(b, out / b.path.name) for b in built]


def _build_scenario(scenario, out: Path | None) -> int:
    """build --scenario: the FMUs with the scenario's cycle 1 baked in as their start values."""
    from .export.bake import ExportError, bake_cycle, build_baked
    from .fmus import BuildError
    from .scenario import ScenarioError
    try:
        built = build_baked(bake_cycle(scenario))
    except (ScenarioError, ExportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BuildError as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    paths = _deliver(list(built.values()), out) if out is not None else [b.path for b in built.values()]
    for p in paths:
        print(p)
    return 0


# fmpy's validation of an FMU file, by path and modification time: it takes seconds (its
# variable-name grammar), and the built FMUs' paths carry their content hash.
_FMPY_PROBLEMS: dict[tuple[str, int], list] = {}


def _fmpy_problems(path: Path, validate) -> list:
    key = (str(Path(path).resolve()), Path(path).stat().st_mtime_ns)
    if key not in _FMPY_PROBLEMS:
        _FMPY_PROBLEMS[key] = list(validate(path))
    return _FMPY_PROBLEMS[key]


def cmd_validate(args) -> int:
    from .fmus import BuildError, build_fmu, validate
    worst = 0
    for path in args.paths:
        fmu_paths = []
        if path.suffix == ".fmu":
            if not path.is_file():
                print(f"error: {path}: no such FMU file", file=sys.stderr)
                worst = max(worst, 2)
                continue
            fmu_paths = [path]
        else:
            s = _load(path)
            code = 2 if s is None else _check(s)
            if code:
                worst = max(worst, code)
                continue
            print(f"{path}: scenario OK ({s.ndof} joints, law {s.controller.law}, "
                  f"{s.cycle.iterations} cycles, learning {s.cycle.learning})")
            try:
                fmu_paths = [build_fmu(k, s.ndof).path for k in ("controller", "plant")]
            except BuildError as e:
                print(f"error: {e}", file=sys.stderr)
                worst = max(worst, 3)
                continue
        for f in fmu_paths:
            problems = _fmpy_problems(f, validate)
            print(f"{f}: fmpy validate: " + (f"{len(problems)} problem(s)" if problems else "no problems"))
            for problem in problems:
                print(f"  {problem}")
            if problems:
                worst = max(worst, 1)
    return worst


def cmd_run(args) -> int:
    from .scenario import with_overrides
    if args.resume is not None:
        return _cmd_resume(args)
    if args.scenario is None:
        print("error: a scenario file is needed (or --resume RUN_DIR)", file=sys.stderr)
        return 2
    if args.epoch is not None and not (0 <= args.epoch < 2**63 / 1e9):
        print("error: --epoch must be Unix seconds in [0, 9.2e9)", file=sys.stderr)
        return 2
    started = time.perf_counter()
    refused = _refuse_run(args)   # validate's checks, for each law the run runs
    if refused:
        return refused
    scenario = _load(args.scenario)
    laws = list(LAWS) if args.law == "all" else [args.law]
    status = 0
    rows = []
    compare_dir = None
    if len(laws) > 1 and not args.no_log:
        # One comparison folder: a run folder per law inside, the table and the figure beside them.
        from .cycle import new_run_dir
        first = with_overrides(scenario, iterations=args.iterations, learning=args.learning,
                               law=laws[0], out=args.out)
        if first.logging.enabled:
            try:
                compare_dir = new_run_dir(first, None)
            except OSError as e:
                print(f"error: cannot create the comparison folder: {e}", file=sys.stderr)
                return 1
    for law in laws:
        s = with_overrides(scenario, iterations=args.iterations, learning=args.learning, law=law,
                           out=args.out)
        how = {"scenario": str(Path(args.scenario).resolve()), "iterations": args.iterations,
               "learning": args.learning, "law": law, "epoch": args.epoch}
        code, row = _run_one(s, log=not args.no_log, label=law if len(laws) > 1 else None,
                             epoch=args.epoch, how=how, started=started,
                             run_dir=None if compare_dir is None else compare_dir / law)
        started = time.perf_counter()
        status = _graver(status, code)
        if row is not None:
            rows.append(row)
        if code in (2, 3, 130):
            return code
    if len(rows) > 1:
        print()
        _print_table(rows[0][0], [r[1] for r in rows], title="comparison of laws")
        if compare_dir is not None:
            from .summary import plot_comparison, write_comparison_csv
            write_comparison_csv(compare_dir / "comparison.csv", rows[0][0], [r[1] for r in rows])
            plot_comparison(compare_dir / "comparison.png", [(r[1][0], r[2]) for r in rows],
                            title=f"{scenario.name}: every law, last cycle")
            print(f"comparison folder: {compare_dir} (comparison.csv, comparison.png, a run folder per law)")
    return status


RUN_FILE = "run.json"   # in a run folder: how the run was started, for --resume
CYCLE_LAYOUT = "cycle-runner.foxglove-layout.json"   # the shipped per-cycle layout, and a run's copy


def _write_cycle_layout(run_dir: Path, curve) -> None:
    """The run folder's copy of the per-cycle Foxglove layout, its 3D camera on this run's curve."""
    import json
    from .foxglove_scene import layout_with_camera
    from .package_data import shipped_folder
    shipped = json.loads((shipped_folder("layouts", "layouts") / CYCLE_LAYOUT).read_text())
    (run_dir / CYCLE_LAYOUT).write_text(json.dumps(layout_with_camera(shipped, curve), indent=1) + "\n")


def _cmd_resume(args) -> int:
    import json
    from .scenario import with_overrides
    started = time.perf_counter()
    run_dir = args.resume
    try:
        how = json.loads((run_dir / RUN_FILE).read_text())
    except (OSError, ValueError) as e:
        print(f"error: {run_dir}: not a run folder to resume ({RUN_FILE}: {e})", file=sys.stderr)
        return 2
    if args.law == "all":
        print("error: --resume continues one law's run; --law all is not allowed", file=sys.stderr)
        return 2
    for name in ("iterations", "learning", "law", "epoch"):
        given = getattr(args, name)
        if given is not None and given != how.get(name):
            print(f"error: --{name} {given}: a resumed run keeps the settings it was started with; "
                  f"leave --{name} out", file=sys.stderr)
            return 2
    path = Path(args.scenario) if args.scenario is not None else Path(how["scenario"])
    scenario = _load(path)
    if scenario is None:
        return 2
    s = with_overrides(scenario, iterations=how.get("iterations"), learning=how.get("learning"),
                       law=how.get("law"))
    code, _ = _run_one(s, log=True, label=None, epoch=how.get("epoch"), how=how, started=started,
                       resume_dir=run_dir)
    return code


def _run_one(scenario, log: bool, label: str | None, epoch: float | None = None,
             how: dict | None = None, started: float | None = None, resume_dir: Path | None = None,
             run_dir: Path | None = None):
    """Run one scenario; returns (exit code, (header, row, last cycle's error series) of its
    final figures). run_dir: the run folder to create (default: a new one under the log folder).

    Keeps only what the summary needs of each cycle (figures, flags, log name) and the
    tool paths of the first and the latest cycle, so memory stays flat in the cycles."""
    import json
    from .cosim import CosimError
    from .cycle import AssemblyRun, RunStopped, new_run_dir
    from .fmus import BuildError
    from .metrics import CycleFigures
    from .scenario import JointTrajectory, ScenarioError

    started = time.perf_counter() if started is None else started
    tag = f"[{label}] " if label else ""
    try:
        run = AssemblyRun(scenario, resume_dir, log=log, epoch=epoch)
        # Setup as the user waits for it: reading the scenario, imports, FMUs, reference.
        run.times.setup = time.perf_counter() - started
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2, None
    except BuildError as e:
        print(f"error: {e}", file=sys.stderr)
        return 3, None
    except CosimError as e:
        print(f"error: initialising the FMUs failed: {e}", file=sys.stderr)
        return 1, None
    entries: list[dict] = []       # per finished cycle: figures, flags, kept_previous, log
    if resume_dir is not None:
        try:
            entries = [dict(h, figures=_figures_from_dict(CycleFigures, h["figures"]))
                       for h in run.resume()]
        except (ValueError, OSError, KeyError, CosimError) as e:
            print(f"error: cannot resume {resume_dir}: {e}", file=sys.stderr)
            run.free()
            return 2, None
    given_dir, run_dir = run_dir, resume_dir
    if run.log_enabled and run_dir is None:
        try:
            if given_dir is not None:
                given_dir.mkdir(parents=True, exist_ok=False)
            run_dir = run.run_dir = given_dir if given_dir is not None else new_run_dir(scenario, None)
            (run_dir / RUN_FILE).write_text(json.dumps(how or {}, indent=2) + "\n")
            _write_cycle_layout(run_dir, run.reference.x)
        except OSError as e:
            print(f"error: cannot create the run folder: {e}", file=sys.stderr)
            run.free()
            return 1, None
    joint_case = isinstance(scenario.trajectory, JointTrajectory)
    n_cycles = scenario.cycle.iterations
    print(f"{tag}{scenario.name}: {scenario.ndof} joints, law {scenario.controller.law}, "
          f"{n_cycles} cycle(s) of {scenario.period:g} s, learning {scenario.cycle.learning}"
          + (f", logs in {run_dir}" if run_dir else "")
          + (f", resumed after cycle {len(entries)}" if resume_dir is not None else ""), flush=True)
    for e in entries:
        _print_cycle(tag, e, n_cycles, joint_case, None)
    run_log = _open_run_log(run, scenario, run_dir, len(entries) if resume_dir is not None else None)
    series: dict[str, dict | None] = {"first": None, "last": None}   # error against time, summary.png
    if run_log is not None and entries:
        series["first"] = _series_from_run_log(run_log, 1, joint_case)
    code = 0
    stopped = None
    last_joint = None
    run_log_pending = None          # run.mcap being rewritten with the latest cycle
    cycle_started = time.perf_counter()
    current = len(entries) + 1
    try:
        for result in run.cycles():
            f = result.figures
            entry = {"figures": f, "flags": list(result.flags), "kept_previous": result.kept_previous,
                     "log": result.log_path.name if result.log_path else None}
            entries.append(entry)
            if joint_case:
                last_joint = _joint_row(run, result, "")
            series["last"] = _error_series(run, result.record, joint_case)
            if f.cycle == 1:
                series["first"] = series["last"]
            logging = result.seconds.get("logging", 0.0)
            if run_log is not None:
                if run_log_pending is not None:    # the previous cycle's run.mcap, whole
                    run_log_pending.wait()
                run_log_pending = _add_to_run_log(run_log, run, scenario, entries)
            error = result.error
            del result                                   # the record goes with it
            took = time.perf_counter() - cycle_started
            cycle_started = time.perf_counter()
            _print_cycle(tag, entry, n_cycles, joint_case, took, logging)
            current = f.cycle + 1
            if entry["flags"]:
                code = _graver(code, EXIT_LOST_CONTROL)
            if error:
                print(f"{tag}error: cycle {f.cycle} stopped: {error}", file=sys.stderr)
                stopped = error
                code = 1
        if run_log_pending is not None:           # the last cycle's run.mcap, whole
            t_log = time.perf_counter()
            run_log_pending.wait()
            run.times.logging += time.perf_counter() - t_log
    except RunStopped as e:
        print(f"{tag}error: {e}", file=sys.stderr)
        _finish(run, entries, run_dir, scenario, status="stopped", stopped=str(e), started=started,
                series=series)
        run.free()
        return 1, None
    except KeyboardInterrupt:
        done = len(entries)
        where = f"; cycles 1-{done} are complete in {run_dir}" if (done and run_dir) else ""
        resume = f" (cycle-runner --resume {run_dir} continues it)" if (done and run_dir) else ""
        print(f"\n{tag}interrupted during cycle {current}{where}{resume}", file=sys.stderr)
        _finish(run, entries, run_dir, scenario, status="interrupted",
                stopped=f"interrupted at cycle {current}", started=started, series=series)
        run.free()
        return 130, None
    except OSError as e:  # e.g. the disk filled up while a cycle's log was written
        done = len(entries)
        where = f"; cycles 1-{done} are complete in {run_dir}" if done else ""
        print(f"{tag}error: writing the log of cycle {current} failed: {e}{where}", file=sys.stderr)
        run.free()
        return 1, None
    lost = [e["figures"].cycle for e in entries if e["flags"]]
    status = ("stopped" if code == 1 else "lost control" if lost else "completed")
    t_summary = time.perf_counter()
    _finish(run, entries, run_dir, scenario, status=status,
            stopped=stopped if code == 1 else None, started=started, series=series)
    run.free()
    t_summary = time.perf_counter() - t_summary
    if not entries:
        return _graver(code, 1), None
    if lost:
        print(f"{tag}warning: control was lost in cycle(s) {', '.join(map(str, lost))} (see the flags "
              f"above and in summary.json)", file=sys.stderr)
        code = _graver(code, EXIT_LOST_CONTROL)
    figs = [e["figures"] for e in entries]
    if joint_case:
        if last_joint is not None:
            header, row = last_joint
            row = (label or scenario.controller.law,) + row[1:]
            if label is None:
                _print_table(header, [row], title=f"{scenario.name}: figures")
        else:
            header, row = ("law", "joint RMS rad"), (label or scenario.controller.law, f"{figs[-1].joint_rms:.4e}")
    else:
        from .summary import cycle_table
        header, table = cycle_table(figs, _floor(run, scenario, figs), corners=bool(run.corners))
        notes = ((["F_hat: the controller's push estimate along the push, mean over its plateau"]
                  if "F_hat N" in header else [])
                 + ([f"% of c1: of this run's cycle 1, which {scenario.cycle.learning} already "
                     "compensates in the cycle; motor: against the reference the controller tracks"]
                    if run.compensates_push else [])
                 + (["floor: what the push's change from the previous cycle leaves, as % of cycle 1"]
                    if "floor %" in header else []))
        note = f" ({'; '.join(notes)})" if notes else ""
        _print_table(header, table, title=f"{scenario.name}: figures per cycle{note}")
        print(f"{tag}learning {scenario.cycle.learning}: {_sensors_text(scenario.cycle.learning)}")
        last = figs[-1]
        row = (label or scenario.controller.law, f"{last.tool_rms * 1e3:.3f}", f"{last.closure_gap * 1e3:.3f}")
        header = ("law", "last tool RMS mm", "last gap mm")
    t = run.times
    elapsed = time.perf_counter() - started
    parts = t.setup + t.hold + t.cosim + t.learning + t.logging + t_summary
    print(f"{tag}wall time {elapsed:.1f} s: setup {t.setup:.1f}, hold {t.hold:.1f}, "
          f"co-simulation {t.cosim:.1f}, learning {t.learning:.1f}, logging {t.logging:.1f}, "
          f"summary {t_summary:.1f}, other {max(elapsed - parts, 0.0):.1f}")
    if run_dir:
        print(f"{tag}run folder: {run_dir}")
    return code, (header, row, series["last"])


def _floor(run, scenario, figs):
    """The push-variation floor per cycle (m), or None where it does not apply: no push, no
    learning between cycles, or the push compensated inside the cycle, whose estimate follows
    each cycle's own push (docs/learning.md#push-variation-floor)."""
    from .summary import floor_applies
    if (scenario.disturbances.contact is None or not floor_applies(scenario.cycle.learning, run.compensates_push)
            or not figs):
        return None
    import numpy as np
    from .metrics import push_variation_floor
    return push_variation_floor(np.array([f.push for f in figs]), figs[0].tool_rms)


def _open_run_log(run, scenario, run_dir, resumed_after: int | None):
    """The run's run.mcap writer (None without a run folder); a resumed run takes its
    finished cycles back from the run.mcap there."""
    if run_dir is None:
        return None
    from .run_log import RunLog
    meta = {"run": {"scenario": scenario.name, "law": scenario.controller.law,
                    "learning": scenario.cycle.learning, "iterations": str(scenario.cycle.iterations),
                    "closed": str(run.closed).lower(), "log_time_origin_ns": str(run.log_time_origin_ns)}}
    # Written by the run's log writer process, beside the cycles (its Python work here would
    # take the interpreter from the co-simulation's step loop); the copy here only reads back
    # a resumed run's cycles, for the summary.
    run.log_writer().open_run_log(Path(run_dir), run.log_time_origin_ns, run.closed, run.ndof, meta,
                                  resumed_after)
    log = RunLog(Path(run_dir), run.log_time_origin_ns, run.closed, run.ndof, meta)
    if resumed_after:
        log.resume(resumed_after)
    return log


def _add_to_run_log(run_log, run, scenario, entries):
    """The latest finished cycle's series (from the record its log was written from) and
    figures into run.mcap, rewritten by the writer process; returns its PendingLog."""
    from .run_log import figures_message
    figs = [e["figures"] for e in entries]
    f = figs[-1]
    floor = _floor(run, scenario, figs)
    return run.log_writer().add_to_run_log(run_log.run_dir, f.cycle, figures_message(
        run.log_time_origin_ns, f.cycle, f.tool_rms, f.tool_max, figs[0].tool_rms,
        f.closure_gap if run.closed else None, f.push, None if floor is None else float(floor[-1]),
        f.joint_rms, f.saturation_time))


def _error_series(run, rec, joint_case: bool) -> dict:
    """One cycle's error against time for the summary figures: t (s), error (m at the tool, or
    rad, the joint error's norm against the scenario's reference, for a joint-space task),
    saturated and pushed (bool per row)."""
    import numpy as np
    k = max(rec.rows - 1, 0)
    if joint_case:
        err = np.linalg.norm(rec.q[:k] - run.predeflected.q[:k], axis=1)
    else:
        err = np.linalg.norm(rec.tool[:k] - rec.tool_ref[:k], axis=1)
    return {"t": rec.t[:k].copy(), "error": err, "unit": "rad" if joint_case else "m",
            "saturated": rec.saturated[:k].any(axis=1), "pushed": np.linalg.norm(rec.F_contact[:k], axis=1) > 1e-3}


def _series_from_run_log(run_log, cycle: int, joint_case: bool) -> dict | None:
    """A resumed run's first-cycle error series, back from run.mcap (its SERIES_RATE_HZ
    samples; saturation not kept there)."""
    import json
    import numpy as np
    t, err, pushed = [], [], []
    got = [c for c in run_log.cycles if c.cycle == cycle]
    if not got:
        return None
    prefix = f"/cycle_{cycle:02d}/"
    force = {}
    for lt, topic, data in got[0].messages:
        m = json.loads(data)
        if topic == prefix + "contact/force":
            force[lt] = m.get("norm", 0.0)
        if topic == prefix + ("joint/error" if joint_case else "tool/error"):
            t.append((lt - run_log.origin_ns) / 1e9)
            if joint_case:
                err.append(float(np.linalg.norm(list(m["error_mrad"].values()))) / 1e3)
            else:
                err.append(m.get("norm_mm", np.nan) / 1e3)
    for lt in sorted(force):
        pushed.append(force[lt] > 1e-3)
    n = min(len(t), len(pushed))
    return {"t": np.array(t[:n]), "error": np.array(err[:n]), "unit": "rad" if joint_case else "m",
            "saturated": None, "pushed": np.array(pushed[:n], bool)}


def _figures_from_dict(cls, d: dict):
    d = dict(d)
    d["corner_settling"] = tuple(d.get("corner_settling", ()))
    return cls(**d)


def _print_cycle(tag: str, entry: dict, n_cycles: int, joint_case: bool, took: float | None,
                 logging: float = 0.0) -> None:
    """The per-cycle progress line: error, saturation, what went wrong, and the cycle's wall
    time without its logging (co-simulation, learning), then the logging's."""
    f = entry["figures"]
    took_s = (f", {max(took - logging, 0.0):5.1f} s + {logging:.1f} s logging" if took is not None
              else ", done before")
    if joint_case:
        line = (f"{tag}cycle {f.cycle}/{n_cycles}: joint RMS {f.joint_rms:.3e} rad, "
                f"sat {f.saturation_time:.3f} s{took_s}")
    else:
        line = (f"{tag}cycle {f.cycle:2d}/{n_cycles}: tool RMS {f.tool_rms * 1e3:7.3f} mm, "
                f"closure gap {f.closure_gap * 1e3:6.3f} mm, push {f.push:5.2f} N, "
                f"sat {f.saturation_time:5.3f} s, F_hat {f.push_estimate:5.2f} N{took_s}")
    flags = [x for x in entry["flags"] if "correction is dropped" not in x]
    if flags:
        line += "; LOST CONTROL: " + "; ".join(flags)
    if entry.get("kept_previous"):
        line += "; worse than the last accepted cycle: the previous correction is kept"
    print(line, flush=True)


def _sensors_text(learning: str) -> str:
    """What the learning method needs beyond encoders and torque, for the run's summary."""
    from .learning import LEARNERS
    sensors = LEARNERS[learning].sensors
    return ("needs the " + " and the ".join(f"{s} sensor" for s in sensors)) if sensors else \
        "needs no sensor beyond the encoders and the torque command"


def _joint_row(run, result, law: str):
    from .metrics import joint_figures
    rec = result.record
    k = rec.rows - 1  # steps: the end row starts none
    # Against the scenario's joint reference (what the task asks for), as the cycle's figures.
    jf = joint_figures(rec.t[:k], rec.q[:k], run.predeflected.q[:k], rec.tau[:k], rec.saturated[:k],
                       run.step)
    header = ("law", "RMS e rad", "max e rad", "t(|e|<1e-3) s", "TV tau N m", "sat s",
              "RMS e t>5s rad", "TV tau t>5s N m/s")
    return header, (law, f"{jf.rms_error:.4e}", f"{jf.max_error:.4e}", f"{jf.settling_time:.3f}",
                    f"{jf.torque_variation:.1f}", f"{jf.saturation_time:.3f}",
                    f"{jf.steady_rms_error:.3e}", f"{jf.steady_torque_variation:.2f}")


def _finish(run, entries, run_dir, scenario, status: str, stopped: str | None,
            started: float, series: dict | None = None) -> None:
    """Write the run summary for the cycles that finished: summary.json/.csv/.png (the
    same bytes for the same input: no wall times, log names relative to the run folder)
    and timings.json (the wall times, which differ from run to run)."""
    if run_dir is None:
        return
    import json
    t = dict(vars(run.times), total=time.perf_counter() - started)
    tmp = run_dir / "timings.json.part"
    tmp.write_text(json.dumps({"wall_time": t, "status": status}, indent=2) + "\n")
    tmp.replace(run_dir / "timings.json")
    if not entries:
        return
    from .summary import plot_summary, write_summary
    figures = [e["figures"] for e in entries]
    k = len(entries)
    from .learning import LEARNERS
    extra = {"law": scenario.controller.law, "learning": scenario.cycle.learning,
             "sensors": list(LEARNERS[scenario.cycle.learning].sensors),
             "step": run.step, "pushes": run.pushes[:k].tolist(),
             "status": status, "stopped": stopped,
             "lost_control": [e["figures"].cycle for e in entries if e["flags"]],
             "logs": [e["log"] for e in entries]}
    floor = _floor(run, scenario, figures)
    # null where it does not apply (no push, or no learning between cycles)
    extra["push_variation_floor"] = None if floor is None else floor.tolist()
    write_summary(run_dir, scenario.name, figures, extra,
                  cycle_extra=[{"flags": e["flags"], "kept_previous": e["kept_previous"]} for e in entries])
    first = run.first_tool if run.first_tool is not None else run.last_tool
    if first is None:
        return
    note = "" if status == "completed" else f" -- {status}: {stopped}" if stopped else f" -- {status}"
    series = series or {}
    plot_summary(run_dir / "summary.png", figures, run.reference.x, first, run.last_tool,
                 f"{scenario.name}: law {scenario.controller.law}, learning {scenario.cycle.learning}{note}",
                 floor, first_series=series.get("first"), last_series=series.get("last"),
                 corners=[(a * run.step, b * run.step) for a, b in run.corners], closed=run.closed,
                 gravity=run.nominal.gravity)


def _print_table(header, rows, title: str = "") -> None:
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    if title:
        print(title)
    print("  ".join(str(h).rjust(w) for h, w in zip(header, widths)))
    for r in rows:
        print("  ".join(str(c).rjust(w) for c, w in zip(r, widths)))


if __name__ == "__main__":
    sys.exit(main())
