"""Chunk-level operations of the reader: size guard, decompression, CRC, message indexes, gather.

A chunk's records are decompressed once; the messages of one ESU channel are then pulled out
with a single fancy index over a structured view of the bytes (``ndarray`` with a record dtype
and a one-byte stride), so there is no per-message Python work on the fast path.
"""

from __future__ import annotations

import struct
import threading
import zlib
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from logging_io.schema import CDR_HEADER, MessageSchema

__all__ = [
    "DEFAULT_MAX_CHUNK_BYTES",
    "ChunkDamage",
    "ChunkRef",
    "decompress",
    "parse_message_indexes",
    "gather_records",
    "not_a_record",
    "iter_records",
    "MIN_BODY",
    "MAX_WALK_RECORDS",
    "SLACK_RECORDS",
]

#: Largest uncompressed chunk accepted [bytes]; ESU chunks are about 1 MiB.
DEFAULT_MAX_CHUNK_BYTES = 256 * 2**20

_OP_MESSAGE = 0x05
_OP_MESSAGE_INDEX = 0x07
_CDR_LE = int.from_bytes(CDR_HEADER, "little")
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])
_TLS = threading.local()


class ChunkDamage(Exception):
    """Internal: a chunk cannot be used (the reader turns this into a finding or an error)."""


@dataclass
class ChunkRef:
    """What the reader knows about one chunk before decompressing it.

    ``message_index`` maps channel id -> entries (``log_time``, ``offset`` into the uncompressed
    records), or is ``None`` when the file has no message indexes for the chunk.
    """

    start_time: int
    end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    compressed_size: int
    file_offset: int
    data: bytes | None = None
    message_index: dict[int, np.ndarray] | None = field(default=None)
    #: True: not a Chunk record but Message records outside chunks, ``compressed_size`` bytes at
    #: ``file_offset`` (read and decoded like an uncompressed chunk without CRC)
    loose: bool = False

    def describe(self, t0: int) -> str:
        """Where it is and which log times it holds, for messages about it."""
        span = f"log time {(self.start_time - t0) * 1e-9:.3f} s to {(self.end_time - t0) * 1e-9:.3f} s"
        if self.loose:
            return f"messages outside chunks at bytes {self.file_offset}-{self.file_offset + self.compressed_size} ({span})"
        return f"chunk at byte {self.file_offset} ({self.compressed_size} bytes, {span})"


def decompress(ref: ChunkRef, data: bytes, max_bytes: int, out: bytearray | None = None) -> np.ndarray:
    """Decompress a chunk's records and check them; returns a ``uint8`` array.

    The declared uncompressed size is checked against ``max_bytes`` *before* anything is
    allocated, and the decompressor is capped at the declared size.

    Parameters
    ----------
    out : bytearray, optional
        A reusable buffer: zstd chunks are decompressed straight into its first
        ``ref.uncompressed_size`` bytes (a new buffer is used when it is too small), and the
        returned array is a view of it, valid until the buffer is used again. A buffer reused from chunk to chunk stays
        in the CPU cache and is not page-faulted in anew for every chunk.

    Raises
    ------
    LogSizeError
        The declared size exceeds ``max_bytes``.
    ChunkDamage
        Unknown compression, decompression failure, size or CRC mismatch.
    """
    from logging_io.errors import LogSizeError

    size = ref.uncompressed_size
    verified = False
    if size > max_bytes:
        raise LogSizeError(
            f"chunk at byte {ref.file_offset} declares {size} uncompressed bytes; expected at most "
            f"{max_bytes} (max_chunk_bytes). The file is damaged, or pass a larger max_chunk_bytes "
            "if it really has chunks this big."
        )
    if ref.compression == "zstd":
        import zstandard

        try:
            params = zstandard.get_frame_parameters(data)
            if params.content_size not in (zstandard.CONTENTSIZE_UNKNOWN, size):
                raise ChunkDamage(f"zstd frame declares {params.content_size} bytes, chunk header {size}")
            if out is None:
                res: bytes | memoryview = _zstd().decompress(data, max_output_size=size)
            else:
                res = memoryview(out if len(out) >= size else bytearray(size))[:size]
                reader = _zstd().stream_reader(data, read_across_frames=False)
                got = reader.readinto(res)
                # reading on after the declared size lets zstd finish the frame (and verify its
                # checksum); a frame longer than declared yields more bytes here
                if got == size and reader.read(1):
                    raise ChunkDamage(f"zstd frame holds more than the {size} bytes the chunk header declares")
                res = res[:got]
            # a single frame with a checksum was verified by zstd itself (xxhash64 of the output)
            verified = bool(params.has_checksum)
        except zstandard.ZstdError as exc:
            raise ChunkDamage(f"zstd decompression failed: {exc}") from None
    elif ref.compression == "lz4":
        try:
            import lz4.frame
        except ImportError:  # lz4 is a runtime dependency; a broken install must not look like damage
            from logging_io.errors import LogDependencyError

            raise LogDependencyError(
                f"chunk at byte {ref.file_offset} is lz4-compressed; expected the 'lz4' package (a dependency "
                "of esu-toolkit) but it is not installed. Run `pip install lz4` (or reinstall esu-toolkit)"
            ) from None
        try:
            declared = lz4.frame.get_frame_info(data).get("content_size", 0)
            if declared and declared != size:  # refuse before lz4 allocates what the frame declares
                raise ChunkDamage(f"lz4 frame declares {declared} bytes, chunk header {size}")
            res = lz4.frame.decompress(data)
        except (RuntimeError, ValueError) as exc:
            raise ChunkDamage(f"lz4 decompression failed: {exc}") from None
    elif ref.compression == "":
        res = data
    else:
        raise ChunkDamage(f"unknown chunk compression {ref.compression!r} (expected zstd, lz4 or none)")
    if len(res) != size:
        raise ChunkDamage(f"decompressed to {len(res)} bytes, chunk header says {size}")
    if ref.uncompressed_crc and not verified and zlib.crc32(res) != ref.uncompressed_crc:
        raise ChunkDamage("CRC mismatch of the uncompressed records")
    return np.frombuffer(res, dtype=np.uint8)


def _zstd():
    """One zstd decompression context per thread, reused from chunk to chunk."""
    import zstandard

    d = getattr(_TLS, "zstd", None)
    if d is None:
        d = _TLS.zstd = zstandard.ZstdDecompressor()
    return d


def parse_message_indexes(block: bytes) -> dict[int, np.ndarray]:
    """Parse consecutive MessageIndex records (the bytes after a chunk) -> channel id -> entries."""
    out: dict[int, np.ndarray] = {}
    pos, end = 0, len(block)
    while pos + 9 <= end:
        opcode, length = struct.unpack_from("<BQ", block, pos)
        if opcode != _OP_MESSAGE_INDEX:
            break
        body = pos + 9
        if body + length > end or length < 6:
            raise ChunkDamage(f"message index record at +{pos} overruns its block")
        channel_id, nbytes = struct.unpack_from("<HI", block, body)
        if nbytes % 16 or 6 + nbytes > length:
            raise ChunkDamage(f"message index of channel {channel_id} has a bad length {nbytes}")
        out[channel_id] = np.frombuffer(block, dtype=_INDEX_ENTRY, count=nbytes // 16, offset=body + 6)
        pos = body + length
    return out


def gather_records(buf: np.ndarray, offsets: np.ndarray, schema: MessageSchema, channel_id: int) -> np.ndarray:
    """All messages of one channel in a chunk as an array of ``schema.record_dtype``.

    Parameters
    ----------
    buf : ndarray of uint8, shape (n_bytes,)
        Uncompressed chunk records.
    offsets : ndarray of uint64, shape (n,)
        Byte offsets of the channel's Message records in ``buf`` (from the message index), in
        any order; the records come back in file order.

    Raises
    ------
    ChunkDamage
        An offset does not point at a complete Message record of this channel and schema.
    """
    rec = schema.record_dtype
    n = offsets.shape[0]
    if n == 0:
        return np.zeros(0, dtype=rec)
    if buf.size < rec.itemsize or int(offsets.max()) > buf.size - rec.itemsize:
        raise ChunkDamage("message index points past the end of the chunk")
    first = int(offsets[0])
    d = np.diff(offsets).view(np.int64)  # uint64 steps modulo 2**64 read as signed: no int64 copy
    if n == 1 or (int(offsets[-1]) - first == (n - 1) * rec.itemsize and bool((d == rec.itemsize).all())):
        # the channel's records lie back to back: one structured frombuffer, no copy
        out = np.frombuffer(buf, dtype=rec, count=n, offset=first)
    else:
        if not bool((d >= rec.itemsize).all()):
            offsets = np.sort(offsets)  # file order (message indexes are usually in it already)
            if not bool((np.diff(offsets) >= rec.itemsize).all()):
                raise ChunkDamage(f"message index of channel {channel_id} lists overlapping or repeated offsets")
        # every byte position as the start of a record: a zero-copy, overlapping view of opaque
        # records (a void gather is a plain memcpy per row, ~8x faster than a structured one)
        view = np.ndarray(shape=(buf.size - rec.itemsize + 1,), dtype=np.dtype(f"V{rec.itemsize}"),
                          buffer=buf, offset=0, strides=(1,))
        out = view[offsets.astype(np.intp)].view(rec)
    ok = (
        (out["opcode"] == _OP_MESSAGE)
        & (out["length"] == schema.record_length_field)
        & (out["channel_id"] == channel_id)
        & (out["cdr_header"] == _CDR_LE)
    )
    if not ok.all():
        bad = int(np.flatnonzero(~ok)[0])
        raise not_a_record(buf, int(offsets[bad]), bad, schema, channel_id)
    return out


def not_a_record(buf: np.ndarray, offset: int, number: int, schema: MessageSchema, channel_id: int) -> ChunkDamage:
    """The error for message ``number`` of a channel (at byte ``offset`` of ``buf``) whose
    record header does not match its schema (opcode, length, channel id or CDR header)."""
    opcode = int(buf[offset])
    (length,) = struct.unpack_from("<Q", buf, offset + 1)
    return ChunkDamage(f"message {number} of channel {channel_id} is not a {schema.name} record "
                       f"(opcode {opcode}, length {length})")


#: Shortest body of the records a chunk may hold [bytes]: Schema (id, name, encoding, data
#: lengths), Channel (ids, topic, encoding, metadata lengths), Message (channel, sequence, times).
MIN_BODY = {0x03: 2 + 4 + 4 + 4, 0x04: 2 + 2 + 4 + 4 + 4, 0x05: 2 + 4 + 8 + 8}

#: Most records walked one by one in a chunk that has no message index (one with an index may
#: hold what its index declares plus :data:`SLACK_RECORDS`); a damaged or hostile chunk of
#: tiny records is refused instead of costing a Python step per record.
MAX_WALK_RECORDS = 1 << 20
SLACK_RECORDS = 4096


def iter_records(buf: bytes | np.ndarray, max_records: int | None = None) -> Iterator[tuple[int, int, memoryview]]:
    """Walk the records of an uncompressed chunk (general path, no index needed).

    Yields ``(offset, opcode, body)`` for every record; ``body`` excludes opcode and length.

    Parameters
    ----------
    buf : bytes or ndarray of uint8
        Uncompressed chunk records (not copied).
    max_records : int, optional
        Most records accepted (default :data:`MAX_WALK_RECORDS`).

    Raises
    ------
    ChunkDamage
        A record's length runs past the end of the chunk; a record a chunk cannot hold (opcode 0
        or a top-level MCAP opcode 0x01-0x7f other than Schema, Channel, Message; opcodes from
        0x80 are private records and skipped by the caller); a Schema/Channel/Message shorter
        than its fixed fields; more than ``max_records`` records.
    """
    limit = MAX_WALK_RECORDS if max_records is None else max_records
    mv = memoryview(buf).cast("B") if not isinstance(buf, (bytes, bytearray)) else memoryview(buf)
    pos, end, count = 0, len(mv), 0
    unpack = struct.Struct("<BQ").unpack_from
    while pos < end:
        if pos + 9 > end:
            raise ChunkDamage(f"record header at +{pos} cut off by the end of the chunk")
        opcode, length = unpack(mv, pos)
        body = pos + 9
        if body + length > end:
            raise ChunkDamage(f"record at +{pos} (opcode {opcode}) declares {length} bytes, only {end - body} left")
        if opcode < 0x80 and length < MIN_BODY.get(opcode, 1 << 64):
            what = "cannot be in a chunk" if opcode not in MIN_BODY else f"is shorter ({length} bytes) than its fields"
            raise ChunkDamage(f"record at +{pos} (opcode {opcode:#04x}) {what}: the chunk's records are damaged")
        count += 1
        if count > limit:
            raise ChunkDamage(f"chunk holds more than {limit} records (its message index declares fewer, or it "
                              "has none): refused as damaged")
        yield pos, opcode, mv[body: body + length]
        pos = body + length
