"""Real logs plus the shipped layouts, opened in Foxglove Studio 1.48 (the prebuilt web bundle of
npm @foxglove/studio-base 1.48.0) in headless Chromium through the remote-file data source
(tests/foxglove/render_check.mjs, served with HTTP Range support; one browser for every load):
cycle-01.mcap of the default ten-cycle run with layouts/cycle-runner.foxglove-layout.json, and
the run's run.mcap with layouts/learning.foxglove-layout.json.

Needs /usr/bin/chromium (or $CHROMIUM) and `npm ci --prefix tests/foxglove`. Outside CI the
test skips, saying so, when either is missing; with CI set it fails instead. With CI set (or
UPDATE_DOCS_IMAGES=1) the screenshots the README shows are written to docs/images/ (DOCS_SHOTS).
"""
from __future__ import annotations

import json
import os
import re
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
# render_check.mjs's screenshot -> docs/images/ name: the learning view of run.mcap at 6 s, the
# per-cycle view of cycle 1 at 6 s (the whole app, and its 3D panel alone)
DOCS_SHOTS = {"learning-0.png": "learning-view.png", "cycle-0.png": "cycle-view-6s.png",
              "cycle-3d-0.png": "cycle-3d-6s.png"}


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
    for load in result["loads"]:     # a measurement, printed: the times to the first plot point
        print(f"{load['job']} at {load['time']}: app booted after {load['boot_s']} s, file open after "
              f"{load['open_s']} s, first plot point after {load.get('first_plot_s')} s, done after {load['seconds']} s")
    if os.environ.get("CI") or os.environ.get("UPDATE_DOCS_IMAGES"):
        # the README's pictures: regenerated by every render check under CI (or on request)
        DOCS_IMAGES.mkdir(exist_ok=True)
        for shot, name in DOCS_SHOTS.items():
            shutil.copy(shots / shot, DOCS_IMAGES / name)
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
        # the links in view (foxglove_scene.LINK_COLORS) cover a good patch of the 3D canvas; the
        # camera frames the curve, so link 2 (the upper arm, above and behind it) is out of view.
        # Measured 7834 / 970 / 6933 pixels at 6 s, 7805 / 1765 / 7191 at 2 s.
        for link, floor in (("link1", 3500), ("link3", 400), ("link4", 3000)):
            assert s[link]["count"] > floor, (link, s[link])
    # the arm moved between 2 s and 6 s: /tf poses the frame-locked links
    moved = [abs(stats[0][k]["cx"] - stats[1][k]["cx"]) + abs(stats[0][k]["cy"] - stats[1][k]["cy"])
             for k in ("link3", "link4")]
    assert min(moved) > 10, moved
    # the push arrow (/scene/contact, cyan) is drawn during the push (6 s), not before it (2 s);
    # measured 4687 pixels at 6 s, none at 2 s
    assert stats[0]["contact"]["count"] < 20, stats[0]["contact"]
    assert stats[1]["contact"]["count"] > 200, stats[1]["contact"]
    # the tool error x10 (/scene/error, violet) is drawn beside the reference at both times;
    # measured 746 pixels at 6 s and 787 at 2 s
    assert min(s["error"]["count"] for s in stats) > 300, [s["error"] for s in stats]


def test_3d_panel_shows_the_path_leave_the_reference_during_the_push(view):
    """The traced path (red, 3 px) over the reference's band (green, 8 px): at 6 s of cycle 1,
    1.2 s into the push, the tool is about 3 mm off the curve, 12 px at the layout's camera,
    and the path traced since 4.8 s runs beside the band; at 2 s (no push) it lies on it.
    Counted: red pixels with no green pixel within 4 px (render_check.mjs, path.away). Measured
    141 at 6 s (about 50 px of path 3 px wide) and 0 at 2 s; asserted: more than 70 (half the
    measured) at 6 s, fewer than 15 (anti-aliased edges) at 2 s. The path so far is drawn after
    the seek: the current block's path and its history (/scene/path, /scene/path_history),
    measured 2071 red pixels at 6 s, 139 at 2 s."""
    result, _ = view
    during, before = (load["three_d"]["colors"] for load in result["jobs"]["cycle"])
    assert during["path"]["away"] > 70, during["path"]
    assert before["path"]["away"] < 15, before["path"]
    assert during["path"]["count"] > 1000 > before["path"]["count"] > 60, (during["path"], before["path"])
    assert min(s["reference"]["count"] for s in (during, before)) > 2000, (during["reference"], before["reference"])


def test_the_readme_shows_the_screenshots_the_render_check_writes():
    """Every picture the render check writes for the README (DOCS_SHOTS) is in docs/images/ as a
    PNG of the app's 1600 x 1000 window or its 3D panel, and the README links all three, the
    learning view as a picture."""
    readme = (ROOT / "README.md").read_text()
    assert sorted(DOCS_SHOTS.values()) == ["cycle-3d-6s.png", "cycle-view-6s.png", "learning-view.png"]
    for name in DOCS_SHOTS.values():
        head = (DOCS_IMAGES / name).read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n", name
        width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
        if name == "cycle-3d-6s.png":       # the 3D panel's canvas alone: part of the window
            assert width < 1600 and height < 1000, (name, width, height)
        else:
            assert (width, height) == (1600, 1000), (name, width, height)
        assert f"docs/images/{name}" in readme, name
    assert re.search(r"!\[[^\]]+\]\(docs/images/learning-view\.png\)", readme)
