"""The run summary: summary.json, summary.csv and summary.png beside the cycle logs."""
from __future__ import annotations

import csv
import json
from dataclasses import fields
from pathlib import Path
from typing import Sequence

import numpy as np

from .metrics import CycleFigures

# One value per cell: the per-corner list stays in summary.json, its maximum is a column.
CSV_COLUMNS = tuple(f.name for f in fields(CycleFigures) if f.name != "corner_settling")


def write_summary(run_dir: Path, scenario_name: str, figures: Sequence[CycleFigures],
                  extra: dict, cycle_extra: Sequence[dict] | None = None) -> tuple[Path, Path]:
    """summary.json (figures per cycle, each with its `cycle_extra` entries, plus `extra`)
    and summary.csv (one row per cycle, the figures only)."""
    rows = [f.as_dict() for f in figures]
    json_rows = rows if cycle_extra is None else [r | x for r, x in zip(rows, cycle_extra)]
    json_path, csv_path = run_dir / "summary.json", run_dir / "summary.csv"
    doc = {"scenario": scenario_name, "cycles": json_rows, **extra}
    tmp = json_path.with_suffix(".json.part")
    # Strict JSON: a figure that could not be computed (nan) or did not settle (inf) is null.
    tmp.write_text(json.dumps(_finite_or_null(doc), indent=2, default=_jsonable, allow_nan=False))
    tmp.replace(json_path)
    tmp = csv_path.with_suffix(".csv.part")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(csv_path)
    return json_path, csv_path


def _finite_or_null(x):
    if isinstance(x, dict):
        return {k: _finite_or_null(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_or_null(v) for v in x]
    if isinstance(x, (float, np.floating)) and not np.isfinite(x):
        return None
    return x


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(type(x).__name__)


def plot_summary(path: Path, figures: Sequence[CycleFigures], reference: np.ndarray,
                 first_path: np.ndarray, last_path: np.ndarray, title: str,
                 floor: np.ndarray | None = None) -> Path:
    """Tool RMS error (with the push-variation floor) and closure gap per cycle, the traced
    tool path of the first and last cycle over the reference (top view, mm) and, with a
    push, the push and the controller's estimate F_hat per cycle (N)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cycles = [f.cycle for f in figures]
    pushed = any(f.push > 0 for f in figures)
    fig, axes = plt.subplots(1, 4 if pushed else 3, figsize=(20 if pushed else 15, 4.5))
    ax = axes[0]
    ax.plot(cycles, [f.tool_rms * 1e3 for f in figures], "o-", label="tool RMS error")
    ax.plot(cycles, [f.tool_max * 1e3 for f in figures], "s--", alpha=0.6, label="tool max error")
    if floor is not None and len(cycles) > 1:
        ax.plot(cycles[1:], np.asarray(floor)[1:] * 1e3, "k:", label="push-variation floor")
    ax.set_xlabel("cycle")
    ax.set_ylabel("mm")
    ax.set_yscale("log")
    ax.set_title("tool error per cycle")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax = axes[1]
    ax.plot(cycles, [f.closure_gap * 1e3 for f in figures], "o-", label="|x(T) - x(0)|")
    ax.plot(cycles, [f.closure_to_reference * 1e3 for f in figures], "s--", label="|x(T) - x_ref(0)|")
    ax.set_xlabel("cycle")
    ax.set_ylabel("mm")
    ax.set_yscale("log")
    ax.set_title("closure gap per cycle")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax = axes[2]
    ax.plot(reference[:, 0] * 1e3, reference[:, 1] * 1e3, "k-", lw=1, label="reference")
    ax.plot(first_path[:, 0] * 1e3, first_path[:, 1] * 1e3, "-", lw=1, label=f"cycle {cycles[0]}")
    ax.plot(last_path[:, 0] * 1e3, last_path[:, 1] * 1e3, "-", lw=1, label=f"cycle {cycles[-1]}")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("tool path, top view")
    ax.grid(True, alpha=0.3)
    ax.legend()
    if pushed:  # the controller's push estimate F_hat beside the push
        ax = axes[3]
        ax.plot(cycles, [f.push for f in figures], "o-", label="push")
        ax.plot(cycles, [f.push_estimate for f in figures], "s--", label="F_hat along the push (plateau mean)")
        ax.set_xlabel("cycle")
        ax.set_ylabel("N")
        ax.set_title("push and the controller's estimate")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    tmp = path.with_name(path.name + ".part")
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    tmp.replace(path)
    return path
