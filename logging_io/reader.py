"""``read_log``: read an MCAP log into DataFrames, vectorised where the file allows it.

Paths, chosen per file and per chunk:

* indexed (fast): summary -> chunk index -> message indexes -> decompress each chunk once ->
  one structured gather per ESU channel and chunk. No per-message Python work.
* linear (salvage): when the summary is missing or unusable (a crashed writer, no indexes), the
  file is walked record by record (chunks whole); chunks with message indexes are still decoded
  vectorised, chunks without are walked record by record.
* general: channels with foreign schemas or encodings come back as raw ``data`` bytes (JSON
  channels decoded into columns), in file order.
"""

from __future__ import annotations

import io
import numbers
import os
import struct
import warnings
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from logging_io.checks import Finding, run_checks
from logging_io.chunks import (
    DEFAULT_MAX_CHUNK_BYTES,
    ChunkDamage,
    ChunkRef,
    decompress,
    gather_records,
    iter_records,
    SLACK_RECORDS,
)
from logging_io.collect import RawCollector, SchemaCollector
from logging_io.errors import (
    LogArgumentError,
    LogChannelError,
    LogDamagedError,
    LogFileError,
    LogSalvageWarning,
    LogSchemaError,
    LogSizeError,
)
from logging_io.log import ChannelInfo, Log
from logging_io.recorder_checks import recorder_findings
from logging_io.metadata import CONFIG_RECORD, TRUTH_RECORD, check_schema_version, decode_record, parse_config
from logging_io.pipeline import MIN_CHUNKS_FOR_THREADS, ChunkPrefetcher, default_workers
from logging_io.scatter import COMPILED_MIN_ROWS
from logging_io.scan import FilePlan, Loss, data_section_crc, read_chunk_data, scan_indexed, scan_linear
from logging_io.schema import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    MessageSchema,
    schema_for_name,
)

__all__ = ["read_log"]

_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05
#: Log times from here on [ns] (after the year 2262) do not fit the int64 ``log_time_ns``
#: column: such messages are skipped and counted as lost.
TIME_LIMIT_NS = 2**63


def _fmt_time(ns: int | None, t0: int) -> str:
    return "?" if ns is None else f"{(ns - t0) * 1e-9:.3f} s"


class _Channels:
    """Channel id -> how to decode it (ESU schema, or raw), decided once per channel."""

    def __init__(self, plan: FilePlan, wanted: set[str] | None) -> None:
        self.plan = plan
        self.wanted = wanted
        self._kind: dict[int, MessageSchema | str | None] = {}

    def kind(self, cid: int) -> MessageSchema | str | None:
        """An ESU schema, ``"raw"``, or ``None`` (unknown channel or topic not wanted)."""
        if cid in self._kind:
            return self._kind[cid]
        ch = self.plan.channels.get(cid)
        if ch is None:
            return None  # not cached: the channel record may still come (inside a later chunk)
        if self.wanted is not None and ch.topic not in self.wanted:
            k: MessageSchema | str | None = None
        else:
            sc = self.plan.schemas.get(ch.schema_id)
            ours = schema_for_name(sc.name) if sc is not None else None
            if (ours is not None and sc.encoding == SCHEMA_ENCODING and ch.message_encoding == MESSAGE_ENCODING
                    and bytes(sc.data) == ours.ros2msg.encode()):
                k = ours
            else:
                version = dict(ch.metadata).get("schema_version")
                if ours is not None and version is not None:
                    check_schema_version(version, f"channel {ch.topic!r}")
                k = "raw"
        self._kind[cid] = k
        return k


def _open(path: str | Path) -> tuple[Any, int]:
    p = Path(path)
    try:
        f = open(p, "rb")
    except FileNotFoundError:
        raise LogFileError(f"log file {p} not found; expected the path of an .mcap log") from None
    except IsADirectoryError:
        raise LogFileError(f"{p} is a directory; expected the path of an .mcap log file") from None
    except OSError as exc:
        raise LogFileError(f"cannot open log file {p}: {exc.strerror}") from None
    return f, os.fstat(f.fileno()).st_size


def _plan(f: Any, size: int, max_chunk_bytes: int, use_index: bool) -> FilePlan:
    damaged_summary: str | None = None
    try:
        plan = scan_indexed(f, size) if use_index else None
    except LogSchemaError:
        raise
    except Exception as exc:  # noqa: BLE001 - any summary failure: fall back to the linear walk
        from logging_io.errors import LogFormatError

        if isinstance(exc, LogFormatError):
            raise
        plan, damaged_summary = None, f"{type(exc).__name__}: {exc}"
    if plan is None:
        plan = scan_linear(f, size, max_record_bytes=max_chunk_bytes + (1 << 20))
        if damaged_summary:
            plan.losses.insert(0, Loss("damaged_summary", f"summary unreadable ({damaged_summary}); read linearly", 0, 0))
    return plan


def _wanted_counts(plan: FilePlan, channels: _Channels, lo: int, hi: int) -> dict[int, int]:
    counts: dict[int, int] = {}
    for ref in plan.chunks:
        for cid, entries in (ref.message_index or {}).items():
            if isinstance(channels.kind(cid), MessageSchema):
                if lo <= ref.start_time and ref.end_time < hi:  # the whole chunk is in the window
                    k = entries.shape[0]
                else:
                    t = entries["log_time"]
                    k = int(np.count_nonzero((t >= lo) & (t < hi)))
                counts[cid] = counts.get(cid, 0) + k
    return counts


def _register(plan: FilePlan, opcode: int, body: memoryview) -> None:
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema

    stream = ReadDataStream(io.BytesIO(bytes(body)))
    if opcode == _OP_SCHEMA:
        rec = Schema.read(stream)
        plan.schemas.setdefault(rec.id, rec)
    else:
        rec = Channel.read(stream)
        plan.channels.setdefault(rec.id, rec)


class _Decoder:
    """Pull the wanted messages out of chunks and loose messages into collectors."""

    def __init__(self, plan: FilePlan, channels: _Channels, lo: int, hi: int, counts: dict[int, int],
                 t0: int | None = None) -> None:
        self.plan, self.channels, self.lo, self.hi, self.t0 = plan, channels, lo, hi, t0
        self.schema_cols: dict[int, SchemaCollector] = {}
        self.raw_cols: dict[int, RawCollector] = {}
        self.counts = counts
        self.compiled = sum(counts.values()) >= COMPILED_MIN_ROWS  # else numba's start-up outweighs its gain
        self.malformed: dict[int, int] = {}  # channel id -> messages that do not fit their schema
        self.too_late: dict[int, int] = {}  # channel id -> messages with log_time >= TIME_LIMIT_NS
        self.unknown_channel: dict[int, int] = {}  # channel id without a Channel record -> messages
        #: chunks whose message index did not match their records: (ref, messages per channel id
        #: the index lists, messages per channel id the records hold)
        self.index_damage: list[tuple[ChunkRef, dict[int, int], dict[int, int]]] = []
        self._record_size: dict[int, int] = {}  # channel id -> bytes of one ESU message record

    def _schema_collector(self, cid: int, schema: MessageSchema) -> SchemaCollector:
        if cid not in self.schema_cols:
            self.schema_cols[cid] = SchemaCollector(schema, self.counts.get(cid, 0), self.t0)
        return self.schema_cols[cid]

    def count_late(self, cid: int, log_time: np.ndarray) -> None:
        """Count the messages whose log time int64 cannot hold (the window never keeps them)."""
        k = int(np.count_nonzero(log_time >= np.uint64(TIME_LIMIT_NS))) if log_time.shape[0] else 0
        if k:
            self.too_late[cid] = self.too_late.get(cid, 0) + k

    def _raw(self, cid: int, log_time: int, publish_time: int, sequence: int, data: bytes) -> None:
        if log_time >= TIME_LIMIT_NS:
            self.too_late[cid] = self.too_late.get(cid, 0) + 1
        if not (self.lo <= log_time < self.hi):
            return
        if cid not in self.raw_cols:
            self.raw_cols[cid] = RawCollector(self.plan.channels[cid].message_encoding)
        self.raw_cols[cid].add(log_time, publish_time, sequence, data)

    def _add(self, cid: int, schema: MessageSchema, recs: np.ndarray) -> None:
        """Collect the records inside the time window ``lo <= log_time < hi``."""
        t = recs["log_time"]
        self.count_late(cid, t)
        if recs.shape[0] and not (t.min() >= self.lo and t.max() < self.hi):
            recs = recs[(t >= self.lo) & (t < self.hi)]
        self._schema_collector(cid, schema).add(recs)

    def index_covers(self, size: int, index: dict[int, np.ndarray]) -> bool:
        """True when the index accounts for all ``size`` bytes of a chunk (ESU records only)."""
        total = 0
        for cid, entries in index.items():
            if cid not in self._record_size:
                ch = self.plan.channels.get(cid)
                sc = self.plan.schemas.get(ch.schema_id) if ch is not None else None
                ours = schema_for_name(sc.name) if sc is not None else None
                if ours is None:
                    return False  # not cached: the channel record may still come
                self._record_size[cid] = ours.record_dtype.itemsize
            total += entries.shape[0] * self._record_size[cid]
        return total == size

    def chunk(self, buf: np.ndarray, ref: ChunkRef) -> None:
        """Decode one decompressed chunk; raises ChunkDamage without adding anything.

        The vectorised path runs when the message index accounts for the whole chunk (so no
        message can hide from it); otherwise the chunk's records are walked one by one.
        """
        if ref.message_index is not None and self.index_covers(buf.size, ref.message_index):
            work = []
            for cid, entries in ref.message_index.items():
                kind = self.channels.kind(cid)
                if kind is None:
                    continue
                work.append((cid, kind, entries))
            if self.compiled and all(isinstance(k, MessageSchema) for _, k, _ in work):
                # validate everything first so a damaged chunk adds nothing: rows are staged
                # (checked and decoded in one compiled pass per channel), counted only when
                # every channel of the chunk passed
                try:
                    staged = []
                    for cid, k, e in work:
                        col = self._schema_collector(cid, k)
                        got = col.stage(buf, e["offset"], cid, self.lo, self.hi)
                        if got is None:
                            break
                        staged.append((col, got))
                    else:
                        for col, got in staged:
                            col.commit(got)
                        for cid, _, e in work:
                            self.count_late(cid, e["log_time"])
                        return
                except ChunkDamage:  # the index is wrong but the (CRC-checked) records may be fine
                    self._walk(buf, ref)
                    return
            if all(isinstance(k, MessageSchema) for _, k, _ in work):
                try:
                    pulled = [(cid, k, gather_records(buf, e["offset"], k, cid)) for cid, k, e in work]
                except ChunkDamage:  # the index is wrong but the (CRC-checked) records may be fine
                    self._walk(buf, ref)
                    return
                for cid, k, recs in pulled:
                    self._add(cid, k, recs)
                return
        self._walk(buf, ref)

    def _walk(self, buf: np.ndarray, ref: ChunkRef) -> None:
        """Decode a chunk record by record.

        With a message index, the walk takes at most what the index declares (plus
        ``SLACK_RECORDS``), and the messages found are compared with the index: a mismatch
        (an entry pointing elsewhere, messages the index does not list) is noted in
        :attr:`index_damage`.
        """
        index = ref.message_index
        limit = None if index is None else sum(e.shape[0] for e in index.values()) + SLACK_RECORDS
        offsets: dict[int, list[int]] = {}
        raws: list[tuple[int, int, int, int, bytes]] = []
        found: dict[int, list[int]] = {}
        unknown: dict[int, int] = {}
        for pos, opcode, body in iter_records(buf, limit):
            if opcode == _OP_MESSAGE:
                cid, seq, lt, pt = struct.unpack_from("<HIQQ", body, 0)
                found.setdefault(cid, []).append(pos)
                kind = self.channels.kind(cid)
                if kind is None and cid not in self.plan.channels:
                    unknown[cid] = unknown.get(cid, 0) + 1  # no channel record: cannot be decoded
                    continue
                if isinstance(kind, MessageSchema):
                    if len(body) == kind.record_length_field:
                        offsets.setdefault(cid, []).append(pos)
                    else:  # a message of the wrong size: counted as lost, the rest of the chunk kept
                        self.malformed[cid] = self.malformed.get(cid, 0) + 1
                elif kind == "raw":
                    raws.append((cid, lt, pt, seq, bytes(body[22:])))
            elif opcode in (_OP_SCHEMA, _OP_CHANNEL):
                try:
                    _register(self.plan, opcode, body)
                except Exception as exc:  # noqa: BLE001
                    raise ChunkDamage(f"unreadable schema/channel record at +{pos}: {exc}") from None
        pulled = []
        for cid, offs in offsets.items():
            kind = self.channels.kind(cid)
            pulled.append((cid, kind, gather_records(buf, np.asarray(offs, dtype=np.uint64), kind, cid)))
        for cid, kind, recs in pulled:
            self._add(cid, kind, recs)
        for r in raws:
            self._raw(*r)
        for cid, k in unknown.items():
            self.unknown_channel[cid] = self.unknown_channel.get(cid, 0) + k
        if index is not None and (set(index) != set(found) or any(
                not np.array_equal(np.sort(index[c]["offset"]), np.asarray(found[c], np.uint64)) for c in index)):
            self.index_damage.append((ref, {c: int(e.shape[0]) for c, e in index.items()},
                                      {c: len(v) for c, v in found.items()}))


def read_log(
    path: str | Path,
    topics: Iterable[str] | None = None,
    start: float | None = None,
    end: float | None = None,
    salvage: bool = True,
    *,
    max_chunk_bytes: int = DEFAULT_MAX_CHUNK_BYTES,
    use_index: bool = True,
    workers: int | None = None,
) -> Log:
    """Read an MCAP log into one DataFrame per topic, with metadata and checks.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file.
    topics : iterable of str, optional
        Topics to read (default all). A topic the file lacks raises :class:`LogChannelError`.
    start, end : float, optional
        Keep messages with ``start <= t < end`` [s since the run's start].
    salvage : bool
        True (default): read what is intact of a truncated or damaged file, warn with
        :class:`LogSalvageWarning` and record the loss in ``Log.checks``. False: raise
        :class:`LogDamagedError` instead.
    max_chunk_bytes : int
        Largest uncompressed chunk accepted [bytes]; a chunk declaring more is refused before
        anything is allocated (:class:`LogSizeError` with ``salvage=False``, else skipped).
    use_index : bool
        True (default): use the summary and indexes when the file has usable ones. False: walk
        the file record by record (what a crashed writer's file gets anyway).
    workers : int, optional
        Threads (default: every core this process may use). With 2 or more, ``workers - 1``
        threads read and decompress chunks ahead while this thread decodes them in file order
        (files of at least 4 chunks); the result is identical to ``workers=1``, which does
        everything in this thread.

    Returns
    -------
    Log
    """
    for name, value in (("start", start), ("end", end)):
        if value is not None and (not isinstance(value, numbers.Real) or isinstance(value, bool) or value != value):
            raise LogArgumentError(f"read_log {name}: expected a number of seconds since the run's start or None; "
                                   f"found {value!r}")
    if start is not None and end is not None and not start < end:
        raise LogArgumentError(f"read_log: expected start < end [s]; found start={start}, end={end}")
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 256:
        raise LogArgumentError(f"read_log workers: expected an integer from 1 to 256 (threads); found {workers!r}")
    if not isinstance(max_chunk_bytes, int) or max_chunk_bytes < 1024:
        raise LogArgumentError(f"read_log max_chunk_bytes: expected an integer >= 1024; found {max_chunk_bytes!r}")
    f, size = _open(path)
    with f:
        plan = _plan(f, size, max_chunk_bytes, use_index)
        losses = list(plan.losses)
        metadata = plan.metadata
        config, truth, damaged_metadata = _read_metadata(metadata, losses)
        rig = None
        if CONFIG_RECORD in metadata and CONFIG_RECORD not in damaged_metadata:
            rig = parse_config(config, f"{path}: run config", LogSchemaError, fill_version=False)

        wanted = None if topics is None else {str(t) for t in ([topics] if isinstance(topics, str) else topics)}
        channels = _Channels(plan, wanted)
        starts = [r.start_time for r in plan.chunks if r.uncompressed_size and r.start_time < TIME_LIMIT_NS]
        t0 = rig.start_time_ns if rig is not None and rig.start_time_ns is not None else (min(starts) if starts else 0)
        lo, hi = _window_ns(t0, start, 0), _window_ns(t0, end, TIME_LIMIT_NS)
        decoder = _Decoder(plan, channels, lo, hi, _wanted_counts(plan, channels, lo, hi), t0)
        # one decompression buffer, reused chunk after chunk (each chunk is copied out before the next)
        # (at most 16 MiB up front: a larger chunk gets its own buffer once its zstd frame confirms its size)
        scratch = bytearray(min(max((r.uncompressed_size for r in plan.chunks if not r.loose), default=0), 16 << 20))
        packed = bytearray(min(max((r.compressed_size + 128 for r in plan.chunks), default=0), 16 << 20))
        refs = _unique_chunks(plan.chunks, losses, t0)

        def skip(ref: ChunkRef) -> str | None:
            if ref.message_index is not None and (ref.end_time < lo or ref.start_time >= hi):
                return "window"
            if (ref.message_index and decoder.index_covers(ref.uncompressed_size, ref.message_index)
                    and not any(channels.kind(c) for c in ref.message_index)):
                return "unwanted"  # no wanted channel in this chunk: do not even decompress it
            return None

        # the data-section CRC covers what no other checksum does (metadata, schemas, channels,
        # messages outside chunks): computed in a thread while the chunks are decoded (workers > 1)
        crc_job = (_CrcJob(str(path), plan.data_end, threaded=workers > 1)
                   if plan.data_end is not None and plan.data_crc else None)
        data_crc = None
        ahead = None
        if workers > 1 and len(refs) >= MIN_CHUNKS_FOR_THREADS:
            ahead = ChunkPrefetcher(str(path), [r for r in refs if skip(r) is None], max_chunk_bytes, size,
                                    workers - 1)
        try:
            for ref in refs:
                why = skip(ref)  # asked again: a channel record met inside a chunk may change it
                if why is not None:
                    if ahead is not None:
                        ahead.discard(ref)
                    if why == "window":
                        for cid, e in ref.message_index.items():  # too late for int64 is a loss
                            if channels.kind(cid) is not None:
                                decoder.count_late(cid, e["log_time"])
                    continue
                try:
                    buf = ahead.get(ref) if ahead is not None else None
                    if buf is None:
                        buf = decompress(ref, read_chunk_data(f, ref, packed, size), max_chunk_bytes, scratch)
                    decoder.chunk(buf, ref)
                except (ChunkDamage, LogSizeError) as exc:
                    if isinstance(exc, LogSizeError) and not salvage:
                        raise
                    losses.append(Loss(
                        "damaged_chunk", f"{ref.describe(t0)} skipped: {exc}",
                        ref.file_offset, ref.compressed_size, ref.start_time, ref.end_time,
                    ))
        finally:  # no thread outlives the call, also when it raises
            if ahead is not None:
                ahead.close()
            if crc_job is not None:
                data_crc = crc_job.result()

    for ref, declared, found in decoder.index_damage:
        same = declared == found
        losses.append(Loss(
            "damaged_index" if same else "index_mismatch",
            f"chunk at byte {ref.file_offset}: its message index does not match its records; the records "
            f"(CRC-checked) were walked instead: messages per channel id found {found}, index lists {declared}"
            + ("" if same else ": the index and the records disagree, some messages may be missing"),
            ref.file_offset, 0, ref.start_time, ref.end_time))
    for cid, count in decoder.unknown_channel.items():
        losses.append(Loss("unknown_channel", f"{count} messages on channel id {cid}, which has no Channel record "
                                              "(damaged or missing), could not be decoded and were skipped", 0, 0))
    for cid, count in decoder.too_late.items():
        losses.append(Loss("time_overflow", f"{count} messages on {plan.channels[cid].topic!r} have log times "
                                            f">= 2^63 ns (after the year 2262), which the int64 log_time_ns "
                                            "column cannot hold, and were skipped", 0, 0))
    for cid, count in decoder.malformed.items():
        losses.append(Loss("malformed", f"{count} messages on {plan.channels[cid].topic!r} do not match "
                                        f"their schema (wrong size or header) and were skipped", 0, 0))
    if crc_job is not None:
        _check_data_crc(plan, data_crc, losses)
    frames, infos = _frames(plan, decoder, t0)
    if wanted is not None:
        missing = sorted(wanted - set(frames))
        if missing:
            have = sorted(c.topic for c in plan.channels.values())
            raise LogChannelError(
                f"{path}: expected channel(s) {missing}; the log has {have or 'no channels'}. "
                "Ask for one of these topics."
            )
    ends = [int(df["log_time_ns"].max()) for df in frames.values() if len(df)]
    fs_hz = rig.fs_hz if rig is not None else None
    findings = _loss_findings(path, losses, plan, t0, salvage, max(ends) if ends else None, fs_hz)
    checks = run_checks(frames, config, extra=tuple(findings) + recorder_findings(metadata))
    return Log(path=str(path), topics=frames, config=config, truth=truth, metadata=metadata,
               checks=checks, channels=infos, start_time_ns=t0, rig=rig, damaged_metadata=tuple(damaged_metadata))


class _CrcJob:
    """CRC32 of the file's bytes ``[0, end)``: in a background thread, or (``threaded=False``)
    in the calling thread when the result is asked for."""

    def __init__(self, path: str, end: int, threaded: bool = True) -> None:
        import threading

        self._value: int | None = None
        self._error: BaseException | None = None
        self._args = (path, end)
        self._thread = threading.Thread(target=self._run, args=self._args, daemon=True) if threaded else None
        if self._thread is not None:
            self._thread.start()

    def _run(self, path: str, end: int) -> None:
        try:
            self._value = data_section_crc(path, end)
        except BaseException as exc:  # noqa: BLE001 - reported by result()
            self._error = exc

    def result(self) -> int | None:
        """The CRC, or ``None`` when the file could not be read again."""
        if self._thread is None:
            self._run(*self._args)
        else:
            self._thread.join()
        return self._value


def _check_data_crc(plan: FilePlan, got: int | None, losses: list[Loss]) -> None:
    """Report a data-section CRC mismatch, naming the records only that CRC covers."""
    if got is None or got == plan.data_crc:
        return
    if plan.indexed:
        covers = (f"the header, {len(plan.schemas)} schema and {len(plan.channels)} channel records, "
                  f"metadata records {sorted(plan.metadata)}, the chunk headers and message indexes")
    else:
        names = {0x01: "header", 0x03: "schema records", 0x04: "channel records", 0x05: "messages outside chunks",
                 0x09: "attachments", 0x0C: "metadata records"}
        parts = [f"{n} {names.get(op, f'records of opcode {op:#04x}')}" for op, n in sorted(plan.outside.items())
                 if op not in (0x0F, 0x02)]
        covers = ", ".join(parts) + f" (metadata {sorted(plan.metadata)}), the chunk headers and message indexes"
    explained = any(x.kind in ("damaged_chunk", "damaged_records", "skipped_record", "orphan_index", "duplicate_chunk",
                               "damaged_index", "index_mismatch") for x in losses)
    losses.append(Loss(
        "data_crc_explained" if explained else "data_crc",
        f"data-section CRC mismatch (bytes 0-{plan.data_end}): a byte outside the chunks' own checksums changed"
        + (" (the damage reported above may be all of it)" if explained else "")
        + f". That CRC alone covers {covers}: values in them (the run config, messages outside chunks) may be "
        "altered; chunk contents are checked by their own CRCs.",
        0, 0))


def _read_metadata(metadata: dict[str, dict[str, str]], losses: list[Loss]) -> tuple[Any, Any, list[str]]:
    """``(config, truth, names of damaged records)``.

    A record whose bytes are damaged (its text is not JSON at all: a syntax error) is left out
    (config ``{}``, truth ``None``) and reported as a loss, so the samples can still be read.
    JSON that parses but is not what the toolkit writes (NaN, nesting, another type, bad
    fields) is refused by :func:`decode_record` / :func:`parse_config` as before.
    """
    import json

    out: dict[str, Any] = {}
    damaged = []
    for name in (CONFIG_RECORD, TRUTH_RECORD):
        if name not in metadata:
            continue
        text = metadata[name].get("json") if isinstance(metadata[name], dict) else None
        if isinstance(text, str):
            try:
                json.loads(text)
            except json.JSONDecodeError as exc:
                damaged.append(name)
                losses.append(Loss("damaged_metadata", f"metadata record {name!r} is damaged (not valid JSON: {exc}) "
                                   "and was not used" + ("; t counts from the first message"
                                                         if name == CONFIG_RECORD else ""), 0, 0))
                continue
            except RecursionError:
                pass  # decode_record says so
        out[name] = decode_record(name, metadata[name])
    return out.get(CONFIG_RECORD, {}), out.get(TRUTH_RECORD), damaged


def _unique_chunks(chunks: list[ChunkRef], losses: list[Loss], t0: int) -> list[ChunkRef]:
    """The chunks in file order, each once.

    A chunk repeating another (same log times, sizes and CRC: a duplicated record, or one
    listed twice in the index) is read once and the repeat reported. Of the copies, the one
    that fits the time order of its neighbours is kept (a copy pasted elsewhere does not).
    """
    ordered = sorted(chunks, key=lambda r: r.file_offset)
    groups: dict[tuple, list[int]] = {}
    for k, ref in enumerate(ordered):
        if not ref.loose and ref.uncompressed_crc:
            key = (ref.start_time, ref.end_time, ref.uncompressed_size, ref.uncompressed_crc, ref.compressed_size,
                   ref.compression)
            groups.setdefault(key, []).append(k)
    drop: set[int] = set()
    for ks in groups.values():
        if len(ks) < 2:
            continue
        dup = set(ks)
        others = [k for k in range(len(ordered)) if k not in dup]

        def misfit(k: int) -> int:
            ref = ordered[k]
            before = [ordered[j] for j in others if j < k]
            after = [ordered[j] for j in others if j > k]
            return (int(bool(before) and before[-1].end_time > ref.start_time)
                    + int(bool(after) and after[0].start_time < ref.end_time))

        keep = min(ks, key=lambda k: (misfit(k), k))
        for k in ks:
            if k != keep:
                drop.add(k)
                ref = ordered[k]
                losses.append(Loss("duplicate_chunk", f"{ref.describe(t0)} repeats the chunk at byte "
                                                      f"{ordered[keep].file_offset} (same log times, sizes and CRC): "
                                                      "skipped, its messages are read once",
                                   ref.file_offset, 0, ref.start_time, ref.end_time))
    return [ref for k, ref in enumerate(ordered) if k not in drop]


def _window_ns(t0: int, t_s: float | None, default: int) -> int:
    """The log time [ns] of ``t_s`` seconds after ``t0``, clamped to ``[0, TIME_LIMIT_NS]``."""
    if t_s is None:
        return default
    x = float(t_s) * 1e9
    if x != x or abs(x) == float("inf"):
        return 0 if x < 0 else TIME_LIMIT_NS
    return min(max(t0 + int(round(x)), 0), TIME_LIMIT_NS)


def _frames(plan: FilePlan, decoder: _Decoder, t0: int) -> tuple[dict, dict]:
    frames: dict[str, Any] = {}
    infos: dict[str, ChannelInfo] = {}
    for cid in sorted(set(decoder.schema_cols) | set(decoder.raw_cols) | set(plan.channels)):
        ch = plan.channels.get(cid)
        if ch is None or decoder.channels.kind(cid) is None:
            continue
        sc = plan.schemas.get(ch.schema_id)
        if cid in decoder.schema_cols:
            df, decoded = decoder.schema_cols[cid].frame(t0), True
        elif cid in decoder.raw_cols:
            df, decoded = decoder.raw_cols[cid].frame(t0)
        else:
            kind = decoder.channels.kind(cid)
            if isinstance(kind, MessageSchema):
                df, decoded = SchemaCollector(kind).frame(t0), True
            else:
                df, decoded = RawCollector(ch.message_encoding).frame(t0)
        topic = ch.topic if ch.topic not in frames else f"{ch.topic}#{cid}"
        frames[topic] = df
        infos[topic] = ChannelInfo(
            topic=topic, schema_name=sc.name if sc else "", schema_encoding=sc.encoding if sc else "",
            message_encoding=ch.message_encoding, message_count=len(df), decoded=decoded,
        )
    return frames, infos


#: Severity of each kind of loss ("error" for every other kind): a warning lost no data, info
#: is not damage. ``salvage=False`` raises on errors and warnings.
_SEVERITY = {"damaged_tail": "info", "private_record": "info", "damaged_summary": "warning",
             "damaged_index": "warning", "duplicate_chunk": "warning", "data_crc_explained": "warning"}


def _samples(t_a: int, t_b: int, fs_hz: float | None) -> str:
    """", about N samples at F Hz" for the log-time span [t_a, t_b] ns (empty without a rate)."""
    if not fs_hz or not 0 < fs_hz < 1e9:
        return ""
    return f", about {int(round((t_b - t_a) * 1e-9 * fs_hz)) + 1} samples at {fs_hz:g} Hz"


def _loss_findings(path: Any, losses: list[Loss], plan: FilePlan, t0: int, salvage: bool,
                   last_read: int | None, fs_hz: float | None = None) -> list[Finding]:
    findings = []
    for loss in losses:
        if loss.kind == "truncated":
            upto = "nothing read" if last_read is None else f"data read up to t = {_fmt_time(last_read, t0)}"
            cut = ""
            if loss.start_time is not None and loss.end_time is not None:
                cut = (f" (the cut chunk held t = {_fmt_time(loss.start_time, t0)} to "
                       f"{_fmt_time(loss.end_time, t0)}{_samples(loss.start_time, loss.end_time, fs_hz)})")
            held = f", about {fs_hz:.0f} samples at {fs_hz:g} Hz" if _samples(0, 0, fs_hz) else ""
            msg = (f"{path}: truncated or damaged at byte {loss.file_offset} of {plan.file_size}: "
                   f"{loss.lost_bytes} bytes ({loss.lost_bytes / max(plan.file_size, 1):.1%}) after the last "
                   f"complete chunk lost{cut}; {upto}. The file was not finished by its writer: whatever it still "
                   f"held in memory when it stopped is not in the file either (a LogWriter holds up to its "
                   f"flush_interval_s of log time, 1 s by default{held}). ({loss.message})")
        elif loss.kind == "damaged_chunk":
            msg = f"{path}: damaged chunk: {loss.message}"
        elif loss.kind in ("damaged_records", "orphan_index", "skipped_record") and loss.start_time is not None:
            span = "" if loss.end_time is None else _samples(loss.start_time, loss.end_time, fs_hz)
            msg = (f"{path}: {loss.message}; messages logged between t = {_fmt_time(loss.start_time, t0)} "
                   f"and {_fmt_time(loss.end_time, t0)} lost{span}")
        else:
            msg = f"{path}: {loss.message}"
        severity = _SEVERITY.get(loss.kind, "error")
        if not salvage and severity != "info":
            raise LogDamagedError(msg + " Pass salvage=True to read what is intact.")
        if severity != "info":
            warnings.warn(msg, LogSalvageWarning, stacklevel=3)
        t_s = None if loss.start_time is None else (loss.start_time - t0) * 1e-9
        findings.append(Finding("salvage", "", severity, msg, loss.lost_bytes, t_s))
    return findings
