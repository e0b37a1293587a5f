"""`cycle-runner export SCENARIO --out DIR [--run RUN_DIR --cycle K]`."""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Sequence

DESCRIPTION = """\
Write one assembly cycle of a scenario for other co-simulation tools: the reference-player,
controller and plant FMUs with the cycle baked in as their start values (arm, gains,
disturbances; the player's table is the cycle's reference and push), an SSP 1.0 archive
wiring them (SystemStructure.ssd, the parameter values as .ssv files), a README.md saying
how to run it in libcosim, Ecos and other tools, and two example scripts that do.

Without --run the cycle is the unlearned reference (cycle 1); with --run RUN_DIR it is
cycle K of that finished run (its learned correction and push)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        print(f"error: {self.prog}: {' '.join(message.split())} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def _path(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return Path(text)


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="cycle-runner export", description=DESCRIPTION,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", type=_path, help="scenario YAML file")
    p.add_argument("--out", type=_path, required=True, metavar="DIR", help="folder to write into (created)")
    p.add_argument("--run", type=_path, metavar="RUN_DIR",
                   help="a finished run of the scenario (logs/<scenario>/<run-id>/): export one of its cycles")
    p.add_argument("--cycle", type=int, metavar="K",
                   help="the cycle to export (default: 1 without --run, the last finished one with it)")
    return p


def _last_finished(run_dir: Path) -> int:
    done = [int(p.name[6:8]) for p in run_dir.glob("cycle-[0-9][0-9].state.npz")]
    return max(done) if done else 1


def main(argv: Sequence[str]) -> int:
    from ..fmus import BuildError
    from ..scenario import ScenarioError, load_scenario
    from .bake import ExportError, bake_cycle, build_baked
    from .crosscheck import add_cross_check
    from .readme import readme
    from .scripts import ECOS, LIBCOSIM
    from .ssp import write_ssp
    args = parser().parse_args(list(argv))
    if args.run is None and args.cycle not in (None, 1):
        print(f"error: cycle-runner export: --cycle {args.cycle} needs --run RUN_DIR "
              "(without a run only the unlearned cycle 1 exists)", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario)
        cycle = args.cycle if args.cycle is not None else (_last_finished(args.run) if args.run else 1)
        baked = bake_cycle(scenario, args.run, cycle)
    except (ScenarioError, ExportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        fmus = build_baked(baked)
    except BuildError as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    out: Path = args.out
    if out.exists() and not out.is_dir():
        print(f"error: cycle-runner export: --out {out} is a file, not a folder", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    names = {}
    for kind, built in fmus.items():
        # the delivered FMUs carry their reference results; the archive takes these copies
        fmus[kind] = replace(built, path=add_cross_check(built, out / built.path.name))
        names[kind] = built.path.name
        print(out / built.path.name)
    ssp_name = f"{scenario.name}-cycle{cycle:02d}.ssp"
    h = scenario.cosim.step
    write_ssp(out / ssp_name, f"{scenario.name}-cycle{cycle:02d}", fmus, baked.starts, h, baked.steps * h)
    print(out / ssp_name)
    (out / "README.md").write_text(readme(baked, ssp_name, names))
    (out / "run_libcosim.py").write_text(LIBCOSIM)
    (out / "run_ecos.py").write_text(ECOS)
    print(out / "README.md")
    return 0
