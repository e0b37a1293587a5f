"""Same input, same output; and a run interrupted in a cycle and resumed with --resume gives
the same figures and logs, bit for bit, as one never interrupted."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from _short_scenarios import ROOT, short_closed_curve
from cycle_runner.cli import main
from cycle_runner.cycle import DEFAULT_LOG_EPOCH_S, AssemblyRun

CYCLES = 6


def _run_dir(out: Path) -> Path:
    (scenario_dir,) = out.iterdir()
    (run_dir,) = scenario_dir.iterdir()
    return run_dir


def payloads(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, message bytes) of every message, in file order."""
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, bytes(m.data)) for _s, c, m in make_reader(f).iter_messages()]


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    return short_closed_curve(tmp_path_factory.mktemp("scenario"))


@pytest.fixture(scope="module")
def whole_run(scenario, tmp_path_factory):
    out = tmp_path_factory.mktemp("whole")
    assert main([str(scenario), "--iterations", str(CYCLES), "--out", str(out)]) == 0
    return _run_dir(out)


def test_the_same_run_twice_gives_the_same_summary_and_messages(scenario, whole_run, tmp_path):
    assert main([str(scenario), "--iterations", str(CYCLES), "--out", str(tmp_path)]) == 0
    again = _run_dir(tmp_path)
    assert (again / "summary.json").read_bytes() == (whole_run / "summary.json").read_bytes()
    assert (again / "summary.csv").read_bytes() == (whole_run / "summary.csv").read_bytes()
    for k in (1, CYCLES):
        a, b = payloads(whole_run / f"cycle-{k:02d}.mcap"), payloads(again / f"cycle-{k:02d}.mcap")
        assert len(a) > 1000 and a == b
    # Wall times live beside it, not in it; the log time starts at the fixed origin.
    summary = json.loads((whole_run / "summary.json").read_text())
    assert "wall_time" not in summary and summary["status"] == "completed" and summary["stopped"] is None
    assert summary["logs"] == [f"cycle-{k:02d}.mcap" for k in range(1, CYCLES + 1)]
    assert "wall_time" in json.loads((whole_run / "timings.json").read_text())
    first = payloads(whole_run / "cycle-01.mcap")
    assert min(t for _topic, t, _d in first) == DEFAULT_LOG_EPOCH_S * 10**9


def test_epoch_sets_the_log_time_origin(scenario, tmp_path):
    assert main([str(scenario), "--iterations", "1", "--epoch", "1000.5", "--out", str(tmp_path)]) == 0
    times = [t for _topic, t, _d in payloads(_run_dir(tmp_path) / "cycle-01.mcap")]
    assert min(times) == 1_000_500_000_000
    assert max(times) == 1_000_500_000_000 + 1_000_000_000        # the 1 s cycle's last row


def test_a_run_interrupted_in_cycle_5_and_resumed_equals_the_whole_run(scenario, whole_run, tmp_path,
                                                                       monkeypatch, capsys):
    original = AssemblyRun.run_cycle

    def killed_in_cycle_5(self, cycle):
        if cycle == 5:
            # Half of cycle 5 runs before the interrupt arrives; none of it may count.
            self.sim.run(self.reference_block(self.learner.offset(self._carried.u, self.step))[1][:500],
                         self.force_shape[:500], self.plant_block, self.ctrl_block, restore_plant=True)
            raise KeyboardInterrupt
        return original(self, cycle)

    monkeypatch.setattr(AssemblyRun, "run_cycle", killed_in_cycle_5)
    assert main([str(scenario), "--iterations", str(CYCLES), "--out", str(tmp_path)]) == 130
    run_dir = _run_dir(tmp_path)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["stopped"] == "interrupted at cycle 5"
    assert len(summary["cycles"]) == 4
    monkeypatch.setattr(AssemblyRun, "run_cycle", original)
    capsys.readouterr()
    assert main(["--resume", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "resumed after cycle 4" in out
    assert (run_dir / "summary.json").read_bytes() == (whole_run / "summary.json").read_bytes()
    assert (run_dir / "run.mcap").read_bytes() == (whole_run / "run.mcap").read_bytes()
    for k in (5, 6):
        assert payloads(run_dir / f"cycle-{k:02d}.mcap") == payloads(whole_run / f"cycle-{k:02d}.mcap")


def test_resume_refuses_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert main(["--resume", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {tmp_path}: not a run folder to resume (run.json:")


def test_resume_refuses_changed_settings(whole_run, capsys):
    assert main(["--resume", str(whole_run), "--learning", "none"]) == 2
    assert capsys.readouterr().err.strip() == ("error: --learning none: a resumed run keeps the settings "
                                               "it was started with; leave --learning out")


def test_a_real_sigint_then_resume_equals_the_whole_run(scenario, whole_run, tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "cycle_runner.cli", str(scenario), "--iterations",
                             str(CYCLES), "--out", str(tmp_path)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:
            if line.startswith("cycle  3/"):
                proc.send_signal(signal.SIGINT)
                break
        _out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    run_dir = _run_dir(tmp_path)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["stopped"].startswith("interrupted at cycle ")
    assert main(["--resume", str(run_dir)]) == 0
    assert (run_dir / "summary.json").read_bytes() == (whole_run / "summary.json").read_bytes()


def test_resume_refuses_a_changed_scenario_file(tmp_path, capsys):
    path = short_closed_curve(tmp_path / "s")
    assert main([str(path), "--iterations", "2", "--out", str(tmp_path / "logs")]) == 0
    path.write_text(path.read_text().replace("magnitude: 20.0 ", "magnitude: 21.0 "))
    run_dir = _run_dir(tmp_path / "logs")
    assert main(["--resume", str(run_dir)]) == 2
    assert capsys.readouterr().err.strip() == (f"error: cannot resume {run_dir}: {run_dir}: the scenario "
                                               "or robot file changed since the run started")
