"""The command line end to end: a logged closed-curve run, the 2-link law comparison,
malformed scenarios, a run killed mid-cycle, build and validate."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from _mcap_checks import foxglove_validator, node_counts
from cycle_runner.cli import _run_parser, main
from cycle_runner.laws import LAW_NAMES
from cycle_runner.learning import LEARNERS, LEARNING_METHODS
from cycle_runner.logbook import TOPIC_TABLE, TOPICS, read_messages, read_topic_counts

ROOT = Path(__file__).resolve().parents[1]
CLOSED = ROOT / "scenarios" / "closed_curve.yaml"
TWO_LINK = ROOT / "scenarios" / "two_link.yaml"


def run_dirs(out: Path) -> list[Path]:
    return sorted(p for p in (out / "closed_curve").iterdir() if p.is_dir())


@pytest.fixture(scope="module")
def logged_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("logs")
    code = main([str(CLOSED), "--iterations", "3", "--learning", "stiffness+ilc", "--out", str(out)])
    assert code == 0
    (run_dir,) = run_dirs(out)
    return run_dir


def test_run_writes_one_mcap_per_cycle_and_a_summary(logged_run):
    names = sorted(p.name for p in logged_run.iterdir())
    assert names == ["cycle-01.mcap", "cycle-01.state.npz", "cycle-02.mcap", "cycle-02.state.npz",
                     "cycle-03.mcap", "cycle-03.state.npz", "cycle-runner.foxglove-layout.json", "run.json",
                     "run.mcap", "summary.csv", "summary.json", "summary.png", "timings.json"]
    # the per-cycle layout with the camera on this run's curve: closed_curve's, the shipped one
    shipped = json.loads((ROOT / "layouts" / "cycle-runner.foxglove-layout.json").read_text())
    assert json.loads((logged_run / "cycle-runner.foxglove-layout.json").read_text()) == shipped
    summary = json.loads((logged_run / "summary.json").read_text())
    assert [c["cycle"] for c in summary["cycles"]] == [1, 2, 3]
    assert summary["learning"] == "stiffness+ilc"
    assert len(summary["push_variation_floor"]) == 3
    first = summary["cycles"][0]
    assert 2e-3 <= first["closure_gap"] <= 3e-3
    assert summary["cycles"][2]["tool_rms"] < 0.3 * first["tool_rms"]
    csv_lines = (logged_run / "summary.csv").read_text().strip().splitlines()
    assert len(csv_lines) == 4 and csv_lines[0].startswith("cycle,tool_rms_mm,")
    assert (logged_run / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_cycle_has_the_same_topics_and_counts_from_the_same_origin(logged_run):
    counts = [read_topic_counts(p) for p in sorted(logged_run.glob("cycle-*.mcap"))]
    # the push's magnitude is drawn per cycle: the rows its ramps round to equal values differ
    pushes = [c.pop("/contact/force") for c in counts]
    assert counts[0] == counts[1] == counts[2]
    c = counts[0]
    # 10 s at 1 ms: 10001 rows (the last is the end of the cycle) on the numeric topics;
    # 3D topics at 50 Hz: every 20th row plus the last; the constant entities once; the traced
    # path's history every 25 scene frames (0.5 s): frames 0, 25, ..., 500 = 21.
    assert set(c) | {"/contact/force"} == set(TOPICS)
    per_rate = {"numeric": 10001, "scene": 501, "once": 1, "blocks": 21}
    for topic in TOPIC_TABLE:
        if topic.rate in per_rate and topic.name != "/contact/force":
            assert c[topic.name] == per_rate[topic.rate], topic.name
    # The push holds its runs of equal values (0 before and after it, its plateau): the first
    # and last row of each run, and the rows of the ramps (4.8-5.2 s, 8.2-8.6 s; 401 rows each, 390
    # in cycle 1: the ones nearest their ends round to the run's value) in between.
    for p, n in zip(sorted(logged_run.glob("cycle-*.mcap")), pushes):
        msgs = [(lt, m) for _, _, lt, m in read_messages(p, ["/contact/force"])]
        ms = [round((lt - msgs[0][0]) / 1e6) for lt, _ in msgs]
        assert len(ms) == n and ms[0] == 0 and ms[-1] == 10000
        assert all(k in (0, 10000) or 4799 <= k <= 5201 or 8199 <= k <= 8601 for k in ms), ms
        for a, b in ((4800, 5200), (8200, 8600)):
            assert len([k for k in ms if a <= k <= b]) >= 380, (a, b)
        for (a, ma), (b, mb) in zip(msgs, msgs[1:]):
            if b - a > 1_000_000:        # a run left out: the messages either side are equal
                assert {**ma, "timestamp": 0} == {**mb, "timestamp": 0}, (a, b)
    assert {t.rate for t in TOPIC_TABLE} - set(per_rate) == {"events"}   # no rate left unchecked
    starts = []
    for p in sorted(logged_run.glob("cycle-*.mcap")):
        with open(p, "rb") as f:
            stats = make_reader(f).get_summary().statistics
        starts.append(stats.message_start_time)
    assert starts[0] == starts[1] == starts[2]


def test_logged_foxglove_messages_validate_against_the_official_schemas(logged_run):
    checked = {}
    with open(logged_run / "cycle-02.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if not schema.name.startswith("foxglove."):
                continue
            n = checked.get(channel.topic, 0)
            if n >= 40:  # a sample of every topic; the logbook tests check every message
                continue
            errors = list(foxglove_validator(schema.name).iter_errors(json.loads(message.data)))
            assert errors == [], f"{channel.topic}: {errors[0].message}"
            checked[channel.topic] = n + 1
    assert sorted(checked) == sorted(t.name for t in TOPIC_TABLE if t.schema.startswith("foxglove."))


def test_metadata_and_attachments_describe_the_run(logged_run):
    with open(logged_run / "cycle-01.mcap", "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = sorted(a.name for a in reader.iter_attachments())
    assert meta["scenario"]["name"] == "closed_curve"
    assert meta["scenario"]["law"] == "fastsmc"
    assert meta["seeds"] == {"uncertainty": "1", "noise": "1", "contact": "7"}
    assert meta["fmus"]["plant_guid"].startswith("{") and meta["fmus"]["controller_guid"].startswith("{")
    # The installed fmpy, not a copy of pyproject's pin.
    from importlib.metadata import version
    assert meta["versions"]["fmpy"] == version("fmpy")
    assert attachments == ["closed_curve.yaml", "paper_4dof.yaml"]


def test_second_reader_reads_a_run_log(logged_run):
    path = logged_run / "cycle-03.mcap"
    res = node_counts(path)
    assert res["indexed"] == read_topic_counts(path)
    assert res["json_errors"] == 0


def test_two_link_comparison_prints_every_law_and_writes_one_comparison_folder(capsys, tmp_path):
    code = main([str(TWO_LINK), "--law", "all", "--out", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr().out
    table = out[out.index("comparison of laws"):out.index("comparison folder:")].splitlines()[2:]
    rows = {line.split()[0]: [float(x) for x in line.split()[1:]] for line in table if line.strip()}
    assert sorted(rows) == sorted(LAW_NAMES)
    # one folder: a run folder per law, the printed table as CSV (units in the column names) and
    # the figure of every law's error against time
    (folder,) = (tmp_path / "two_link").iterdir()
    assert sorted(p.name for p in folder.iterdir()) == sorted([*LAW_NAMES, "comparison.csv", "comparison.png"])
    for law in LAW_NAMES:
        assert (folder / law / "summary.csv").is_file() and (folder / law / "cycle-01.mcap").is_file(), law
    csv = [line.split(",") for line in (folder / "comparison.csv").read_text().splitlines()]
    assert csv[0] == ["law", "RMS_e_rad", "max_e_rad", "t(|e|<1e-3)_s", "TV_tau_N_m", "sat_s",
                      "RMS_e_t>5s_rad", "TV_tau_t>5s_N_m/s"]
    assert [r[0] for r in csv[1:]] == list(rows)
    for r in csv[1:]:
        assert [float(x) for x in r[1:]] == pytest.approx(rows[r[0]], rel=1e-3), r
    assert (folder / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Columns: RMS e, max e, t(|e|<1e-3), TV tau, sat, steady RMS e, steady TV tau/s.
    for law in ("smc", "stsmc", "fastsmc"):
        assert rows[law][2] < 3.0  # every sliding-mode law tracks within 3 s
        assert rows[law][5] < 1e-3
    assert rows["fastsmc"][5] < rows["smc"][5] / 5   # FASTSMC more accurate than SMC ...
    assert rows["stsmc"][6] > 5 * rows["fastsmc"][6]  # ... and much smoother than STSMC


@pytest.mark.parametrize("text, message", [
    ("name: x\nrobot: 3\n", r"robot: "),
    ("name: x\nrobbot: {}\n", "did you mean 'robot'"),
    ("name: x\n", "missing"),
])
def test_malformed_scenario_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert main([str(bad), "--no-log"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"error: {bad}:")
    assert message in err


def test_wrong_type_names_file_line_and_field(tmp_path, capsys):
    text = CLOSED.read_text().replace("iterations: 10", "iterations: ten")
    bad = tmp_path / "closed_curve.yaml"
    bad.write_text(text)
    (tmp_path / "robots").symlink_to(CLOSED.parent / "robots")
    assert main([str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    line = 1 + text.splitlines().index("  iterations: ten")
    assert err.startswith(f"error: {bad}:{line}: cycle.iterations: ")


def test_help_lists_every_learning_method(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for spec in LEARNERS.values():
        line = next(i for i, l in enumerate(out.splitlines()) if l.split()[:1] == [spec.name])
        text = out.splitlines()[line] + " " + out.splitlines()[line + 1]
        assert spec.summary in text
        assert ("needs the tool position sensor" in text) == spec.needs_tool_sensor
        assert all(f in text for f in spec.scenario_fields)


@pytest.mark.parametrize("name", LEARNING_METHODS)
def test_learning_choices_are_the_registered_learners(name):
    from cycle_runner.scenario import load_scenario, with_overrides
    assert _run_parser().parse_args([str(CLOSED), "--learning", name]).learning == name
    assert with_overrides(load_scenario(CLOSED), learning=name).cycle.learning == name


def test_unknown_learning_method_lists_the_registered_ones(capsys):
    assert main([str(CLOSED), "--learning", "pid"]) == 2
    assert "(choose from " + ", ".join(f"'{m}'" for m in LEARNING_METHODS) + ")" in capsys.readouterr().err


def test_killed_run_keeps_every_finished_cycle(tmp_path):
    """SIGKILL during cycle 5: cycles 1-4 complete and readable, no incomplete .mcap."""
    proc = subprocess.Popen([sys.executable, "-m", "cycle_runner.cli", str(CLOSED),
                             "--learning", "none", "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:
            if line.startswith("cycle  4/10"):
                break
        time.sleep(0.1)  # cycle 4's log is finished before its line; cycle 5 is running
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    (run_dir,) = run_dirs(tmp_path)
    mcaps = sorted(p.name for p in run_dir.glob("*.mcap"))
    assert mcaps == ["cycle-01.mcap", "cycle-02.mcap", "cycle-03.mcap", "cycle-04.mcap", "run.mcap"]
    for p in run_dir.glob("cycle-*.mcap"):
        assert read_topic_counts(p)["/joint_states"] == 10001
    # run.mcap is whole and holds the four finished cycles (it is rewritten before each line)
    run_counts = read_topic_counts(run_dir / "run.mcap")
    assert run_counts["/run/figures"] == 4 and run_counts["/cycle_04/tool/error"] == 1001
    assert not any(t.startswith("/cycle_05") for t in run_counts)
    assert all(p.name == "cycle-05.mcap.part" for p in run_dir.glob("*.part"))


def test_build_exports_the_three_fmus(tmp_path, capsys):
    assert main(["build", "--ndof", "3", "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["CycleRunnerController.fmu", "CycleRunnerPlant.fmu", "CycleRunnerPlayer.fmu"]
    with zipfile.ZipFile(tmp_path / "CycleRunnerPlant.fmu") as z:
        md = z.read("modelDescription.xml").decode()
    assert [f'name="q[{k}]"' in md for k in (1, 2, 3, 4)] == [True, True, True, False]


def test_validate_checks_scenario_and_fmus(capsys):
    assert main(["validate", str(TWO_LINK)]) == 0
    out = capsys.readouterr().out
    assert "scenario OK (2 joints, law fastsmc, 1 cycles, learning none)" in out
    assert out.count("fmpy validate: no problems") == 2


def test_unreachable_curve_names_the_first_bad_point(tmp_path, capsys):
    text = CLOSED.read_text().replace("center: [0.20, 0.0, 0.12]", "center: [0.50, 0.0, 0.12]") \
                             .replace("start: [0.15, 0.0, 0.12]", "start: [0.45, 0.0, 0.12]")
    bad = tmp_path / "closed_curve.yaml"
    bad.write_text(text)
    (tmp_path / "robots").symlink_to(CLOSED.parent / "robots")
    assert main([str(bad), "--no-log"]) == 2
    err = capsys.readouterr().err.strip()
    line = 1 + text.splitlines().index("trajectory:")
    assert err.startswith(f"error: {bad}:{line}: trajectory: point 0 at t = 0.0000 s, "
                          "x = (0.45000, 0.00000, 0.12000) m: out of reach")


def test_missing_compiler_is_a_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))          # no cc, gcc or clang here
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("CYCLE_RUNNER_BUILD_DIR", str(tmp_path / "fresh"))  # nothing cached
    assert main(["build", "--ndof", "2"]) == 3
    err = capsys.readouterr().err.strip()
    assert err == ("error: no C compiler found (looked for $CC, cc, gcc, clang); install one, "
                   "e.g. 'apt-get install gcc', or set CC")


def test_fmu_error_mid_run_keeps_the_finished_cycles_and_says_where(tmp_path, monkeypatch, capsys):
    from cycle_runner.cycle import AssemblyRun
    original = AssemblyRun.reference_block
    calls = []

    def poisoned(self, correction):
        ref, block = original(self, correction)
        calls.append(1)
        if len(calls) == 2:  # cycle 2: a NaN reference at t = 3 s
            block = block.copy()
            block[3000, 0] = np.nan
        return ref, block

    monkeypatch.setattr(AssemblyRun, "reference_block", poisoned)
    code = main([str(CLOSED), "--iterations", "3", "--learning", "none", "--out", str(tmp_path)])
    assert code == 1
    err = capsys.readouterr().err
    # Controller time: 2 s hold + cycle 1 + 3 s.
    assert ("error: cycle 2 stopped: 3.000 s into the cycle, controller: fmi2SetReal(q_ref, dq_ref, "
            "ddq_ref) returned Error at t = 15.0000 s: fmi2SetReal: q_ref[1] = nan is not a finite "
            "number") in err
    (run_dir,) = run_dirs(tmp_path)
    assert read_topic_counts(run_dir / "cycle-01.mcap")["/joint_states"] == 10001
    assert read_topic_counts(run_dir / "cycle-02.mcap")["/joint_states"] == 3001  # up to the error
    assert not (run_dir / "cycle-03.mcap").exists()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert [c["completed"] for c in summary["cycles"]] == [True, False]
    assert summary["stopped"].startswith("3.000 s into the cycle, controller: fmi2SetReal(q_ref")


def test_fmu_error_at_the_first_step_still_logs_and_summarises(tmp_path, monkeypatch, capsys):
    from cycle_runner.cycle import AssemblyRun
    original = AssemblyRun.reference_block

    def poisoned(self, correction):
        ref, block = original(self, correction)
        block = block.copy()
        block[0, 0] = np.nan
        return ref, block

    monkeypatch.setattr(AssemblyRun, "reference_block", poisoned)
    scenario = CLOSED.with_name("rounded_rectangle.yaml")  # has corners: figures of no steps
    assert main([str(scenario), "--out", str(tmp_path)]) == 1
    assert "error: cycle 1 stopped: 0.000 s into the cycle" in capsys.readouterr().err
    (run_dir,) = sorted(p for p in (tmp_path / "rounded_rectangle").iterdir())
    assert read_topic_counts(run_dir / "cycle-01.mcap")["/joint_states"] == 1
    def strict(name):
        raise ValueError(f"summary.json holds {name}")
    summary = json.loads((run_dir / "summary.json").read_text(), parse_constant=strict)
    assert [c["completed"] for c in summary["cycles"]] == [False]
    assert summary["cycles"][0]["joint_rms"] is None  # no control step was taken


def test_unwritable_log_folder_is_a_clear_error(tmp_path, capsys):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    assert main([str(TWO_LINK), "--out", str(blocker)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: cannot create the run folder: ")
    assert "Not a directory" in err
