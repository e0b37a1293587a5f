"""One MCAP file per cycle, written crash-safely, and read back.

:class:`CycleLog` writes ``<path>.part`` and renames it to ``path`` only after the MCAP
writer's ``finish()`` succeeded and the file was fsync'ed. An exception inside the with-block
removes the ``.part`` (``keep_part_on_error=True`` keeps it for post-mortem, still named
``.part``); a killed process leaves ``<path>.part`` behind (see :func:`remove_stale_parts`).
So no file named ``*.mcap`` is ever incomplete. What goes into the file (topics, schemas,
messages) is cycle_runner.logbook's job; this module only writes and reads it.

The writer (:class:`McapWriter`) is this module's own, so that a whole cycle's messages go in
as one block of records built with numpy (:meth:`CycleLog.write_records`, see
:func:`message_headers`) instead of one Python call per message; single messages
(:meth:`CycleLog.write`) are buffered into chunks alike. The file is standard MCAP: chunks
(zstd by default) each followed by its message indexes, the schema and channel records at
the head of the first chunk after their registration (compressed with it), then a summary
(schemas, channels, statistics, chunk, attachment and metadata indexes, summary offsets) and
the footer; it is read back with the mcap library (and, in the tests, with TypeScript
@mcap/core).

The message indexes (16 bytes a message, uncompressed: 0.54 MB of a default cycle's 1.8 MB) are
optional in the MCAP spec but kept: Foxglove Studio 1.48 opens a file with chunk indexes
through @mcap/core's McapIndexedReader, whose ChunkCursor takes a chunk's messages only from
the MessageIndex records its ChunkIndex points to (loadMessageIndexes; a chunk without them
yields no message), and it falls back to reading the whole file as a stream only when the
summary has no chunk indexes, which would also take the python and TypeScript readers' indexed
(seeking) reads away.
"""
from __future__ import annotations

import json
import os
import struct
import time
import zlib
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np
from mcap.reader import make_reader

# 2: the numeric topics at a stated resolution (logbook.DECIMALS), the duplicate units dropped.
# 3: /contact/force without the messages inside its runs of equal values (logbook.held_runs).
# 4: a decimal less for angles, velocities, energy and the adaptive gain; F_hat a field of
#    /controller (no /contact/force_estimate); no reference velocity and acceleration.
# 5: the scene topics' numbers in fixed point at 1e-6 (logbook.SCENE_FORMAT), not 9 digits.
LOGBOOK_VERSION = "5"
LIBRARY = f"cycle-runner logbook/{LOGBOOK_VERSION}"
SCHEMA_DIR = Path(__file__).with_name("foxglove_schemas")


def official_schema_bytes(name: str, schema_dir: Path | None = None) -> bytes:
    """The official Foxglove schema file of a foxglove.* schema name, byte for byte."""
    if not name.startswith("foxglove."):
        raise ValueError(f"{name} is not a foxglove.* schema: pass its text")
    path = (schema_dir or SCHEMA_DIR) / f"{name.split('.', 1)[1]}.json"
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"official Foxglove schema for {name} not found at {path}") from None


COMPRESSIONS = ("zstd", "lz4", "none")
# Measured by benchmarks/log_cost.py on the default cycle's 17.6 MB of records (file MB with the
# message indexes, ms on two threads): these parameters (greedy) 1.79 MB in 47 ms; lazy2 with
# the same tables 1.60 MB in 64 ms; level 1 2.03 MB in 25 ms; level 9 1.68 MB in 133 ms. These
# fixed-width rows line a field up with itself a row back (about 1.8 kB), so a small hash table
# (2**13 entries: it keeps the latest position, the previous row's) and matches of 7 bytes or
# more (shorter ones cost more than the digits they replace) do best for every strategy. The
# writer must keep pace with the co-simulation beside it (about 0.2 s a cycle on one core,
# benchmarks/run_time.py): greedy does, at 1.84 MB a cycle, where lazy2 (1.65 MB) falls behind
# and level 1 would pass 2 MB. A reader decompresses any of them as fast as level 1. lz4 gives
# more than twice the bytes.
# The chunk size hardly changes bytes or time (1, 4, 16 MiB within 3 %), but a player reads
# and decompresses a whole chunk for any message in it: 1 MiB keeps Foxglove's seeks and plot
# loading cheap.
ZSTD_PARAMETERS = dict(window_log=20, chain_log=6, hash_log=13, search_log=1, min_match=7,
                       target_length=16, strategy=3)   # 3: zstd's greedy
DEFAULT_CHUNK_SIZE = 1 << 20


def _str_dict(name: str, data: Mapping) -> dict[str, str]:
    out = {}
    for k, v in data.items():
        if isinstance(v, (bool, int, float, str, Path)) and not isinstance(v, type):
            out[str(k)] = str(v)
        else:
            raise TypeError(f"metadata {name!r}: value of {k!r} must be a str (or a number), "
                            f"got {type(v).__name__}")
    return out


# ----------------------------------------------------------------------------- the MCAP writer

_POOL = None


def worker_pool():
    """Two threads for the work that releases the GIL (numpy rendering, chunk compression):
    the logs use the second core while the first waits for them."""
    global _POOL
    if _POOL is None:
        from concurrent.futures import ThreadPoolExecutor
        _POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="cycle-log")
    return _POOL


MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_MESSAGE_INDEX, _OP_CHUNK_INDEX, _OP_ATTACHMENT, _OP_ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
_OP_STATISTICS, _OP_METADATA, _OP_METADATA_INDEX, _OP_SUMMARY_OFFSET, _OP_DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F

# A Message record's fixed part: opcode, record length, channel id, sequence, log time, publish time.
MESSAGE_HEADER = np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                           ("log_time", "<u8"), ("publish_time", "<u8")])
MESSAGE_HEADER_SIZE = MESSAGE_HEADER.itemsize        # 31 bytes


def message_headers(channel_id: int, log_times: np.ndarray, data_length: int) -> np.ndarray:
    """(M, 31) uint8: the Message record headers of M messages of ``data_length`` bytes each
    on one channel, log time = publish time; the data follows each header in the record."""
    h = np.zeros(len(log_times), MESSAGE_HEADER)
    h["op"] = _OP_MESSAGE
    h["length"] = 22 + int(data_length)
    h["channel"] = channel_id
    h["log_time"] = log_times
    h["publish_time"] = log_times
    return h.view(np.uint8).reshape(len(log_times), MESSAGE_HEADER_SIZE)


def message_record(channel_id: int, log_time_ns: int, data: bytes) -> bytes:
    """One Message record (header and data)."""
    return struct.pack("<BQHIQQ", _OP_MESSAGE, 22 + len(data), channel_id, 0, log_time_ns, log_time_ns) + data


def _s(text: str) -> bytes:
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def _map(d: Mapping[str, str]) -> bytes:
    body = b"".join(_s(k) + _s(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def _record(op: int, content: bytes) -> bytes:
    return struct.pack("<BQ", op, len(content)) + content


class McapWriter:
    """A chunked, indexed MCAP writer over a binary file.

    Messages arrive as blocks of ready Message records (:meth:`add_records`, with each
    record's offset in the block, channel and log time) or one by one (:meth:`add_message`);
    both are cut into chunks of about ``chunk_size`` uncompressed bytes at record boundaries,
    each chunk compressed and followed by its message indexes (per channel, the log time and
    offset of each message). Records must come in log-time order.

    The chunk CRC is not computed unless ``chunk_crc`` (0, "not computed", as the MCAP spec
    allows): it would cost about a tenth of the write time, and the .part-then-rename protocol
    of :class:`CycleLog` already guarantees that a ``.mcap`` file is whole. Attachments and
    the summary carry their CRCs.
    """

    def __init__(self, f, *, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 zstd_level: int | None = None, zstd_parameters: Mapping[str, int] | None = None,
                 chunk_crc: bool = False):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {list(COMPRESSIONS)}, got {compression!r}")
        self._f = f
        self._pos = 0
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.chunk_crc = chunk_crc
        if compression == "zstd":
            import zstandard

            # a level, else zstd_parameters (default ZSTD_PARAMETERS); one compressor per call:
            # a ZstdCompressor must not be shared between threads
            params = (zstandard.ZstdCompressionParameters.from_level(zstd_level) if zstd_level is not None
                      else zstandard.ZstdCompressionParameters(**(zstd_parameters or ZSTD_PARAMETERS)))
            self._compress = lambda data: zstandard.ZstdCompressor(compression_params=params).compress(data)
        elif compression == "lz4":
            import lz4.frame
            self._compress = lz4.frame.compress
        else:
            self._compress = bytes
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._attachment_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._channel_counts: dict[int, int] = {}
        self.message_count = 0
        self._start = None
        self._end = 0
        self._pending: list[bytes] = []        # single messages not yet in a chunk
        self._pending_meta: list[tuple[int, int, int]] = []    # (offset, channel, log time)
        self._pending_size = 0
        # Schema and channel records not yet written: they go first into the next chunk,
        # compressed (the official SceneUpdate schema alone is 35 kB of text); the summary
        # repeats them for the indexed readers.
        self._head: list[bytes] = []

    def _write(self, data) -> None:
        self._f.write(data)
        self._pos += len(data) if isinstance(data, bytes) else memoryview(data).nbytes

    def start(self, profile: str, library: str) -> None:
        self._write(MAGIC)
        self._write(_record(_OP_HEADER, _s(profile) + _s(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        rec = _record(_OP_SCHEMA, struct.pack("<H", sid) + _s(name) + _s(encoding)
                      + struct.pack("<I", len(data)) + data)
        self._schemas.append(rec)
        self._head.append(rec)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        cid = len(self._channels) + 1
        rec = _record(_OP_CHANNEL, struct.pack("<HH", cid, schema_id) + _s(topic) + _s(message_encoding)
                      + _map({}))
        self._channels.append(rec)
        self._head.append(rec)
        return cid

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._flush_pending()
        rec = _record(_OP_METADATA, _s(name) + _map(data))
        self._metadata_indexes.append(_record(_OP_METADATA_INDEX, struct.pack("<QQ", self._pos, len(rec)) + _s(name)))
        self._write(rec)

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        self._flush_pending()
        body = struct.pack("<QQ", log_time, create_time) + _s(name) + _s(media_type) + struct.pack("<Q", len(data)) + data
        rec = _record(_OP_ATTACHMENT, body + struct.pack("<I", zlib.crc32(body)))
        self._attachment_indexes.append(_record(_OP_ATTACHMENT_INDEX, struct.pack(
            "<QQQQQ", self._pos, len(rec), log_time, create_time, len(data)) + _s(name) + _s(media_type)))
        self._write(rec)

    def add_message(self, channel_id: int, log_time: int, data: bytes) -> None:
        rec = message_record(channel_id, log_time, data)
        self._pending_meta.append((self._pending_size, channel_id, log_time))
        self._pending.append(rec)
        self._pending_size += len(rec)
        if self._pending_size >= self.chunk_size:
            self._flush_pending()

    def _flush_pending(self) -> None:
        if not self._pending:
            return
        meta = np.array(self._pending_meta, dtype=np.int64)
        buf = b"".join(self._pending)
        self._pending, self._pending_meta, self._pending_size = [], [], 0
        self._chunks(buf, meta[:, 0], meta[:, 1], meta[:, 2])

    def add_records(self, records, offsets: np.ndarray, channels: np.ndarray, log_times: np.ndarray) -> None:
        """A block of Message records (bytes-like) with each record's offset in the block,
        channel id and log time, in log-time order."""
        self._flush_pending()
        if len(offsets):
            self._chunks(records, np.asarray(offsets, np.int64), np.asarray(channels, np.int64),
                         np.asarray(log_times, np.int64))

    def _chunks(self, records, offsets: np.ndarray, channels: np.ndarray, log_times: np.ndarray) -> None:
        mv = memoryview(records).cast("B")
        total = mv.nbytes
        # cut at the first record starting at or after each multiple of chunk_size
        cuts = np.unique(np.searchsorted(offsets, np.arange(0, total, self.chunk_size)))
        cuts = cuts[cuts < len(offsets)]
        bounds = np.append(cuts, len(offsets))
        pieces = []
        for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
            start = int(offsets[a])
            stop = int(offsets[b]) if b < len(offsets) else total
            pieces.append((mv[start:stop], offsets[a:b] - start, channels[a:b], log_times[a:b]))
        if self._head and pieces:
            head = b"".join(self._head)
            self._head = []
            data, offs, chans, lts = pieces[0]
            pieces[0] = (memoryview(head + bytes(data)), offs + len(head), chans, lts)
        # The chunks are compressed on both cores (zstd and lz4 release the GIL), written in order.
        if self.compression == "none":
            packed = [p[0] for p in pieces]
        elif len(pieces) > 1:
            packed = list(worker_pool().map(self._compress, [p[0] for p in pieces]))
        else:
            packed = [self._compress(pieces[0][0])]
        for (data, offs, chans, lts), pk in zip(pieces, packed):
            self._chunk(data, pk, offs, chans, lts)

    def _chunk(self, data: memoryview, packed, offsets: np.ndarray, channels: np.ndarray,
               log_times: np.ndarray) -> None:
        t0, t1 = int(log_times.min()), int(log_times.max())
        crc = zlib.crc32(data) if self.chunk_crc else 0
        comp = "" if self.compression == "none" else self.compression
        head = struct.pack("<QQQI", t0, t1, data.nbytes, crc) + _s(comp) + struct.pack("<Q", len(packed))
        chunk_start = self._pos
        self._write(struct.pack("<BQ", _OP_CHUNK, len(head) + len(packed)) + head)
        self._write(packed)
        chunk_length = self._pos - chunk_start
        index_offsets = {}
        order = np.argsort(channels, kind="stable")
        ch_sorted = channels[order]
        for cid in np.unique(ch_sorted).tolist():
            sel = order[np.searchsorted(ch_sorted, cid, "left"):np.searchsorted(ch_sorted, cid, "right")]
            pairs = np.empty((len(sel), 2), "<u8")
            pairs[:, 0] = log_times[sel]
            pairs[:, 1] = offsets[sel]
            index_offsets[cid] = self._pos
            body = pairs.tobytes()
            self._write(struct.pack("<BQHI", _OP_MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body)
            self._channel_counts[cid] = self._channel_counts.get(cid, 0) + len(sel)
        index_length = self._pos - chunk_start - chunk_length
        entries = b"".join(struct.pack("<HQ", c, o) for c, o in index_offsets.items())
        self._chunk_indexes.append(_record(_OP_CHUNK_INDEX, struct.pack("<QQQQ", t0, t1, chunk_start, chunk_length)
                                           + struct.pack("<I", len(entries)) + entries
                                           + struct.pack("<Q", index_length) + _s(comp)
                                           + struct.pack("<QQ", len(packed), data.nbytes)))
        self.message_count += len(offsets)
        self._start = t0 if self._start is None else min(self._start, t0)
        self._end = max(self._end, t1)

    def finish(self) -> None:
        """Flush the last chunk, write the data end, the summary and the footer."""
        self._flush_pending()
        for rec in self._head:            # registered, but no message came after them
            self._write(rec)
        self._head = []
        self._write(_record(_OP_DATA_END, struct.pack("<I", 0)))
        summary_start = self._pos
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(self._channel_counts.items()))
        stats = _record(_OP_STATISTICS, struct.pack(
            "<QHIIII QQ".replace(" ", ""), self.message_count, len(self._schemas), len(self._channels),
            len(self._attachment_indexes), len(self._metadata_indexes), len(self._chunk_indexes),
            self._start or 0, self._end) + struct.pack("<I", len(counts)) + counts)
        groups = [(_OP_SCHEMA, self._schemas), (_OP_CHANNEL, self._channels), (_OP_STATISTICS, [stats]),
                  (_OP_CHUNK_INDEX, self._chunk_indexes), (_OP_ATTACHMENT_INDEX, self._attachment_indexes),
                  (_OP_METADATA_INDEX, self._metadata_indexes)]
        summary = bytearray()
        offsets = bytearray()
        for op, recs in groups:
            if not recs:
                continue
            start = summary_start + len(summary)
            for r in recs:
                summary += r
            offsets += _record(_OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, start, summary_start + len(summary) - start))
        summary_offset_start = summary_start + len(summary)
        tail = bytes(summary) + bytes(offsets)
        footer_head = struct.pack("<BQQQ", _OP_FOOTER, 20, summary_start if summary else 0,
                                  summary_offset_start if offsets else 0)
        crc = zlib.crc32(tail + footer_head)
        self._write(tail + footer_head + struct.pack("<I", crc) + MAGIC)


class CycleLog:
    """One cycle's MCAP file, written to ``<path>.part`` and renamed to ``path`` by
    :meth:`finish` (called by a normal exit of the with-block).

    metadata: record name -> {key: value}; values must be str (numbers are converted).
    attachments: (name, data, media_type) tuples, e.g. the scenario file.
    An exception inside the with-block, or a failing finish(), closes and removes the
    ``.part`` (kept, still as ``.part``, if ``keep_part_on_error``) and re-raises.
    """

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Mapping[str, str]] | None = None,
                 attachments: Iterable[tuple[str, bytes, str]] = (), *, log_time_origin_ns: int = 0,
                 compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 keep_part_on_error: bool = False, schema_dir: Path | None = None):
        self.path = Path(path)
        self.part_path = self.path.with_name(self.path.name + ".part")
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {list(COMPRESSIONS)}, got {compression!r}")
        self._metadata = {str(n): _str_dict(n, d) for n, d in (metadata or {}).items()}
        self._attachments = [(str(n), bytes(d), str(m)) for n, d, m in attachments]
        self.log_time_origin_ns = int(log_time_origin_ns)
        self._compression = compression
        self._chunk_size = int(chunk_size)
        self.keep_part_on_error = keep_part_on_error
        self._schema_dir = schema_dir
        self._file = None
        self._writer: McapWriter | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self.message_count = 0
        self.finished = False

    # context management
    def __enter__(self) -> "CycleLog":
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is not None:
            self.abort()
            return False
        if not self.finished:
            self.finish()
        return False

    def open(self) -> None:
        if self._writer is not None:
            raise RuntimeError(f"{self.part_path} is already open")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.part_path, "wb")
        try:
            self._writer = McapWriter(self._file, chunk_size=self._chunk_size, compression=self._compression)
            self._writer.start(profile="", library=LIBRARY)
            if "logbook" not in self._metadata:
                self._writer.add_metadata("logbook", _versions())
            for name, data in self._metadata.items():
                self._writer.add_metadata(name, data)
            now = time.time_ns()
            for name, data, media_type in self._attachments:
                self._writer.add_attachment(create_time=now, log_time=self.log_time_origin_ns,
                                            name=name, media_type=media_type, data=data)
        except BaseException:
            self.abort()
            raise

    def _live(self) -> McapWriter:
        if self._writer is None or self.finished:
            raise RuntimeError(f"{self.part_path} is not open for writing")
        return self._writer

    def channel(self, topic: str, schema_name: str, schema_data: bytes | None = None) -> int:
        """The channel id of ``topic``, registered with its schema on first use (schema_data:
        the schema's text; None for a foxglove.* schema, read from the official file)."""
        got = self._channels.get(topic)
        if got is not None:
            if got[1] != schema_name:
                raise ValueError(f"topic {topic} already has schema {got[1]}, not {schema_name}")
            return got[0]
        w = self._live()
        sid = self._schemas.get(schema_name)
        if sid is None:
            if schema_data is None:
                schema_data = official_schema_bytes(schema_name, self._schema_dir)
            sid = w.register_schema(name=schema_name, encoding="jsonschema", data=schema_data)
            self._schemas[schema_name] = sid
        cid = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        self._channels[topic] = (cid, schema_name)
        return cid

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._live().add_metadata(name, _str_dict(name, data))

    def add_attachment(self, name: str, data: bytes, media_type: str, log_time_ns: int | None = None) -> None:
        lt = self.log_time_origin_ns if log_time_ns is None else int(log_time_ns)
        self._live().add_attachment(create_time=time.time_ns(), log_time=lt, name=name,
                                    media_type=media_type, data=bytes(data))

    def write(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        self._live().add_message(channel_id, log_time_ns, data)
        self.message_count += 1

    def write_many(self, messages: Iterable[tuple[int, int, bytes]]) -> int:
        """Write (log_time_ns, channel_id, data) tuples; log time doubles as publish time."""
        add = self._live().add_message
        n = 0
        for lt, cid, data in messages:
            add(cid, lt, data)
            n += 1
        self.message_count += n
        return n

    def write_records(self, records, offsets: np.ndarray, channels: np.ndarray, log_times: np.ndarray) -> int:
        """Write a block of ready Message records (see :func:`message_headers`): the bytes, each
        record's offset in them, its channel id and log time, in log-time order."""
        self._live().add_records(records, offsets, channels, log_times)
        self.message_count += len(offsets)
        return len(offsets)

    def finish(self) -> Path:
        """Write the summary, fsync, rename ``.part`` to the final name. Returns the path."""
        w = self._live()
        try:
            w.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.replace(self.part_path, self.path)
        except BaseException:
            self.abort()
            raise
        self.finished = True
        _fsync_dir(self.path.parent)
        return self.path

    def abort(self) -> None:
        """Close without finishing; remove the ``.part`` unless ``keep_part_on_error``."""
        self._writer = None
        if self._file is not None and not self._file.closed:
            try:
                self._file.close()
            except OSError:
                pass
        if not self.keep_part_on_error:
            try:
                self.part_path.unlink()
            except FileNotFoundError:
                pass


def _versions() -> dict[str, str]:
    import platform
    from importlib.metadata import PackageNotFoundError, version

    out = {"logbook_version": LOGBOOK_VERSION, "python": platform.python_version(), "numpy": np.__version__}
    try:
        out["mcap"] = version("mcap")
    except PackageNotFoundError:
        out["mcap"] = "unknown"
    return out


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def remove_stale_parts(folder: str | os.PathLike) -> list[Path]:
    """Delete ``*.mcap.part`` files (left by a killed run) under ``folder``; returns them."""
    gone = []
    for p in Path(folder).rglob("*.mcap.part"):
        p.unlink(missing_ok=True)
        gone.append(p)
    return gone



# ----------------------------------------------------------------------------- reading

def read_topic_counts(path: str | os.PathLike) -> dict[str, int]:
    """Messages per topic, counted by reading every message back with mcap.reader."""
    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, _message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def read_messages(path: str | os.PathLike, topics: Sequence[str] | None = None):
    """Yield (topic, schema name, log_time_ns, decoded JSON) from a cycle file."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(topics=topics):
            yield channel.topic, schema.name if schema else "", message.log_time, json.loads(message.data)
