"""report.md: the key table, the verdicts, a table per case, Table 2, the sensitivity sweep
and the project's assumptions. Pure text from the runs: the same runs give the same file
(wall times go to timing.md)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Optional, Sequence

from ..laws import LAWS, SHARED_GAINS
from ..scenario import Scenario
from .cases import Case
from .claims import Claim, Evidence, Verdict
from .runs import Run
from .sweep import Sweep

# The columns of a case table: (header, how a Run gives the value). Units in the headers.
def num(x: Optional[float]) -> str:
    """A figure in a table: 4 significant digits; n/a for no value, never for a settling
    time that is not reached."""
    if x is None or x != x:
        return "n/a"
    if math.isinf(x):
        return "never"
    return f"{x:.4g}"


def _corners(r: Run) -> str:
    if r.last is None or not r.last.corner_settling:
        return "-"
    return " / ".join(num(x) for x in r.last.corner_settling)


def _status(r: Run) -> str:
    if r.error is not None:
        return "stopped: " + r.error.replace("|", "/")[:90]
    if r.flags:
        return "lost control: " + "; ".join(r.flags).replace("|", "/")[:90]
    return "ok"


COLUMNS = (
    ("tool RMS (mm)", lambda r: r.last.tool_rms * 1e3 if r.last else None),
    ("tool max (mm)", lambda r: r.last.tool_max * 1e3 if r.last else None),
    ("joint RMS (rad)", lambda r: r.joint.rms_error if r.joint else None),
    ("joint max (rad)", lambda r: r.joint.max_error if r.joint else None),
    ("settling (s)", lambda r: r.joint.settling_time if r.joint else None),
    ("torque TV (N m)", lambda r: r.last.torque_variation if r.last else None),
    ("effort (N^2 m^2 s)", lambda r: r.effort),
    ("saturated (s)", lambda r: r.last.saturation_time if r.last else None),
)


def case_table(case: Case, runs: Sequence[Run]) -> list[str]:
    closed = not case.joint_space
    head = ["law", *(c[0] for c in COLUMNS)]
    if closed:
        head += ["closure gap (mm)", "re-converge per turn (s)"]
    head += ["cycles", "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in runs:
        cells = [r.law, *(num(f(r)) for _, f in COLUMNS)]
        if closed:
            cells += [num(r.last.closure_gap * 1e3) if r.last else "n/a", _corners(r)]
        cells += [str(len(r.cycles)), _status(r)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def key_table(cases: Sequence[Case], laws: Sequence[str], ev: Evidence) -> list[str]:
    """Laws x cases: the tool RMS error of the last cycle (mm); the 2-link case's joint RMS (rad)."""
    head = ["law", *(c.key for c in cases)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for law in laws:
        cells = [law]
        for c in cases:
            r = ev.run(c.key, law)
            if r is None or r.last is None:
                cells.append("n/a")
            elif r.error is not None:
                cells.append("stopped")
            elif c.joint_space:
                cells.append(num(r.joint.rms_error if r.joint else None) + " rad")
            else:
                cells.append(num(r.last.tool_rms * 1e3) + (" (lost)" if r.flags else ""))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def verdict_table(verdicts: Sequence[tuple[Claim, Verdict]]) -> list[str]:
    lines = ["| # | where | claim | verdict | deciding number | rule |", "|---|---|---|---|---|---|"]
    for c, v in verdicts:
        lines.append(f"| {c.key} | {c.where} | {c.text} | **{v.status}** | {v.number} | {c.rule} |")
    return lines


def table2(laws: Sequence[str], timing: dict) -> list[str]:
    ins = timing.get("instructions")
    lines = ["| law | instructions per control step (in fmi2DoStep) | relative to SMC |", "|---|---|---|"]
    for law in laws:
        if ins is None:
            lines.append(f"| {law} | {timing.get('why_not', 'not measured')} | - |")
        else:
            lines.append(f"| {law} | {ins[law]:.0f} | {ins[law] / ins['smc']:.2f} |")
    return lines


def sweep_table(sw: Sweep) -> list[str]:
    lines = [f"| {sw.gain} | settling (s) | RMS after 5 s (rad) | max error (rad) | torque TV after 5 s (N m/s) |",
             "|---|---|---|---|---|"]
    for v, r in zip(sw.values, sw.runs):
        j = r.joint
        if j is None or r.error is not None:
            lines.append(f"| {v:g} | stopped | n/a | n/a | n/a |")
        else:
            lines.append(f"| {v:g} | {num(j.settling_time)} | {num(j.steady_rms_error)} | {num(j.max_error)} | "
                         f"{num(j.steady_torque_variation)} |")
    return lines


ASSUMPTIONS = (
    ("beta (eq. 10)", "5 1/s (= lambda)", "not in Table 3; swept below"),
    ("mu (eq. 17)", "0.2", "inside 0 < mu < 1/beta0 = 0.503"),
    ("eps (eq. 17)", "3 (2-link), 450 (4-DOF tuned)", "\"not too large\"; the floor of L"),
    ("psi (eq. 10)", "1 on every joint", "a constant diagonal matrix, no value given"),
    ("eps_phi (arctangent width)", "3e-4 (2-link), 3e-3 (4-DOF tuned)", "no value given"),
    ("fuzzy input scales", "60 (sigma), 6 (sigma')", "no value given"),
    ("delta (eq. 29)", "500", "no value given"),
    ("fuzzy consequent bound", "10", "a projection the paper does not have"),
    ("L bounds, r bound", "L in [0.05, 50] (4-DOF tuned: 2000), r <= 500", "keep the explicit update stable"),
    ("STSMC omega0", "40 (2-link), 600 (4-DOF tuned); Table 3's 4 in table3 and the sweep",
     "read as a bound on the disturbance's rate"),
    ("SMC k, phi", "8, 0.005 (2-link); 200, 0.4 with lambda 150 (4-DOF)", "its ref. [30] gives none"),
    ("MPC weights and horizon", "1e4, 1e2, 1, N = 1000 (2-link); 1e7, 1e3, 1 (4-DOF)", "a joint-space LQ MPC"),
    ("the 2-link arm", "1 kg, 1 m uniform rods, vertical, rigid, no friction, start q = [0.5, 0.5] rad",
     "the paper gives no arm"),
    ("joint stiffness", "300, 420, 300, 300 N m/rad", "no datasheet gives it"),
    ("inertias, centres of mass, link 4 mass", "uniform boxes; 0.10 kg", "Table 3 gives masses 1-3 only"),
    ("motor inertias, friction", "0.02-0.03 kg m^2; 0.05 v + 0.05 tanh(v / 0.01) N m", "assumption"),
    ("the force's shape", "20 N + U(-2, 2) N per cycle, direction (-0.6, -0.8, 0), on 3.0-3.4 s, off 5.6-6.0 s "
     "(Fig 13 and table3: 4.8-5.2 s, 8.2-8.6 s), quintic ramps", "the paper gives 20 +/- 2 N only"),
    ("where the force acts", "mid-link 2 (\"at the second joint\": on this arm joint 2's axis meets the base axis, "
     "where a force gives no torque), or the tool", "the paper's Simscape model is not published"),
    ("torque error", "0.2 sat(tau) sin(2 pi t / 2 s) (4-DOF), 0.2 sat(tau) sin^2 pulse of 0.5 s every 2 s (2-link)",
     "\"periodic 20 %\""),
    ("the curves", "case 1: ellipse 140 x 120 mm; cases 2-3: 50 x 40 mm rectangle, 4 mm corners; Fig 13: "
     "ellipse 100 x 80 mm; 8 s each", "no size given"),
    ("Fig 13(b)'s links", "links 2 and 3 at 0.20 m (Table 3: 0.15 m)", "the paper gives no second set"),
    ("contact impedance (eq. 6)", "K_h 1000 N/m, D_h 20 N s/m, no mass term, in case1_impedance",
     "the paper gives eq. 6 without values; a relaxed human arm"),
    ("task-space MPC (eqs. 35-36)", "K/M 3000 1/s^2, D/M 85 1/s (the joint MPC's loop; 2-link 100, 20), horizon "
     "d = 5 steps, F_e = 0 in the prediction, the tool point the last frame's origin",
     "the paper gives no values and no force measurement"),
    ("learning in case 3 and Fig 13", "the stiffness model (eq. 34) between cycles, no tool sensor",
     "the paper's compensation before the next iteration"),
)


def assumptions_table() -> list[str]:
    lines = ["| parameter | value here | why |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in ASSUMPTIONS]
    return lines


def write_report(out: Path, cases: Sequence[Case], scenarios: dict[str, Scenario], laws: Sequence[str],
                 ev: Evidence, verdicts: Sequence[tuple[Claim, Verdict]], timing: dict,
                 figures: dict[str, list[str]], quick: bool, command: str) -> Path:
    counts = {s: sum(v.status == s for _, v in verdicts) for s in ("holds", "does not hold", "not reproducible")}
    L: list[str] = [
        "# The source paper's study, run on this implementation",
        "",
        f"Made by `{command}`" + (" (--quick: short horizons, at most 2 cycles, the 2-link figures \"after 5 s\" taken "
                                   "after 2 s; the numbers are not the paper's cases' but have their "
                                   "structure)." if quick else "."),
        "Every law of `cycle_runner/laws.py` on every case of `scenarios/paper/`, in process, no logs; "
        "each run's figures are in `runs/<case>/<law>/summary.json`. A table shows the last cycle of a run.",
        "Wall times are in [timing.md](timing.md) (they differ from run to run; this file does not).",
        "",
        f"Verdicts: {counts['holds']} hold, {counts['does not hold']} do not hold, "
        f"{counts['not reproducible']} are not reproducible, of {len(verdicts)} claims.",
        "",
        "## Key table: laws x cases",
        "",
        "Tool RMS error of the last cycle, mm (the 2-link case: joint RMS error, rad).",
        "",
        *key_table(cases, laws, ev),
        "",
        "## The claims",
        "",
        *verdict_table(verdicts),
        "",
        "## The cases",
        "",
    ]
    for c in cases:
        s = scenarios[c.key]
        runs = [ev.run(c.key, law) for law in laws if ev.run(c.key, law) is not None]
        L += [f"### {c.key}: {c.title}", "",
              f"`scenarios/paper/{c.file}` ({c.paper_figures}); {s.cycle.iterations} cycle(s) of "
              f"{s.period:g} s, learning {s.cycle.learning}, {s.uncertainty.inertial:.0%} inertial "
              f"uncertainty, {s.disturbances.torque_error.amplitude:.0%} {s.disturbances.torque_error.shape} "
              f"torque error" + (", push on link %d" % s.disturbances.contact.link if s.disturbances.contact else ", no push")
              + ".", "", *case_table(c, runs), ""]
        for f in figures.get(c.key, []):
            L += [f"![{f}](figures/{f})", ""]
    L += ["## Table 2: cost of a control step, inside the controller FMU", "",
          "The paper's Table 2 gives MATLAB seconds for a whole run (SMC 2.230, STSMC 2.520, FASTSMC 7.372: "
          "FASTSMC / SMC = 3.31). Here callgrind counts the instructions of the controller FMU's fmi2DoStep "
          "(2-link case, inputs held at its start state); times per step and the whole run's mean of "
          f"{timing.get('repeats', 1)} are in [timing.md](timing.md).", "", *table2(laws, timing), ""]
    L += ["## Sensitivity where the paper is silent", "",
          "FASTSMC's beta (eq. 10) and STSMC's omega0 (Table 3: 4) on the 2-link case, the other gains at the "
          "case's values; the lines are the other laws' settling times at their scenario gains.", ""]
    for sw in ev.sweeps.values():
        L += [f"**{sw.law.upper()}, {sw.gain}**", "", *sweep_table(sw), ""]
    if "sensitivity" in figures:
        L += [f"![sensitivity](figures/{figures['sensitivity'][0]})", ""]
    L += ["## The project's assumptions", "",
          "What the paper does not publish, and the values these runs use (the full list with sources: "
          "docs/defaults.md).", "", *assumptions_table(), ""]
    path = Path(out) / "report.md"
    path.write_text("\n".join(L))
    return path


def write_timing(out: Path, laws: Sequence[str], timing: dict) -> Path:
    lines = ["# Wall times (differ from run to run)", "",
             f"ctypes call floor: {timing['step_us'].get('ctypes_floor', float('nan')):.2f} us.", "",
             "| law | us per controller fmi2DoStep (Python loop) | "
             f"whole 2-link run, mean of {timing['repeats']} (s) |", "|---|---|---|"]
    for law in laws:
        lines.append(f"| {law} | {timing['step_us'][law]:.2f} | {timing['run_s'][law]:.3f} |")
    path = Path(out) / "timing.md"
    path.write_text("\n".join(lines) + "\n")
    return path
