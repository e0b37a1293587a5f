"""The content of the MCAP cycle logs, for Foxglove: one table of topics, one encoder each.

Every topic is declared once, in TOPIC_TABLE: its name, schema name, encoder function, the
CycleRecord fields it reads and its rate. The channels of a cycle file, the order of messages
with equal log time (the table's), the expected counts in the tests and the topics the shipped
layout may use follow from it. Adding a topic is one encoder plus one table line.

After the cycle, :func:`write_cycle` encodes the cycle's finished record and writes it through
a :class:`~cycle_runner.mcap_file.CycleLog` (the crash-safe file). The topics with a message
every numeric row return :class:`ColumnMessages`: one JSON shape over numpy columns, which
cycle_runner.json_columns renders for all rows at once as fixed-width text (fixed point at
the log's resolution, DECIMALS: a stated number of decimals per unit) straight into one
block of MCAP records, each block row the records of all those
topics at that row; the few other messages (scene at 50 Hz, events) are JSON from string
templates, spliced into the block at their log times. No Python work is done per numeric
message::

    with CycleLog(path, metadata={"scenario": {...}}, attachments=[(name, data, mime)]) as log:
        write_cycle(log, record, arm, cycle_index, log_time_origin_ns)
    # here, and only here, `path` exists: the writer wrote `<path>.part` and renamed it

Time: every message's log time, publish time and header timestamp is
``log_time_origin_ns + (t[k] - t[0])``. Pass the same origin for every cycle of a run (e.g. the
run's start time, once) and Foxglove overlays the cycles; topic names are identical in every
cycle. All messages are JSON, schema encoding ``jsonschema``.

Rates: "numeric", every row (``numeric_rate_hz=None``) or decimated (a topic whose value holds
over long stretches, /contact/force, leaves out the messages inside its runs of equal values,
see :func:`held_runs`); "scene", ``scene_rate_hz``
(default 50 Hz); "once", one message at the first scene row (the constant link entities, the
reference curve and the tool error magnified ERROR_MAGNIFICATION times: SceneEntity lifetime 0 keeps them until replaced, and Foxglove, seeking,
delivers each topic's latest message before the seek point, so they stay shown); "events",
the /log events (cycle start and end, saturation on and off); "blocks", every
PATH_BLOCK_S among the scene rows (the traced path's history, see :func:`encode_scene_path`).
Decimated topics take rows ``0, s, 2s, ...`` plus the last row. The numeric topics' numbers
are at the resolution of their unit (DECIMALS), the scene topics' at SCENE_FORMAT's (1 um).
Non-finite values are left out of the numeric topics' messages (the key is absent: JSON has
no NaN, and Foxglove Studio 1.48's JSON-schema reader rejects a ``["number", "null"]`` type, so
the schemas say ``"number"`` and do not require the numeric fields) and the scene rows
holding them (in any of SCENE_ROW_FIELDS) are skipped (Foxglove's schemas need numbers); a
/log warning says so.
"""
from __future__ import annotations

import json
import os
import re
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from . import foxglove_scene as scene
from .foxglove_scene import BASE_FRAME, CONTACT_COLOR, TOOL_FRAME
from .json_columns import (Columns, fixed_texts, float_texts, message_length, number_text,
                           render, render_all, render_rows_text, slot_widths)
from .mcap_file import (LIBRARY, LOGBOOK_VERSION, MESSAGE_HEADER_SIZE, SCHEMA_DIR, CycleLog, message_headers,
                        message_record, official_schema_bytes, read_messages, read_topic_counts,
                        remove_stale_parts, worker_pool)
from .record import CycleRecord

__all__ = [
    "TOPIC_TABLE", "TOPICS", "Topic", "RATES", "CycleFrame", "CycleLog", "CycleLogStats",
    "encode_cycle", "write_cycle", "write_cycle_file", "read_messages", "read_topic_counts",
    "remove_stale_parts", "schema_bytes", "PROJECT_SCHEMAS", "LOGBOOK_VERSION", "LIBRARY",
    "BASE_FRAME", "TOOL_FRAME", "CONTACT_COLOR", "SCHEMA_DIR", "SCENE_ROW_FIELDS",
]

# The log's resolution: every number of the numeric topics is written in fixed point with the
# decimals of its unit here, i.e. rounded to 10**-d of the unit (README, "The cycle log's
# topics"). Below these the float64 record's digits are integration and round-off noise to a
# plot, and they cost the most bytes: at 1 kHz the last digits change every message and do
# not compress. The joint error, in mrad, gets ten times the angles' resolution (its plot
# spans 0.3 mrad); the tool error, in mm, has the positions' (1 um; its plot spans 4 mm).
DECIMALS: dict[str, int] = {
    "rad": 5,        # 10 urad (the joint error has its own field, in mrad)
    "rad/s": 3,
    "mrad": 4,       # 0.1 urad
    "m": 6,          # 1 um
    "mm": 3,         # 1 um
    "N m": 3,        # 1 mN m
    "N": 3,          # 1 mN
    "J": 5,          # 10 uJ
    "sigma": 6,      # the sliding variable, in the law's own unit (rad/s for FASTSMC)
    "gain": 1,       # the FASTSMC adaptive gain L (some hundreds)
}

# Per-joint fields, in message order: (JSON key, CycleRecord attribute or derived name, unit).
# The joint error is logged once, in mrad (error_mrad = 1e3 (position - reference)).
JOINT_FIELDS = (
    ("position", "q", "rad"), ("velocity", "dq", "rad/s"), ("effort", "tau_applied", "N m"),
    ("link_position", "q_link", "rad"), ("link_velocity", "dq_link", "rad/s"),
    ("reference", "q_ref", "rad"), ("error_mrad", "1e3*(q-q_ref)", "mrad"),
)
CONTROLLER_FIELDS = (
    ("sigma", "sigma", "sigma"), ("adaptive_gain", "adaptive_gain", "gain"), ("fuzzy", "fuzzy", "N m"),
    ("disturbance", "disturbance", "N m"), ("tau", "tau", "N m"),
)
# The scene topics' numbers (positions and lengths in m, quaternion components) in fixed point
# at the positions' resolution, 1 um (and 1e-6 a quaternion component, about 2 urad): finer
# digits draw nothing at any zoom of the 3D panel and cost a sixth of the cycle's bytes.
SCENE_FORMAT = "%%.%df" % DECIMALS["m"]
# A scene row is drawn only where all of these are finite.
SCENE_ROW_FIELDS = ("q_link", "q_ref", "tool", "tool_ref", "F_contact")

# ----------------------------------------------------------------------------- schemas

_TIME = {"type": "object", "title": "time", "required": ["sec", "nsec"],
         "properties": {"sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
# One type name per field: Foxglove Studio 1.48 turns the schema into its datatypes and fails the
# whole topic on a type list such as ["number", "null"]. Numeric fields are not required: a
# non-finite value is left out of the message (see _drop_nulls).
_NUM = {"type": "number"}


def _vec(desc: str) -> dict:
    return {"type": "object", "description": desc, "required": [],
            "properties": {k: _NUM for k in "xyz"}}


def _obj(title: str, desc: str, props: dict) -> dict:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "description": desc, "type": "object", "required": _required(props), "properties": props}


def _required(props: dict) -> list[str]:
    """Every field but the numbers (absent where the simulation produced NaN/inf)."""
    return [k for k, v in props.items() if v is not _NUM]


def _joint_list(fields_: Sequence[str], extra: dict | None = None) -> dict:
    props = {"name": {"type": "string"}, **{f: _NUM for f in fields_}, **(extra or {})}
    return {"type": "array", "items": {"type": "object", "required": _required(props), "properties": props}}


PROJECT_SCHEMAS: dict[str, dict] = {
    "cycle_runner.JointStates": _obj(
        "cycle_runner.JointStates",
        "Joint states of the arm. position/velocity: motor side (encoders), rad, rad/s, to 1e-5 rad "
        "and 1e-3 rad/s; effort: applied (saturated) torque, N m, to 1e-3; link_*: link side; "
        "reference: the controller's reference (motor side), rad; "
        "error_mrad = 1e3 (position - reference), mrad, to 1e-4. energy: plant total energy, J, to 1e-5. "
        "A number is left out where the simulation produced NaN/inf.",
        {"timestamp": _TIME, "energy": _NUM, "joints": _joint_list([k for k, *_ in JOINT_FIELDS])}),
    "cycle_runner.ToolError": _obj(
        "cycle_runner.ToolError",
        "Tool position (true, with deflection) against the reference, base frame. actual: m, to 1e-6; "
        "error_mm = actual - reference, mm, to 1e-3 (so the reference is actual - error_mm / 1e3); "
        "norm_mm = |error_mm|.",
        {"timestamp": _TIME, "frame_id": {"type": "string"}, "actual": _vec("m"),
         "error_mm": _vec("mm"), "norm_mm": _NUM}),
    "cycle_runner.ContactForce": _obj(
        "cycle_runner.ContactForce",
        "A force on the arm (the human's push), world (base) frame, N, to 1e-3; norm = |force|.",
        {"timestamp": _TIME, "frame_id": {"type": "string"}, "force": _vec("N"), "norm": _NUM}),
    "cycle_runner.Controller": _obj(
        "cycle_runner.Controller",
        "Controller internals per joint: sliding variable sigma (to 1e-6), adaptive_gain (the FASTSMC "
        "law's adaptive gain L, to 1e-1), fuzzy compensation P, disturbance estimate (N m), commanded "
        "torque tau (N m), the torques to 1e-3 N m; saturated: the plant applied the torque limit over "
        "this step. F_hat: the controller's estimate of the push at the tool (its F_hat output; 0 "
        "where it does not estimate it), world (base) frame, N, to 1e-3.",
        {"timestamp": _TIME, "joints": _joint_list([k for k, *_ in CONTROLLER_FIELDS],
                                                   {"saturated": {"type": "boolean"}}),
         "F_hat": _vec("N")}),
}


def schema_bytes(name: str, schema_dir: Path | None = None) -> bytes:
    """The schema text logged for schema ``name``: the official Foxglove file for foxglove.*
    names (byte for byte), compact JSON for the project's own."""
    if name.startswith("foxglove."):
        return official_schema_bytes(name, schema_dir)
    return json.dumps(PROJECT_SCHEMAS[name], separators=(",", ":")).encode()


# ----------------------------------------------------------------------------- encoding helpers

_BAD = {"nan", "inf", "-inf", "NaN", "Infinity", "-Infinity"}


_FIXED_FORMAT = re.compile(r"%\.(\d+)f")


def _strs(a: np.ndarray, fmt: str) -> list[str]:
    """Row-major list of number strings of ``a``; non-finite values -> ``null``. A fixed-point
    fmt (``"%.6f"``, the default SCENE_FORMAT) or "%.9g" is json_columns' fixed-width text
    (vectorised; no ``-0.000000``); any other fmt is Python's."""
    flat = np.ascontiguousarray(a, dtype=np.float64).ravel()
    fixed = _FIXED_FORMAT.fullmatch(fmt)
    if len(flat) and (fixed or fmt == "%.9g"):
        chars, fits = fixed_texts(flat, int(fixed.group(1))) if fixed else float_texts(flat)
        if fits.all():
            return chars
    if fixed:
        out = [number_text(v, int(fixed.group(1))) for v in flat.tolist()]
    else:
        out = list(map(fmt.__mod__, flat.tolist()))
    if not np.isfinite(flat).all():
        out = ["null" if s in _BAD else s for s in out]
    return out


def _rows(strs: list[str], k: int):
    """Group a flat list into tuples of k (row by row)."""
    return zip(*[iter(strs)] * k)


def _stamp_strs(log_times: np.ndarray) -> list[str]:
    return ['"sec":%d,"nsec":%d' % divmod(int(x), 1_000_000_000) for x in log_times.tolist()]


def _decimate(n: int, stride: int) -> np.ndarray:
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    idx = np.arange(0, n, max(1, stride), dtype=np.int64)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


# ----------------------------------------------------------------------------- one cycle's frame

@dataclass
class CycleFrame:
    """What the topic encoders of one cycle share, computed once: the record's filled rows,
    the rows each rate takes with their log times and stamps, and the link poses along the
    scene rows (on first use; the seconds spent are in kinematics_s)."""

    rec: CycleRecord                 # the filled rows only (record.done())
    arm: Any
    cycle_index: int
    capacity: int                    # rows allocated: the cycle's planned rows
    fmt: str                         # the scene topics' number format, e.g. "%.6f"
    origin: int                      # ns
    dt: float                        # s, the median row spacing (0 below two rows)
    log_times: np.ndarray            # (rows,) int64 ns
    numeric_rows: np.ndarray
    scene_rows: np.ndarray           # decimated, and finite in every SCENE_ROW_FIELDS
    skipped_scene_rows: int
    link_transforms: Callable
    scene_rate_hz: float
    force_arrow_m_per_n: float
    max_saturation_events: int
    kinematics_s: float = 0.0
    shared: dict = field(default_factory=dict)      # what several encoders reuse

    @property
    def rows(self) -> int:
        return self.rec.rows

    @property
    def ndof(self) -> int:
        return self.rec.ndof

    @cached_property
    def joint_names(self) -> list[str]:
        return [f"j{i + 1}" for i in range(self.ndof)]

    def times(self, rows: np.ndarray) -> list[int]:
        return self.log_times[rows].tolist()

    def stamps_of(self, rows: np.ndarray) -> list[str]:
        """'"sec":..,"nsec":..' of each of the rows."""
        return _stamp_strs(self.log_times[rows])

    def stamp(self, row: int) -> str:
        return _stamp_strs(self.log_times[row:row + 1])[0]

    @cached_property
    def numeric_stamps(self) -> list[str]:
        return self.stamps_of(self.numeric_rows)

    @cached_property
    def scene_stamps(self) -> list[str]:
        return self.stamps_of(self.scene_rows)

    def _poses(self, q: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        T = scene.base_frames(self.link_transforms, self.arm, q)
        self.kinematics_s += time.perf_counter() - t0
        return T

    @cached_property
    def link_poses(self) -> np.ndarray:
        """(M, n, 4, 4) frames link1..linkn in base along the scene rows, from q_link."""
        return self._poses(self.rec.q_link[self.scene_rows])

    @cached_property
    def reference_poses(self) -> np.ndarray:
        """The same from the reference q_ref."""
        return self._poses(self.rec.q_ref[self.scene_rows])

    @cached_property
    def saturated_steps(self) -> list[int]:
        """Rows with the joint saturated, per joint."""
        return self.rec.saturated.sum(axis=0).tolist() if self.rows else [0] * self.ndof

    @property
    def saturated_steps_text(self) -> str:
        return ", ".join(f"{nm} {c}" for nm, c in zip(self.joint_names, self.saturated_steps))


def cycle_frame(record: CycleRecord, arm, cycle_index: int, log_time_origin_ns: int, *,
                scene_rate_hz: float = 50.0, numeric_rate_hz: float | None = None,
                link_transforms: Callable | None = None,
                float_format: str = SCENE_FORMAT, force_arrow_m_per_n: float = 0.005,
                max_saturation_events: int = 50) -> CycleFrame:
    """The CycleFrame of ``record``'s filled rows (options: see :func:`encode_cycle`)."""
    rec = record.done()
    N = rec.rows
    origin = int(log_time_origin_ns)
    if N:
        log_times = origin + np.rint((rec.t - rec.t[0]) * 1e9).astype(np.int64)
    else:
        log_times = np.zeros(0, dtype=np.int64)
    dt = float(np.median(np.diff(rec.t))) if N >= 2 else 0.0

    def stride(rate):
        if rate is None or dt <= 0:
            return 1
        return max(1, int(round(1.0 / (float(rate) * dt))))

    scene_rows = _decimate(N, stride(scene_rate_hz))
    skipped = 0
    if N:
        finite = np.ones(len(scene_rows), dtype=bool)
        for name in SCENE_ROW_FIELDS:
            finite &= np.isfinite(getattr(rec, name)[scene_rows]).all(axis=1)
        skipped = int((~finite).sum())
        scene_rows = scene_rows[finite]
    return CycleFrame(
        rec=rec, arm=arm, cycle_index=cycle_index, capacity=record.capacity, fmt=float_format,
        origin=origin, dt=dt, log_times=log_times,
        numeric_rows=_decimate(N, stride(numeric_rate_hz)), scene_rows=scene_rows,
        skipped_scene_rows=skipped, link_transforms=link_transforms or scene.default_link_transforms(),
        scene_rate_hz=scene_rate_hz,
        force_arrow_m_per_n=force_arrow_m_per_n, max_saturation_events=max_saturation_events)


# An encoder gives one topic's messages of a cycle: their log times (ns) and JSON texts, or,
# for the topics with a message every numeric row, a ColumnMessages (all texts at once).
Messages = tuple[Sequence[int], Iterable[str]]


@dataclass
class ColumnMessages:
    """One topic's messages as one JSON shape over value columns (see json_columns); kept:
    the messages written (None: all of them, see :func:`held_runs`)."""

    times: np.ndarray            # (M,) int64 log times, ns
    columns: Columns
    kept: np.ndarray | None = None

    def kept_mask(self) -> np.ndarray:
        return np.ones(len(self.times), bool) if self.kept is None else self.kept


STAMP_COLUMNS = 2      # a numeric topic's first columns: the time stamp's sec and nsec


def held_runs(columns: Columns) -> np.ndarray:
    """(M,) bool, the messages to write of a topic whose value holds for long stretches: all
    but those equal, at the log's resolution and time stamp aside, to the message before and
    the one after. Foxglove draws a plot as straight lines from one message to the next, so the
    first and last message of a run of equal values draw the same line as all of them; a panel
    showing the latest message before a time shows the same values (with the run's first time
    stamp). A non-finite value equals nothing, so its message stays."""
    M = columns.count
    keep = np.ones(M, bool)
    if M < 3:
        return keep
    inner = np.ones(M - 2, bool)
    for x, d in zip(columns.columns[STAMP_COLUMNS:], columns.decimals[STAMP_COLUMNS:]):
        v = np.rint(x * 10.0 ** d) if d is not None else np.asarray(x)     # as json_columns rounds
        inner &= (v[1:-1] == v[:-2]) & (v[1:-1] == v[2:])
    keep[1:-1] = ~inner
    return keep

_NONE: Messages = ([], ())
_XYZ = '{"x":%s,"y":%s,"z":%s}'


# ----------------------------------------------------------------------------- the encoders

def _stamp_columns(c: CycleFrame, rows: np.ndarray) -> list[np.ndarray]:
    """[sec, nsec] of the rows' log times; the same arrays for every topic of these rows (so
    json_columns formats them once per cycle)."""
    key = ("stamps", rows.ctypes.data, len(rows))
    got = c.shared.get(key)
    if got is None:
        lt = c.log_times[rows]
        got = c.shared[key] = [lt // 1_000_000_000, lt % 1_000_000_000]
    return list(got)


_STAMP = '"timestamp":{"sec":%s,"nsec":%s}'


def _stamped(c: CycleFrame, rows: np.ndarray, tmpl: str, columns: list[np.ndarray],
             units: list[str | None]) -> ColumnMessages:
    """The ColumnMessages of one numeric topic: the time stamp columns, then ``columns``, each
    float column at the resolution of its unit (DECIMALS; None for a bool column)."""
    decimals = (None, None) + tuple(None if u is None else DECIMALS[u] for u in units)
    return ColumnMessages(c.log_times[rows], Columns(tmpl, _stamp_columns(c, rows) + columns, decimals))


def encode_joint_states(c: CycleFrame) -> ColumnMessages:
    rec, rows = c.rec, c.numeric_rows
    joint = '{"name":"%s",' + ",".join('"%s":%%%%s' % k for k, *_ in JOINT_FIELDS) + "}"
    tmpl = "{" + _STAMP + ',"energy":%s,"joints":[' + ",".join(joint % nm for nm in c.joint_names) + "]}"
    derived = {"1e3*(q-q_ref)": lambda: 1e3 * (rec.q[rows] - rec.q_ref[rows])}
    values = {attr: derived[attr]() if attr in derived else getattr(rec, attr)[rows] for _, attr, _ in JOINT_FIELDS}
    cols, units = [rec.energy[rows]], ["J"]
    for j in range(c.ndof):
        cols.extend(values[attr][:, j] for _, attr, _ in JOINT_FIELDS)
        units.extend(unit for *_, unit in JOINT_FIELDS)
    return _stamped(c, rows, tmpl, cols, units)


def encode_tool_error(c: CycleFrame) -> ColumnMessages:
    """The true tool position and its error against the reference in mm (the reference itself
    is actual - error: at 1 kHz here, at the scene rate on /tool/reference)."""
    rec, rows = c.rec, c.numeric_rows
    act = rec.tool[rows]
    err_mm = 1e3 * (act - rec.tool_ref[rows])
    tmpl = "{" + _STAMP + ',"frame_id":"base","actual":' + _XYZ + ',"error_mm":' + _XYZ + ',"norm_mm":%s}'
    cols = list(act.T) + list(err_mm.T) + [np.linalg.norm(err_mm, axis=1)]
    return _stamped(c, rows, tmpl, cols, ["m"] * 3 + ["mm"] * 4)


def force_encoder(attr: str, hold: bool = False) -> Callable[[CycleFrame], ColumnMessages]:
    """The encoder of a force topic of record field ``attr`` (rows, 3) N, base frame:
    ``{"timestamp", "frame_id": "base", "force": {x, y, z}, "norm"}`` every numeric row
    (schema cycle_runner.ContactForce). With it a force topic is one TOPIC_TABLE line::

        Topic("/contact/force", "cycle_runner.ContactForce", force_encoder("F_contact"), ("t", "F_contact"), "numeric")

    hold: leave out the messages inside runs of equal values (:func:`held_runs`), for a force
    that is constant over long stretches.
    """
    tmpl = "{" + _STAMP + ',"frame_id":"base","force":' + _XYZ + ',"norm":%s}'

    def encode(c: CycleFrame) -> ColumnMessages:
        rows = c.numeric_rows
        force = np.asarray(getattr(c.rec, attr), np.float64)[rows]
        if force.ndim != 2 or force.shape[1] != 3:
            raise ValueError(f"record field {attr} has shape {force.shape[1:]} a row, a force topic needs (3,)")
        out = _stamped(c, rows, tmpl, list(force.T) + [np.linalg.norm(force, axis=1)], ["N"] * 4)
        if hold:
            out.kept = held_runs(out.columns)
        return out
    encode.__name__ = f"encode_{attr}"
    return encode


# The human's push. It is 0 outside its window and constant on its plateau: 92 % of the default
# cycle's messages are inside runs of equal values, left out (held_runs; 0.15 MB of message index
# and about 0.07 MB of chunk a cycle). The controller's estimate of it, which changes every step,
# is a field of /controller (F_hat), not a topic of its own: a 1 kHz topic costs 16 bytes of
# message index and ~10 of record header and time stamp a message before any number (0.26 MB a
# cycle more than the field).
encode_contact_force = force_encoder("F_contact", hold=True)


def encode_controller(c: CycleFrame) -> ColumnMessages:
    rec, rows = c.rec, c.numeric_rows
    joint = ('{"name":"%s",' + ",".join('"%s":%%%%s' % k for k, *_ in CONTROLLER_FIELDS)
             + ',"saturated":%%s}')
    tmpl = ("{" + _STAMP + ',"joints":[' + ",".join(joint % nm for nm in c.joint_names) + ']'
            + ',"F_hat":' + _XYZ + "}")
    values = [getattr(rec, attr)[rows] for _, attr, _ in CONTROLLER_FIELDS]
    sat = rec.saturated[rows]
    cols, units = [], []
    for j in range(c.ndof):
        cols.extend(v[:, j] for v in values)
        units.extend(unit for *_, unit in CONTROLLER_FIELDS)
        cols.append(sat[:, j])
        units.append(None)
    cols.extend(np.asarray(rec.F_hat, np.float64)[rows].T)
    units.extend(["N"] * 3)
    return _stamped(c, rows, tmpl, cols, units)


def encode_tf(c: CycleFrame) -> Messages:
    """base->link1, ..., link(n-1)->linkn (FK of q_link), linkn->tool."""
    rows, n, fmt = c.scene_rows, c.ndof, c.fmt
    if not len(rows):
        return _NONE
    prel, Rrel = scene.relative_transforms(c.link_poses)
    tf_vals = np.concatenate([prel, scene.quat_xyzw(Rrel)], axis=2).reshape(len(rows), n * 7)
    tool_point = np.asarray(c.arm.tool_point, dtype=np.float64)
    frames = [BASE_FRAME] + [f"link{i + 1}" for i in range(n)]
    tf_t = ",".join('{"timestamp":{%s},"parent_frame_id":"' + frames[i] + '","child_frame_id":"' + frames[i + 1]
                    + '","translation":{"x":%s,"y":%s,"z":%s},"rotation":{"x":%s,"y":%s,"z":%s,"w":%s}}'
                    for i in range(n))
    tool_tf = ('{"timestamp":{%s},"parent_frame_id":"' + frames[-1] + '","child_frame_id":"' + TOOL_FRAME
               + '","translation":{"x":' + fmt % tool_point[0] + ',"y":' + fmt % tool_point[1] + ',"z":'
               + fmt % tool_point[2] + '},"rotation":{"x":0,"y":0,"z":0,"w":1}}')
    tmpl = '{"transforms":[' + tf_t + "," + tool_tf + "]}"

    def texts():
        for s, r in zip(c.scene_stamps, _rows(_strs(tf_vals, fmt), n * 7)):
            v = []
            for j in range(n):
                v.append(s)
                v.extend(r[j * 7:(j + 1) * 7])
            v.append(s)
            yield tmpl % tuple(v)
    return c.times(rows), texts()


_POSE_T = ('{"timestamp":{%s},"frame_id":"base","pose":{"position":{"x":%s,"y":%s,"z":%s},'
           '"orientation":{"x":%s,"y":%s,"z":%s,"w":%s}}}')


def _pose_messages(c: CycleFrame, position: np.ndarray, poses: np.ndarray) -> Messages:
    """Poses in base: position (M, 3), orientation of the last link frame of poses (M, n, 4, 4)."""
    vals = np.concatenate([position, scene.quat_xyzw(poses[:, -1, :3, :3])], axis=1)
    return c.times(c.scene_rows), (_POSE_T % ((s,) + r)
                                   for s, r in zip(c.scene_stamps, _rows(_strs(vals, c.fmt), 7)))


def encode_tool_pose(c: CycleFrame) -> Messages:
    """The tool's true position, oriented as the last link (FK of q_link)."""
    if not len(c.scene_rows):
        return _NONE
    return _pose_messages(c, c.rec.tool[c.scene_rows], c.link_poses)


def encode_tool_reference(c: CycleFrame) -> Messages:
    """The reference tool position, oriented as the last link at q_ref."""
    if not len(c.scene_rows):
        return _NONE
    return _pose_messages(c, c.rec.tool_ref[c.scene_rows], c.reference_poses)


def encode_scene_links(c: CycleFrame) -> Messages:
    """The constant frame-locked link entities, once, at the first scene frame: lifetime 0
    keeps them until replaced, and a player seeking anywhere in the cycle gets this message
    as the topic's latest one before the seek point."""
    rows = c.scene_rows
    if not len(rows):
        return _NONE
    links_t = scene.links_update(c.arm, c.link_poses[0], np.asarray(c.arm.tool_point, dtype=np.float64))
    entities = c.ndof + 1
    return c.times(rows[:1]), [links_t % ((c.scene_stamps[0],) * entities)]


def encode_scene_contact(c: CycleFrame) -> Messages:
    """An arrow with its head at the tool, along the force; deleted when |F| ~ 0."""
    rows = c.scene_rows
    if not len(rows):
        return _NONE
    forces = c.rec.F_contact[rows]
    magnitude = np.linalg.norm(forces, axis=1)
    on = magnitude > 1e-3
    dirs = np.zeros_like(forces)
    dirs[on] = forces[on] / magnitude[on, None]
    length = magnitude * c.force_arrow_m_per_n
    tail = c.rec.tool[rows] - dirs * length[:, None]
    # quaternion turning +x onto d: (x cross d, 1 + x.d), normalised; d = -x -> 180 deg about z
    qa = np.column_stack([np.zeros(len(rows)), -dirs[:, 2], dirs[:, 1], 1.0 + dirs[:, 0]])
    anti = np.linalg.norm(qa, axis=1) < 1e-9
    qa[anti] = (0.0, 0.0, 1.0, 0.0)
    qa /= np.linalg.norm(qa, axis=1, keepdims=True)
    arrow_vals = np.concatenate([tail, qa, 0.8 * length[:, None], 0.2 * length[:, None]], axis=1)
    arrow_t = ('[{"pose":{"position":{"x":%s,"y":%s,"z":%s},"orientation":{"x":%s,"y":%s,"z":%s,"w":%s}},'
               '"shaft_length":%s,"shaft_diameter":0.006,"head_length":%s,"head_diameter":0.016,"color":'
               + scene.color(CONTACT_COLOR).replace("%", "%%") + "}]")
    ent_on = scene.entity(BASE_FRAME, "contact_force", False,
                          arrows=arrow_t.replace("%s", "\x00")).replace("\x00", "%s")
    upd_on = '{"deletions":[],"entities":[' + ent_on + "]}"
    # No push: the arrow entity is deleted (there is nothing to draw).
    upd_off = '{"deletions":[{"timestamp":{%s},"type":0,"id":"contact_force"}],"entities":[]}'

    def texts():
        for s, r, o in zip(c.scene_stamps, _rows(_strs(arrow_vals, c.fmt), 9), on.tolist()):
            yield upd_on % ((s,) + r) if o else upd_off % s
    return c.times(rows), texts()


# The traced path: red, a hue no link, the reference (green) or the push arrow (cyan) uses; a
# 3 px line drawn over the reference's 8 px band, so it leaves the band where the tool is more
# than about 3 px off the curve (about 0.6 mm at the shipped camera).
PATH_COLOR = (0.95, 0.15, 0.15)
PATH_PX = 3.0
REFERENCE_COLOR = (0.2, 0.85, 0.3)
REFERENCE_PX = 8.0
# The traced path's history is cut in blocks of PATH_BLOCK_S (see encode_scene_path).
PATH_BLOCK_S = 0.5
# The tool error drawn magnified about the reference: violet, its label in the same colour.
ERROR_MAGNIFICATION = 10.0
ERROR_COLOR = (0.5, 0.1, 1.0)
ERROR_PX = 2.0
ERROR_ENTITY = "error-x%g" % ERROR_MAGNIFICATION


def _path_block(c: CycleFrame) -> int:
    """Scene frames per block of the traced path's history (PATH_BLOCK_S at the scene rate)."""
    return max(1, int(round(PATH_BLOCK_S * c.scene_rate_hz)))


def encode_scene_path(c: CycleFrame) -> Messages:
    """The traced tool path of the current block, every scene frame: entity ``path``, the line
    through the tool points from the block's first frame ``b = B floor(k / B)`` to frame k
    (B frames a block, PATH_BLOCK_S), replacing the last one; /scene/path_history holds the
    path from the start to frame b. Foxglove, seeking, delivers each topic's latest message, so
    at any time the two show the whole path traced so far, and the bytes grow as M B / 2 + M^2 / (2 B)
    points for M frames (not M^2 / 2, as the whole path in every message would)."""
    rows = c.scene_rows
    if not len(rows):
        return _NONE
    pts = _path_points(c)
    B = _path_block(c)
    tmpl = '{"deletions":[],"entities":[' + _line_entity_template("path", PATH_COLOR, PATH_PX, pixels=True) + "]}"
    return c.times(rows), [tmpl % (c.scene_stamps[k], ",".join(pts[k - k % B:k + 1])) for k in range(len(rows))]


def encode_scene_path_history(c: CycleFrame) -> Messages:
    """The traced path from the start to the first frame of each block (frames 0, B, 2B, ...,
    see encode_scene_path): entity ``path-history``, replacing the last one."""
    rows = c.scene_rows
    if not len(rows):
        return _NONE
    pts = _path_points(c)
    ks = list(range(0, len(rows), _path_block(c)))
    tmpl = ('{"deletions":[],"entities":['
            + _line_entity_template("path-history", PATH_COLOR, PATH_PX, pixels=True) + "]}")
    return c.times(rows[ks]), [tmpl % (c.scene_stamps[k], ",".join(pts[:k + 1])) for k in ks]


def _path_points(c: CycleFrame) -> list[str]:
    got = c.shared.get("path_points")
    if got is None:
        got = c.shared["path_points"] = [_XYZ % r for r in _rows(_strs(c.rec.tool[c.scene_rows], c.fmt), 3)]
    return got


def _line_entity_template(eid: str, rgb, thickness: float, pixels: bool = False) -> str:
    """A base-frame SceneEntity with one line strip (thickness m, or px with ``pixels``): slots
    for the timestamp body and the points."""
    line = scene.line([], rgb, thickness, pixels=pixels).replace('"points":[]', '"points":[\x00]')
    ent = scene.entity(BASE_FRAME, eid, False, lines="[" + line + "]")
    return ent.replace("\x00", "%s")


def encode_scene_reference(c: CycleFrame) -> Messages:
    """The reference curve, once at the first scene frame (lifetime 0; a seek gets this message
    as the topic's latest): entity ``reference``, an 8 px band (REFERENCE_PX) through the
    reference tool points at the scene rows, under the traced path's 3 px line."""
    rows = c.scene_rows
    if not len(rows):
        return _NONE
    ref_pts = ",".join(_XYZ % r for r in _rows(_strs(c.rec.tool_ref[rows], c.fmt), 3))
    ref = _line_entity_template("reference", REFERENCE_COLOR, REFERENCE_PX, pixels=True) % (c.scene_stamps[0], ref_pts)
    return c.times(rows[:1]), ['{"deletions":[],"entities":[' + ref + "]}"]


def encode_scene_error(c: CycleFrame) -> Messages:
    """The cycle's tool error magnified ERROR_MAGNIFICATION times about the reference, once
    at the first scene frame (lifetime 0; a seek gets this message as the topic's latest):
    entity ``error-x10``, the line ``tool_ref + M (tool - tool_ref)`` (m, base frame) over
    the scene rows, labelled "tool error x10" at the point of the largest error. A 1 mm
    error is drawn 10 mm off the reference, so a cycle's error shows at the default camera
    where the true path (within a few mm of the reference) lies on top of it."""
    rows = c.scene_rows
    if not len(rows):
        return _NONE
    ref = c.rec.tool_ref[rows]
    err = c.rec.tool[rows] - ref
    pts = ref + ERROR_MAGNIFICATION * err
    line_pts = ",".join(_XYZ % r for r in _rows(_strs(pts, c.fmt), 3))
    k = int(np.argmax(np.linalg.norm(err, axis=1)))
    at = _strs(pts[k] + np.array([0.0, 0.0, 0.015]), c.fmt)
    label = ('[{"pose":{"position":' + _XYZ % tuple(at) + ',"orientation":{"x":0,"y":0,"z":0,"w":1}},'
             '"billboard":true,"font_size":14,"scale_invariant":true,"color":' + scene.color(ERROR_COLOR)
             + ',"text":' + json.dumps("tool error x%g" % ERROR_MAGNIFICATION) + "}]")
    line = scene.line([], ERROR_COLOR, ERROR_PX, pixels=True).replace('"points":[]', '"points":[\x00]')
    ent = scene.entity(BASE_FRAME, ERROR_ENTITY, False, lines="[" + line + "]", texts=label.replace("%", "%%"))
    ent = ent.replace("\x00", line_pts.replace("%", "%%")) % c.scene_stamps[0]
    return c.times(rows[:1]), ['{"deletions":[],"entities":[' + ent + "]}"]


_LOG_T = ('{"timestamp":{%s},"level":%d,"message":%s,"name":"cycle_runner","file":"cycle_runner/logbook.py",'
          '"line":0}')


def encode_log(c: CycleFrame) -> Messages:
    """Events: the cycle's start and end (or early stop), saturation on and off per joint, skipped
    scene rows. Levels: 2 info, 3 warning."""
    rec, N, n, names = c.rec, c.rows, c.ndof, c.joint_names
    arm, cycle_index, cap = c.arm, c.cycle_index, c.capacity
    events: list[tuple[int, int, str]] = []   # (row, level, message)
    events.append((0, 2, f"cycle {cycle_index} start: {cap} steps planned, dt {c.dt:g} s, "
                         f"arm {getattr(arm, 'name', 'arm')} ({n} DOF)"))
    if c.skipped_scene_rows:
        events.append((0, 3, f"{c.skipped_scene_rows} scene frames skipped: non-finite values in the record"))
    tau_max = np.asarray(getattr(arm, "tau_max", np.full(n, np.nan)), dtype=np.float64)
    for j in range(n):
        if not N:
            break
        s = rec.saturated[:, j].astype(np.int8)
        edges = np.diff(np.concatenate([[0], s, [0]]))
        starts = np.flatnonzero(edges == 1)
        ends = np.flatnonzero(edges == -1)
        for r, (a, b) in enumerate(zip(starts.tolist(), ends.tolist())):
            if r == c.max_saturation_events:
                events.append((a, 3, f"{names[j]}: further saturation events not logged "
                                     f"({len(starts)} in total this cycle)"))
                break
            events.append((a, 3, f"{names[j]} torque saturated: commanded {rec.tau[a, j]:.4g} N m, "
                                 f"applied {rec.tau_applied[a, j]:.4g} N m (limit {tau_max[j]:.4g})"))
            if b < N:
                events.append((b, 2, f"{names[j]} saturation ended after {(rec.t[b] - rec.t[a]) * 1e3:.1f} ms"))
    last = max(N - 1, 0)
    sat_txt = c.saturated_steps_text
    if N < cap:
        events.append((last, 3, f"cycle {cycle_index} stopped early: {N} of {cap} steps"
                                f"{f', t = {rec.t[last]:.4f} s' if N else ''}; saturated steps: {sat_txt}"))
    else:
        events.append((last, 2, f"cycle {cycle_index} end: {N} steps, t = {rec.t[last]:.4f} s; "
                                f"saturated steps: {sat_txt}"))
    events.sort(key=lambda e: e[0])
    times, texts = [], []
    for row, level, text in events:
        times.append(int(c.log_times[row]) if N else c.origin)
        stamp = c.stamp(row) if N else '"sec":%d,"nsec":%d' % divmod(c.origin, 1_000_000_000)
        texts.append(_LOG_T % (stamp, level, json.dumps(text)))
    return times, texts


# ----------------------------------------------------------------------------- the topic table

RATES = ("numeric", "scene", "once", "events", "blocks")


@dataclass(frozen=True)
class Topic:
    """One logged topic. reads: the CycleRecord fields its messages are computed from (t for
    the time stamps; scene topics also drop the rows non-finite in SCENE_ROW_FIELDS)."""

    name: str
    schema: str
    encode: Callable[[CycleFrame], Messages]
    reads: tuple[str, ...]
    rate: str

    def __post_init__(self) -> None:
        if self.rate not in RATES:
            raise ValueError(f"topic {self.name}: rate {self.rate!r}, not one of {RATES}")


_JOINT_READS = ("t", "energy", "q", "dq", "tau_applied", "q_link", "dq_link", "q_ref")

# The order is the order of messages with equal log time in the file.
TOPIC_TABLE: tuple[Topic, ...] = (
    Topic("/log", "foxglove.Log", encode_log, ("t", "saturated", "tau", "tau_applied"), "events"),
    Topic("/joint_states", "cycle_runner.JointStates", encode_joint_states, _JOINT_READS, "numeric"),
    Topic("/tool/error", "cycle_runner.ToolError", encode_tool_error, ("t", "tool", "tool_ref"), "numeric"),
    Topic("/contact/force", "cycle_runner.ContactForce", encode_contact_force, ("t", "F_contact"), "numeric"),
    Topic("/controller", "cycle_runner.Controller", encode_controller,
          ("t", "sigma", "adaptive_gain", "fuzzy", "disturbance", "tau", "saturated", "F_hat"), "numeric"),
    Topic("/tf", "foxglove.FrameTransforms", encode_tf, ("t", "q_link"), "scene"),
    Topic("/tool/pose", "foxglove.PoseInFrame", encode_tool_pose, ("t", "tool", "q_link"), "scene"),
    Topic("/tool/reference", "foxglove.PoseInFrame", encode_tool_reference, ("t", "tool_ref", "q_ref"), "scene"),
    Topic("/scene/links", "foxglove.SceneUpdate", encode_scene_links, ("q_link",), "once"),
    Topic("/scene/contact", "foxglove.SceneUpdate", encode_scene_contact, ("t", "F_contact", "tool"), "scene"),
    Topic("/scene/path", "foxglove.SceneUpdate", encode_scene_path, ("t", "tool"), "scene"),
    Topic("/scene/path_history", "foxglove.SceneUpdate", encode_scene_path_history, ("t", "tool"), "blocks"),
    Topic("/scene/reference", "foxglove.SceneUpdate", encode_scene_reference, ("t", "tool_ref"), "once"),
    Topic("/scene/error", "foxglove.SceneUpdate", encode_scene_error, ("t", "tool", "tool_ref"), "once"),
)
# Topic -> schema name, in table order.
TOPICS: dict[str, str] = {topic.name: topic.schema for topic in TOPIC_TABLE}



@dataclass
class CycleLogStats:
    """What write_cycle wrote and how long it took."""

    counts: dict[str, int] = field(default_factory=dict)
    messages: int = 0
    encode_s: float = 0.0
    write_s: float = 0.0
    kinematics_s: float = 0.0

    @property
    def total_s(self) -> float:
        return self.encode_s + self.write_s

    @property
    def messages_per_s(self) -> float:
        return self.messages / self.total_s if self.total_s > 0 else float("inf")



# ----------------------------------------------------------------------------- encoding

def _frame(record: CycleRecord, arm, cycle_index: int, log_time_origin_ns: int, *,
           scene_rate_hz: float = 50.0, numeric_rate_hz: float | None = None,
           link_transforms: Callable | None = None, float_format: str = SCENE_FORMAT,
           force_arrow_m_per_n: float = 0.005, max_saturation_events: int = 50) -> tuple[CycleFrame, dict[str, str]]:
    c = cycle_frame(record, arm, cycle_index, log_time_origin_ns, scene_rate_hz=scene_rate_hz,
                    numeric_rate_hz=numeric_rate_hz, link_transforms=link_transforms,
                    float_format=float_format, force_arrow_m_per_n=force_arrow_m_per_n,
                    max_saturation_events=max_saturation_events)
    N, rec = c.rows, c.rec
    last = max(N - 1, 0)
    n = c.ndof
    meta = {
        "cycle_index": str(int(cycle_index)),
        "rows": str(N),
        "rows_planned": str(c.capacity),
        "stopped_early": str(N < c.capacity).lower(),
        "dt_s": repr(c.dt),
        "t_start_s": repr(float(rec.t[0])) if N else "",
        "t_end_s": repr(float(rec.t[last])) if N else "",
        "ndof": str(n),
        "joint_names": ",".join(c.joint_names),
        "frames": ",".join([BASE_FRAME] + [f"link{i + 1}" for i in range(n)] + [TOOL_FRAME]),
        "arm": str(getattr(arm, "name", "arm")),
        "log_time_origin_ns": str(c.origin),
        "numeric_rate_hz": "full" if numeric_rate_hz is None else repr(float(numeric_rate_hz)),
        "scene_rate_hz": repr(float(scene_rate_hz)),
        "error_magnification": "%g" % ERROR_MAGNIFICATION,
        "saturated_steps": c.saturated_steps_text,
        "logbook_version": LOGBOOK_VERSION,
    }
    return c, meta


def encode_cycle(record: CycleRecord, arm, cycle_index: int, log_time_origin_ns: int, **options,
                 ) -> tuple[list[tuple[int, str, bytes]], dict[str, str], float]:
    """Encode one cycle message by message: (messages as (log_time_ns, topic, data) in
    log-time order, the ``cycle`` metadata record, seconds spent in link_transforms). The
    same messages :func:`write_cycle` writes; for tests and inspection.

    Options: scene_rate_hz (50), numeric_rate_hz (None: every row), link_transforms,
    float_format (of the scene topics, SCENE_FORMAT: "%.6f"), force_arrow_m_per_n, max_saturation_events.
    Uses rows ``[:record.rows]`` only. ``link_transforms(arm, q) -> (n, 4, 4)`` must give
    the poses of frames link1..linkn in the base frame (default: cycle_runner.robot's).
    """
    c, meta = _frame(record, arm, cycle_index, log_time_origin_ns, **options)
    msgs: list[tuple[int, int, str, bytes]] = []   # (log_time, topic order, topic, data)
    for order, topic in enumerate(TOPIC_TABLE):
        out = topic.encode(c)
        if isinstance(out, ColumnMessages):
            keep = out.kept_mask()
            times = out.times[keep].tolist()
            datas = [d for d, k in zip(render_all(out.columns), keep.tolist()) if k]
        else:
            times, texts = out
            datas = [t.encode() for t in texts]
        msgs.extend((int(lt), order, topic.name, d) for lt, d in zip(times, datas))
    msgs.sort(key=lambda m: (m[0], m[1]))
    return [(m[0], m[2], m[3]) for m in msgs], meta, c.kinematics_s


# The last cycle's block of column-topic records, by shape: (log times, block).
_BLOCKS: dict = {}


def cycle_records(c: CycleFrame, channel_ids: Mapping[str, int]):
    """The cycle's Message records as one block, in log-time order (topic-table order at
    equal log time; a row's column topics are written together, at the first one's place):
    (bytes, each record's offset, channel id and log time, messages per topic).

    The column topics (one message per numeric row) are rendered all at once into a
    (rows, W) array, each row the records of all of them at that row; the other topics'
    messages, and the numeric rows the fixed width cannot hold, are spliced in between.
    """
    column_topics = []                        # (order, name, channel id, ColumnMessages)
    sparse: list[tuple[int, int, int, bytes]] = []    # (log time, order, channel id, record)
    counts: dict[str, int] = {}
    for order, topic in enumerate(TOPIC_TABLE):
        out = topic.encode(c)
        cid = channel_ids[topic.name]
        if isinstance(out, ColumnMessages):
            column_topics.append((order, topic.name, cid, out))
            counts[topic.name] = int(out.kept_mask().sum())
        else:
            times, texts = out
            before = len(sparse)
            sparse.extend((int(lt), order, cid, message_record(cid, int(lt), t.encode()))
                          for lt, t in zip(times, texts))
            counts[topic.name] = len(sparse) - before
    if column_topics:
        times = column_topics[0][3].times
        for _, name, _, cm in column_topics:
            if not np.array_equal(cm.times, times):
                raise ValueError(f"column topic {name} has other rows than {column_topics[0][1]}")
        cache: dict = {}
        # The topics that leave messages out (held runs) are rendered apart and their records
        # spliced into the rows at their place: cutting the left-out cells from the block
        # would copy all of its ~18 MB (half the rendering's time).
        dense = [ct for ct in column_topics if ct[3].kept is None]
        held = [(t, ct) for t, ct in enumerate(column_topics) if ct[3].kept is not None]
        # Formatting the columns is most of the rendering: it happens here, on both threads
        # (into ``cache``, where the time stamps shared by the topics are formatted once), and
        # the fills below copy the texts into the block.
        widths = [MESSAGE_HEADER_SIZE + job.result() for job in
                  [worker_pool().submit(message_length, cm.columns, cache) for *_, cm in dense]]
        topic_off = np.cumsum([0] + widths).astype(np.int64)      # [D]: the row's width
        # Rendered straight into the block: row k holds every dense topic's record at row k.
        # The cycles of a run share their shapes and log times (one origin, the same steps), so
        # the last block is kept: its headers, time stamps and constant text stay, and only
        # the values are written again.
        key = (tuple(cm.columns.template for *_, cm in dense),
               tuple(cid for _, _, cid, _ in dense),
               tuple(slot_widths(cm.columns, cache) for *_, cm in dense))
        kept = _BLOCKS.get(key)
        same = kept is not None and np.array_equal(kept[0], times)
        block = kept[1] if same else np.empty((len(times), int(topic_off[-1])), np.uint8)
        if not same:
            _BLOCKS.clear()
            _BLOCKS[key] = (times.copy(), block)
        fits = np.ones(len(times), dtype=bool)

        def fill(cid: int, cm: ColumnMessages, o: int, w: int) -> np.ndarray:
            if not same:
                block[:, o:o + MESSAGE_HEADER_SIZE] = message_headers(cid, times, w - MESSAGE_HEADER_SIZE)
            return render(cm.columns, block[:, o + MESSAGE_HEADER_SIZE:o + w], cache, values_only=same)[1]
        # each topic writes its own columns of the block: two threads share the topics
        jobs = [worker_pool().submit(fill, cid, cm, o, w)
                for (_, _, cid, cm), o, w in zip(dense, topic_off.tolist(), widths)]
        held_jobs = [worker_pool().submit(render, ct[3].columns, None, cache) for _, ct in held]
        for job in jobs:
            fits &= job.result()
        held_texts = []
        for job in held_jobs:
            text, f = job.result()
            held_texts.append(text)
            fits &= f
        good_times = times[fits]
        if not fits.all():
            block = block[fits]
        bad = np.flatnonzero(~fits).tolist()
        for order, name, cid, cm in column_topics:
            keep = cm.kept_mask()
            for i, data in zip(bad, render_rows_text(cm.columns, bad)):
                if keep[i]:
                    sparse.append((int(times[i]), order, cid, message_record(cid, int(times[i]), data)))
        good_row = np.cumsum(fits) - 1            # a row's place among the block's rows
        first_order = column_topics[0][0]
        block_cids = np.array([cid for _, _, cid, _ in dense], np.int64)
    else:
        good_times = np.zeros(0, np.int64)
        block = np.zeros((0, 0), np.uint8)
        topic_off = np.zeros(1, np.int64)
        block_cids = np.zeros(0, np.int64)
        held, held_texts, good_row, fits = [], [], np.zeros(0, np.int64), np.zeros(0, bool)
        first_order = len(TOPIC_TABLE)
    sparse.sort(key=lambda m: (m[0], m[1]))
    G, W = block.shape[0], int(topic_off[-1])
    flat = block.reshape(-1)
    row_base = np.arange(G + 1, dtype=np.int64) * W      # each block row's first byte in flat
    # What goes in between the block's bytes, each at its byte in flat (``ins``): the other
    # topics' messages before or after a row (by log time, then table order against the
    # row's column topics, written at the first one's place), and the held topics' records
    # inside their row, after the dense topics that come before them in the table.
    lt_s = np.array([m[0] for m in sparse], np.int64)
    ord_s = np.array([m[1] for m in sparse], np.int64)
    pos = np.where(ord_s < first_order, np.searchsorted(good_times, lt_s, "left"),
                   np.searchsorted(good_times, lt_s, "right")).astype(np.int64)
    items = list(sparse)
    ins = [row_base[pos]]
    for (t, (order, _, cid, cm)), text in zip(held, held_texts):
        rows = np.flatnonzero(cm.kept_mask() & fits)
        recs = np.hstack([message_headers(cid, times[rows], text.shape[1]), text[rows]])
        dense_before = sum(1 for ct in column_topics[:t] if ct[3].kept is None)
        ins.append(row_base[good_row[rows]] + topic_off[dense_before])
        items.extend((int(lt), order, cid, r.tobytes()) for lt, r in zip(times[rows].tolist(), recs))
    ins = np.concatenate(ins) if items else np.zeros(0, np.int64)
    lts = np.array([m[0] for m in items], np.int64)
    if held:    # merge the held records in: by place, then log time, then table order
        by = np.lexsort((np.array([m[1] for m in items], np.int64), lts, ins))
        items = [items[k] for k in by.tolist()]
        ins, lts = ins[by], lts[by]
    sizes = np.array([len(m[3]) for m in items], np.int64)
    before = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)    # bytes inserted before item k
    # a block cell at byte P of flat moves by the items inserted at or before P
    cells = (row_base[:G, None] + topic_off[None, :-1]).reshape(-1)
    cell_offsets = cells + before[np.searchsorted(ins, cells, "right")]
    offsets = np.concatenate([cell_offsets, ins + before[:-1]])
    channels = np.concatenate([np.broadcast_to(block_cids, (G, len(block_cids))).reshape(-1),
                               np.array([m[2] for m in items], np.int64)])
    log_times = np.concatenate([np.repeat(good_times, len(block_cids)), lts])
    order = np.argsort(offsets, kind="stable")
    pieces = []
    cur = 0
    for p, m in zip(ins.tolist(), items):
        if p > cur:
            pieces.append(flat[cur:p])
            cur = p
        pieces.append(m[3])
    if cur < flat.size:
        pieces.append(flat[cur:])
    return b"".join(pieces), offsets[order], channels[order], log_times[order], counts


def write_cycle(log: CycleLog, record: CycleRecord, arm, cycle_index: int, log_time_origin_ns: int,
                **options) -> CycleLogStats:
    """Encode ``record`` (after the cycle) and write it into ``log``, plus a ``cycle``
    metadata record. Options: see :func:`encode_cycle`. Returns counts and timings."""
    t0 = time.perf_counter()
    c, meta = _frame(record, arm, cycle_index, log_time_origin_ns, **options)
    ids = {t.name: log.channel(t.name, t.schema, None if t.schema.startswith("foxglove.") else schema_bytes(t.schema))
           for t in TOPIC_TABLE}
    data, offsets, channels, log_times, counts = cycle_records(c, ids)
    t1 = time.perf_counter()
    log.write_records(data, offsets, channels, log_times)
    log.add_metadata("cycle", meta)
    t2 = time.perf_counter()
    return CycleLogStats(counts=counts, messages=len(offsets), encode_s=t1 - t0, write_s=t2 - t1,
                         kinematics_s=c.kinematics_s)


def write_cycle_file(path: str | os.PathLike, record: CycleRecord, arm, cycle_index: int,
                     log_time_origin_ns: int, metadata: Mapping[str, Mapping[str, str]] | None = None,
                     attachments: Iterable[tuple[str, bytes, str]] = (), *, compression: str = "zstd",
                     **options) -> CycleLogStats:
    """One finished cycle file in one call (a top-level function, so a process pool can run it
    beside the next cycle: the record's arrays pickle)."""
    with CycleLog(path, metadata, attachments, log_time_origin_ns=log_time_origin_ns,
                  compression=compression) as log:
        stats = write_cycle(log, record, arm, cycle_index, log_time_origin_ns, **options)
    return stats
