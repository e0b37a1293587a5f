"""The sweep's report: report.md with a table per group (learning method, law, ...) of each
per-run figure's median and 95th percentile, the fraction of runs within the stated
tolerance, a box plot per figure, and the failed runs with their reasons."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .spec import RUN_FIGURES, RunSpec, Sweep


def run_figures(outcome: dict) -> dict[str, float]:
    """The per-run figures (spec.RUN_FIGURES) of a run's cycles; nan where it has none.

    last_percent = 100 e_N / e_1 (e the tool RMS, N the last cycle); worst_closure_gap_mm =
    1e3 max_k gap_k over k = 2..N (cycle 1 alone when N = 1)."""
    cycles = outcome["cycles"]
    nan = math.nan
    if not cycles or outcome["status"] in ("failed", "stopped"):
        return {k: nan for k in RUN_FIGURES}
    first, last = cycles[0], cycles[-1]
    learned = cycles[1:] or cycles
    return {
        "last_percent": 100.0 * last["tool_rms"] / first["tool_rms"] if first["tool_rms"] > 0 else nan,
        "worst_closure_gap_mm": 1e3 * max(c["closure_gap"] for c in learned),
        "last_tool_rms_mm": 1e3 * last["tool_rms"],
        "last_joint_rms_mrad": 1e3 * last["joint_rms"],
        "max_saturation_s": max(c["saturation_time"] for c in cycles),
        "last_torque_variation": last["torque_variation"],
    }


def _label(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def groups(sweep: Sweep, outcomes: dict[str, dict]) -> list[tuple[str, list[tuple[RunSpec, dict]]]]:
    """(group label, [(run, outcome)]) in the order the group's values first appear."""
    out: dict[str, list] = {}
    for run in sweep.runs:
        if run.run_id not in outcomes:
            continue
        key = _label(dict(run.overrides).get(sweep.report.group_by)) if sweep.report.group_by else "all runs"
        out.setdefault(key, []).append((run, outcomes[run.run_id]))
    return list(out.items())


def summary(sweep: Sweep, outcomes: dict[str, dict]) -> list[dict[str, Any]]:
    """Per group: runs, failed, each figure's median and 95th percentile over the finished
    runs, and the fraction of all its runs within the tolerance (every bound met)."""
    rows = []
    tol = sweep.report.tolerance
    for label, members in groups(sweep, outcomes):
        figs = [run_figures(o) for _, o in members]
        row: dict[str, Any] = {"group": label, "runs": len(members),
                               "failed": sum(o["status"] in ("failed", "stopped") for _, o in members)}
        for name in sweep.report.figures:
            x = np.array([f[name] for f in figs], float)
            x = x[np.isfinite(x)]
            row[f"{name} median"] = float(np.median(x)) if x.size else math.nan
            row[f"{name} p95"] = float(np.percentile(x, 95)) if x.size else math.nan
        if tol:
            ok = sum(all(math.isfinite(f[k]) and f[k] <= v for k, v in tol.items()) for f in figs)
            row["within tolerance"] = ok / len(members)
        rows.append(row)
    return rows


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.3g}"
    return str(v)


def box_plots(sweep: Sweep, outcomes: dict[str, dict], out: Path) -> list[Path]:
    """One PNG per report figure: a box per group, the tolerance as a dashed line."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    gs = groups(sweep, outcomes)
    if not gs:
        return paths
    for name in sweep.report.figures:
        data, labels = [], []
        for label, members in gs:
            x = np.array([run_figures(o)[name] for _, o in members], float)
            data.append(x[np.isfinite(x)])
            labels.append(f"{label}\n(n={len(x)})")
        fig, ax = plt.subplots(figsize=(max(4.0, 1.3 * len(gs) + 1.5), 3.6))
        ax.boxplot([d if d.size else [math.nan] for d in data], whis=(5, 95), showfliers=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
        if name in sweep.report.tolerance:
            ax.axhline(sweep.report.tolerance[name], ls="--", color="tab:red", lw=1, label="tolerance")
            ax.legend(fontsize=8)
        ax.set_ylabel(RUN_FIGURES[name], fontsize=8)
        ax.set_title(f"{sweep.name}: {name} ({sweep.report.group_by or 'all runs'}; whiskers 5-95 %)", fontsize=9)
        fig.tight_layout()
        p = out / f"{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def write_report(sweep: Sweep, outcomes: dict[str, dict], out: Path, interrupted: bool = False) -> Path:
    rows = summary(sweep, outcomes)
    figures = box_plots(sweep, outcomes, out)
    n_axes = " x ".join(f"{len(a.points)} ({', '.join(a.fields)})" for a in sweep.axes)
    lines = [f"# Sweep {sweep.name}", "",
             f"Base scenario `{sweep.scenario_path.name}`; {len(sweep.runs)} runs, "
             f"{sweep.combine} of {n_axes}" + (f"; set: {', '.join(f'{k}={v!r}' for k, v in sweep.fixed)}"
                                                 if sweep.fixed else "") + ".",
             f"Runs with a result: {len(outcomes)} of {len(sweep.runs)}"
             + (" (the sweep was interrupted: run it again to finish it)" if interrupted else "") + ".", ""]
    if sweep.report.tolerance:
        lines.append("Within tolerance: " + " and ".join(f"{k} <= {v:g}" for k, v in sweep.report.tolerance.items())
                     + " (a failed or stopped run is not).")
        lines.append("")
    for name in sweep.report.figures:
        lines.append(f"- `{name}`: {RUN_FIGURES[name]}")
    lines.append("")
    if rows:
        head = list(rows[0])
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for r in rows:
            lines.append("| " + " | ".join(_fmt(r[h]) for h in head) + " |")
        lines.append("")
    for p in figures:
        lines.append(f"![{p.stem}]({p.name})")
    failed = [(run, outcomes[run.run_id]) for run in sweep.runs
              if run.run_id in outcomes and outcomes[run.run_id]["status"] in ("failed", "stopped", "lost control")]
    if failed:
        lines += ["", f"## Runs that failed, stopped or lost control ({len(failed)})", ""]
        for run, o in failed[:50]:
            over = ", ".join(f"{k}={_label(v)}" for k, v in run.overrides)
            lines.append(f"- run {run.index} ({over}): {o['status']}: {o['reason']}")
        if len(failed) > 50:
            lines.append(f"- ... and {len(failed) - 50} more (table.csv: status, reason)")
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def summary_lines(sweep: Sweep, outcomes: dict[str, dict]) -> list[str]:
    """The report's table as aligned text, for the terminal."""
    rows = summary(sweep, outcomes)
    if not rows:
        return []
    head = list(rows[0])
    cells = [[_fmt(r[h]) for h in head] for r in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)]
    return ["  ".join(h.rjust(w) for h, w in zip(head, widths))] + \
           ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells]
