"""A chunk-at-a-time MCAP file writer for the vectorised :class:`~logging_io.LogWriter`.

``mcap.writer.Writer`` takes one message per Python call (about 4 us each, 12 s for a
10-minute 5 kHz log). This writer takes whole chunks whose records the caller has laid out with
numpy, and writes every other record with ``mcap.records`` (Header, Schema, Channel, Metadata,
Chunk, ChunkIndex, Statistics, MetadataIndex, SummaryOffset, DataEnd, Footer), so the file
layout is the library's. Message indexes are built with numpy. CRCs: chunk (uncompressed
records), data section and summary, as ``mcap`` writes them.
"""

from __future__ import annotations

import struct
import zlib
from collections import OrderedDict
from typing import BinaryIO, Mapping

import numpy as np

__all__ = ["McapFileWriter"]

_MAGIC = b"\x89MCAP0\r\n"


class McapFileWriter:
    """Write an MCAP file from pre-built chunks.

    Parameters
    ----------
    stream : binary file
        Opened for writing; not closed here.
    profile, library : str
        Header fields.
    zstd_level : int
        zstd compression level of the chunks (3 as ``mcap``'s writer).
    """

    def __init__(self, stream: BinaryIO, profile: str, library: str, zstd_level: int = 3) -> None:
        import zstandard
        from mcap.records import Header, Statistics

        self._stream = stream
        # the frame checksum (xxhash64) lets a reader verify a chunk while decompressing it
        self._compressor = zstandard.ZstdCompressor(level=zstd_level, write_content_size=True, write_checksum=True)
        self._crc = 0
        self._schemas: OrderedDict[int, object] = OrderedDict()
        self._channels: OrderedDict[int, object] = OrderedDict()
        self._chunk_indexes: list[object] = []
        self._metadata_indexes: list[object] = []
        self._stats = Statistics(
            message_count=0, schema_count=0, channel_count=0, attachment_count=0, metadata_count=0,
            chunk_count=0, message_start_time=0, message_end_time=0, channel_message_counts={},
        )
        self._raw(_MAGIC)
        self._record(Header(profile=profile, library=library))

    # -------------------------------------------------------------- low level
    def _raw(self, data: bytes) -> None:
        self._crc = zlib.crc32(data, self._crc)
        self._stream.write(data)

    def _record(self, record: object) -> int:
        """Write one ``mcap.records`` record; returns its start offset."""
        from mcap.data_stream import RecordBuilder

        b = RecordBuilder()
        record.write(b)  # type: ignore[attr-defined]
        start = self._stream.tell()
        self._raw(b.end())
        return start

    # -------------------------------------------------------------- registration
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record; returns its id (1, 2, ...)."""
        from mcap.records import Schema

        sid = len(self._schemas) + 1
        rec = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._schemas[sid] = rec
        self._stats.schema_count += 1
        self._record(rec)
        return sid

    def add_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str]) -> int:
        """Write a Channel record; returns its id (1, 2, ...)."""
        from mcap.records import Channel

        cid = len(self._channels) + 1
        rec = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                      metadata=dict(metadata))
        self._channels[cid] = rec
        self._stats.channel_count += 1
        self._stats.channel_message_counts[cid] = 0
        self._record(rec)
        return cid

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record (indexed in the summary)."""
        from mcap.data_stream import RecordBuilder
        from mcap.records import Metadata, MetadataIndex

        b = RecordBuilder()
        Metadata(name=name, metadata=dict(data)).write(b)
        raw = b.end()
        start = self._stream.tell()
        self._raw(raw)
        self._metadata_indexes.append(MetadataIndex(offset=start, length=len(raw), name=name))
        self._stats.metadata_count += 1

    # -------------------------------------------------------------- chunks
    def write_chunk(self, records: bytes, index: Mapping[int, tuple[np.ndarray, np.ndarray]]) -> None:
        """Compress and write one chunk and its message indexes.

        Parameters
        ----------
        records : bytes
            The uncompressed Message records, back to back.
        index : dict of channel id -> (log_time uint64 (n,), offset uint64 (n,))
            Where each channel's messages start in ``records``, in file order.
        """
        from mcap.records import Chunk, ChunkIndex

        times = np.concatenate([t for t, _ in index.values()])
        t0, t1 = int(times.min()), int(times.max())
        data = self._compressor.compress(records)
        chunk = Chunk(compression="zstd", data=data, message_start_time=t0, message_end_time=t1,
                      uncompressed_crc=zlib.crc32(records), uncompressed_size=len(records))
        start = self._record(chunk)
        chunk_length = self._stream.tell() - start
        offsets: dict[int, int] = {}
        parts = []
        pos = self._stream.tell()
        for cid, (t, off) in index.items():
            entries = np.empty(t.shape[0], dtype=[("t", "<u8"), ("o", "<u8")])
            entries["t"], entries["o"] = t, off
            body = entries.tobytes()
            head = struct.pack("<BQHI", 0x07, 2 + 4 + len(body), cid, len(body))
            offsets[cid] = pos
            pos += len(head) + len(body)
            parts += [head, body]
            self._stats.channel_message_counts[cid] += int(t.shape[0])
        self._raw(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=start, chunk_length=chunk_length,
            message_index_offsets=offsets, message_index_length=pos - start - chunk_length,
            compression="zstd", compressed_size=len(data), uncompressed_size=len(records),
        ))
        s = self._stats
        s.message_start_time = t0 if s.message_count == 0 else min(s.message_start_time, t0)
        s.message_end_time = max(s.message_end_time, t1)
        s.message_count += int(times.shape[0])
        s.chunk_count += 1
        self._stream.flush()

    # -------------------------------------------------------------- summary
    def finish(self) -> None:
        """Write DataEnd, the summary (schemas, channels, statistics, chunk and metadata
        indexes, summary offsets), the footer and the closing magic."""
        from mcap.data_stream import RecordBuilder
        from mcap.opcode import Opcode
        from mcap.records import DataEnd, Footer, SummaryOffset

        self._record(DataEnd(data_section_crc=self._crc))
        summary_start = self._stream.tell()
        b = RecordBuilder()
        groups = []
        for opcode, records in (
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, list(self._channels.values())),
            (Opcode.STATISTICS, [self._stats]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ):
            if not records:
                continue
            g0 = b.count
            for r in records:
                r.write(b)  # type: ignore[attr-defined]
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + g0,
                                        group_length=b.count - g0))
        summary_offset_start = summary_start + b.count
        for g in groups:
            g.write(b)
        summary = b.end()
        # summary CRC: summary bytes plus the footer up to (not including) the CRC field
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc)
        self._stream.write(summary)
        fb = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(fb)
        self._stream.write(fb.end())
        self._stream.write(_MAGIC)
        self._stream.flush()
