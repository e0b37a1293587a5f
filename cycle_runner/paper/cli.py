"""cycle-runner paper [--out DIR] [--quick]: every law on every case of the paper, and a
report folder (report.md, figures/, runs/<case>/<law>/summary.json, timing.md,
timings.json, claims.json)."""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from ..laws import LAW_NAMES
from ..scenario import ScenarioError
from . import figures as fig
from .cases import CASES, SCENARIO_DIR, load_case
from .claims import Evidence, verdicts
from .report import write_report, write_timing
from .runs import STEADY_FROM, run_case
from .sweep import BETAS, OMEGA0S, QUICK_BETAS, QUICK_OMEGA0S, sweep
from .timing import measure

FIGURE_NAMES = {"two_link": "fig02-04_two_link", "case1_joint2": "fig06-07_case1_joint2",
                "case1_tool": "fig06-07_case1_tool", "case1_impedance": "fig06-07_case1_impedance",
                "case2": "fig08-09_case2",
                "case3": "fig10-11_case3", "table3": "table3_gains"}
# FASTSMC without its fuzzy layer: consequents held at (almost) 0, no adaptation.
QUICK_STEADY_FROM = 2.0
NO_FUZZY = {"fuzzy_psi_max": 1e-12, "fuzzy_delta": 0.0}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cycle-runner paper",
        description="Run every control law on every case of the source paper (scenarios/paper/: the "
                    "2-link case, cases 1-3, Fig 13(a, b), Table 3's gains), sweep the gains it does not "
                    "give, measure the cost of a control step inside the controller FMU, and write a "
                    "report folder: report.md (a table per case, the figures, Table 2, a verdict for "
                    "every claim, the assumptions), figures/, runs/<case>/<law>/summary.json, timing.md.",
        epilog="The full run takes some minutes (Fig 13 is 10 cycles a law); --quick runs short horizons "
               "(about a minute) with the same structure. Same input, same report.md.")
    p.add_argument("--out", type=Path, default=Path("paper-report"),
                   help="report folder (default: paper-report); its runs/ and figures/ are replaced")
    p.add_argument("--quick", action="store_true",
                   help="short horizons: 1/8 of each curve's time, 4 s of the 2-link case, at most 2 "
                        "cycles, 3 sweep points a gain, no instruction counts, timing runs once")
    p.add_argument("--scenarios", type=Path, default=SCENARIO_DIR,
                   help=f"folder of the case scenarios (default: {SCENARIO_DIR})")
    return p


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    out: Path = args.out
    if out.exists() and not out.is_dir():
        print(f"error: --out {out}: exists and is not a folder", file=sys.stderr)
        return 2
    if not (args.scenarios / CASES[0].file).is_file():
        print(f"error: --scenarios {args.scenarios}: no {CASES[0].file} there", file=sys.stderr)
        return 2
    try:
        scenarios = {c.key: load_case(c, args.scenarios, short=args.quick) for c in CASES}
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for sub in ("runs", "figures"):
        shutil.rmtree(out / sub, ignore_errors=True)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    laws = LAW_NAMES
    # The 2-link figures "after 5 s" leave out the start transient; --quick's 4 s horizon
    # has them from 2 s.
    steady = QUICK_STEADY_FROM if args.quick else STEADY_FROM
    t_start = time.perf_counter()
    total = len(CASES) * len(laws)
    ev = Evidence(runs={}, laws=laws)
    k = 0
    for c in CASES:
        for law in laws:
            k += 1
            print(f"[{k}/{total}] {c.key} {law} ...", end="", file=sys.stderr, flush=True)
            r = run_case(c.key, scenarios[c.key], law, out / "runs" / c.key / law,
                         progress=lambda m: print(f" {m}", end="", file=sys.stderr, flush=True),
                         steady_from=steady)
            ev.runs[(c.key, law)] = r
            state = "ok" if r.error is None and not r.flags else ("stopped" if r.error else "lost control")
            print(f" {state} ({r.wall_time:.1f} s)", file=sys.stderr, flush=True)
    print("FASTSMC without its fuzzy layer (2-link) ...", file=sys.stderr, flush=True)
    ev.no_fuzzy = run_case("two_link", scenarios["two_link"], "fastsmc",
                           out / "runs" / "two_link" / "fastsmc_no_fuzzy", gains=NO_FUZZY,
                           steady_from=steady)
    two = scenarios["two_link"]
    for law, gain, values in (("fastsmc", "beta", QUICK_BETAS if args.quick else BETAS),
                              ("stsmc", "stsmc_omega0", QUICK_OMEGA0S if args.quick else OMEGA0S)):
        ev.sweeps[f"{law}_{gain.replace('stsmc_', '')}"] = sweep(
            two, law, gain, values, out / "runs",
            progress=lambda m: print(m, file=sys.stderr, flush=True), steady_from=steady)
    print("Table 2: instructions and times per control step ...", file=sys.stderr, flush=True)
    timing = measure(two, laws, args.quick)
    ev.instructions = timing["instructions"]
    results = verdicts(ev)

    print("figures ...", file=sys.stderr, flush=True)
    figs: dict[str, list[str]] = {}
    for c in CASES:
        runs = [ev.runs[(c.key, law)] for law in laws if len(ev.runs[(c.key, law)].t)]
        if not runs:
            continue
        if c.key in ("fig13a", "fig13b"):
            r = ev.runs[(c.key, "fastsmc")]
            if r.tools:
                name = f"{c.key}_closed_curves.png"
                fig.closed_curves(out / "figures" / name, r, f"{c.title} (FASTSMC, every cycle)")
                figs[c.key] = [name]
            continue
        base = FIGURE_NAMES[c.key]
        fig.joint_tracking(out / "figures" / f"{base}_joints.png", runs, f"{c.title}: joints, every law")
        figs[c.key] = [f"{base}_joints.png"]
        if not c.joint_space:
            fig.tool_tracking(out / "figures" / f"{base}_tool.png", runs, f"{c.title}: tool, every law")
            figs[c.key].append(f"{base}_tool.png")
    refs = {law: ev.runs[("two_link", law)].joint.settling_time for law in ("smc", "stsmc", "fastsmc")
            if ev.runs[("two_link", law)].joint is not None}
    fig.sensitivity(out / "figures" / "sensitivity.png", list(ev.sweeps.values()), refs)
    figs["sensitivity"] = ["sensitivity.png"]

    command = "cycle-runner paper" + (" --quick" if args.quick else "")
    report = write_report(out, CASES, scenarios, laws, ev, results, timing, figs, args.quick, command)
    write_timing(out, laws, timing)
    (out / "claims.json").write_text(json.dumps(
        [{"key": c.key, "where": c.where, "claim": c.text, "rule": c.rule, "verdict": v.status,
          "number": v.number} for c, v in results], indent=2) + "\n")
    (out / "timings.json").write_text(json.dumps(
        {"step_us": timing["step_us"], "run_s": timing["run_s"], "repeats": timing["repeats"],
         "wall_s": time.perf_counter() - t_start,
         "runs_s": {f"{c}/{l}": r.wall_time for (c, l), r in ev.runs.items()}}, indent=2) + "\n")
    counts = {s: sum(v.status == s for _, v in results) for s in ("holds", "does not hold", "not reproducible")}
    print(f"{report}: {len(results)} claims, {counts['holds']} hold, {counts['does not hold']} do not, "
          f"{counts['not reproducible']} not reproducible ({time.perf_counter() - t_start:.0f} s)")
    return 0
