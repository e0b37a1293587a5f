"""What one cycle's MCAP log costs, by topic, and the writer's choices (a benchmark, not a test).

    python benchmarks/log_cost.py [--scenario scenarios/closed_curve.yaml]

Runs one cycle of the scenario without logs, then, on its record, prints in one run:

- per topic: messages, microseconds per message to encode (JSON text, or fixed-width
  columns for the numeric topics), bytes per message before compression and after zstd
  level 1 (each topic's records compressed on their own, so the shares add up roughly);
- the whole cycle file: wall time of write_cycle_file by part, bytes on disk by kind of record
  (chunks, message indexes, the rest), the memory it allocates at its peak (tracemalloc) and
  the record's own size;
- compression by measurement: the writer's zstd parameters (mcap_file.ZSTD_PARAMETERS), its
  lazy2 parameters before, zstd levels 1, 3 and 9, lz4 and none, chunk sizes 1, 4 and 16 MiB (time and bytes of the same
  cycle's records);
- the numeric topics' bytes in other encodings: JSON with a decimal less or more for every
  unit than the log's resolution (logbook.DECIMALS), at 9 significant digits, and packed
  binary float64 and float32 (a lower bound for protobuf or flatbuffer messages);
- if the `foxglove-sdk` package is installed, its Rust MCAP writer on the same message bytes
  (us per message through Channel.log), for comparison with this project's block writer.

Measured on the default cycle (10001 rows, 33 316 messages: /contact/force holds its runs of
equal values, 782 messages; F_hat a field of /controller; the scene topics at 1e-6), one run on
a 2-core machine: 1.86 MB a cycle on disk: chunks 1.26 MB, message indexes 0.54 MB (16 bytes a
message, uncompressed: the MCAP index Foxglove's indexed reader needs, see
cycle_runner/mcap_file.py), the rest 0.07 MB (the summary's copy of the schemas, most of it).
Per message (each topic alone, zstd level 1): /controller 60 B, /joint_states 53 B,
/contact/force 19 B (its runs' ends only), /tool/error 18 B, /tf 76 B. write_cycle_file 144 ms
(encode 69, compress and write 67), CPU time 221 ms (both threads), 39 MB allocated at the
peak. Compression of the same 17.6 MB of records, chunks and index: the writer's zstd
parameters (greedy) 1.77-1.79 MB in 76-87 ms (47 ms in a quieter run), its lazy2 parameters
before 1.58-1.60 MB in 63-137 ms (64 ms at 1 MiB in that run), zstd level 1 2.03 MB in 22-29
ms, level 3 2.30 MB, level 9 1.67-1.68 MB in 127-275 ms, lz4 4.1 MB, none 18.1 MB. The numeric topics alone
(zstd level 1): 1.10 MB at the log's resolution (1.74 B a number), 0.43 MB a decimal less,
1.89 MB a decimal more, 3.55 MB at 9 significant digits; packed float64 4.47 MB, float32
2.18 MB. Measured before: lazy2 search and the scene topics at 9 significant digits, 1.79 MB in
414 ms (CPU 523 ms); with /contact/force_estimate a topic and the reference's velocity and
acceleration in /joint_states, 2.05 MB (43 317 messages); every /contact/force message and
zstd level 1, 3.05 MB; foxglove-sdk 0.30.3's Rust writer took 45 us a message through
Channel.log (this writer: about 4 us to encode, compress and write), so it is not adopted.
"""
from __future__ import annotations

import argparse
import struct
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from cycle_runner import logbook as lb
from cycle_runner.cycle import AssemblyRun
from cycle_runner.json_columns import render
from cycle_runner.mcap_file import McapWriter
from cycle_runner.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]
ORIGIN = 1_700_000_000_000_000_000
# zstd's lazy2 search with the writer's small hash table: mcap_file.ZSTD_PARAMETERS before
# logbook version 5 (greedy since, for the writer's time)
LAZY2 = dict(window_log=20, chain_log=12, hash_log=13, search_log=1, min_match=6, target_length=16, strategy=5)


def one_cycle(scenario_path: Path):
    s = with_overrides(load_scenario(scenario_path), iterations=1)
    run = AssemblyRun(s, None, log=False)
    rec = list(run.cycles())[0].record
    run.free()
    return rec, run.nominal, s.logging.rate_3d


def per_topic(rec, arm, rate) -> None:
    import zstandard
    z = zstandard.ZstdCompressor(level=1)
    c, _ = lb._frame(rec, arm, 1, ORIGIN, scene_rate_hz=rate)
    ids = {t.name: i + 1 for i, t in enumerate(lb.TOPIC_TABLE)}
    data, offsets, channels, _, counts = lb.cycle_records(c, ids)
    sizes = np.diff(np.append(offsets, len(data)))
    mv = memoryview(data)
    print(f"{'topic':<18}{'messages':>9}{'us/msg':>9}{'B/msg raw':>11}{'B/msg zstd':>11}")
    for t in lb.TOPIC_TABLE:
        t0 = time.perf_counter()
        out = t.encode(c)
        if isinstance(out, lb.ColumnMessages):
            render(out.columns)
        else:
            list(out[1])
        dt = time.perf_counter() - t0
        sel = np.flatnonzero(channels == ids[t.name])
        n = len(sel)
        raw = b"".join(mv[offsets[i]:offsets[i] + sizes[i]] for i in sel.tolist())
        packed = len(z.compress(raw))
        print(f"{t.name:<18}{n:>9}{1e6 * dt / max(n, 1):>9.2f}{len(raw) / max(n, 1):>11.0f}{packed / max(n, 1):>11.1f}")
    print(f"{'all':<18}{len(offsets):>9}{'':>9}{len(data) / len(offsets):>11.0f}")


def whole_file(rec, arm, rate, tmp: Path) -> None:
    path = tmp / "cycle-01.mcap"
    lb.write_cycle_file(path, rec, arm, 1, ORIGIN, scene_rate_hz=rate)         # warm
    t0, c0 = time.perf_counter(), time.process_time()
    stats = lb.write_cycle_file(path, rec, arm, 1, ORIGIN, scene_rate_hz=rate)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    tracemalloc.start()
    lb.write_cycle_file(path, rec, arm, 1, ORIGIN, scene_rate_hz=rate)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    record_bytes = sum(getattr(rec, f).nbytes for f in lb.CycleRecord.signal_names())
    print(f"cycle file: {stats.messages} messages in {1e3 * total:.0f} ms (encode {1e3 * stats.encode_s:.0f}, "
          f"compress and write {1e3 * stats.write_s:.0f}), {1e6 * total / stats.messages:.2f} us a message; "
          f"CPU time (both threads) {1e3 * cpu:.0f} ms")
    print(f"bytes per cycle: {path.stat().st_size / 1e6:.2f} MB on disk: " + ", ".join(
        f"{name} {size / 1e6:.2f} MB" for name, size in file_parts(path).items()))
    print(f"memory per cycle: the record {record_bytes / 1e6:.1f} MB; writing its log allocates "
          f"{peak / 1e6:.0f} MB at the peak")


def file_parts(path: Path) -> dict[str, int]:
    """The file's bytes by kind of record: the chunks (compressed messages, and the schemas
    at the head of the first), the message indexes (16 bytes a message, uncompressed), the
    rest (header, metadata, attachments, summary with its copy of the schemas, footer)."""
    data = path.read_bytes()
    parts = {"chunks": 0, "message indexes": 0, "the rest": 16}      # the two magics
    pos = 8
    while pos < len(data) - 8:
        op, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        kind = "chunks" if op == 0x06 else "message indexes" if op == 0x07 else "the rest"
        parts[kind] += 9 + length
        pos += 9 + length
    return parts


def compression(rec, arm, rate, tmp: Path) -> None:
    c, _ = lb._frame(rec, arm, 1, ORIGIN, scene_rate_hz=rate)
    ids = {t.name: i + 1 for i, t in enumerate(lb.TOPIC_TABLE)}
    data, offsets, channels, log_times, _ = lb.cycle_records(c, ids)
    print(f"compression of the same {len(data) / 1e6:.1f} MB of records (chunk MiB, ms, MB on disk):")
    # level None: the writer's own zstd parameters (mcap_file.ZSTD_PARAMETERS); "lazy2" its
    # parameters before logbook version 5
    for comp, level in (("zstd", None), ("zstd", "lazy2"), ("zstd", 1), ("zstd", 3), ("zstd", 9),
                        ("lz4", 0), ("none", 0)):
        for chunk in (1 << 20, 4 << 20, 16 << 20):
            path = tmp / "c.mcap"
            with open(path, "wb") as f:
                w = McapWriter(f, compression=comp, chunk_size=chunk,
                               zstd_level=level if isinstance(level, int) else None,
                               zstd_parameters=LAZY2 if level == "lazy2" else None)
                w.start("", "bench")
                t0 = time.perf_counter()
                w.add_records(data, offsets, channels, log_times)
                w.finish()
                dt = time.perf_counter() - t0
            name = f"{comp}-{level or 'own'}" if comp == "zstd" else comp
            print(f"  {name:<11}{chunk >> 20:>4}{1e3 * dt:>8.0f}{path.stat().st_size / 1e6:>8.2f}")


def _round_significant(x: np.ndarray, digits: int) -> np.ndarray:
    x = np.asarray(x, np.float64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        e = np.floor(np.log10(np.abs(x)))
        e[~np.isfinite(e)] = 0
        f = 10.0 ** (digits - 1 - e)
        out = np.rint(x * f) / f
    return np.where(np.isfinite(out), out, x)


def encodings(rec, arm, rate) -> None:
    """The numeric topics' bytes a cycle in other encodings, against this log's JSON (fixed
    point at DECIMALS, fixed width), each topic's messages compressed with zstd-1 in one
    piece: the same JSON with one decimal less and one more for every unit, at 9 significant
    digits (the format before the stated resolution), and the numbers as packed binary floats
    (what a protobuf or flatbuffer message of float64 or float32 fields holds, tags and headers
    left out: a lower bound for those encodings)."""
    import zstandard
    z = zstandard.ZstdCompressor(level=1)
    c, _ = lb._frame(rec, arm, 1, ORIGIN, scene_rate_hz=rate)
    topics = [(t.name, out.columns) for t in lb.TOPIC_TABLE
              if isinstance(out := t.encode(c), lb.ColumnMessages)]
    floats = {name: np.column_stack([x for x in cols.columns if x.dtype.kind == "f"]) for name, cols in topics}
    print("numeric topics' bytes a cycle (zstd-1, MB; encode ms):")
    rows = []
    for label, change in (("JSON, DECIMALS (this log)", lambda d: d), ("JSON, a decimal less", lambda d: d - 1),
                          ("JSON, a decimal more", lambda d: d + 1), ("JSON, 9 significant digits", lambda d: None)):
        t0 = time.perf_counter()
        texts = []
        for name, cols in topics:
            decimals = [None if d is None else change(d) for d in cols.decimals]
            texts.append(render(lb.Columns(cols.template, cols.columns, decimals))[0].tobytes())
        dt = time.perf_counter() - t0
        rows.append((label, sum(len(z.compress(b)) for b in texts), dt))
    for label, dtype in (("binary float64", "<f8"), ("binary float32", "<f4")):
        t0 = time.perf_counter()
        blobs = [f.astype(dtype).tobytes() for f in floats.values()]
        dt = time.perf_counter() - t0
        rows.append((label, sum(len(z.compress(b)) for b in blobs), dt))
    numbers = sum(f.size for f in floats.values())
    for label, size, dt in rows:
        print(f"  {label:<28}{size / 1e6:>7.2f} MB{1e3 * dt:>8.0f} ms{size / numbers:>7.2f} B a number")


def foxglove_sdk(rec, arm, rate, tmp: Path) -> None:
    try:
        import foxglove
        from foxglove import Channel, Context, Schema
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions
    except ImportError:
        print("foxglove-sdk: not installed (pip install foxglove-sdk) -- skipped")
        return
    msgs, _, _ = lb.encode_cycle(rec, arm, 1, ORIGIN, scene_rate_hz=rate)
    ctx = Context()
    path = tmp / "fg.mcap"
    writer = foxglove.open_mcap(path, context=ctx, writer_options=MCAPWriteOptions(compression=MCAPCompression.Zstd))
    chans = {t.name: Channel(t.name, schema=Schema(name=t.schema, encoding="jsonschema",
                                                   data=lb.schema_bytes(t.schema)),
                             message_encoding="json", context=ctx) for t in lb.TOPIC_TABLE}
    t0 = time.perf_counter()
    for lt, topic, data in msgs:
        chans[topic].log(data, log_time=lt)
    writer.close()
    dt = time.perf_counter() - t0
    from importlib.metadata import version
    print(f"foxglove-sdk {version('foxglove-sdk')} Rust writer, the same {len(msgs)} messages (zstd): "
          f"{1e6 * dt / len(msgs):.2f} us a message, {1e3 * dt:.0f} ms, {path.stat().st_size / 1e6:.2f} MB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "closed_curve.yaml")
    args = ap.parse_args()
    rec, arm, rate = one_cycle(args.scenario)
    print(f"{args.scenario.name}: one cycle, {rec.rows} rows, scene at {rate:g} Hz")
    with tempfile.TemporaryDirectory() as tmp:
        per_topic(rec, arm, rate)
        whole_file(rec, arm, rate, Path(tmp))
        compression(rec, arm, rate, Path(tmp))
        encodings(rec, arm, rate)
        foxglove_sdk(rec, arm, rate, Path(tmp))


if __name__ == "__main__":
    main()
