"""Real logs plus the shipped layouts, opened in Foxglove Studio 1.48 (the prebuilt web bundle of
npm @foxglove/studio-base 1.48.0) in headless Chromium through the remote-file data source
(tests/foxglove/render_check.mjs, served with HTTP Range support; one browser for every load):
cycle-01.mcap of the default ten-cycle run with layouts/cycle-runner.foxglove-layout.json, and
the run's run.mcap with layouts/learning.foxglove-layout.json.

Needs /usr/bin/chromium (or $CHROMIUM) and `npm ci --prefix tests/foxglove`. Outside CI the
test skips, saying so, when either is missing; with CI set it fails instead. With
UPDATE_DOCS_IMAGES=1 the screenshots the README shows are written to docs/images/.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import pytest
from mcap.reader import make_reader

from cycle_runner.logbook import TOPICS
from cycle_runner.mcap_file import read_topic_counts

ROOT = Path(__file__).resolve().parents[1]
HARNESS = ROOT / "tests" / "foxglove"
LAYOUT = ROOT / "layouts" / "cycle-runner.foxglove-layout.json"
LEARNING = ROOT / "layouts" / "learning.foxglove-layout.json"
DOCS_IMAGES = ROOT / "docs" / "images"
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
OFFSETS_S = (6, 2)      # seconds into cycle 1: during the push (plots read there), and before it
LEARNING_AT_S = 6       # the learning view, during the push
CYCLES = 10


def _rfc3339(ns: int) -> str:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return datetime.fromtimestamp(sec, timezone.utc).strftime("%Y-%m-%dT%H:%M:%S") + f".{nsec:09d}Z"


def _missing() -> list[str]:
    out = []
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        out.append(f"{CHROMIUM} (apt-get install chromium)")
    if shutil.which("node") is None:
        out.append("node")
    for pkg in ("@foxglove/studio-base", "playwright-core", "react", "react-dom"):
        if not (HARNESS / "node_modules" / pkg / "package.json").is_file():
            out.append(f"{pkg} (npm ci --prefix tests/foxglove)")
    return out


def _start_ns(path: Path) -> int:
    with open(path, "rb") as f:
        return make_reader(f).get_summary().statistics.message_start_time


@pytest.fixture(scope="module")
def view(tmp_path_factory):
    missing = _missing()
    if missing:
        msg = "Foxglove render check needs: " + ", ".join(missing)
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    tmp = tmp_path_factory.mktemp("foxglove")
    # Ten cycles of closed_curve, stiffness model then ILC: the learning view's error falls from
    # cycle 1's 1.65 mm (the default method, online, compensates from cycle 1 on; its in-FMU
    # pre-deflection is not in the logged q_ref, so the joint-error plot's fixed range would clip).
    subprocess.run([sys.executable, "-m", "cycle_runner.cli", str(ROOT / "scenarios" / "closed_curve.yaml"),
                    "--learning", "stiffness+ilc", "--out", str(tmp / "logs")],
                   check=True, cwd=ROOT, capture_output=True, timeout=600)
    cycle = next((tmp / "logs").rglob("cycle-01.mcap"))
    run = cycle.with_name("run.mcap")
    start = _start_ns(cycle)
    jobs = [{"name": "cycle", "mcap": str(cycle), "layout": str(LAYOUT), "first_topic": "/tf",
             "log_contains": "cycle 1 start",
             "times": [_rfc3339(start + k * 1_000_000_000) for k in OFFSETS_S]},
            {"name": "learning", "mcap": str(run), "layout": str(LEARNING), "first_topic": "/run/figures",
             "times": [_rfc3339(_start_ns(run) + LEARNING_AT_S * 1_000_000_000)]}]
    shots = tmp / "shots"
    shots.mkdir()
    (tmp / "jobs.json").write_text(json.dumps(jobs))
    proc = subprocess.run(["node", str(HARNESS / "render_check.mjs"), str(tmp / "jobs.json"), str(shots)],
                          cwd=HARNESS, capture_output=True, text=True, timeout=900,
                          env={**os.environ, "CHROMIUM": CHROMIUM})
    assert proc.returncode == 0, f"render_check.mjs failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    result = json.loads((shots / "result.json").read_text())
    result["cycle_counts"] = read_topic_counts(cycle)
    print(f"Foxglove screenshots in {shots}")
    if os.environ.get("UPDATE_DOCS_IMAGES"):
        DOCS_IMAGES.mkdir(exist_ok=True)
        shutil.copy(shots / "learning-0.png", DOCS_IMAGES / "learning-view.png")
        shutil.copy(shots / "cycle-0.png", DOCS_IMAGES / "cycle-view-6s.png")
    return result, read_topic_counts(run)


def _plots(layout_path: Path) -> dict:
    return {k: v for k, v in json.loads(layout_path.read_text())["configById"].items() if k.startswith("Plot!")}


def test_app_opens_the_logs_without_problems(view):
    result, run_topics = view
    assert result["ranged_mcap_requests"] > 0          # the remote-file source read by ranges
    assert len(result["loads"]) == len(OFFSETS_S) + 1
    for load in result["loads"]:
        assert load["boot"]["stage"] == "rendered"
        assert load["page_errors"] == []
        assert load["player_problems"] == [], load["player_problems"][:3]
        assert load["no_problems_text"] == 1 and load["problems_tab"] == "Problems"   # no count badge
        assert load["snackbars"] == []
        assert load["crashed_panels"] == 0
    for load in result["jobs"]["cycle"]:
        assert load["topics"] == TOPICS
        # the Log panel shows /log's events up to the playback time (the end comes at 10 s)
        assert "cycle 1 start: 10001 steps planned" in load["log_text"]
    (learning,) = result["jobs"]["learning"]
    assert sorted(learning["topics"]) == sorted(run_topics)


def test_every_plot_path_of_the_cycle_layout_has_the_whole_cycle(view):
    result, _ = view
    plots = _plots(LAYOUT)
    assert len(plots) == 5
    for load in result["jobs"]["cycle"][:1]:    # the plots are read at the first time only
        for pid, cfg in plots.items():
            got = load["plots"][pid]
            labels = [p["label"] for p in cfg["paths"]]
            assert got["legend"] == labels, pid
            assert sorted(got["series"]) == sorted(labels), pid
            topic_of = {p["label"]: p["value"].split(".")[0] for p in cfg["paths"]}
            for label, s in got["series"].items():
                # 10 s at 1 kHz, one point per message, every one a number, x = time into the cycle
                # (/contact/force holds its runs of equal values: the first and last message of each)
                n = 10001 if topic_of[label] != "/contact/force" else result["cycle_counts"]["/contact/force"]
                assert s["count"] == s["finite"] == n, (pid, label, s)
                assert s["xmin"] == 0 and s["xmax"] == 10, (pid, label, s)
        assert 700 < result["cycle_counts"]["/contact/force"] < 900       # the ramps' rows and 4
        force = load["plots"]["Plot!crforce"]["series"]["|F| N"]
        assert force["min"] == 0 and 15 < force["max"] < 30          # the scenario's ~20 N push
        gain = load["plots"]["Plot!crgain"]["series"]["j1 1/s^3"]
        assert gain["max"] > gain["min"] > 0
        # the fixed y-ranges hold cycle 1's values (nothing clipped)
        for pid in ("Plot!crtool", "Plot!crforce", "Plot!crjerr"):
            lo, hi = plots[pid]["minYValue"], plots[pid]["maxYValue"]
            for s in load["plots"][pid]["series"].values():
                assert lo <= s["min"] and s["max"] <= hi, (pid, s)


def test_the_learning_view_overlays_ten_cycles_and_the_rms_falls(view):
    result, _ = view
    (load,) = result["jobs"]["learning"]
    err = load["plots"]["Plot!lrerr"]
    labels = [f"cycle {k}" for k in range(1, CYCLES + 1)]
    assert err["legend"] == labels
    assert sorted(err["series"]) == sorted(labels)                   # ten series in one plot
    peaks = [err["series"][label]["max"] for label in labels]
    for label in labels:
        s = err["series"][label]
        # 100 Hz over the 10 s cycle, all from the same origin: time into the cycle
        assert s["count"] == s["finite"] == 1001 and s["xmin"] == 0 and s["xmax"] == 10, (label, s)
    assert 3 < peaks[0] < 4 and peaks[-1] < peaks[0] / 10, peaks    # cycle 1's 3.4 mm peak shrinks
    fig = load["plots"]["Plot!lrfig"]["series"]
    rms = fig["tool RMS mm"]
    # one point per cycle, against the cycle number
    assert rms["count"] == CYCLES and rms["xmin"] == 1 and rms["xmax"] == CYCLES, rms
    assert 1.5 < rms["max"] < 1.8 and rms["min"] < 0.1, rms           # 1.65 mm -> below 0.1 mm
    assert fig["closure gap mm"]["count"] == CYCLES and fig["floor mm"]["count"] == CYCLES
    joints = load["plots"]["Plot!lrjerr"]["series"]
    assert sorted(joints) == sorted(f"j{j} c{k}" for k in (1, 10) for j in range(1, 5))
    force = load["plots"]["Plot!lrforce"]["series"]
    assert 15 < force["|F| c1"]["max"] < 30 and 15 < force["|F| c10"]["max"] < 30


def test_3d_panel_draws_the_arm_from_tf(view):
    result, _ = view
    during, before = (load["three_d"]["colors"] for load in result["jobs"]["cycle"])
    stats = [before, during]
    for s in stats:
        # every link's colour (foxglove_scene.LINK_COLORS) covers a good patch of the 3D canvas
        for link, floor in (("link1", 1500), ("link2", 1000), ("link3", 800), ("link4", 150)):
            assert s[link]["count"] > floor, (link, s[link])
    # the arm moved between 2 s and 6 s: /tf poses the frame-locked links
    moved = [abs(stats[0][k]["cx"] - stats[1][k]["cx"]) + abs(stats[0][k]["cy"] - stats[1][k]["cy"])
             for k in ("link3", "link4")]
    assert min(moved) > 10, moved
    # the push arrow (/scene/contact, cyan) is drawn during the push (6 s), not before it (2 s);
    # measured 470 pixels at 6 s, a few anti-aliased edge pixels at 2 s
    assert stats[0]["contact"]["count"] < 20, stats[0]["contact"]
    assert stats[1]["contact"]["count"] > 200, stats[1]["contact"]
    # the tool error x10 (/scene/error, violet) is drawn beside the reference at both times;
    # measured 127 pixels at 6 s and 386 at 2 s (the links cover part of it)
    assert min(s["error"]["count"] for s in stats) > 60, [s["error"] for s in stats]
