"""``decompress`` into a reused buffer: same bytes as the allocating path, same refusals."""

from __future__ import annotations

import zlib

import numpy as np
import pytest
import zstandard

from logging_io.chunks import ChunkDamage, ChunkRef, decompress


def _ref(raw: bytes, comp: bytes, size: int | None = None) -> ChunkRef:
    return ChunkRef(start_time=0, end_time=1, uncompressed_size=len(raw) if size is None else size,
                    uncompressed_crc=zlib.crc32(raw), compression="zstd", compressed_size=len(comp), file_offset=0)


def _payload(n: int = 50_000) -> bytes:
    rng = np.random.default_rng(3)
    return np.round(rng.normal(0, 1e3, n)).astype("<f8").tobytes()


@pytest.mark.parametrize("checksum", [True, False])
def test_buffer_path_gives_the_bytes_compressed(checksum: bool) -> None:
    raw = _payload()
    comp = zstandard.ZstdCompressor(level=3, write_checksum=checksum).compress(raw)
    scratch = bytearray(len(raw) + 100)  # larger than needed: only the first bytes are used
    got = decompress(_ref(raw, comp), comp, 1 << 24, scratch)
    assert got.tobytes() == raw
    assert np.shares_memory(got, np.frombuffer(scratch, np.uint8))  # decompressed in place, no copy
    small = bytearray(10)  # too small: a buffer of its own, the given one untouched
    assert decompress(_ref(raw, comp), comp, 1 << 24, small).tobytes() == raw and small == bytearray(10)
    assert decompress(_ref(raw, comp), comp, 1 << 24).tobytes() == raw


def test_buffer_path_verifies_the_frame_checksum() -> None:
    raw = _payload()
    comp = bytearray(zstandard.ZstdCompressor(level=3, write_checksum=True).compress(raw))
    comp[-1] ^= 0x01  # the last byte belongs to the xxhash64 checksum, not to the data
    ref = _ref(raw, bytes(comp))
    ref.uncompressed_crc = 0  # no chunk CRC: only zstd's checksum can notice
    for out in (None, bytearray(len(raw))):
        with pytest.raises(ChunkDamage, match="zstd"):
            decompress(ref, bytes(comp), 1 << 24, out)


def test_buffer_path_refuses_a_frame_longer_than_declared() -> None:
    raw = _payload()
    comp = zstandard.ZstdCompressor(level=3, write_content_size=False).compress(raw)
    ref = _ref(raw[:-800], comp)  # the chunk header declares 800 bytes fewer than the frame holds
    with pytest.raises(ChunkDamage, match="more than"):
        decompress(ref, comp, 1 << 24, bytearray(len(raw)))
    with pytest.raises(ChunkDamage):
        decompress(ref, comp, 1 << 24)


def test_buffer_path_refuses_a_frame_shorter_than_declared() -> None:
    raw = _payload()
    comp = zstandard.ZstdCompressor(level=3, write_content_size=False).compress(raw)
    ref = _ref(raw + bytes(800), comp)
    with pytest.raises(ChunkDamage, match="decompressed to"):
        decompress(ref, comp, 1 << 24, bytearray(len(raw) + 800))
