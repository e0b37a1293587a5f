"""The run-level log (run.mcap) and the run summary's table, CSV and figures, in process on
small synthetic records (the end-to-end run is in test_cli.py and test_foxglove_view.py)."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

from cycle_runner.metrics import CycleFigures
from cycle_runner.record import CycleRecord
from cycle_runner.run_log import (FIGURES_TOPIC, RUN_LOG_NAME, RunLog, cycle_topics, figures_message,
                                  series_rows)
from cycle_runner.mcap_file import read_messages, read_topic_counts
from cycle_runner.summary import (CSV_COLUMNS, UNITS, cycle_table, path_view, plot_comparison,
                                  plot_summary, write_comparison_csv, write_summary)

ORIGIN = 1_767_225_600_000_000_000
ROWS = 2001      # 2 s at 1 ms


def record(cycle: int, ndof: int = 2, f_hat: bool = False) -> CycleRecord:
    """A cycle whose tool error is (3 / cycle) mm along x, pushed from 0.5 s to 1.5 s."""
    rec = CycleRecord.allocate(ROWS, ndof)
    rec.rows = ROWS
    rec.t[:] = np.arange(ROWS) * 1e-3
    angle = 2 * np.pi * rec.t / 2.0
    rec.tool_ref[:] = np.column_stack([0.2 + 0.05 * np.cos(angle), 0.04 * np.sin(angle), np.full(ROWS, 0.12)])
    rec.tool[:] = rec.tool_ref + np.array([3e-3 / cycle, 0.0, 0.0])
    rec.q[:] = 1e-4 / cycle
    rec.F_contact[(rec.t >= 0.5) & (rec.t < 1.5)] = (-12.0, -16.0, 0.0)
    if f_hat:
        rec.F_hat = rec.F_contact * 0.9          # the learner's estimate, where a record has one
    return rec


def figures(cycle: int, gap_to_ref: float | None = None) -> CycleFigures:
    rms = 3e-3 / cycle
    return CycleFigures(cycle=cycle, tool_rms=rms, tool_max=1.5 * rms, closure_gap=rms,
                        closure_to_reference=rms if gap_to_ref is None else gap_to_ref,
                        joint_rms=1e-4 / cycle, encoder_error_at_tool=1e-5, torque_rms=1.0,
                        torque_variation=50.0, saturation_time=0.0, correction_rms=0.0, push=20.0 + cycle,
                        corner_settling_max=0.0)


def _log(tmp_path: Path, cycles, closed=True, f_hat=False) -> RunLog:
    tmp_path.mkdir(parents=True, exist_ok=True)
    log = RunLog(tmp_path, ORIGIN, closed, 2, {"run": {"scenario": "test"}})
    for k in cycles:
        f = figures(k)
        log.add_cycle(record(k, f_hat=f_hat), k, figures_message(
            ORIGIN, k, f.tool_rms, f.tool_max, 3e-3, f.closure_gap if closed else None, f.push,
            1e-4 if k > 1 else 3e-3, f.joint_rms, 0.0))
        log.write()
    return log


def test_run_log_holds_every_cycle_on_its_own_topics_from_one_origin(tmp_path):
    log = _log(tmp_path, range(1, 4))
    counts = read_topic_counts(log.path)
    # 100 Hz over 2 s: 201 samples a topic and cycle; one figures message per cycle
    assert counts == {FIGURES_TOPIC: 3, **{t: 201 for k in range(1, 4) for t, _ in cycle_topics(k, True)}}
    err = {k: [(lt, m) for _, _, lt, m in read_messages(log.path, [f"/cycle_{k:02d}/tool/error"])]
           for k in (1, 3)}
    assert [lt for lt, _ in err[1]] == [lt for lt, _ in err[3]]          # the same times ...
    assert err[1][0][0] == ORIGIN and err[1][-1][0] == ORIGIN + 2_000_000_000   # ... into the cycle
    assert err[1][5][1]["norm_mm"] == pytest.approx(3.0) and err[3][5][1]["norm_mm"] == pytest.approx(1.0)
    joint = [m for *_, m in read_messages(log.path, ["/cycle_02/joint/error"])]
    assert joint[0]["error_mrad"] == {"j1": pytest.approx(0.05), "j2": pytest.approx(0.05)}
    closure = [m for *_, m in read_messages(log.path, ["/cycle_01/closure"])]
    assert closure[0]["to_start_mm"] == 0 and closure[0]["to_reference_start_mm"] == pytest.approx(3.0)
    figs = [m for *_, m in read_messages(log.path, [FIGURES_TOPIC])]
    assert [f["cycle"] for f in figs] == [1, 2, 3]
    assert [f["tool_rms_mm"] for f in figs] == pytest.approx([3.0, 1.5, 1.0])
    assert figs[1]["percent_of_cycle_1"] == pytest.approx(50.0) and figs[1]["floor_mm"] == pytest.approx(0.1)
    # no estimate in the record (F_hat all zero: the observer off): no F_hat in the message
    force = [m for *_, m in read_messages(log.path, ["/cycle_01/contact/force"])]
    assert "F_hat" not in force[100] and force[100]["norm"] == pytest.approx(20.0)


def test_run_log_carries_f_hat_where_the_record_has_it_and_no_closure_on_an_open_path(tmp_path):
    log = _log(tmp_path, [1], closed=False, f_hat=True)
    counts = read_topic_counts(log.path)
    assert "/cycle_01/closure" not in counts and counts["/cycle_01/tool/error"] == 201
    force = [m for *_, m in read_messages(log.path, ["/cycle_01/contact/force"])]
    assert force[100]["F_hat_norm"] == pytest.approx(18.0) and force[100]["F_hat"]["y"] == pytest.approx(-14.4)
    (fig,) = [m for *_, m in read_messages(log.path, [FIGURES_TOPIC])]
    assert "closure_gap_mm" not in fig


def test_run_log_is_whole_after_each_cycle_and_a_resumed_run_rewrites_it_the_same(tmp_path):
    whole = _log(tmp_path / "whole", range(1, 4))
    before = _log(tmp_path / "cut", range(1, 3))     # killed after cycle 2: run.mcap holds 1-2
    assert read_topic_counts(before.path)[FIGURES_TOPIC] == 2
    assert not (before.path.with_name(RUN_LOG_NAME + ".part")).exists()
    resumed = RunLog(before.run_dir, ORIGIN, True, 2, {"run": {"scenario": "test"}})
    assert resumed.resume(2) == 2
    f = figures(3)
    resumed.add_cycle(record(3), 3, figures_message(ORIGIN, 3, f.tool_rms, f.tool_max, 3e-3, f.closure_gap,
                                                    f.push, 1e-4, f.joint_rms, 0.0))
    resumed.write()
    assert resumed.path.read_bytes() == whole.path.read_bytes()


def test_series_rows_take_the_rate_and_the_last_row():
    t = np.arange(1005) * 1e-3
    rows = series_rows(t, 100.0)
    assert rows[:3].tolist() == [0, 10, 20] and rows[-2:].tolist() == [1000, 1004]


def test_cycle_table_has_units_one_gap_column_and_the_floor_only_where_it_applies():
    figs = [figures(k) for k in (1, 2, 3)]
    header, rows = cycle_table(figs, None, corners=False)
    assert "floor %" not in header and "gap to ref mm" not in header     # equal gaps: one column
    assert all(h == "cycle" or h == "% of c1" or h.rsplit(" ", 1)[-1] in ("N", "mm", "mrad", "m", "s")
               for h in header), header
    assert rows[1][header.index("tool RMS mm")] == "1.500" and rows[1][header.index("% of c1")] == "50.0"
    header, rows = cycle_table([figures(1), figures(2, gap_to_ref=2e-3)], np.array([3e-3, 3e-4]), corners=True)
    assert header.index("floor %") == header.index("% of c1") + 1 and "corner s" in header
    assert rows[1][header.index("gap to ref mm")] == "2.000" and rows[1][header.index("floor %")] == "10.0"


def test_summary_csv_names_every_unit_and_json_carries_the_units(tmp_path):
    figs = [figures(1), figures(2)]
    write_summary(tmp_path, "test", figs, {"law": "fastsmc"})
    with open(tmp_path / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert float(rows[1]["tool_rms_mm"]) == pytest.approx(1.5) and float(rows[1]["motor_joint_rms_mrad"]) == pytest.approx(0.05)
    assert float(rows[1]["push_N"]) == 22.0
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert doc["units"] == UNITS and doc["units"]["tool_rms"] == "m"
    assert doc["cycles"][1]["tool_rms"] == pytest.approx(1.5e-3)        # summary.json stays SI


def test_path_view_is_named_for_the_plane_the_path_spans():
    s = np.linspace(0, 2 * np.pi, 50)
    horizontal = np.column_stack([0.2 + 0.05 * np.cos(s), 0.04 * np.sin(s), np.full(50, 0.12)])
    vertical = np.column_stack([0.5 + 0.3 * np.cos(s), np.zeros(50), 0.2 * np.sin(s)])
    assert path_view(horizontal) == ((0, 1), "top view (x-y)")
    assert path_view(vertical) == ((0, 2), "side view (x-z)")
    # the 2-link arm: joint axes along z, gravity along -y, so x-y is its vertical plane, y up
    planar = np.column_stack([0.3 * np.cos(s), 0.2 * np.sin(s), np.zeros(50)])
    assert path_view(planar, (0.0, -9.81, 0.0)) == ((0, 1), "side view (x-y)")
    assert path_view(planar[:, [1, 0, 2]], (-9.81, 0.0, 0.0)) == ((1, 0), "side view (y-x)")


def _series(cycle: int) -> dict:
    rec = record(cycle)
    err = np.linalg.norm(rec.tool - rec.tool_ref, axis=1)
    sat = np.zeros(ROWS, bool)
    sat[100:120] = True
    return {"t": rec.t, "error": err, "unit": "m", "saturated": sat,
            "pushed": np.linalg.norm(rec.F_contact, axis=1) > 0}


def _legends(fig_path: Path, monkeypatch) -> list[list[str]]:
    """The legend texts of every axis of the figure plot_summary draws (caught before saving)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.figure
    got = []
    real = matplotlib.figure.Figure.savefig

    def spy(self, *a, **k):
        got.extend([[t.get_text() for t in ax.get_legend().get_texts()] if ax.get_legend() else []
                    for ax in self.axes])
        got.append([ax.get_title() for ax in self.axes])
        return real(self, *a, **k)
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    return got


def test_summary_png_shows_error_against_time_of_first_and_last_cycle(tmp_path, monkeypatch):
    got = _legends(tmp_path, monkeypatch)
    rec1, rec3 = record(1), record(3)
    plot_summary(tmp_path / "summary.png", [figures(k) for k in (1, 2, 3)], rec1.tool_ref, rec1.tool, rec3.tool,
                 "test", np.array([3e-3, 1e-4, 1e-4]), first_series=_series(1), last_series=_series(3),
                 corners=[(0.2, 0.3)], closed=True)
    *legends, titles = got
    assert titles == ["tool error |x - x_ref|", "tool error per cycle", "closure gap per cycle (T: the curve's end)",
                      "tool path, top view (x-y)"]
    assert legends[0] == ["push", "corner", "cycle 1", "saturated", "cycle 3"]
    assert legends[3] == ["reference", "cycle 1", "cycle 3"]
    assert legends[2] == ["|x(T) - x(0)|"]                           # equal gaps: one curve
    assert (tmp_path / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_summary_png_of_one_open_cycle_has_no_per_cycle_panels_and_one_legend_entry(tmp_path, monkeypatch):
    got = _legends(tmp_path, monkeypatch)
    rec = record(1)
    vertical = rec.tool_ref[:, [0, 2, 1]]       # an arm moving in the vertical x-z plane
    plot_summary(tmp_path / "summary.png", [figures(1)], vertical, vertical, vertical, "two_link",
                 None, first_series=_series(1), last_series=_series(1), closed=False)
    *legends, titles = got
    assert titles == ["tool error |x - x_ref|", "tool path, side view (x-z)"]
    assert legends[1] == ["reference", "cycle 1"]
    assert legends[0].count("cycle 1") == 1


def test_law_comparison_writes_its_table_and_a_figure_of_every_law(tmp_path, monkeypatch):
    got = _legends(tmp_path, monkeypatch)
    write_comparison_csv(tmp_path / "comparison.csv", ("law", "RMS e rad"), [("smc", "1e-3"), ("pd", "2e-3")])
    assert (tmp_path / "comparison.csv").read_text().splitlines() == ["law,RMS_e_rad", "smc,1e-3", "pd,2e-3"]
    plot_comparison(tmp_path / "comparison.png", [("smc", _series(1)), ("pd", _series(2))], "every law")
    assert [x for x in got[0] if x in ("smc", "pd")] == ["smc", "pd"]


def test_run_log_leaves_non_finite_values_out_of_their_messages(tmp_path):
    rec = record(1)
    rec.tool[1000:1011] = np.nan          # a stretch the plant's output was not finite
    rec.q[1000:1011, 1] = np.inf
    log = RunLog(tmp_path, ORIGIN, True, 2)
    log.add_cycle(rec, 1, figures_message(ORIGIN, 1, 3e-3, 4e-3, 3e-3, 3e-3, 20.0, None, 1e-4, 0.0))
    log.write()
    err = [m for *_, m in read_messages(log.path, ["/cycle_01/tool/error"])]
    assert err[100] == {"timestamp": {"sec": 1767225601, "nsec": 0}}          # 1 s: nothing finite
    assert err[99]["norm_mm"] == pytest.approx(3.0)
    joint = [m for *_, m in read_messages(log.path, ["/cycle_01/joint/error"])]
    assert joint[100]["error_mrad"] == {"j1": pytest.approx(0.1)}
    (fig,) = [m for *_, m in read_messages(log.path, [FIGURES_TOPIC])]
    assert "floor_mm" not in fig and fig["tool_rms_mm"] == pytest.approx(3.0)   # no floor: left out


def test_the_floor_applies_only_to_methods_that_learn_the_push_between_cycles():
    from cycle_runner.learning import LEARNERS
    from cycle_runner.summary import floor_applies
    got = {m: floor_applies(m, compensates_push=bool(LEARNERS[m].controller_parameters.get("push_compensation")))
           for m in LEARNERS}
    assert got == {"none": False, "stiffness": True, "ilc": True, "stiffness+ilc": True,
                   "online": False, "online+ilc": False, "sensor": False, "sensor+ilc": False}
    # online+ilc on a rigid arm (no pre-deflection, the compensation off): ILC alone, floored
    assert floor_applies("online+ilc", compensates_push=False)


def test_tracked_reference_is_the_reference_pre_deflected_for_the_push_estimate():
    """q_d = q_ref - K^-1 J^T F_hat: a 20 N push along -y on a point whose Jacobian has
    dy/dq_j = 0.3 m, K = 300 N m/rad gives 20 mrad on joint j."""
    from cycle_runner.metrics import tracked_reference
    q_ref = np.full((2, 2), 0.5)
    J = np.zeros((2, 3, 2))
    J[:, 1, 0] = 0.3
    J[1, 0, 1] = 0.2
    F = np.array([[0.0, -20.0, 0.0], [10.0, 0.0, 0.0]])
    got = tracked_reference(q_ref, J, F, np.array([300.0, 400.0]))
    assert np.allclose(got, [[0.5 + 0.02, 0.5], [0.5, 0.5 - 0.005]], rtol=0, atol=1e-15)
