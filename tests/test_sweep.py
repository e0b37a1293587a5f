"""Sweep files, their runs and results, in-process (cycle_runner/sweep/)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from _sweep_files import SMALL_SWEEP, small_sweep
from cycle_runner.cli import main
from cycle_runner.learning import LEARNING_METHODS
from cycle_runner.scenario import ScenarioError, load_scenario
from cycle_runner.sweep import report, table
from cycle_runner.sweep.execute import RunTask, execute_run
from cycle_runner.sweep.runner import run_sweep
from cycle_runner.sweep.spec import load_sweep, set_field, validate_runs

ROOT = Path(__file__).resolve().parent.parent


def test_grid_of_a_list_and_zipped_draws(tmp_path):
    sweep = load_sweep(small_sweep(tmp_path))
    assert len(sweep.runs) == 8
    assert sweep.fields == ("cycle.learning", "uncertainty.seed", "disturbances.contact.seed")
    over = [dict(r.overrides) for r in sweep.runs]
    # The first axis outermost; the zipped draws paired value by value, seeded.
    assert [o["cycle.learning"] for o in over] == ["none"] * 4 + ["stiffness+ilc"] * 4
    rng1, rng2 = np.random.default_rng(1), np.random.default_rng(2)
    seeds = rng1.integers(1, 1000000, 100_000, endpoint=True)[:4].tolist()
    pushes = rng2.integers(1, 1000000, 100_000, endpoint=True)[:4].tolist()
    assert [o["uncertainty.seed"] for o in over] == seeds * 2
    assert [o["disturbances.contact.seed"] for o in over] == pushes * 2
    # Each run's scenario carries its values, and is the base otherwise.
    scenarios = validate_runs(sweep)
    base = load_scenario(tmp_path / "short_cycle.yaml")
    for s, o in zip(scenarios, over):
        assert s.cycle.learning == o["cycle.learning"] and s.uncertainty.seed == o["uncertainty.seed"]
        assert s.disturbances.contact.seed == o["disturbances.contact.seed"]
        assert s.cycle.iterations == 2
        assert s.trajectory == base.trajectory and s.robot.dh.tolist() == base.robot.dh.tolist()
        assert s.controller.gains == base.controller.gains
    assert len({r.run_id for r in sweep.runs}) == 8


def test_all_takes_every_registered_method_and_draws_take_a_prefix(tmp_path):
    text = SMALL_SWEEP.replace("values: [none, stiffness+ilc]", "values: all").replace("draws: 4", "draws: 50")
    full = load_sweep(small_sweep(tmp_path, text))
    assert len(full.runs) == len(LEARNING_METHODS) * 50
    assert full.axes[0].points == tuple((m,) for m in LEARNING_METHODS)
    prefix = load_sweep(tmp_path / "small.yaml", draws=3)
    assert len(prefix.runs) == len(LEARNING_METHODS) * 3
    # --draws k gives the first k draws of the full study: the same runs, the same identities.
    assert {r.run_id for r in prefix.runs} <= {r.run_id for r in full.runs}


def test_ranges_linspace_zip_and_sections_made_on_the_way(tmp_path):
    text = """\
scenario: short_cycle.yaml
combine: zip
axes:
  - field: controller.gains_by_law.fastsmc.lambda
    range: [10, 20, 5]
  - field: disturbances.torque_noise
    linspace: [0.0, 0.02, 3]
  - field: disturbances.contact.magnitude
    uniform: [15, 25]
    draws: 3
    seed: 4
"""
    sweep = load_sweep(small_sweep(tmp_path, text))
    over = [dict(r.overrides) for r in sweep.runs]
    assert [o["controller.gains_by_law.fastsmc.lambda"] for o in over] == [10, 15, 20]
    assert [o["disturbances.torque_noise"] for o in over] == [0.0, 0.01, 0.02]
    mags = np.random.default_rng(4).uniform(15, 25, 100_000)[:3].tolist()
    assert [o["disturbances.contact.magnitude"] for o in over] == mags
    s = validate_runs(sweep)
    assert [x.controller.gains["lambda"] for x in s] == [10.0, 15.0, 20.0]
    assert [x.disturbances.contact.magnitude for x in s] == mags      # exact through the YAML text
    tree: dict = {"a": {"b": [1, 2]}}
    set_field(tree, "a.b[2]", 5)
    set_field(tree, "x.y.z", 1.5)
    assert tree == {"a": {"b": [1, 5]}, "x": {"y": {"z": 1.5}}}


TWICE = ("report:", "  - field: uncertainty.seed\n    values: [1, 2]\nreport:")


@pytest.mark.parametrize("edit, line, field, what", [
    (("  - field: cycle.learning\n", "  - feild: cycle.learning\n"), 7, "axes[1].feild",
     "unknown key (did you mean 'field'?)"),
    (("combine: grid", "combine: cross"), 5, "combine", "unknown combination 'cross'"),
    (("draws: 4, seed: 2", "draws: 5, seed: 2"), 9, "axes[2].zip", "the paired axes have 4, 5 values"),
    (("values: [none, stiffness+ilc]", "values: [none, stifness]"), 7,
     "cycle.learning = 'stifness' (run 5: cycle.learning='stifness'", "unknown learning method 'stifness'"),
    (("cycle.iterations: 2", "cycle.iterations: 0"), 4, "cycle.iterations = 0 (run 1:", "0 is out of range"),
    (TWICE, 12, "axes[3]", "field uncertainty.seed is varied twice (first at line 10)"),
    (("scenario: short_cycle.yaml", "scenario: nowhere.yaml"), None, "(file)", "cannot read"),
])
def test_malformed_sweeps_are_one_line_at_their_line_and_exit_2(tmp_path, capsys, edit, line, field, what):
    path = small_sweep(tmp_path, SMALL_SWEEP.replace(*edit))
    code = main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    where = f"{path}:{line}" if line else str(tmp_path / "nowhere.yaml")
    assert err.startswith(f"error: {where}: {field}"), err
    assert what in err, err
    assert not (tmp_path / "out").exists()          # refused before anything ran


def test_a_value_the_scenario_refuses_is_blamed_on_its_axis_line(tmp_path):
    text = SMALL_SWEEP.replace("  - zip:", "  - field: uncertainty.inertial\n    values: [0.1, 1.5]\n  - zip:")
    with pytest.raises(ScenarioError) as e:
        validate_runs(load_sweep(small_sweep(tmp_path, text)))
    assert e.value.file == str(tmp_path / "small.yaml") and e.value.line == 9
    assert e.value.field.startswith("uncertainty.inertial = 1.5 (run 5: cycle.learning='none', uncertainty.inertial=1.5,")
    assert "1.5 is out of range" in str(e.value) and "allowed: a number in [0, 1)" in str(e.value)


def test_a_run_that_cannot_start_is_a_result_with_its_one_line_reason(tmp_path):
    sweep = load_sweep(small_sweep(tmp_path))
    run = sweep.runs[0]
    bad = RunTask(1, run.run_id, str(sweep.scenario_path), run.text.replace("iterations: 2", "iterations: -1"), None)
    out = execute_run(bad)
    assert out["status"] == "failed" and out["cycles"] == []
    assert "cycle.iterations: -1 is out of range" in out["reason"] and "\n" not in out["reason"]


def test_serial_sweep_table_report_and_rerun_skips_what_is_done(tmp_path):
    text = SMALL_SWEEP.replace("draws: 4", "draws: 1")
    sweep = load_sweep(small_sweep(tmp_path, text))
    out = tmp_path / "out"
    res = run_sweep(sweep, out, workers=0, stream=open("/dev/null", "w"))
    assert len(res.outcomes) == 2 and res.skipped == 0
    files = sorted((out / "runs").glob("*.json"))
    assert [p.stem for p in files] == sorted(r.run_id for r in sweep.runs)
    mtimes = [p.stat().st_mtime_ns for p in files]
    again = run_sweep(sweep, out, workers=0, stream=open("/dev/null", "w"))
    assert again.skipped == 2 and [p.stat().st_mtime_ns for p in files] == mtimes
    assert again.outcomes == res.outcomes

    cols = table.columns(sweep.fields)
    rows = table.rows(sweep.runs, sweep.fields, res.outcomes)
    table.write_table(out, rows, cols)
    import pyarrow.parquet as pq
    pt = pq.read_table(out / "table.parquet")
    assert pt.column_names == list(cols) and pt.num_rows == 4        # 2 runs x 2 cycles
    assert pt.column("cycle").to_pylist() == [1, 2, 1, 2]
    assert pt.column("cycle.learning").to_pylist() == ["none", "none", "stiffness+ilc", "stiffness+ilc"]
    csv_rows = (out / "table.csv").read_text().splitlines()
    assert csv_rows[0].split(",") == list(cols) and len(csv_rows) == 5
    # CSV and Parquet hold the same numbers, exactly.
    for k, line in enumerate(csv_rows[1:]):
        cells = dict(zip(cols, line.split(",")))
        assert float(cells["tool_rms"]) == pt.column("tool_rms")[k].as_py()
    tool = pt.column("tool_rms").to_pylist()
    pct = pt.column("percent_of_cycle1").to_pylist()
    assert pct == [100.0, 100 * tool[1] / tool[0], 100.0, 100 * tool[3] / tool[2]]
    # The report: per method, the figures from the table, the fraction within tolerance.
    summary = {r["group"]: r for r in report.summary(sweep, res.outcomes)}
    for g, k in (("none", 1), ("stiffness+ilc", 3)):
        gap = max(pt.column("closure_gap")[k].as_py(), 0) * 1e3
        assert summary[g]["last_percent median"] == pytest.approx(pct[k], rel=0, abs=0)
        assert summary[g]["worst_closure_gap_mm median"] == gap
        assert summary[g]["within tolerance"] == float(pct[k] <= 50 and gap <= 0.3)
    md = report.write_report(sweep, res.outcomes, out).read_text()
    assert "| none | 1 | 0 |" in md and "![last_percent](last_percent.png)" in md
    assert (out / "last_percent.png").stat().st_size > 1000 and (out / "worst_closure_gap_mm.png").is_file()


def test_shipped_studies_load_and_validate():
    rob = load_sweep(ROOT / "sweeps" / "robustness.yaml", draws=2)
    assert len(rob.runs) == 2 * len(LEARNING_METHODS)
    assert {dict(r.overrides)["cycle.learning"] for r in rob.runs} == set(LEARNING_METHODS)
    full = load_sweep(ROOT / "sweeps" / "robustness.yaml")
    assert len(full.runs) == 100 * len(LEARNING_METHODS)
    assert len({dict(r.overrides)["uncertainty.seed"] for r in full.runs}) == 100
    s = validate_runs(rob)
    assert all(x.name == "closed_curve" and x.cycle.iterations == 10 for x in s)
    gains = load_sweep(ROOT / "sweeps" / "gains.yaml")
    assert len(gains.runs) == 36
    g = validate_runs(gains)
    assert {x.controller.gains["eps"] for x in g} == {1.5, 3.75, 6.0}
    assert all(x.controller.law == "fastsmc" and x.ndof == 2 for x in g)


def test_ctrl_c_keeps_the_finished_runs_and_the_same_command_finishes_the_sweep(tmp_path, capsys):
    import signal
    import subprocess
    import sys
    import time
    path = small_sweep(tmp_path)
    out = tmp_path / "out"
    exe = Path(sys.executable).parent / "cycle-runner"
    p = subprocess.Popen([str(exe), "sweep", str(path), "--workers", "0", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "runs").glob("*.json")) and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.02)
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr and "the same command continues the sweep" in stderr
    done = len(list((out / "runs").glob("*.json")))
    assert 1 <= done < 8
    assert len((out / "table.csv").read_text().splitlines()) == 1 + 2 * done   # the finished runs' cycles
    assert main(["sweep", str(path), "--workers", "0", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert f"{done} done before, {8 - done} to run" in said
    assert len((out / "table.csv").read_text().splitlines()) == 1 + 16


def test_mcap_logs_only_when_asked(tmp_path):
    sweep = load_sweep(small_sweep(tmp_path))
    run = sweep.runs[0]
    text = run.text.replace("iterations: 2", "iterations: 1")
    quiet = execute_run(RunTask(1, run.run_id, str(sweep.scenario_path), text, None))
    logged = execute_run(RunTask(1, run.run_id, str(sweep.scenario_path), text, str(tmp_path / "logs" / run.run_id)))
    assert quiet["status"] == logged["status"] == "completed"
    assert quiet["cycles"] == logged["cycles"]                  # logging changes no figure
    assert sorted(p.name for p in (tmp_path / "logs" / run.run_id).iterdir()) == ["cycle-01.mcap",
                                                                                 "cycle-01.state.npz"]
    assert not list(tmp_path.glob("**/*.mcap"))[1:]             # and the quiet run wrote none


def test_workers_heap_is_that_of_a_plain_process_only_where_dask_changed_it(monkeypatch):
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_ for its workers; the worker plugin undoes it
    (glibc's mallopt returns 1 for each threshold set) and leaves any other process alone."""
    import sys

    from cycle_runner.sweep.execute import heap_like_a_plain_process

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    assert heap_like_a_plain_process() is False
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    assert heap_like_a_plain_process() is sys.platform.startswith("linux")
