"""The run-level log, ``run.mcap``: every cycle's key series side by side, for comparing cycles.

Foxglove opens one MCAP file at a time, and every cycle file has the same topics at the same
times, so cycles cannot be overlaid from the per-cycle files. ``run.mcap`` holds, for each
finished cycle NN, its own topics with the same time origin as the cycle files (time into the
cycle), so that one Plot panel draws all cycles over each other:

- ``/cycle_NN/tool/error``: ``norm_mm`` = |x - x_ref| and ``error_mm`` {x, y, z}, mm;
- ``/cycle_NN/closure`` (closed curves only): ``to_start_mm`` = |x(t) - x(0)| and
  ``to_reference_start_mm`` = |x(t) - x_ref(0)|, mm; at the time the curve closes they are the
  cycle's closure gaps;
- ``/cycle_NN/contact/force``: the push ``force`` {x, y, z} and ``norm``, N, and, where the record
  carries the learner's contact-force estimate ``F_hat``, ``F_hat`` {x, y, z} and ``F_hat_norm``, N;
- ``/cycle_NN/joint/error``: ``error_mrad`` {j1, ..., jn} = q_m - q_ref, motor side, mrad;

sampled at SERIES_RATE_HZ (plus the cycle's last row), and one topic over the cycle number:

- ``/run/figures``: per cycle ``cycle``, ``tool_rms_mm``, ``tool_max_mm``, ``percent_of_cycle_1``,
  ``closure_gap_mm`` (closed curves), ``push_N``, ``floor_mm`` and ``floor_percent`` (where the
  push-variation floor applies: a push and learning), ``joint_rms_mrad``, ``saturation_s``;
  message k at log time origin + (k - 1) us, so a Plot with x = ``/run/figures.cycle`` draws
  them against the cycle number.

The file is rewritten after every cycle from the messages kept of the cycles before (a few
hundred kB a cycle), by the run's log writer process (cycle_runner.log_writer), to
``run.mcap.part`` then renamed: a killed run leaves the ``run.mcap`` of
its last finished cycle, a whole file. A resumed run reads the earlier cycles' messages back
from it (:meth:`RunLog.resume`). The per-cycle ``cycle-NN.mcap`` files stay the full record.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from .json_columns import Columns, render
from .logbook import DECIMALS
from .record import CycleRecord

RUN_LOG_NAME = "run.mcap"
# The unit of each cycle topic's numbers (their resolution: logbook.DECIMALS), in cycle_topics order.
_UNITS = ("mm", "mm", "N", "mrad")
SERIES_RATE_HZ = 100.0           # 10 ms: the corners' error peaks (tens of ms) stay visible
FIGURES_TOPIC = "/run/figures"
# 2: the numbers in fixed point at the cycle logs' resolution (logbook.DECIMALS), not 9 digits.
LIBRARY = "cycle-runner run log/2"
_NUM = {"type": "number"}
_TIME = {"type": "object", "required": ["sec", "nsec"],
         "properties": {"sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}


def _vec(unit: str) -> dict:
    return {"type": "object", "description": unit, "properties": {k: _NUM for k in "xyz"}}


def _schema(title: str, description: str, props: dict) -> bytes:
    doc = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
           "description": description, "type": "object", "required": ["timestamp"],
           "properties": {"timestamp": _TIME, **props}}
    return json.dumps(doc, separators=(",", ":")).encode()


# Foxglove Studio 1.48 fails a topic on a type list such as ["number", "null"]: every number is
# "number", and a value that is not finite is left out of its message.
SCHEMAS: dict[str, bytes] = {
    "cycle_runner.RunToolError": _schema(
        "cycle_runner.RunToolError", "Tool position error x - x_ref, base frame, mm; norm_mm = |x - x_ref|.",
        {"norm_mm": _NUM, "error_mm": _vec("mm")}),
    "cycle_runner.RunClosure": _schema(
        "cycle_runner.RunClosure", "Distance of the tool from its start x(0) and from the reference's "
        "start x_ref(0), mm; where the curve closes, the cycle's closure gaps.",
        {"to_start_mm": _NUM, "to_reference_start_mm": _NUM}),
    "cycle_runner.RunContact": _schema(
        "cycle_runner.RunContact", "The human's push at the tool, base frame, N; F_hat: the learner's "
        "estimate of it, where the record has one.",
        {"force": _vec("N"), "norm": _NUM, "F_hat": _vec("N"), "F_hat_norm": _NUM}),
    "cycle_runner.RunFigures": _schema(
        "cycle_runner.RunFigures", "One cycle's figures: tool RMS and max error (mm), as % of cycle 1, "
        "closure gap |x(T) - x(0)| (mm), push (N), push-variation floor (mm, % of cycle 1; where it "
        "applies), motor-side joint RMS error (mrad), saturation time (s).",
        {k: _NUM for k in ("cycle", "tool_rms_mm", "tool_max_mm", "percent_of_cycle_1", "closure_gap_mm",
                           "push_N", "floor_mm", "floor_percent", "joint_rms_mrad", "saturation_s")}),
}


def joint_error_schema(ndof: int) -> bytes:
    """The joint-error schema of an arm of ndof joints: Foxglove's message paths follow the
    schema's named properties (j1..jn), so each joint is one."""
    return _schema("cycle_runner.RunJointError", "Joint tracking error q_m - q_ref per joint (motor "
                   "side, what the encoders read against the controller's reference), mrad.",
                   {"error_mrad": {"type": "object", "description": "mrad, by joint name",
                                   "properties": {f"j{j + 1}": _NUM for j in range(ndof)}}})


def cycle_topics(cycle: int, closed: bool) -> list[tuple[str, str]]:
    """(topic, schema) of one cycle, in message order at equal log time."""
    p = f"/cycle_{cycle:02d}"
    out = [(f"{p}/tool/error", "cycle_runner.RunToolError")]
    if closed:
        out.append((f"{p}/closure", "cycle_runner.RunClosure"))
    out += [(f"{p}/contact/force", "cycle_runner.RunContact"), (f"{p}/joint/error", "cycle_runner.RunJointError")]
    return out


def series_rows(t: np.ndarray, rate_hz: float = SERIES_RATE_HZ) -> np.ndarray:
    """Rows 0, s, 2s, ... and the last, s the row stride of rate_hz on the time grid t (s)."""
    n = len(t)
    if n == 0:
        return np.zeros(0, np.int64)
    dt = float(np.median(np.diff(t))) if n > 1 else 0.0
    stride = max(1, int(round(1.0 / (rate_hz * dt)))) if dt > 0 else 1
    rows = np.arange(0, n, stride, dtype=np.int64)
    return rows if rows[-1] == n - 1 else np.append(rows, n - 1)


def _num(x: float) -> str | None:
    return "%.9g" % x if np.isfinite(x) else None


def _obj(pairs) -> str:
    """A JSON object of (key, text) pairs, the numbers already text (None: left out)."""
    return "{" + ",".join(f'"{k}":{v}' for k, v in pairs if v is not None) + "}"


def _xyz(v: np.ndarray) -> str:
    return _obj(zip("xyz", map(_num, v)))


@dataclass
class CycleSeries:
    """The run log's messages of one cycle: (log time ns, topic, data), in time order."""

    cycle: int
    messages: list[tuple[int, str, bytes]]


def encode_cycle_series(rec: CycleRecord, cycle: int, origin_ns: int, closed: bool,
                        rate_hz: float = SERIES_RATE_HZ) -> CycleSeries:
    """One cycle's series messages from its finished record (rows [:rec.rows]).

    Times: origin_ns + (t_k - t_0), as in the cycle's own file. Units: mm, N, mrad. A value
    that is not finite is left out of its message (Foxglove's JSON has no NaN)."""
    n = rec.rows
    rows = series_rows(rec.t[:n], rate_hz)
    times = (origin_ns + np.rint((rec.t[rows] - rec.t[0]) * 1e9).astype(np.int64)).tolist() if n else []
    tool, ref = rec.tool[rows], rec.tool_ref[rows]
    err_mm = (tool - ref) * 1e3
    force = rec.F_contact[rows]
    f_hat = getattr(rec, "F_hat", None)
    f_hat = None if f_hat is None else np.asarray(f_hat, np.float64)[rows]
    if f_hat is not None and not np.any(f_hat):   # the controller made no estimate (its observer off)
        f_hat = None
    names = [f"j{j + 1}" for j in range(rec.ndof)]
    # (template, value columns) per topic, in cycle_topics order
    xyz = '{"x":%s,"y":%s,"z":%s}'
    parts = [('{"norm_mm":%s,"error_mm":' + xyz + "}",
              np.column_stack([np.linalg.norm(err_mm, axis=1), err_mm]), ["norm_mm", "x", "y", "z"])]
    if closed:
        start = rec.tool[0] if n else np.zeros(3)
        ref_start = rec.tool_ref[0] if n else np.zeros(3)
        parts.append(('{"to_start_mm":%s,"to_reference_start_mm":%s}',
                      np.column_stack([np.linalg.norm(tool - start, axis=1) * 1e3,
                                       np.linalg.norm(tool - ref_start, axis=1) * 1e3]), None))
    contact = '{"force":' + xyz + ',"norm":%s'
    cols = [force, np.linalg.norm(force, axis=1)[:, None]]
    if f_hat is not None:
        contact += ',"F_hat":' + xyz + ',"F_hat_norm":%s'
        cols += [f_hat, np.linalg.norm(f_hat, axis=1)[:, None]]
    parts.append((contact + "}", np.column_stack(cols), None))
    parts.append(('{"error_mrad":{' + ",".join(f'"{nm}":%s' for nm in names) + "}}",
                  (rec.q[rows] - rec.q_ref[rows]) * 1e3, None))
    topics = [t for t, _ in cycle_topics(cycle, closed)]
    lt = np.asarray(times, np.int64)
    stamp_columns = [lt // 1_000_000_000, lt % 1_000_000_000]
    stamps = ['{"timestamp":{"sec":%d,"nsec":%d},' % divmod(t, 1_000_000_000) for t in times]
    per_topic = []
    for (tmpl, values, _), unit in zip(parts, _UNITS[:1] + (_UNITS[1:2] if closed else ()) + _UNITS[2:]):
        values = values.reshape(len(times), -1)
        # every row at once in fixed point at the cycle logs' resolution (logbook.DECIMALS);
        # the rows with a number that is not finite (or too large) key by key
        cols = Columns('{"timestamp":{"sec":%s,"nsec":%s},' + tmpl[1:], stamp_columns + list(values.T),
                       (None, None) + (DECIMALS[unit],) * values.shape[1])
        text, fits = render(cols)
        width = text.shape[1]
        flat = text.tobytes()
        texts = [flat[i:i + width] for i in range(0, len(flat), width)]
        for i in np.flatnonzero(~fits).tolist():
            body = _sparse(tmpl, values[i])[1:]
            texts[i] = (stamps[i] + body if body != "}" else stamps[i][:-1] + "}").encode()
        per_topic.append(texts)
    out: list[tuple[int, str, bytes]] = []
    for i, t in enumerate(times):
        for topic, texts in zip(topics, per_topic):
            out.append((t, topic, texts[i]))
    return CycleSeries(cycle, out)


def _sparse(tmpl: str, values: np.ndarray) -> str:
    """tmpl % values with each non-finite value's key left out (keys before each %s)."""
    import re
    text = tmpl % tuple("\x00" if not np.isfinite(v) else "%.9g" % v for v in values)
    text = re.sub(r'"[A-Za-z_0-9]+":\x00,?', "", text)
    text = re.sub(r'"[A-Za-z_]+":\{\}', "", text).replace(",}", "}").replace("{,", "{").replace(",,", ",")
    return text


def figures_message(origin_ns: int, cycle: int, tool_rms: float, tool_max: float, first_tool_rms: float,
                    closure_gap: float | None, push: float, floor: float | None, joint_rms: float,
                    saturation_time: float) -> tuple[int, str, bytes]:
    """The /run/figures message of one cycle (inputs in m, rad, N, s; the message in mm, mrad)."""
    lt = origin_ns + (cycle - 1) * 1000
    pairs = [("cycle", str(int(cycle))), ("tool_rms_mm", _num(tool_rms * 1e3)),
             ("tool_max_mm", _num(tool_max * 1e3)),
             ("percent_of_cycle_1", _num(100 * tool_rms / first_tool_rms) if first_tool_rms > 0 else None)]
    if closure_gap is not None:
        pairs.append(("closure_gap_mm", _num(closure_gap * 1e3)))
    pairs.append(("push_N", _num(push)))
    if floor is not None:
        pairs += [("floor_mm", _num(floor * 1e3)),
                  ("floor_percent", _num(100 * floor / first_tool_rms) if first_tool_rms > 0 else None)]
    pairs += [("joint_rms_mrad", _num(joint_rms * 1e3)), ("saturation_s", _num(saturation_time))]
    body = _obj(pairs)
    stamp = '"timestamp":{"sec":%d,"nsec":%d}' % divmod(lt, 1_000_000_000)
    return lt, FIGURES_TOPIC, ("{" + stamp + "," + body[1:]).encode()


@dataclass
class RunLog:
    """run.mcap of one run folder, rewritten whole after each cycle (see the module docstring)."""

    run_dir: Path
    origin_ns: int
    closed: bool
    ndof: int
    metadata: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    rate_hz: float = SERIES_RATE_HZ
    cycles: list[CycleSeries] = field(default_factory=list)
    figures: list[tuple[int, str, bytes]] = field(default_factory=list)
    _records: dict = field(default_factory=dict, repr=False)

    @property
    def path(self) -> Path:
        return Path(self.run_dir) / RUN_LOG_NAME

    def add_cycle(self, rec: CycleRecord, cycle: int, figures_msg: tuple[int, str, bytes]) -> None:
        """Keep cycle `cycle`'s series (from its record) and its /run/figures message."""
        self.cycles = [c for c in self.cycles if c.cycle != cycle]
        self.cycles.append(encode_cycle_series(rec, cycle, self.origin_ns, self.closed, self.rate_hz))
        self.cycles.sort(key=lambda c: c.cycle)
        self.figures = sorted([m for m in self.figures if m[0] != figures_msg[0]] + [figures_msg])

    def topics(self) -> list[tuple[str, str]]:
        out = [(FIGURES_TOPIC, "cycle_runner.RunFigures")]
        for c in self.cycles:
            out += cycle_topics(c.cycle, self.closed)
        return out

    def write(self) -> Path:
        """Write run.mcap (to .part, then renamed) from every kept cycle.

        Channel ids follow from the cycle numbers (1 the figures, then each cycle's topics in
        order), so a cycle's Message records are built once, when it is added, and each
        rewrite only merges them by time and compresses the chunks."""
        from .mcap_file import McapWriter
        path = self.path
        tmp = path.with_name(path.name + ".part")
        topics = self.topics()
        ids = {t: i + 1 for i, (t, _) in enumerate(topics)}
        blobs, starts, lengths, times, cids = [], [], [], [], []
        base = 0
        for msgs in [self.figures] + [c.messages for c in self.cycles]:
            blob, start, length, lt, ch = self._records_of(msgs, ids)
            blobs.append(blob)
            starts.append(start + base)
            lengths.append(length)
            times.append(lt)
            cids.append(ch)
            base += len(blob)
        starts, lengths, times, cids = (np.concatenate(a) if a else np.zeros(0, np.int64)
                                        for a in (starts, lengths, times, cids))
        live = {id(self.figures)} | {id(c.messages) for c in self.cycles}
        self._records = {k: v for k, v in self._records.items() if k in live}
        order = np.lexsort((cids, times))              # by log time, then channel
        lengths = lengths[order]
        offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) if len(order) else lengths
        # the records in that order from the cycles' blobs, a run of consecutive ones at a time
        # (at each time, a cycle's topics follow each other)
        first, end = starts[order], starts[order] + lengths
        cut = np.flatnonzero(first[1:] != end[:-1]) + 1
        every = memoryview(b"".join(blobs))
        records = b"".join([every[a:b] for a, b in zip(first[np.r_[0, cut]].tolist(),
                                                      end[np.r_[cut - 1, len(end) - 1]].tolist())]
                           if len(order) else [])
        with open(tmp, "wb") as f:
            w = McapWriter(f)
            w.start(profile="", library=LIBRARY)
            schema_ids = {}
            for name in (*SCHEMAS, "cycle_runner.RunJointError"):
                data = joint_error_schema(self.ndof) if name == "cycle_runner.RunJointError" else SCHEMAS[name]
                schema_ids[name] = w.register_schema(name, "jsonschema", data)
            for topic, schema in topics:
                w.register_channel(topic, "json", schema_ids[schema])
            for name, data in self.metadata.items():
                w.add_metadata(name, {str(k): str(v) for k, v in data.items()})
            w.add_records(records, offsets, cids[order], times[order])
            w.finish()
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        return path

    def _records_of(self, msgs: list, ids: dict):
        """The Message records of msgs as one blob, each record's start and length in it, log
        time and channel id: built once for a cycle's list (which does not change once added)
        while its channel ids stay the same."""
        from .mcap_file import message_record
        channels = np.array([ids[m[1]] for m in msgs], np.int64)
        got = self._records.get(id(msgs))
        if got is None or got[0] is not msgs or not np.array_equal(got[5], channels):
            recs = [message_record(int(c), lt, data) for (lt, _, data), c in zip(msgs, channels.tolist())]
            length = np.fromiter(map(len, recs), np.int64, len(recs))
            start = np.concatenate([[0], np.cumsum(length)[:-1]]).astype(np.int64) if len(recs) else length
            got = (msgs, b"".join(recs), start, length, np.array([m[0] for m in msgs], np.int64), channels)
            self._records[id(msgs)] = got
        return got[1:]

    def resume(self, done: int) -> int:
        """Take cycles 1..done back from an existing run.mcap (a resumed run); returns how many
        cycles it held (those after `done` are dropped: they are run again)."""
        if not self.path.is_file():
            return 0
        from mcap.reader import make_reader
        by_cycle: dict[int, list] = {}
        figures = []
        with open(self.path, "rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                topic = channel.topic
                if topic == FIGURES_TOPIC:
                    k = int(json.loads(message.data)["cycle"])
                    if k <= done:
                        figures.append((message.log_time, topic, bytes(message.data)))
                elif topic.startswith("/cycle_"):
                    k = int(topic[7:].split("/", 1)[0])
                    if k <= done:
                        by_cycle.setdefault(k, []).append((message.log_time, topic, bytes(message.data)))
        order = {}
        for k in by_cycle:
            order |= {t: i for i, (t, _) in enumerate(cycle_topics(k, self.closed))}
        self.cycles = [CycleSeries(k, sorted(v, key=lambda m: (m[0], order.get(m[1], 0))))
                       for k, v in sorted(by_cycle.items())]
        self.figures = sorted(figures)
        return len(self.cycles)
