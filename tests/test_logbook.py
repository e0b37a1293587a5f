"""MCAP cycle logs: schemas, exact counts, an independent TypeScript reader, crash safety,
and the shipped Foxglove layout's paths."""
from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from jsonschema.validators import validator_for

from cycle_runner.logbook import (
    CONTROLLER_FIELDS, DECIMALS, JOINT_FIELDS, RATES, SCENE_ROW_FIELDS, TOPIC_TABLE, TOPICS, CycleLog,
    encode_cycle, read_messages, read_topic_counts, remove_stale_parts, schema_bytes, write_cycle,
)
from cycle_runner.record import SIGNALS, CycleRecord
from cycle_runner.robot import ArmModel

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
from _mcap_checks import OFFICIAL, SCHEMAS, VENDORED, node_counts  # noqa: E402
LAYOUT = ROOT / "layouts" / "cycle-runner.foxglove-layout.json"
ORIGIN = 1_700_000_000_000_000_000
# A scene topic's number is its value rounded to 1e-6 (logbook.SCENE_FORMAT, "%.6f"): within
# half of it (and the float64 rounding of the value itself).
SCENE_ROUNDING = 0.5e-6 + 1e-15
STEPS = 300


# ----------------------------------------------------------------------------- stubs

def make_arm() -> ArmModel:
    n = 4
    z = np.zeros(n)
    return ArmModel(
        dh=np.array([[0.0, math.pi / 2, 0.25, 0.0], [0.15, 0.0, 0.0, 0.0],
                     [0.15, 0.0, 0.0, -math.pi / 2], [0.05, 0.0, 0.0, 0.0]]),
        mass=np.array([0.45, 0.30, 0.50, 0.10]), com=np.zeros((n, 3)), inertia=np.zeros((n, 6)),
        gravity=np.array([0.0, 0.0, -9.81]), tool_point=np.array([0.02, 0.0, -0.01]),
        stiffness=np.full(n, 300.0), spring_damping=z, motor_inertia=z, motor_viscous=z,
        motor_coulomb=z, link_viscous=z, link_coulomb=z, tau_max=np.array([6.0, 8.4, 6.0, 6.0]),
        joint_limits=np.tile([-3.0, 3.0], (n, 1)), name="stub4",
    )


def stub_link_transforms(arm, q):
    """Standard DH, the signature robot.link_transforms will have: poses of link1..n in base."""
    out = np.empty((arm.ndof, 4, 4))
    T = np.eye(4)
    for i, (a, alpha, d, off) in enumerate(arm.dh):
        th = q[i] + off
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(alpha), math.sin(alpha)
        A = np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                      [0, sa, ca, d], [0, 0, 0, 1.0]])
        T = T @ A
        out[i] = T
    return out


def stub_tool(arm, q):
    return (stub_link_transforms(arm, q)[-1] @ np.append(arm.tool_point, 1.0))[:3]


def make_record(arm, steps=STEPS, capacity=None, seed=1) -> CycleRecord:
    rng = np.random.default_rng(seed)
    n = arm.ndof
    rec = CycleRecord.allocate(capacity or steps, n)
    dt = 1e-3
    for k in range(steps):          # the way the co-simulation loop fills it: row by row
        t = k * dt
        rec.t[k] = t
        rec.q_ref[k] = 0.3 * np.sin(2 * np.pi * 2 * t + np.arange(n))
        rec.dq_ref[k] = 0.3 * 4 * np.pi * np.cos(2 * np.pi * 2 * t + np.arange(n))
        rec.ddq_ref[k] = -0.3 * (4 * np.pi) ** 2 * np.sin(2 * np.pi * 2 * t + np.arange(n))
        rec.q[k] = rec.q_ref[k] + 1e-3 * rng.standard_normal(n)
        rec.dq[k] = rec.dq_ref[k]
        rec.q_link[k] = rec.q[k] - 0.01
        rec.dq_link[k] = rec.dq[k]
        rec.tool[k] = stub_tool(arm, rec.q_link[k])
        rec.tool_ref[k] = stub_tool(arm, rec.q_ref[k])
        rec.tau[k] = rng.standard_normal(n)
        rec.tau_applied[k] = np.clip(rec.tau[k], -arm.tau_max, arm.tau_max)
        rec.sigma[k] = 1e-3 * rng.standard_normal(n)
        rec.adaptive_gain[k] = 450 + k
        rec.fuzzy[k] = 0.1
        rec.disturbance[k] = 0.5
        rec.F_contact[k] = (-12.0, -16.0, 0.0) if 150 <= k < 220 else (0.0, 0.0, 0.0)
        rec.energy[k] = 1.0 + t
        rec.saturated[k, 1] = 100 <= k < 120
        rec.saturated[k, 3] = k >= 250
        rec.rows = k + 1
    return rec


OPTS = dict(link_transforms=stub_link_transforms, scene_rate_hz=50.0, )

# 300 rows at 1 ms: numeric every row; scene rows 0, 20, ..., 280 and the last (299) = 16;
# the constant scene entities (links, reference curve, magnified error) once; /log events: start, j2 on,
# j2 off, j4 on, end = 5; the path's history at scene frames 0, 25, ... (0.5 s at 50 Hz) = 1.
# /contact/force holds its runs of equal values (0, the push's plateau at rows 150-219, 0):
# their first and last rows 0, 149, 150, 219, 220, 299 = 6.
PER_RATE = {"numeric": 300, "scene": 16, "once": 1, "events": 5, "blocks": 1}
EXPECTED = {t.name: PER_RATE[t.rate] for t in TOPIC_TABLE} | {"/contact/force": 6}
FOXGLOVE_TOPICS = [t.name for t in TOPIC_TABLE if t.schema.startswith("foxglove.")]


@pytest.fixture(scope="module")
def arm():
    return make_arm()


@pytest.fixture(scope="module")
def logged(tmp_path_factory, arm):
    folder = tmp_path_factory.mktemp("logs")
    path = folder / "cycle-01.mcap"
    rec = make_record(arm)
    meta = {"scenario": {"name": "stub", "seed": "7"}, "fmus": {"controller_guid": "{abc}"}}
    with CycleLog(path, meta, [("scenario.yaml", b"name: stub\n", "application/yaml")],
                  log_time_origin_ns=ORIGIN) as log:
        stats = write_cycle(log, rec, arm, 1, ORIGIN, **OPTS)
    msgs = list(read_messages(path))
    return path, rec, stats, msgs


# ----------------------------------------------------------------------------- record

def test_allocate_shapes_and_dtypes():
    r = CycleRecord.allocate(10, 3)
    assert r.rows == 0 and r.capacity == 10 and r.ndof == 3
    assert r.q.shape == (10, 3) and r.tool.shape == (10, 3) and r.F_contact.shape == (10, 3)
    assert r.t.shape == (10,) and r.energy.shape == (10,)
    assert r.saturated.dtype == bool and r.q.dtype == np.float64
    assert len(CycleRecord.signal_names()) == 20 and r.F_hat.shape == (10, 3)
    r.rows = 4
    assert r.done().q.shape == (4, 3)


# ----------------------------------------------------------------------------- counts

def test_counts_exact(logged):
    path, _, stats, _ = logged
    assert read_topic_counts(path) == EXPECTED
    assert stats.counts == EXPECTED
    assert stats.messages == sum(EXPECTED.values()) == 995


def test_early_stop_counts(tmp_path, arm):
    rec = make_record(arm, steps=250, capacity=400)
    path = tmp_path / "c.mcap"
    with CycleLog(path) as log:
        write_cycle(log, rec, arm, 3, ORIGIN, **OPTS)
    counts = read_topic_counts(path)
    # scene rows 0..240 step 20 (13) + last row 249 = 14; links and reference curve once
    # /log: start, j2 on, j2 off, stopped early (j4 saturates only after step 250) = 4
    # /contact/force: rows 0, 149, 150, 219, 220 and the last, 249 = 6
    per_rate = {"numeric": 250, "scene": 14, "once": 1, "events": 4, "blocks": 1}
    assert counts == {t.name: per_rate[t.rate] for t in TOPIC_TABLE} | {"/contact/force": 6}
    logs = [m[3] for m in read_messages(path, ["/log"])]
    assert logs[-1]["level"] == 3
    assert logs[-1]["message"].startswith("cycle 3 stopped early: 250 of 400 steps")


def test_times_start_at_origin(logged):
    _, rec, _, msgs = logged
    assert min(m[2] for m in msgs) == ORIGIN
    assert max(m[2] for m in msgs) == ORIGIN + 299_000_000
    js = [m for m in msgs if m[0] == "/joint_states"]
    assert js[123][3]["timestamp"] == {"sec": 1_700_000_000, "nsec": 123_000_000}
    assert js[123][2] == ORIGIN + 123_000_000
    # log times never go backwards in the file
    lts = [m[2] for m in msgs]
    assert lts == sorted(lts)


def test_metadata_and_attachment(logged):
    from mcap.reader import make_reader
    path = logged[0]
    with open(path, "rb") as f:
        r = make_reader(f)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        att = [(a.name, a.media_type, a.data) for a in r.iter_attachments()]
    assert meta["scenario"] == {"name": "stub", "seed": "7"}
    assert meta["fmus"] == {"controller_guid": "{abc}"}
    assert meta["cycle"]["cycle_index"] == "1"
    assert meta["cycle"]["rows"] == "300" and meta["cycle"]["rows_planned"] == "300"
    assert meta["cycle"]["saturated_steps"] == "j1 0, j2 20, j3 0, j4 50"
    # The installed mcap, whatever pyproject's range (>=1.2,<2) resolved to.
    from importlib.metadata import version
    assert meta["logbook"]["mcap"] == version("mcap")
    assert att == [("scenario.yaml", "application/yaml", b"name: stub\n")]


# ----------------------------------------------------------------------------- schemas

def test_foxglove_messages_validate_against_official_schemas(logged):
    path, _, _, msgs = logged
    validators = {}
    checked = 0
    for topic, schema_name, _, data in msgs:
        if not schema_name.startswith("foxglove."):
            continue
        if schema_name not in validators:
            schema = json.loads((SCHEMAS / (schema_name.split(".", 1)[1] + ".json")).read_text())
            validators[schema_name] = validator_for(schema)(schema)
        errors = list(validators[schema_name].iter_errors(data))
        assert errors == [], f"{topic}: {errors[0].message}"
        checked += 1
    assert checked == sum(EXPECTED[t] for t in FOXGLOVE_TOPICS) == 16 * 5 + 3 + 5 + 1
    assert sorted(validators) == ["foxglove.FrameTransforms", "foxglove.Log", "foxglove.PoseInFrame",
                                  "foxglove.SceneUpdate"]


def test_schema_records_carry_official_text(logged):
    from mcap.reader import make_reader
    with open(logged[0], "rb") as f:
        summary = make_reader(f).get_summary()
    by_name = {s.name: s for s in summary.schemas.values()}
    assert len(by_name) == len(set(TOPICS.values())) == 8
    for name, s in by_name.items():
        assert s.encoding == "jsonschema"
        if name.startswith("foxglove."):
            assert s.data == (SCHEMAS / (name.split(".", 1)[1] + ".json")).read_bytes()
    assert {c.topic: by_name_of(summary, c) for c in summary.channels.values()} == TOPICS
    assert {c.message_encoding for c in summary.channels.values()} == {"json"}


def by_name_of(summary, channel):
    return summary.schemas[channel.schema_id].name


@pytest.mark.skipif(not OFFICIAL.is_dir(),
                    reason="no copy of foxglove-sdk's schemas/jsonschema beside the checkout "
                           "(the vendored copies are checked instead)")
def test_vendored_schemas_are_the_official_files():
    names = sorted(p.name for p in VENDORED.glob("*.json"))
    assert names == ["FrameTransforms.json", "Log.json", "PoseInFrame.json", "SceneUpdate.json"]
    for n in names:
        assert (VENDORED / n).read_bytes() == (OFFICIAL / n).read_bytes()


def test_project_messages_validate_against_their_schemas(logged):
    from mcap.reader import make_reader
    with open(logged[0], "rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {s.name: json.loads(s.data) for s in summary.schemas.values()}
    checked = 0
    for topic, name, _, data in logged[3][::7]:
        if name.startswith("cycle_runner."):
            s = schemas[name]
            assert list(validator_for(s)(s).iter_errors(data)) == []
            checked += 1
    assert checked > 100


# ----------------------------------------------------------------------------- content

def test_tf_chain_reproduces_forward_kinematics(logged, arm):
    _, rec, _, msgs = logged
    tf = [m[3] for m in msgs if m[0] == "/tf"]
    row = 140                                   # 8th scene frame
    chain = tf[7]["transforms"]
    assert [(t["parent_frame_id"], t["child_frame_id"]) for t in chain] == [
        ("base", "link1"), ("link1", "link2"), ("link2", "link3"), ("link3", "link4"), ("link4", "tool")]
    T = np.eye(4)
    for t in chain:
        x, y, z, w = (t["rotation"][k] for k in "xyzw")
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        A = np.eye(4)
        A[:3, :3] = R
        A[:3, 3] = [t["translation"][k] for k in "xyz"]
        T = T @ A
    ref = stub_link_transforms(arm, rec.q_link[row])
    # to the scene topics' resolution (SCENE_ROUNDING for each number) compounded over the
    # chain's five transforms: a few um, a few urad
    assert np.abs(T[:3, 3] - rec.tool[row]).max() < 3e-6
    assert np.abs(T[:3, :3] - ref[-1][:3, :3]).max() < 1e-5
    pose = [m[3] for m in msgs if m[0] == "/tool/pose"][7]["pose"]
    assert np.abs(np.array([pose["position"][k] for k in "xyz"]) - rec.tool[row]).max() <= SCENE_ROUNDING


def test_link_entities_end_at_their_frame_origins(logged, arm):
    """Each link's polyline, drawn in its own frame, starts at the parent frame's origin."""
    _, rec, _, msgs = logged
    upd = [m[3] for m in msgs if m[0] == "/scene/links"][0]
    ents = {e["id"]: e for e in upd["entities"]}
    assert sorted(ents) == ["link1", "link2", "link3", "link4", "tool"]
    assert all(e["frame_locked"] for e in ents.values())
    T = stub_link_transforms(arm, rec.q_link[60])
    for i in range(1, 4):
        p0 = ents[f"link{i + 1}"]["lines"][0]["points"][0]
        in_base = T[i] @ np.array([p0["x"], p0["y"], p0["z"], 1.0])
        assert np.abs(in_base[:3] - T[i - 1][:3, 3]).max() < 1e-9


def test_contact_arrow_and_path(logged):
    _, rec, _, msgs = logged
    contact = [m[3] for m in msgs if m[0] == "/scene/contact"]
    arrows = [len(u["entities"][0]["arrows"]) if u["entities"] else 0 for u in contact]
    assert arrows == [0] * 8 + [1] * 3 + [0] * 5        # force on for steps 150..219: frames 160, 180, 200
    # without a push the arrow entity is deleted, not sent empty
    assert [u["deletions"][0]["id"] for u in contact if not u["entities"]] == ["contact_force"] * 13
    a = contact[8]["entities"][0]["arrows"][0]
    assert a["shaft_length"] + a["head_length"] == pytest.approx(20.0 * 0.005)
    # the path of the current block, replaced every frame: frames 0..k of the block (16 frames,
    # all in the first 25-frame block); its history holds frame 0 alone; the reference curve once
    path = [m[3] for m in msgs if m[0] == "/scene/path"]
    assert [[e["id"] for e in u["entities"]] for u in path] == [["path"]] * 16
    assert all(e["lifetime"] == {"sec": 0, "nsec": 0} for u in path for e in u["entities"])
    refc = [m[3] for m in msgs if m[0] == "/scene/reference"]
    assert len(refc) == 1 and [e["id"] for e in refc[0]["entities"]] == ["reference"]
    ref_line = refc[0]["entities"][0]["lines"][0]
    assert len(ref_line["points"]) == 16 and ref_line["scale_invariant"] and ref_line["thickness"] == 8.0
    rows = list(range(0, 300, 20)) + [299]
    for k in range(16):
        line = path[k]["entities"][0]["lines"][0]
        pts = np.array([(p["x"], p["y"], p["z"]) for p in line["points"]])
        assert np.abs(pts - rec.tool[rows[:k + 1]]).max() <= SCENE_ROUNDING
        assert line["scale_invariant"] and line["thickness"] == 3.0
    (hist,) = [m[3] for m in msgs if m[0] == "/scene/path_history"]
    (p,) = hist["entities"][0]["lines"][0]["points"]
    assert np.abs(np.array([p["x"], p["y"], p["z"]]) - rec.tool[0]).max() <= SCENE_ROUNDING


def test_path_and_history_show_the_whole_path_traced_so_far(arm):
    """At any scene frame the latest /scene/path message and the latest /scene/path_history one
    (what Foxglove shows after a seek) hold the tool points from the start to that frame, once
    each but for the block's first, which both hold."""
    from cycle_runner.logbook import cycle_frame, encode_scene_path, encode_scene_path_history
    rec = make_record(arm, steps=1300)
    c = cycle_frame(rec, arm, 1, ORIGIN, **OPTS)
    times, texts = encode_scene_path(c)
    htimes, htexts = encode_scene_path_history(c)
    assert len(times) == 66 and len(htimes) == 3         # frames 0, 25, 50 (0.5 s at 50 Hz)

    def points(text):
        (line,) = json.loads(text)["entities"][0]["lines"]
        return [(p["x"], p["y"], p["z"]) for p in line["points"]]
    hist = [points(t) for t in htexts]
    for k, (t, text) in enumerate(zip(times, texts)):
        h = hist[max(i for i, ht in enumerate(htimes) if ht <= t)]
        recent = points(text)
        assert h[-1] == recent[0]
        got = np.array(h + recent[1:])
        assert got.shape == (k + 1, 3) and np.abs(got - rec.tool[c.scene_rows[:k + 1]]).max() <= SCENE_ROUNDING


def test_magnified_error_trace_and_colours(logged):
    """/scene/error: once, the reference plus ten times the tool error at the scene rows,
    labelled with its factor at the largest error; path and error colours are no link's."""
    from cycle_runner.foxglove_scene import CONTACT_COLOR, LINK_COLORS
    from cycle_runner.logbook import ERROR_COLOR, ERROR_MAGNIFICATION, PATH_COLOR, REFERENCE_COLOR
    _, rec, _, msgs = logged
    upd = [m[3] for m in msgs if m[0] == "/scene/error"]
    assert len(upd) == 1 and [e["id"] for e in upd[0]["entities"]] == ["error-x10"]
    ent = upd[0]["entities"][0]
    assert ERROR_MAGNIFICATION == 10.0 and ent["lifetime"] == {"sec": 0, "nsec": 0}
    rows = list(range(0, 300, 20)) + [299]
    pts = np.array([(p["x"], p["y"], p["z"]) for p in ent["lines"][0]["points"]])
    want = rec.tool_ref[rows] + 10.0 * (rec.tool[rows] - rec.tool_ref[rows])
    assert pts.shape == (16, 3) and np.abs(pts - want).max() <= SCENE_ROUNDING
    (label,) = ent["texts"]
    assert label["text"] == "tool error x10"
    k = int(np.argmax(np.linalg.norm(rec.tool[rows] - rec.tool_ref[rows], axis=1)))
    at = label["pose"]["position"]
    assert np.abs(np.array([at["x"], at["y"], at["z"] - 0.015]) - want[k]).max() <= SCENE_ROUNDING
    colour = ent["lines"][0]["color"]
    assert (colour["r"], colour["g"], colour["b"]) == ERROR_COLOR
    path_colour = [m[3] for m in msgs if m[0] == "/scene/path"][3]["entities"][0]["lines"][0]["color"]
    ref_colour = [m[3] for m in msgs if m[0] == "/scene/reference"][0]["entities"][0]["lines"][0]["color"]
    assert (ref_colour["r"], ref_colour["g"], ref_colour["b"]) == REFERENCE_COLOR
    assert (path_colour["r"], path_colour["g"], path_colour["b"]) == PATH_COLOR
    for c in (PATH_COLOR, ERROR_COLOR):
        for other in (*LINK_COLORS, CONTACT_COLOR, REFERENCE_COLOR):
            assert np.abs(np.subtract(c, other)).max() >= 0.3, (c, other)


def test_writer_process_writes_the_bytes_of_an_inline_write(tmp_path, arm):
    """A cycle written by the run's writer process (beside the next cycle) is the file the
    same call writes in-process, byte for byte; the process dies with its run."""
    from cycle_runner.log_writer import LogWriter
    from cycle_runner.logbook import write_cycle_file
    rec = make_record(arm)
    meta = {"scenario": {"name": "stub"}}
    write_cycle_file(tmp_path / "inline.mcap", rec, arm, 3, ORIGIN, metadata=meta, **OPTS)
    writer = LogWriter()
    try:
        pending = writer.submit(tmp_path / "child.mcap", rec, arm, 3, ORIGIN, metadata=meta, **OPTS)
        rec.q[:] = np.nan                 # the caller goes on with its arrays: the writer has a copy
        assert pending.wait() == tmp_path / "child.mcap"
        assert pending.stats.counts == EXPECTED
        child_pid = writer.pid
        assert child_pid != os.getpid()
    finally:
        writer.close()
    assert (tmp_path / "child.mcap").read_bytes() == (tmp_path / "inline.mcap").read_bytes()
    assert sorted(q.name for q in tmp_path.iterdir()) == ["child.mcap", "inline.mcap"]


def test_writer_process_dies_with_its_run(tmp_path):
    """A run killed by SIGKILL takes its writer process with it (no file it did not report)."""
    code = ("import sys; sys.path[:0] = [%r]\n"
            "from cycle_runner.log_writer import LogWriter\n"
            "w = LogWriter(); print(w.pid, flush=True); sys.stdin.read()\n" % str(ROOT))
    p = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        child = int(p.stdout.readline())
        os.kill(child, 0)                                  # alive
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
        deadline = time.monotonic() + 30
        while Path(f"/proc/{child}").exists() and "Z" not in _proc_state(child):
            assert time.monotonic() < deadline, "the writer outlived its run"
            time.sleep(0.02)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def _proc_state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return "gone"


def test_log_events(logged):
    logs = [m[3] for m in logged[3] if m[0] == "/log"]
    assert [(l["level"], l["timestamp"]["nsec"]) for l in logs] == [
        (2, 0), (3, 100_000_000), (2, 120_000_000), (3, 250_000_000), (2, 299_000_000)]
    assert logs[2]["message"] == "j2 saturation ended after 20.0 ms"
    assert logs[-1]["message"] == "cycle 1 end: 300 steps, t = 0.2990 s; saturated steps: j1 0, j2 20, j3 0, j4 50"


def test_non_finite_values_become_null(tmp_path, arm):
    rec = make_record(arm, steps=60)
    rec.q[10, 2] = np.nan
    rec.q_link[20, 0] = np.inf               # scene frame 20 is skipped
    path = tmp_path / "nan.mcap"
    with CycleLog(path) as log:
        write_cycle(log, rec, arm, 1, ORIGIN, **OPTS)
    from mcap.reader import make_reader

    def strict(s):
        raise ValueError(s)
    with open(path, "rb") as f:
        raw = [(c.topic, json.loads(m.data, parse_constant=strict)) for _, c, m in make_reader(f).iter_messages()]
    js = [d for t, d in raw if t == "/joint_states"]
    # left out (Foxglove 1.48 cannot read a nullable number type), the rest of the joint kept
    assert "position" not in js[10]["joints"][2] and "error_mrad" not in js[10]["joints"][2]
    assert js[10]["joints"][2]["velocity"] == round(rec.dq[10, 2], DECIMALS["rad/s"])
    assert js[10]["joints"][1]["position"] == round(rec.q[10, 1], DECIMALS["rad"])
    assert all("position" in j for j in js[9]["joints"])
    with open(path, "rb") as f:
        schema = {s.name: json.loads(s.data) for s in make_reader(f).get_summary().schemas.values()}
    s = schema["cycle_runner.JointStates"]
    assert list(validator_for(s)(s).iter_errors(js[10])) == []
    assert sum(1 for t, _ in raw if t == "/tf") == 3     # rows 0, 40, 59 (20 skipped)


# ----------------------------------------------------------------------------- second reader

def test_typescript_reader_agrees(logged):
    path = logged[0]
    res = node_counts(path)
    py = read_topic_counts(path)
    assert res["indexed"] == py
    assert res["stream"] == py
    assert res["statistics"] == py
    assert res["messages"] == 995
    assert res["json_errors"] == 0
    assert res["schemas"]["/tf"] == ["foxglove.FrameTransforms", "jsonschema", "json"]
    assert sorted(res["metadata"]) == ["cycle", "fmus", "logbook", "scenario"]
    assert res["attachments"] == ["scenario.yaml"]


# ----------------------------------------------------------------------------- crash safety

def test_exception_leaves_no_mcap(tmp_path, arm):
    rec = make_record(arm, steps=50)
    path = tmp_path / "cycle-02.mcap"
    with pytest.raises(RuntimeError, match="boom"):
        with CycleLog(path) as log:
            write_cycle(log, rec, arm, 2, ORIGIN, **OPTS)
            raise RuntimeError("boom")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError, match="boom"):
        with CycleLog(path, keep_part_on_error=True) as log:
            write_cycle(log, rec, arm, 2, ORIGIN, **OPTS)
            raise RuntimeError("boom")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cycle-02.mcap.part"]
    assert remove_stale_parts(tmp_path) == [tmp_path / "cycle-02.mcap.part"]
    assert list(tmp_path.iterdir()) == []


CHILD = textwrap.dedent("""
    import sys, numpy as np
    sys.path[:0] = [{root!r}, {tests!r}]
    from test_logbook import make_arm, make_record, OPTS, ORIGIN
    from cycle_runner.logbook import CycleLog, write_cycle
    arm = make_arm()
    rec = make_record(arm)
    folder = sys.argv[1]
    with CycleLog(folder + "/cycle-01.mcap") as log:
        write_cycle(log, rec, arm, 1, ORIGIN, **OPTS)
    with CycleLog(folder + "/cycle-02.mcap", chunk_size=4096) as log:
        write_cycle(log, rec, arm, 2, ORIGIN, **OPTS)
        cid = log.channel("/joint_states", "cycle_runner.JointStates")
        data = b'{{"timestamp":{{"sec":0,"nsec":0}},"energy":0,"joints":[]}}'
        print("writing", flush=True)
        k = 0
        while True:                      # still writing when the parent kills us
            log.write(cid, ORIGIN + k, data)
            k += 1
""")


def test_sigkill_mid_write_leaves_finished_cycles_only(tmp_path):
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(root=str(ROOT), tests=str(TESTS)))
    out = tmp_path / "logs"
    out.mkdir()
    p = subprocess.Popen([sys.executable, str(script), str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "writing"
        part = out / "cycle-02.mcap.part"
        deadline = time.monotonic() + 60
        while part.stat().st_size < 200_000:          # chunks of 4 KiB are reaching the disk
            assert p.poll() is None, "the child died before it was killed"
            assert time.monotonic() < deadline, "the child wrote too slowly"
            time.sleep(0.005)
        os.kill(p.pid, signal.SIGKILL)
        assert p.wait(timeout=30) == -signal.SIGKILL
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert sorted(q.name for q in out.iterdir()) == ["cycle-01.mcap", "cycle-02.mcap.part"]
    assert read_topic_counts(out / "cycle-01.mcap") == EXPECTED


# ----------------------------------------------------------------------------- layout

_TOKEN = re.compile(r'\.(\w+)|\[:\]|\{(\w+)==("[^"]*"|-?[\d.]+)\}')


def eval_path(message, path: str) -> list:
    """Foxglove message path (the subset the layout uses) on one decoded message."""
    vals = [message]
    pos = 0
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        assert m, f"cannot parse {path!r} at {path[pos:]!r}"
        pos = m.end()
        if m.group(1):
            vals = [v[m.group(1)] for v in vals if isinstance(v, dict) and m.group(1) in v]
        elif m.group(0) == "[:]":
            vals = [x for v in vals if isinstance(v, list) for x in v]
        else:
            key, want = m.group(2), json.loads(m.group(3))
            vals = [v for v in vals if isinstance(v, dict) and v.get(key) == want]
    return vals


def test_layout_structure_and_paths(logged):
    layout = json.loads(LAYOUT.read_text())
    assert sorted(layout) == ["configById", "globalVariables", "layout", "playbackConfig", "userNodes"]
    msgs = logged[3]
    first = {}
    for topic, _, _, data in msgs:
        first.setdefault(topic, []).append(data)
    kinds = {}
    n_paths = 0
    for pid, cfg in layout["configById"].items():
        kind = pid.split("!")[0]
        kinds[kind] = kinds.get(kind, 0) + 1
        if kind == "Plot":
            for p in cfg["paths"]:
                topic, _, rest = p["value"].partition(".")
                assert topic in first, f"{pid}: topic {topic} is not logged"
                got = eval_path(first[topic][-1], "." + rest)
                assert len(got) == 1 and isinstance(got[0], (int, float)), f"{pid}: {p['value']} -> {got}"
                n_paths += 1
        elif kind == "3D":
            assert cfg["followTf"] == "base"
            # the 3D panel shows every scene and pose topic
            assert sorted(t for t, v in cfg["topics"].items() if v["visible"]) == sorted(
                t.name for t in TOPIC_TABLE if t.schema in ("foxglove.SceneUpdate", "foxglove.PoseInFrame"))
        elif kind == "RosOut":     # the Log panel
            assert cfg["topicToRender"] == "/log"
    assert kinds == {"3D": 1, "Plot": 5, "RosOut": 1}
    assert n_paths == 20
    # every panel id in configById appears once in the layout tree
    ids = re.findall(r'"([A-Za-z0-9]+![a-z0-9]+)"', json.dumps(layout["layout"]))
    assert sorted(ids) == sorted(layout["configById"])


def test_default_kinematics_is_robot_link_transforms(tmp_path):
    """Without link_transforms=..., write_cycle uses cycle_runner.robot's (batched over rows)."""
    from cycle_runner import robot
    arm = robot.paper_4dof_arm()
    rec = make_record(arm)
    path = tmp_path / "real.mcap"
    with CycleLog(path) as log:
        write_cycle(log, rec, arm, 1, ORIGIN, scene_rate_hz=50.0, )
    assert read_topic_counts(path) == EXPECTED
    tf = [m[3] for m in read_messages(path, ["/tf"])][7]["transforms"]
    T0 = robot.link_transforms(arm, rec.q_link[140])
    t = tf[0]["translation"]
    assert np.abs(np.array([t["x"], t["y"], t["z"]]) - T0[0][:3, 3]).max() < 1e-9
    assert np.abs(stub_link_transforms(arm, rec.q_link[140]) - T0).max() < 1e-12


def test_every_topic_the_layout_uses_is_in_the_topic_table():
    layout = json.loads(LAYOUT.read_text())
    used = set()
    for pid, cfg in layout["configById"].items():
        used.update(p["value"].partition(".")[0] for p in cfg.get("paths", []))
        used.update(cfg.get("topics", {}))
        if "topicToRender" in cfg:
            used.add(cfg["topicToRender"])
    assert used and used <= set(TOPICS), sorted(used - set(TOPICS))


# ----------------------------------------------------------------------------- the topic table

def test_topic_table_declarations_are_consistent():
    names = [t.name for t in TOPIC_TABLE]
    assert len(set(names)) == len(names) and list(TOPICS) == names
    assert len({t.encode for t in TOPIC_TABLE}) == len(TOPIC_TABLE)   # one encoder per topic
    assert set(SCENE_ROW_FIELDS) <= set(SIGNALS)
    for t in TOPIC_TABLE:
        assert t.rate in RATES
        assert t.reads and set(t.reads) <= set(SIGNALS), (t.name, set(t.reads) - set(SIGNALS))
        json.loads(schema_bytes(t.schema))            # a schema, official or the project's


def _payloads(rec, arm):
    msgs, _, _ = encode_cycle(rec, arm, 1, ORIGIN, **OPTS)
    out = {t.name: [] for t in TOPIC_TABLE}
    for _, topic, data in msgs:
        out[topic].append(data)
    return out


def _perturbed(rec, name):
    out = CycleRecord(**{f: getattr(rec, f).copy() for f in SIGNALS}, rows=rec.rows)
    a = getattr(out, name)
    if a.dtype == bool:
        a[:] = ~a
    elif name == "t":
        a *= 1.5                                  # still increasing: every time stamp moves
    else:
        a += 0.01 * (1.0 + np.abs(a))
    return out


@pytest.mark.parametrize("signal", SIGNALS)
def test_a_topic_changes_only_with_the_record_fields_it_declares(arm, signal):
    """Changing one record field changes exactly the topics whose `reads` name it (for these
    records every declared field shows in the messages)."""
    # pushed at rows 150..219, saturating twice; 700 rows: the path's history has two messages
    rec = make_record(arm, steps=700)
    before, after = _payloads(rec, arm), _payloads(_perturbed(rec, signal), arm)
    changed = {t for t in TOPICS if before[t] != after[t]}
    declared = {t.name for t in TOPIC_TABLE if signal in t.reads}
    assert changed == declared


# ----------------------------------------------------------------------------- fixed-width numbers

def test_fixed_width_numbers_round_trip_to_nine_digits():
    from cycle_runner.json_columns import FLOAT_WIDTH, Columns, render, render_all
    rng = np.random.default_rng(3)
    edge = [0.0, -0.0, 1.0, 10.0, 1000.0, 9.999999995, 9.9999999949, 123456789.5, 0.1, 0.3,
            1e-99, 1.5e-100, 5e-324, 1e99, 1e100, -2.5e300, np.nan, np.inf, -np.inf]
    x = np.concatenate([rng.standard_normal(5000) * 10.0 ** rng.integers(-40, 40, 5000), edge])
    sat = x > 0
    cols = Columns('{"t":{"sec":%s,"nsec":%s},"v":%s,"b":%s}', [np.arange(len(x)) // 7, np.arange(len(x)) * 3, x, sat])
    fixed, fits = render(cols)
    assert fixed.shape[1] == len(fixed[0].tobytes())
    assert fits.sum() == len(x) - 5          # 1e100, -2.5e300 and the three non-finite: row by row
    for i, data in enumerate(render_all(cols)):
        d = json.loads(data)
        assert d["t"] == {"sec": i // 7, "nsec": 3 * i} and d["b"] == bool(sat[i])
        if not np.isfinite(x[i]):
            assert "v" not in d
        elif abs(x[i]) < 1e-99:
            assert d["v"] == 0.0                 # below the two-digit exponent: written as 0
        else:
            assert abs(d["v"] - x[i]) <= 5.0000001e-9 * abs(x[i]), (x[i], data)
    # every fixed-width number takes the same 15 characters
    assert render_all(Columns("[%s]", [np.array([1.0, -2e-7, 0.0])])) == [
        b"[ 1.00000000e+00]", b"[-2.00000000e-07]", b"[ 0.00000000e+00]"]
    assert FLOAT_WIDTH == 15


def test_second_cycle_reuses_the_block_and_writes_the_same_messages(tmp_path, arm):
    """The block of numeric records kept from the previous cycle gives the messages a fresh one gives."""
    from cycle_runner import logbook
    first, second = make_record(arm, seed=1), make_record(arm, seed=2)
    second.adaptive_gain[:] += 7.0
    second.saturated[:] = ~second.saturated
    with CycleLog(tmp_path / "a.mcap") as log:
        write_cycle(log, first, arm, 1, ORIGIN, **OPTS)
    with CycleLog(tmp_path / "b.mcap") as log:
        write_cycle(log, second, arm, 2, ORIGIN, **OPTS)
    logbook._BLOCKS.clear()
    with CycleLog(tmp_path / "c.mcap") as log:
        write_cycle(log, second, arm, 2, ORIGIN, **OPTS)
    b, c = list(read_messages(tmp_path / "b.mcap")), list(read_messages(tmp_path / "c.mcap"))
    assert b == c and sum(1 for m in b if m[0] == "/joint_states") == 300
    ctl = [m[3] for m in b if m[0] == "/controller"]
    assert ctl[10]["joints"][2]["adaptive_gain"] == round(second.adaptive_gain[10, 2], DECIMALS["gain"])
    assert ctl[110]["joints"][1]["saturated"] is False       # saturated in the first record


def test_many_chunks_read_alike_by_both_readers(tmp_path, arm):
    from mcap.reader import make_reader
    path = tmp_path / "chunks.mcap"
    with CycleLog(path, chunk_size=16384) as log:
        write_cycle(log, make_record(arm), arm, 1, ORIGIN, **OPTS)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) > 30
    starts = [ci.message_start_time for ci in summary.chunk_indexes]
    assert starts == sorted(starts)
    assert read_topic_counts(path) == EXPECTED
    res = node_counts(path)
    assert res["indexed"] == res["stream"] == res["statistics"] == EXPECTED
    assert res["json_errors"] == 0


def test_held_runs_keep_the_ends_of_each_run_of_equal_values():
    from cycle_runner.json_columns import Columns
    sec, nsec = np.zeros(9, np.int64), np.arange(9) * 1_000_000     # the stamps never count
    x = np.array([0.0, 0.0, 0.0, 1.0, 1.0004, 1.0, np.nan, np.nan, 2.0])
    from cycle_runner import logbook
    keep = logbook.held_runs(Columns('{"s":%s,"n":%s,"x":%s}', [sec, nsec, x], (None, None, 3)))
    # 1.0004 is 1.000 at the resolution; a non-finite value equals nothing
    assert keep.tolist() == [True, False, True, True, False, True, True, True, True]
    short = Columns('{"s":%s,"n":%s,"x":%s}', [sec[:2], nsec[:2], x[:2]], (None, None, 3))
    assert logbook.held_runs(short).tolist() == [True, True]      # two messages: both ends


def test_a_force_topic_is_one_table_line(tmp_path, arm, monkeypatch):
    """A 3-vector force field logged by one Topic line (force_encoder): every numeric row,
    its norm, the project schema validating it, read back by both readers."""
    from cycle_runner import logbook
    line = logbook.Topic("/contact/force_again", "cycle_runner.ContactForce", logbook.force_encoder("F_contact"),
                         ("t", "F_contact"), "numeric")
    monkeypatch.setattr(logbook, "TOPIC_TABLE", logbook.TOPIC_TABLE + (line,))
    rec = make_record(arm)
    path = tmp_path / "cycle-01.mcap"
    with CycleLog(path) as log:
        write_cycle(log, rec, arm, 1, ORIGIN, **OPTS)
    msgs = [m for m in read_messages(path, ["/contact/force_again"])]
    assert len(msgs) == 300 and msgs[0][1] == "cycle_runner.ContactForce"
    schema = json.loads(schema_bytes("cycle_runner.ContactForce"))
    validator = validator_for(schema)(schema)
    for k in (0, 160, 299):
        d = msgs[k][3]
        assert list(validator.iter_errors(d)) == []
        assert [d["force"][a] for a in "xyz"] == rec.F_contact[k].tolist()      # whole newtons here
        assert d["norm"] == round(float(np.linalg.norm(rec.F_contact[k])), DECIMALS["N"])
    assert node_counts(path)["indexed"]["/contact/force_again"] == 300
    with pytest.raises(ValueError, match="record field q has shape"):
        logbook.force_encoder("q")(logbook.cycle_frame(rec, arm, 1, ORIGIN, **OPTS))


def _expected_numbers(rec, rows):
    """Per numeric topic, (message path -> (record values at rows, unit)): what the log holds."""
    e = rec.q[rows] - rec.q_ref[rows]
    joint = {"error_mrad": 1e3 * e}
    out = {"/joint_states": {"energy": (rec.energy[rows], "J")}, "/controller": {}}
    for j in range(rec.ndof):
        for key, attr, unit in JOINT_FIELDS:
            out["/joint_states"][f"joints.{j}.{key}"] = ((joint[key] if key in joint else getattr(rec, attr)[rows])[:, j], unit)
        for key, attr, unit in CONTROLLER_FIELDS:
            out["/controller"][f"joints.{j}.{key}"] = (getattr(rec, attr)[rows][:, j], unit)
    err_mm = 1e3 * (rec.tool[rows] - rec.tool_ref[rows])
    out["/tool/error"] = {"norm_mm": (np.linalg.norm(err_mm, axis=1), "mm")}
    for i, a in enumerate("xyz"):
        out["/tool/error"][f"actual.{a}"] = (rec.tool[rows][:, i], "m")
        out["/tool/error"][f"error_mm.{a}"] = (err_mm[:, i], "mm")
    f = rec.F_contact[rows]
    out["/contact/force"] = {"norm": (np.linalg.norm(f, axis=1), "N")}
    out["/contact/force"].update({f"force.{a}": (f[:, i], "N") for i, a in enumerate("xyz")})
    out["/controller"].update({f"F_hat.{a}": (rec.F_hat[rows][:, i], "N") for i, a in enumerate("xyz")})
    return out


def _get(msg, path):
    for k in path.split("."):
        msg = msg[int(k)] if isinstance(msg, list) else msg[k]
    return msg


def test_numbers_are_the_record_at_the_stated_resolution(logged, arm):
    """Every number of the numeric topics is its record value rounded to the log's resolution
    (DECIMALS of its unit): within half a unit of the last decimal, and no more decimals written.
    Where a topic leaves rows out (held runs), the messages either side of the gap are equal and
    hold the record's value at every row between: the straight line a plot draws is the record."""
    _, rec, _, msgs = logged
    rec.F_hat[:] = 0.0        # the fixture's record has no estimate: its zeros
    by_topic, rows_of = {}, {}
    for topic, _, log_time, data in msgs:
        by_topic.setdefault(topic, []).append(data)
        rows_of.setdefault(topic, []).append(round((log_time - ORIGIN) / 1e6))
    all_rows = np.arange(rec.rows)
    expected = _expected_numbers(rec, all_rows)
    assert set(expected) == {t.name for t in TOPIC_TABLE if t.rate == "numeric"}
    assert rows_of["/contact/force"] == [0, 149, 150, 219, 220, 299]
    checked = 0
    for topic, fields in expected.items():
        got, rows = by_topic[topic], np.array(rows_of[topic])
        assert rows[0] == 0 and rows[-1] == rec.rows - 1 and (np.diff(rows) > 0).all(), topic
        gaps = np.flatnonzero(np.diff(rows) > 1)
        assert len(got) == rec.rows - int((np.diff(rows) - 1).sum())
        for path, (values, unit) in fields.items():
            d = DECIMALS[unit]
            logged_values = np.array([_get(m, path) for m in got])
            assert np.array_equal(logged_values[gaps], logged_values[gaps + 1]), (topic, path)
            held = logged_values[np.searchsorted(rows, all_rows, "right") - 1]
            assert np.abs(held - values).max() <= 0.5 * 10.0 ** -d * (1 + 1e-6) + 1e-12, (topic, path)
            assert np.array_equal(np.round(logged_values, d), logged_values), (topic, path)
            checked += len(got)
    # every number of the numeric messages is one of those (none unchecked, no duplicate unit)
    def count(m):
        return sum(count(v) for v in m.values()) if isinstance(m, dict) else (
            sum(count(v) for v in m) if isinstance(m, list) else int(isinstance(m, float) or type(m) is int))
    numbers = sum(count({k: v for k, v in m.items() if k != "timestamp"}) for t in expected for m in by_topic[t])
    assert checked == numbers == rec.rows * (1 + 4 * 7 + 4 * 5 + 3 + 7) + 6 * 4


def test_fixed_point_columns_write_their_decimals():
    from cycle_runner.json_columns import Columns, render, render_all
    x = np.array([0.0, -0.0, 1.5, -1.5, -4e-5, -6e-5, 123.456789, -99.99999, 0.25, np.nan, 1e20])
    cols = Columns('{"v":%s}', [x], (4,))
    fixed, fits = render(cols)
    assert fits.tolist() == [True] * 9 + [False, False]
    assert [bytes(r).decode() for r in fixed[:9]] == [
        '{"v":   0.0000}', '{"v":   0.0000}', '{"v":   1.5000}', '{"v":  -1.5000}', '{"v":   0.0000}',
        '{"v":  -0.0001}', '{"v": 123.4568}', '{"v":-100.0000}', '{"v":   0.2500}']
    out = render_all(cols)
    assert out[9] == b"{}" and json.loads(out[10]) == {"v": 1e20}
    assert render_all(Columns("[%s,%s]", [np.array([2.0, -3.0]), np.array([-1e-9, 7.0])], (0, 2))) == [
        b"[ 2,0.00]", b"[-3,7.00]"]      # a sign column only where a value is negative
    with pytest.raises(ValueError, match="only float columns take decimals"):
        Columns("[%s]", [np.arange(3)], (2,))


def test_the_readme_states_the_log_resolution():
    """README's resolution table is logbook.DECIMALS, unit for unit."""
    text = (ROOT / "README.md").read_text()
    table = dict(re.findall(r"^\| [^|]+ \| `([^`]+)` \| 1e-(\d+) \|$", text, re.M))
    assert {u: int(d) for u, d in table.items()} == DECIMALS


def test_the_shipped_camera_frames_the_default_curve():
    """The per-cycle layout's 3D camera is foxglove_scene.camera_state of closed_curve's ellipse
    (its bounding box: centre +- semi-axes in the xy plane), seen from +x at 45 degrees."""
    from cycle_runner.foxglove_scene import camera_state
    from cycle_runner.scenario import load_scenario
    traj = load_scenario(ROOT / "scenarios" / "closed_curve.yaml").trajectory
    c, (a, b) = np.asarray(traj.center, float), traj.semi_axes
    box = np.array([c + (sx * a, sy * b, 0.0) for sx in (-1, 1) for sy in (-1, 1)])
    want = camera_state(box)
    assert json.loads(LAYOUT.read_text())["configById"]["3D!cr3d"]["cameraState"] == want
    assert want["targetOffset"] == [0.2, 0.0, 0.12] and 0.15 < want["distance"] < 0.25
    # every corner of the box is inside the view, the widest one at the margin
    ph, th = np.radians(want["phi"]), np.radians(want["thetaOffset"])
    back = np.array([-np.sin(ph) * np.sin(th), -np.sin(ph) * np.cos(th), np.cos(ph)])
    up = np.array([np.cos(ph) * np.sin(th), np.cos(ph) * np.cos(th), np.sin(ph)])
    right = np.cross(-back, up)
    eye = c + want["distance"] * back
    ty = np.tan(np.radians(want["fovy"]) / 2)
    for p in box:
        v = p - eye
        depth = -(v @ back)
        assert abs(v @ right) <= 0.68 * ty * depth and abs(v @ up) <= ty * depth


def test_a_curve_elsewhere_gets_a_camera_from_its_side_away_from_the_base():
    """ur5e_closed_curve's ellipse (centre (-0.45, -0.15, 0.25) m, semi-axes 0.10, 0.08 m): the
    run's layout copy looks at its centre from beyond it, azimuth atan2(0.45, 0.15) = 71.6 deg,
    from farther than for the 10 cm ellipse."""
    from cycle_runner.foxglove_scene import camera_state, layout_with_camera
    c = np.array([-0.45, -0.15, 0.25])
    box = np.array([c + (sx * 0.10, sy * 0.08, 0.0) for sx in (-1, 1) for sy in (-1, 1)])
    shipped = json.loads(LAYOUT.read_text())
    got = layout_with_camera(shipped, box)
    cam = got["configById"]["3D!cr3d"]["cameraState"]
    assert cam == camera_state(box) and cam["targetOffset"] == [-0.45, -0.15, 0.25]
    assert cam["thetaOffset"] == 71.6 and cam["distance"] > shipped["configById"]["3D!cr3d"]["cameraState"]["distance"]
    # only the camera changes
    got["configById"]["3D!cr3d"]["cameraState"] = shipped["configById"]["3D!cr3d"]["cameraState"]
    assert got == shipped


def test_a_run_given_its_folder_after_construction_logs_in_the_writer_process(tmp_path):
    """The command line sets run_dir after building the run: its cycles' logs still go to the
    writer process (their writing time is the writer's, beside the next cycle), not inline."""
    from _short_scenarios import short_closed_curve
    from cycle_runner.cycle import AssemblyRun
    from cycle_runner.scenario import load_scenario, with_overrides
    scenario = with_overrides(load_scenario(short_closed_curve(tmp_path)), iterations=2)
    run = AssemblyRun(scenario, None, log=True)
    run.run_dir = tmp_path / "run"
    run.run_dir.mkdir()
    try:
        results = list(run.cycles())
        writer_pid = run._log_writer.pid
    finally:
        run.free()
    assert [r.log_path.name for r in results] == ["cycle-01.mcap", "cycle-02.mcap"]
    assert writer_pid != os.getpid()
    assert all(r.seconds["log_writer"] > 0 for r in results)
    assert run.times.log_writer == pytest.approx(sum(r.seconds["log_writer"] for r in results))
    assert sorted(p.name for p in run.run_dir.glob("*.mcap")) == ["cycle-01.mcap", "cycle-02.mcap"]
