"""The run summary: summary.json, summary.csv and summary.png beside the cycle logs."""
from __future__ import annotations

import csv
import json
from dataclasses import fields
from pathlib import Path
from typing import Sequence

import numpy as np

from .metrics import CycleFigures

# Units of CycleFigures' fields as summary.json stores them (SI); summary.json carries this map.
UNITS: dict[str, str] = {
    "cycle": "", "tool_rms": "m", "tool_max": "m", "closure_gap": "m", "closure_to_reference": "m",
    "joint_rms": "rad", "encoder_error_at_tool": "m", "torque_rms": "N m", "torque_variation": "N m",
    "saturation_time": "s", "correction_rms": "rad", "push": "N", "push_estimate": "N",
    "corner_settling_max": "s",
    "completed": "", "corner_settling": "s",
}
# summary.csv: one value per cell, in the units the screen shows, the unit in the column name
# (field, column, scale from the SI value). The per-corner list stays in summary.json, its
# maximum is a column. joint_rms is the motor-side (encoder) error q_m - q_ref.
CSV_FIELDS: tuple[tuple[str, str, float], ...] = (
    ("cycle", "cycle", 1), ("tool_rms", "tool_rms_mm", 1e3), ("tool_max", "tool_max_mm", 1e3),
    ("closure_gap", "closure_gap_mm", 1e3), ("closure_to_reference", "closure_to_reference_mm", 1e3),
    ("joint_rms", "motor_joint_rms_mrad", 1e3), ("encoder_error_at_tool", "motor_error_at_tool_mm", 1e3),
    ("torque_rms", "torque_rms_Nm", 1), ("torque_variation", "torque_variation_Nm", 1),
    ("saturation_time", "saturation_s", 1), ("correction_rms", "correction_rms_mrad", 1e3),
    ("push", "push_N", 1), ("push_estimate", "push_estimate_N", 1), ("corner_settling_max", "corner_settling_max_s", 1), ("completed", "completed", 1),
)
CSV_COLUMNS = tuple(c for _, c, _ in CSV_FIELDS)
assert {f for f, _, _ in CSV_FIELDS} | {"corner_settling"} == {f.name for f in fields(CycleFigures)} == set(UNITS)


def write_summary(run_dir: Path, scenario_name: str, figures: Sequence[CycleFigures],
                  extra: dict, cycle_extra: Sequence[dict] | None = None) -> tuple[Path, Path]:
    """summary.json (figures per cycle, each with its `cycle_extra` entries, plus `extra`)
    and summary.csv (one row per cycle, the figures only)."""
    rows = [f.as_dict() for f in figures]
    json_rows = rows if cycle_extra is None else [r | x for r, x in zip(rows, cycle_extra)]
    json_path, csv_path = run_dir / "summary.json", run_dir / "summary.csv"
    doc = {"scenario": scenario_name, "units": UNITS, "cycles": json_rows, **extra}
    tmp = json_path.with_suffix(".json.part")
    # Strict JSON: a figure that could not be computed (nan) or did not settle (inf) is null.
    tmp.write_text(json.dumps(_finite_or_null(doc), indent=2, default=_jsonable, allow_nan=False))
    tmp.replace(json_path)
    tmp = csv_path.with_suffix(".csv.part")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        w.writerows([_csv_cell(r[name], scale) for name, _, scale in CSV_FIELDS] for r in rows)
    tmp.replace(csv_path)
    return json_path, csv_path


def _csv_cell(value, scale: float):
    if isinstance(value, bool) or scale == 1:
        return value
    return float(value) * scale


def floor_applies(learning: str, compensates_push: bool) -> bool:
    """Whether the push-variation floor (docs/learning.md#push-variation-floor) bounds a run:
    its method learns between cycles (stiffness, ilc, stiffness+ilc, the +ilc methods) and the
    controller does not compensate the push inside the cycle (``compensates_push``: online,
    sensor and their +ilc, on an elastic arm), whose estimate follows each cycle's own push."""
    from .learning import LEARNERS, NoLearning
    return not issubclass(LEARNERS[learning].cls, NoLearning) and not compensates_push


def cycle_table(figures: Sequence[CycleFigures], floor: np.ndarray | None,
                corners: bool) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """The printed per-cycle table: (header, rows of text), every number with its unit in the
    header. The floor column only where it applies (floor not None); the gap to the reference's
    start only where it differs from the closure gap in some row; the controller's push estimate
    F_hat (along the push, mean over its plateau) where it makes one; corner settling with corners."""
    e1 = figures[0].tool_rms
    gap = [f"{f.closure_gap * 1e3:.3f}" for f in figures]
    to_ref = [f"{f.closure_to_reference * 1e3:.3f}" for f in figures]
    cols: list[tuple[str, list[str]]] = [
        ("cycle", [str(f.cycle) for f in figures]),
        ("push N", [f"{f.push:.2f}" for f in figures])]
    if any(f.push_estimate != 0.0 for f in figures):  # the controller's estimate, where it makes one
        cols.append(("F_hat N", [f"{f.push_estimate:.2f}" for f in figures]))
    cols += [("tool RMS mm", [f"{f.tool_rms * 1e3:.3f}" for f in figures]),
             ("% of c1", [f"{100 * f.tool_rms / e1:.1f}" for f in figures])]
    if floor is not None:
        cols.append(("floor %", [f"{100 * x / e1:.1f}" for x in floor]))
    cols += [("tool max mm", [f"{f.tool_max * 1e3:.3f}" for f in figures]), ("gap mm", gap)]
    if gap != to_ref:
        cols.append(("gap to ref mm", to_ref))
    cols += [("motor RMS mrad", [f"{f.joint_rms * 1e3:.3f}" for f in figures]),
             ("motor @tool mm", [f"{f.encoder_error_at_tool * 1e3:.4f}" for f in figures]),
             ("TV tau N m", [f"{f.torque_variation:.1f}" for f in figures]),
             ("sat s", [f"{f.saturation_time:.3f}" for f in figures])]
    if corners:   # time to converge after the slowest corner (motor side, at the tool, 10 um)
        cols.append(("corner s", [f"{f.corner_settling_max:.2f}" for f in figures]))
    header = tuple(h for h, _ in cols)
    return header, [tuple(c[i] for _, c in cols) for i in range(len(figures))]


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



def path_view(points: np.ndarray, gravity=(0.0, 0.0, -9.81)) -> tuple[tuple[int, int], str]:
    """((horizontal axis, vertical axis), name) of the view of a path (M, 3) m: the two base
    axes along which it extends most, named for the arm's plane: a "top view" when the plane
    is horizontal (gravity across it), else a "side view" with the up axis drawn upwards,
    e.g. ((0, 1), "side view (x-y)") for the 2-link arm moving in the vertical x-y plane."""
    extent = np.ptp(np.asarray(points, float), axis=0) if len(points) else np.ones(3)
    a, b = sorted(np.argsort(-extent, kind="stable")[:2].tolist())
    up = int(np.argmax(np.abs(np.asarray(gravity, float))))
    names = "xyz"
    if up in (a, b):
        a, b = (b, a) if up == a else (a, b)
        return (a, b), f"side view ({names[a]}-{names[b]})"
    return (a, b), f"top view ({names[a]}-{names[b]})"


def _spans(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """[(t_start, t_end)] of the runs of True in mask (one per row of t)."""
    if mask is None or not len(mask):
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask, int), [0]])))
    step = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return [(float(t[a]), float(t[b - 1]) + step) for a, b in zip(edges[::2], edges[1::2])]


def _error_axis(ax, series: Sequence[tuple[str, dict]], corners: Sequence[tuple[float, float]] = (),
                title: str = "") -> None:
    """Error against time of each (label, series) on a log axis; the push window shaded, the
    corners marked on the x axis, saturation as red ticks under the curve."""
    unit = series[0][1]["unit"]
    scale, shown = (1e3, "mm") if unit == "m" else (1.0, "rad")
    pushed = series[-1][1].get("pushed")
    for i, (a, b) in enumerate(_spans(pushed, series[-1][1]["t"])):
        ax.axvspan(a, b, color="tab:cyan", alpha=0.12, lw=0, label="push" if i == 0 else None)
    for i, (a, b) in enumerate(corners):
        ax.axvspan(a, b, ymin=0, ymax=0.04, color="0.35", lw=0, label="corner" if i == 0 else None)
    sat_label = True
    for label, s in series:
        y = np.where(s["error"] > 0, s["error"] * scale, np.nan)
        (line,) = ax.plot(s["t"], y, lw=1, label=label)
        sat = s.get("saturated")
        if sat is not None and np.any(sat):
            top_y = np.nanmax(y) if np.isfinite(y).any() else 1.0
            ax.plot(s["t"][sat], np.full(int(np.sum(sat)), top_y * 2e-4),
                    "|", color="tab:red", ms=8, label="saturated" if sat_label else None)
            sat_label = False
    ax.set_yscale("log")
    # The error starts at ~0 (the arm starts on the reference): four decades below the peak
    # are shown, not the rounding noise of the first steps.
    top = max((float(np.nanmax(s["error"])) for _, s in series if np.isfinite(s["error"]).any()), default=0.0)
    if top > 0:
        ax.set_ylim(bottom=top * scale * 1e-4, top=top * scale * 2)
    ax.set_xlabel("time into the cycle (s)")
    ax.set_ylabel(f"error ({shown})")
    ax.set_title(title or ("tool error |x - x_ref|" if unit == "m" else "joint error |q - q_d|"))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)


def plot_summary(path: Path, figures: Sequence[CycleFigures], reference: np.ndarray,
                 first_path: np.ndarray, last_path: np.ndarray, title: str,
                 floor: np.ndarray | None = None, first_series: dict | None = None,
                 last_series: dict | None = None, corners: Sequence[tuple[float, float]] = (),
                 closed: bool = True, gravity=(0.0, 0.0, -9.81)) -> Path:
    """summary.png: the error against time of the first and last cycle (top); below, the tool
    RMS error per cycle (with the push-variation floor where it applies) and the closure gap
    per cycle (closed curves) and, where the controller estimates the push, the push and its estimate F_hat
    per cycle (N), all only for runs of several cycles, and the traced tool path
    of the first and last cycle over the reference, in the view of the plane the path spans (mm).

    first_series / last_series: dicts t (s), error (m, or rad with unit "rad"), unit,
    saturated and pushed (bool per row); corners: (start, end) s."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    cycles = [f.cycle for f in figures]
    several = len(figures) > 1
    per_cycle = (["rms"] + (["gap"] if closed else [])) if several else []
    estimated = several and any(f.push_estimate != 0.0 for f in figures)
    lower = per_cycle + (["push"] if estimated else []) + ["path"]
    fig = plt.figure(figsize=(15 + 3 * (len(lower) > 3), 8.5))
    grid = fig.add_gridspec(2, len(lower), height_ratios=(1, 1.15))
    series = []
    if first_series is not None:
        series.append((f"cycle {cycles[0]}", first_series))
    if several and last_series is not None:
        series.append((f"cycle {cycles[-1]}", last_series))
    if series:
        _error_axis(fig.add_subplot(grid[0, :]), series, corners if closed else ())
    for k, kind in enumerate(lower):
        ax = fig.add_subplot(grid[1, k])
        if kind == "rms":
            ax.plot(cycles, [f.tool_rms * 1e3 for f in figures], "o-", label="tool RMS error")
            ax.plot(cycles, [f.tool_max * 1e3 for f in figures], "s--", alpha=0.6, label="tool max error")
            if floor is not None:
                ax.plot(cycles[1:], np.asarray(floor)[1:] * 1e3, "k:", label="push-variation floor")
            ax.set_ylabel("error (mm)")
            ax.set_yscale("log")
            ax.set_title("tool error per cycle")
        elif kind == "gap":
            gap = [f.closure_gap * 1e3 for f in figures]
            to_ref = [f.closure_to_reference * 1e3 for f in figures]
            ax.plot(cycles, gap, "o-", label="|x(T) - x(0)|")
            if not np.allclose(gap, to_ref, rtol=1e-3, atol=1e-6):
                ax.plot(cycles, to_ref, "s--", label="|x(T) - x_ref(0)|")
            ax.set_ylabel("closure gap (mm)")
            ax.set_yscale("log")
            ax.set_title("closure gap per cycle (T: the curve's end)")
        elif kind == "push":  # the controller's push estimate F_hat beside the push
            ax.plot(cycles, [f.push for f in figures], "o-", label="push")
            ax.plot(cycles, [f.push_estimate for f in figures], "s--",
                    label="F_hat along the push (plateau mean)")
            ax.set_ylabel("force (N)")
            ax.set_title("push and the controller's estimate")
        else:
            (a, b), view = path_view(reference, gravity)
            names = "xyz"
            ax.plot(reference[:, a] * 1e3, reference[:, b] * 1e3, "-", color="tab:green", lw=6,
                    alpha=0.35, solid_capstyle="round", label="reference", zorder=1)
            ax.plot(first_path[:, a] * 1e3, first_path[:, b] * 1e3, "-", color="tab:blue", lw=1,
                    label=f"cycle {cycles[0]}", zorder=2)
            if several:
                ax.plot(last_path[:, a] * 1e3, last_path[:, b] * 1e3, "-", color="tab:orange", lw=1,
                        label=f"cycle {cycles[-1]}", zorder=3)
            ax.set_xlabel(f"{names[a]} (mm)")
            ax.set_ylabel(f"{names[b]} (mm)")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"tool path, {view}")
        if kind in ("rms", "gap", "push"):
            ax.set_xlabel("cycle")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.grid(True, which="both", alpha=0.3)
        else:
            ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    if not several:
        f = figures[0]
        if first_series is not None and first_series["unit"] == "rad":
            title += f" -- one cycle: joint RMS {f.joint_rms:.3e} rad"
        else:
            title += (f" -- one cycle: tool RMS {f.tool_rms * 1e3:.3f} mm"
                      + (f", closure gap {f.closure_gap * 1e3:.3f} mm" if closed else ""))
    fig.suptitle(title)
    # Fixed margins, room for the top plot's legend on its right and the log axes' labels:
    # tight_layout measured every label for 0.5 s, a third of the figure's time.
    fig.subplots_adjust(left=0.055, right=0.935, bottom=0.075, top=0.9, hspace=0.32, wspace=0.45)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt
    tmp = path.with_name(path.name + ".part")
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    tmp.replace(path)
    return path


def write_comparison_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[str]]) -> Path:
    """comparison.csv of a --law all run: the printed comparison table, one row per law."""
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([h.replace(" ", "_") for h in header])
        w.writerows(rows)
    tmp.replace(path)
    return path


def plot_comparison(path: Path, laws: Sequence[tuple[str, dict | None]], title: str) -> Path:
    """comparison.png of a --law all run: every law's error against time in its last cycle
    (series as for plot_summary)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(12, 5))
    got = [(law, s) for law, s in laws if s is not None]
    if got:
        _error_axis(ax, got, title="error against time, every law")
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)
