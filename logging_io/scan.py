"""Find the records of an MCAP file: through its summary (indexed) or by a linear record scan.

The result, a :class:`FilePlan`, lists schemas, channels, metadata, chunks (with their message
indexes when present) and messages outside chunks, plus what was lost where when the file is
truncated or damaged. Decoding messages is the reader's job.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from typing import Any, BinaryIO

from logging_io.chunks import ChunkDamage, ChunkRef, parse_message_indexes

__all__ = ["Loss", "FilePlan", "scan_indexed", "scan_linear", "read_chunk_data", "data_section_crc"]

_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class Loss:
    """Data the scan could not use: where (file bytes) and, when known, which log times."""

    kind: str  # "truncated", "damaged_chunk", "damaged_summary", "damaged_tail"
    message: str
    file_offset: int
    lost_bytes: int
    start_time: int | None = None
    end_time: int | None = None


@dataclass
class FilePlan:
    """Records of one MCAP file, located but not decoded."""

    file_size: int
    indexed: bool
    profile: str = ""
    library: str = ""
    schemas: dict[int, Any] = field(default_factory=dict)  # id -> mcap.records.Schema
    channels: dict[int, Any] = field(default_factory=dict)  # id -> mcap.records.Channel
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    chunks: list[ChunkRef] = field(default_factory=list)
    losses: list[Loss] = field(default_factory=list)
    message_count: int | None = None
    #: where the DataEnd record starts (= the end of the data section its CRC covers) and that
    #: CRC (0: not set); ``None`` when the file has no DataEnd (truncated)
    data_end: int | None = None
    data_crc: int = 0
    #: records outside chunks seen by a linear scan, by opcode (what only the data CRC covers)
    outside: dict[int, int] = field(default_factory=dict)


def _check_magic(f: BinaryIO, size: int) -> None:
    from logging_io.errors import LogFormatError

    f.seek(0)
    head = f.read(8)
    if size == 0:
        raise LogFormatError("expected an MCAP file; found an empty file (0 bytes). Was the recording started?")
    if head != _MAGIC:
        raise LogFormatError(
            f"expected an MCAP file (magic {_MAGIC!r}); found {head!r} at the start. "
            "Pass an .mcap log, or import other formats with `esu convert`."
        )


def _read_at(f: BinaryIO, offset: int, n: int, size: int, what: str) -> bytes:
    """``n`` bytes at ``offset``; ``ValueError`` (nothing allocated) when they would run past ``size``."""
    if offset < 0 or n < 0 or offset + n > size:
        raise ValueError(f"{what} at byte {offset} declares {n} bytes, past the end of the {size}-byte file")
    f.seek(offset)
    return f.read(n)


def read_chunk_data(f: BinaryIO, ref: ChunkRef, out: bytearray | None = None,
                    file_size: int | None = None) -> bytes | memoryview:
    """The compressed records of an indexed chunk, after checking its record header.

    Parameters
    ----------
    out : bytearray, optional
        A reusable buffer: the chunk record is read into it with one ``readinto`` (a new buffer
        is used when it is too small) and a view of it is returned, valid until it is used again.

    Raises
    ------
    ChunkDamage
        The chunk record at the indexed offset does not match its chunk index.
    """
    if ref.data is not None:
        return ref.data
    if ref.loose:  # messages outside chunks: their records as they are in the file
        if file_size is not None and ref.file_offset + ref.compressed_size > file_size:
            raise ChunkDamage(f"messages at byte {ref.file_offset} run past the end of the file")
        f.seek(ref.file_offset)
        if out is not None and len(out) >= ref.compressed_size:
            mv = memoryview(out)[:ref.compressed_size]
            return mv[:f.readinto(mv)]
        return f.read(ref.compressed_size)
    comp = ref.compression.encode()
    # opcode u8, length u64, start/end time u64, uncompressed size u64, crc u32, compression
    # (u32 length + text), records (u64 length + bytes): one read of all of it
    head = 9 + 8 + 8 + 8 + 4 + 4 + len(comp) + 8
    total = head + ref.compressed_size
    if file_size is not None and ref.file_offset + total > file_size:  # never allocate what the file cannot hold
        raise ChunkDamage(f"chunk index declares {ref.compressed_size} compressed bytes at byte {ref.file_offset}, "
                          f"past the end of the {file_size}-byte file")
    f.seek(ref.file_offset)
    if out is not None and len(out) >= total:
        mv = memoryview(out)[:total]
        got = f.readinto(mv)
        rec: bytes | memoryview = mv[:got]
    else:
        rec = f.read(total)
    if len(rec) < 41:
        raise ChunkDamage("chunk record cut off")
    opcode, _length, t0, t1, usize, crc, clen = struct.unpack_from("<BQQQQII", rec, 0)
    if opcode != 0x06 or (t0, t1, usize, crc) != (ref.start_time, ref.end_time, ref.uncompressed_size, ref.uncompressed_crc) or clen > 64:
        raise ChunkDamage("chunk record header does not match the chunk index")
    if clen != len(comp) or len(rec) < head or bytes(rec[41:41 + clen]) != comp:
        raise ChunkDamage("chunk record header does not match the chunk index")
    (rlen,) = struct.unpack_from("<Q", rec, 41 + clen)
    if rlen != ref.compressed_size:
        raise ChunkDamage("chunk record header does not match the chunk index")
    if len(rec) < total:
        raise ChunkDamage("chunk records cut off by the end of the file")
    return rec[head:]


def scan_indexed(f: BinaryIO, size: int) -> FilePlan | None:
    """Plan from the summary; ``None`` when the file has no usable summary and chunk indexes.

    Usable means: a summary with channels and chunk indexes, message indexes for every chunk,
    and a Statistics record whose message count equals the message-index entries (so no
    message hides outside the chunks).
    """
    from mcap.reader import SeekingReader

    _check_magic(f, size)
    f.seek(max(size - 8, 0))
    if size < 16 + 9 + 20 or f.read(8) != _MAGIC:
        return None  # no closing magic: truncated (a crashed writer), walk it linearly
    _check_summary_crc(f, size)
    f.seek(0)
    reader = SeekingReader(f, validate_crcs=False)
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes or summary.statistics is None or not summary.channels:
        return None
    plan = FilePlan(file_size=size, indexed=True)
    plan.data_end, plan.data_crc = _data_end(f, size)
    plan.schemas = dict(summary.schemas)
    plan.channels = dict(summary.channels)
    total = 0
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        if not ci.message_index_offsets:
            return None
        block = _read_at(f, ci.chunk_start_offset + ci.chunk_length, ci.message_index_length, size, "message index")
        index = parse_message_indexes(block)
        if set(index) != set(ci.message_index_offsets):
            return None
        total += sum(v.shape[0] for v in index.values())
        plan.chunks.append(
            ChunkRef(
                start_time=ci.message_start_time,
                end_time=ci.message_end_time,
                uncompressed_size=ci.uncompressed_size,
                uncompressed_crc=_chunk_crc(f, ci),
                compression=ci.compression,
                compressed_size=ci.compressed_size,
                file_offset=ci.chunk_start_offset,
                message_index=index,
            )
        )
    if total != summary.statistics.message_count:
        return None
    plan.message_count = total
    for mi in summary.metadata_indexes:
        rec = _read_metadata_record(_read_at(f, mi.offset, mi.length, size, "metadata record"))
        if rec is not None:
            plan.metadata[rec.name] = dict(rec.metadata)
    f.seek(8)
    header = _read_header(f)
    if header is not None:
        plan.profile, plan.library = header.profile, header.library
    return plan


def _check_summary_crc(f: BinaryIO, size: int) -> None:
    """Raise ``ValueError`` when the footer's summary CRC does not match the summary bytes.

    The CRC covers the summary section and the footer up to its CRC field; 0 means "not set".
    """
    import zlib

    footer_at = size - 8 - 29
    f.seek(footer_at)
    raw = f.read(29)
    opcode, _length, summary_start, _offset_start, crc = struct.unpack("<BQQQI", raw)
    if opcode != 0x02:
        raise ValueError(f"no footer record at byte {footer_at}")
    if crc == 0 or summary_start == 0:
        return
    if not 8 <= summary_start <= footer_at:
        raise ValueError(f"footer points at a summary at byte {summary_start}, outside the file")
    f.seek(summary_start)
    data = f.read(footer_at + 25 - summary_start)
    if zlib.crc32(data) != crc:
        raise ValueError("summary CRC mismatch")


def _data_end(f: BinaryIO, size: int) -> tuple[int | None, int]:
    """``(offset, data_section_crc)`` of the DataEnd record just before the summary (or the footer)."""
    f.seek(size - 8 - 29 + 9)
    (summary_start,) = struct.unpack("<Q", f.read(8))
    at = (summary_start or size - 8 - 29) - 13
    if at < 8:
        return None, 0
    f.seek(at)
    raw = f.read(13)
    if len(raw) < 13 or raw[0] != 0x0F or struct.unpack_from("<Q", raw, 1)[0] != 4:
        return None, 0
    return at, struct.unpack_from("<I", raw, 9)[0]


def data_section_crc(path: str, end: int, block: int = 4 << 20) -> int:
    """CRC32 of the file's bytes ``[0, end)`` (what the DataEnd record's CRC covers).

    Reads in ``block``-sized pieces from its own file handle, so it can run in a thread while
    the reader decodes (``zlib.crc32`` releases the GIL).
    """
    import zlib

    crc = 0
    with open(path, "rb") as f:
        left = end
        while left > 0:
            piece = f.read(min(block, left))
            if not piece:
                break
            crc = zlib.crc32(piece, crc)
            left -= len(piece)
    return crc


def _chunk_crc(f: BinaryIO, ci: Any) -> int:
    # the chunk index does not carry the CRC; it sits at a fixed place in the chunk record
    f.seek(ci.chunk_start_offset + 9 + 24)
    raw = f.read(4)
    return struct.unpack("<I", raw)[0] if len(raw) == 4 else 0


def _stream(raw: bytes) -> Any:
    from mcap.data_stream import ReadDataStream

    return ReadDataStream(io.BytesIO(raw))


def _read_metadata_record(raw: bytes) -> Any:
    from mcap.records import Metadata

    if len(raw) < 9 or raw[0] != 0x0C:
        return None
    return Metadata.read(_stream(raw[9:]))


def _read_header(f: BinaryIO) -> Any:
    from mcap.records import Header

    head = f.read(9)
    if len(head) < 9 or head[0] != 0x01:
        return None
    (length,) = struct.unpack_from("<Q", head, 1)
    return Header.read(_stream(f.read(min(length, 1 << 16))))


_CHUNK_COMPRESSIONS = (b"zstd", b"lz4", b"")


def _chunk_at(f: BinaryIO, pos: int, size: int) -> tuple[int, int] | None:
    """``(start_time, end_time)`` if a plausible Chunk record starts at ``pos``, else ``None``."""
    f.seek(pos)
    head = f.read(41)
    if len(head) < 41 or head[0] != 0x06:
        return None
    _op, length, t0, t1, _usize, _crc, clen = struct.unpack("<BQQQQII", head)
    comp = f.read(clen) if clen <= 4 else b"?"
    raw = f.read(8)
    if comp not in _CHUNK_COMPRESSIONS or len(raw) < 8 or t1 < t0:
        return None
    (rlen,) = struct.unpack("<Q", raw)
    if length != 8 * 3 + 4 + 4 + clen + 8 + rlen or pos + 9 + length > size:
        return None
    return t0, t1


def _cut_chunk_times(f: BinaryIO, pos: int) -> tuple[int | None, int | None]:
    """Log times a chunk record at ``pos`` declares in its header (cut off or not), else ``(None, None)``."""
    f.seek(pos)
    head = f.read(25)
    if len(head) < 25 or head[0] != 0x06:
        return None, None
    t0, t1 = struct.unpack_from("<QQ", head, 9)
    return (t0, t1) if t0 <= t1 else (None, None)


def _next_chunk(f: BinaryIO, start: int, size: int) -> int | None:
    """Offset of the next plausible Chunk record at or after ``start`` (resynchronisation)."""
    import mmap

    if start >= size:
        return None
    with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        pos = start
        while True:
            # the compression field sits 37 bytes into a chunk record: u32 length + name
            hits = [mm.find(struct.pack("<I", len(c)) + c, pos + 37) for c in (b"zstd", b"lz4")]
            hits = [h for h in hits if h >= 0]
            if not hits:
                return None
            cand = min(hits) - 37
            if cand >= start and _chunk_at(f, cand, size) is not None:
                return cand
            pos = cand + 1


def _iter_top_level(f: BinaryIO, pos: int, size: int, max_record_bytes: int):
    """Yield ``(start, opcode, body, length)`` of the top-level records from ``pos`` on.

    For a Chunk record ``body`` is only its header (times, sizes, CRC, compression, records
    length); the file position is moved past its records.

    Raises ``EOFError`` on a record cut off by the end of the file and ``ValueError`` on a
    record longer than ``max_record_bytes`` (a damaged length field).
    """
    f.seek(pos)
    while True:
        head = f.read(9)
        if len(head) < 9:
            raise EOFError(f"record header at byte {pos} cut off" if head else "no footer before the end of the file")
        opcode, length = struct.unpack("<BQ", head)
        if length > max_record_bytes:
            raise ValueError(f"record at byte {pos} (opcode {opcode:#04x}) declares {length} bytes")
        if pos + 9 + length > size:
            raise EOFError(f"record at byte {pos} (opcode {opcode:#04x}, {length} bytes) cut off by the end of the file")
        if opcode == 0x06:  # a chunk: only its header now; the records are read when decoded
            body = f.read(min(length, 40 + 64))
            f.seek(pos + 9 + length)
        elif opcode == 0x05:  # messages outside chunks: a run of them at once, as a pseudo-chunk
            run = _message_run(f, pos, size)
            if run is not None:
                yield pos, opcode, run, run.compressed_size - 9
                pos += run.compressed_size
                f.seek(pos)
                continue
            body = f.read(length)
        else:
            body = f.read(length)
        yield pos, opcode, body, length
        pos += 9 + length


#: Bytes of messages outside chunks taken as one pseudo-chunk (bounds the reader's buffers).
LOOSE_RUN_BYTES = 4 << 20
_MSG_HEAD = struct.Struct("<BQHIQ")  # opcode, length, channel id, sequence, log time


def _message_run(f: BinaryIO, pos: int, size: int) -> ChunkRef | None:
    """The Message records back to back from ``pos`` (up to :data:`LOOSE_RUN_BYTES`) as a ChunkRef.

    Messages outside chunks (legal MCAP, written by other tools) are laid out exactly like the
    records inside an uncompressed chunk, so the reader decodes a run of them like one: its
    "message index" (log time, offset per channel) is built here, by one walk over the bytes
    in memory (no Python object per message). ``None`` when not even one message fits.
    """
    import numpy as np

    from logging_io.chunks import _INDEX_ENTRY, MIN_BODY

    f.seek(pos)
    window = f.read(min(LOOSE_RUN_BYTES, size - pos))
    end, p = len(window), 0
    offs, cids, times = [], [], []
    unpack, min_body = _MSG_HEAD.unpack_from, MIN_BODY[0x05]
    while p + 23 <= end:
        opcode, length, cid, _seq, lt = unpack(window, p)
        if opcode != 0x05 or length < min_body or p + 9 + length > end:
            break
        offs.append(p)
        cids.append(cid)
        times.append(lt)
        p += 9 + length
    if not offs:
        return None
    off = np.array(offs, np.uint64)
    cid_a = np.array(cids, np.uint16)
    t = np.array(times, np.uint64)
    index = {}
    for c in np.unique(cid_a).tolist():
        sel = cid_a == c
        e = np.empty(int(sel.sum()), _INDEX_ENTRY)
        e["log_time"], e["offset"] = t[sel], off[sel]
        index[int(c)] = e
    return ChunkRef(start_time=int(t.min()), end_time=int(t.max()), uncompressed_size=p, uncompressed_crc=0,
                    compression="", compressed_size=p, file_offset=pos, data=None, message_index=index, loose=True)


def _parse_chunk(start: int, body: bytes, length: int) -> ChunkRef:
    t0, t1, usize, crc, clen = struct.unpack_from("<QQQII", body, 0)
    comp = body[32:32 + clen].decode("utf-8")
    (rlen,) = struct.unpack_from("<Q", body, 32 + clen)
    if 40 + clen + rlen > length:
        raise ValueError(f"chunk at byte {start}: records length {rlen} overruns the record")
    # the records are read again when decoded (read_chunk_data), so the walk holds no chunk data
    return ChunkRef(start_time=t0, end_time=t1, uncompressed_size=usize, uncompressed_crc=crc, compression=comp,
                    compressed_size=rlen, file_offset=start, data=None)


#: Opcodes of the summary section (after DataEnd) besides Schema and Channel.
_SUMMARY_OPCODES = (0x08, 0x0A, 0x0B, 0x0D, 0x0E)


def _index_fits(index: dict, chunk: ChunkRef) -> bool:
    """True when every entry lies inside the chunk: offset below its size, time in its span."""
    for e in index.values():
        if e.shape[0] and (int(e["offset"].max()) >= chunk.uncompressed_size or int(e["log_time"].min()) < chunk.start_time
                           or int(e["log_time"].max()) > chunk.end_time):
            return False
    return True


def _orphan_index(start: int, length: int, index: dict) -> Loss:
    """A message index that follows no chunk: the chunk it indexed was not recognised."""
    n = sum(e.shape[0] for e in index.values())
    times = [int(t) for e in index.values() if e.shape[0] for t in (e["log_time"].min(), e["log_time"].max())]
    t0, t1 = (min(times), max(times)) if times else (None, None)
    return Loss("orphan_index", f"message index at byte {start} ({9 + length} bytes) belongs to no chunk read: the "
                f"chunk before it was not recognised (damaged), or the record itself is damaged; {n} indexed "
                "messages are lost", start, 0, t0, t1)


def _single_message(start: int, body: bytes) -> ChunkRef:
    """A pseudo-chunk of one Message record outside chunks (``body`` without opcode and length)."""
    import numpy as np

    from logging_io.chunks import _INDEX_ENTRY

    if len(body) < 22:
        raise ValueError(f"message record at byte {start} is shorter ({len(body)} bytes) than its fields")
    cid, _seq, lt = struct.unpack_from("<HIQ", body, 0)
    e = np.zeros(1, _INDEX_ENTRY)
    e["log_time"] = lt
    return ChunkRef(start_time=lt, end_time=lt, uncompressed_size=9 + len(body), uncompressed_crc=0, compression="",
                    compressed_size=9 + len(body), file_offset=start, data=None, message_index={cid: e}, loose=True)


def scan_linear(f: BinaryIO, size: int, max_record_bytes: int) -> FilePlan:
    """Plan by reading the file record by record (no summary needed).

    Stops at the footer. Where a record cannot be read (broken structure), the walk
    resynchronises at the next plausible chunk record and records the skipped bytes; at the
    end of a truncated file it records the loss from the last complete record to the end.
    Chunks and message indexes are parsed here (numpy for the index entries); Schema,
    Channel, Message, Metadata and Header bodies by ``mcap.records``.
    """
    from mcap.records import Channel, Header, Metadata, Schema

    _check_magic(f, size)
    plan = FilePlan(file_size=size, indexed=False)
    pos = 8
    done = False
    in_summary = False  # after DataEnd: summary records are expected
    while not done:
        good_end = pos
        last: ChunkRef | None = None  # the chunk the message indexes that follow belong to
        distrusted = False  # its indexes were dropped (two for one channel): the rest are not orphans
        try:
            for start, opcode, body, length in _iter_top_level(f, pos, size, max_record_bytes):
                good_end = start + 9 + length
                if opcode not in (0x06, 0x07):
                    plan.outside[opcode] = plan.outside.get(opcode, 0) + (
                        sum(e.shape[0] for e in body.message_index.values()) if isinstance(body, ChunkRef) else 1)
                if opcode == 0x06:
                    last, distrusted = _parse_chunk(start, body, length), False
                    plan.chunks.append(last)
                    continue
                elif opcode == 0x07:
                    index = parse_message_indexes(struct.pack("<BQ", opcode, len(body)) + body)
                    if last is not None and not _index_fits(index, last):
                        last = None  # not this chunk's index (a damaged record, or the chunk's was lost)
                    if last is None and not distrusted and not in_summary:
                        plan.losses.append(_orphan_index(start, length, index))
                    elif last is not None:
                        have = last.message_index or {}
                        if set(index) & set(have):  # two indexes for one channel: trust neither, walk the chunk
                            last.message_index, last, distrusted = None, None, True
                            continue
                        last.message_index = {**have, **index}
                    continue
                elif opcode == 0x03:
                    rec = Schema.read(_stream(body))
                    plan.schemas.setdefault(rec.id, rec)
                elif opcode == 0x04:
                    rec = Channel.read(_stream(body))
                    plan.channels.setdefault(rec.id, rec)
                elif opcode == 0x05:
                    if isinstance(body, ChunkRef):
                        plan.chunks.append(body)
                    else:  # one message larger than LOOSE_RUN_BYTES
                        plan.chunks.append(_single_message(start, body))
                elif opcode == 0x0C:
                    rec = Metadata.read(_stream(body))
                    plan.metadata[rec.name] = dict(rec.metadata)
                elif opcode == 0x01:
                    if start != 8:
                        raise ValueError(f"a second header record at byte {start}")
                    rec = Header.read(_stream(body))
                    plan.profile, plan.library = rec.profile, rec.library
                elif opcode == 0x0F:  # DataEnd: what follows is the summary
                    if length != 4 or in_summary:
                        raise ValueError(f"a DataEnd record at byte {start} of {length} bytes")
                    plan.data_end, plan.data_crc = start, struct.unpack_from("<I", body, 0)[0]
                    in_summary = True
                elif opcode == 0x02:  # footer: 20 bytes, then the closing magic at the end of the file
                    if length != 20:
                        raise ValueError(f"a footer record at byte {start} of {length} bytes (expected 20)")
                    done = True
                    if f.read(8) != _MAGIC or good_end + 8 != size:
                        plan.losses.append(Loss("damaged_tail", "no closing magic at the end of the file after the "
                                                f"footer at byte {start}", good_end, size - good_end))
                    break
                elif opcode >= 0x80:  # a private record: legal, not read
                    plan.losses.append(Loss("private_record", f"private record (opcode {opcode:#04x}, {length} "
                                            f"bytes) at byte {start} not read", start, 9 + length))
                elif opcode == 0x09 or (in_summary and opcode in _SUMMARY_OPCODES):
                    pass  # attachments are not read; summary records are not needed by a linear scan
                else:  # a record the data section cannot hold here: damage (e.g. a flipped opcode byte)
                    prev_end = max((c.end_time for c in plan.chunks), default=None)
                    plan.losses.append(Loss(
                        "skipped_record",
                        f"record at byte {start} has opcode {opcode:#04x}, which cannot stand "
                        f"{'in the summary' if in_summary else 'in the data section'}; its {9 + length} bytes "
                        "were skipped (a damaged record: a chunk whose opcode byte changed loses its messages)",
                        start, 9 + length, prev_end, None))
                # any record after a chunk other than its message indexes closes that chunk
                last, distrusted = None, False
        except Exception as exc:  # noqa: BLE001 - any failure of the record walk is a truncation/damage point
            reason = type(exc).__name__ + (f": {exc}" if str(exc) else "")
            if last is not None and plan.chunks and plan.chunks[-1] is last:
                # the message indexes of the last chunk may be incomplete: walk its records instead
                last.message_index = None
            nxt = _next_chunk(f, good_end + 1, size)
            if nxt is None:
                plan.losses.append(Loss("truncated", f"file ends or breaks at byte {good_end} of {size} ({reason})",
                                        good_end, size - good_end, *_cut_chunk_times(f, good_end)))
                done = True
            else:
                prev_end = max((c.end_time for c in plan.chunks), default=None)
                t_next = _chunk_at(f, nxt, size)
                plan.losses.append(Loss(
                    "damaged_records",
                    f"record structure broken at byte {good_end} ({reason}); {nxt - good_end} bytes skipped "
                    f"to the next chunk at byte {nxt}",
                    good_end, nxt - good_end, prev_end, t_next[0] if t_next else None,
                ))
                pos = nxt
    return plan
