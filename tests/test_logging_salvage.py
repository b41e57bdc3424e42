"""Salvage: truncated files, damaged chunks, bit flips, absurd chunk sizes."""

from __future__ import annotations

import struct
import tracemalloc
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from esu.errors import EsuError
from logging_io import (
    TOPIC_STABILIZER,
    LogDamagedError,
    LogSalvageWarning,
    LogSizeError,
    LogWriter,
    read_log,
)
from logging_io.synthetic import synthetic_frames

CONFIG = {"fs_hz": 5000.0, "source": "rig", "start_time_ns": 0}


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    """A 1.5 s log in 64 KiB chunks; its bytes, its frames and the chunk layout from its summary."""
    from mcap.reader import make_reader

    path = tmp_path_factory.mktemp("salvage") / "run.mcap"
    frames = synthetic_frames(1.5, np.random.default_rng(7), truth=True)
    with LogWriter(path, CONFIG, chunk_size=64 * 1024) as w:
        for k in range(0, 7500, 500):  # 0.1 s blocks
            lo, hi = k * 200_000, (k + 500) * 200_000
            for topic, write in (("/esu/stabilizer", w.write_stabilizer), ("/esu/truth", w.write_truth),
                                 ("/robot/state", w.write_robot_state)):
                fr = frames[topic]
                sel = (fr["log_time_ns"] >= lo) & (fr["log_time_ns"] < hi)
                write({c: v[sel] for c, v in fr.items()})
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        stab_id = next(c.id for c in summary.channels.values() if c.topic == TOPIC_STABILIZER)
        chunks = []
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.message_index_offsets[stab_id])
            head = f.read(15)
            n_stab = struct.unpack_from("<I", head, 11)[0] // 16
            chunks.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, n_stab,
                           ci.message_start_time, ci.message_end_time))
    data = path.read_bytes()
    assert len(chunks) > 20
    return data, frames, chunks


def _cut_and_read(tmp_path, data, cut, **kw):
    p = tmp_path / f"cut_{cut}.mcap"
    p.write_bytes(data[:cut])
    return p, read_log(p, **kw)


def _check_prefix(log, frames, chunks, cut):
    if TOPIC_STABILIZER not in log.topics:  # cut before the first chunk (it holds the channel records)
        assert sum(c[2] for c in chunks if c[1] <= cut) == 0
        return
    stab = log.stabilizer
    n = len(stab)
    # exactly the messages of the chunks that are complete in the cut file: no complete chunk lost
    assert n == sum(c[2] for c in chunks if c[1] <= cut)
    ref = frames[TOPIC_STABILIZER]
    np.testing.assert_array_equal(stab["counter"].to_numpy(), ref["counter"][:n])
    np.testing.assert_array_equal(stab["x_l"].to_numpy(), ref["x_l"][:n])
    assert np.all(np.diff(stab["log_time_ns"].to_numpy()) > 0)
    losses = log.checks.of_kind("salvage")
    assert losses and losses[0].severity == "error" and f" of {cut}:" in losses[0].message


def test_cut_at_every_chunk_boundary(tmp_path, original):
    data, frames, chunks = original
    cuts = sorted({x for s, e, *_ in chunks for x in (s, e - 1, e)} | {chunks[0][0] - 1, chunks[-1][1] + 20})
    for i, cut in enumerate(cuts):
        with pytest.warns(LogSalvageWarning, match="lost"):
            p, log = _cut_and_read(tmp_path, data, cut)
        _check_prefix(log, frames, chunks, cut)
        if i % 10 == 0:
            with pytest.raises(LogDamagedError, match="salvage=True"):
                read_log(p, salvage=False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frac=st.floats(0.0, 1.0))
def test_cut_at_random_offsets(tmp_path, original, frac):
    data, frames, chunks = original
    cut = 8 + int(frac * (chunks[-1][1] - 8))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogSalvageWarning)
        _, log = _cut_and_read(tmp_path, data, cut)
    _check_prefix(log, frames, chunks, cut)


def test_damaged_chunk_in_the_middle_is_skipped_and_named(tmp_path, original):
    data, frames, chunks = original
    k = len(chunks) // 2
    start, end, n_stab, t0, t1 = chunks[k]
    bad = bytearray(data)
    bad[(start + end) // 2] ^= 0x10  # inside the compressed records
    p = tmp_path / "flip.mcap"
    p.write_bytes(bytes(bad))
    with pytest.warns(LogSalvageWarning, match=f"{t0 * 1e-9:.3f} s to {t1 * 1e-9:.3f} s"):
        log = read_log(p)
    found = log.checks.of_kind("salvage")
    lost = [f for f in found if f.severity == "error"]
    assert len(lost) == 1 and lost[0].t_s == pytest.approx(t0 * 1e-9)
    # the data-section CRC sees the same byte, and says the damage above may explain it
    assert [f.message for f in found if f.severity != "error"] == [
        m for m in (f.message for f in found) if "CRC mismatch (bytes 0-" in m and "may be all of it" in m]
    before = sum(c[2] for c in chunks[:k])
    counter = log.stabilizer["counter"].to_numpy()
    expected = np.r_[np.arange(before), np.arange(before + n_stab, sum(c[2] for c in chunks))]
    np.testing.assert_array_equal(counter, expected)
    assert log.checks.of_kind("drops")[0].count == n_stab  # the checks see the hole too
    with pytest.raises(LogDamagedError, match="damaged chunk"):
        read_log(p, salvage=False)


@settings(max_examples=int(__import__("os").environ.get("ESU_BITFLIP_EXAMPLES", 60)), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pos=st.floats(0.0, 1.0), bit=st.integers(0, 7))
def test_bit_flips_give_a_clear_error_or_a_salvaged_log(tmp_path, original, pos, bit):
    data, frames, _ = original
    bad = bytearray(data)
    i = int(pos * (len(data) - 1))
    bad[i] ^= 1 << bit
    p = tmp_path / "bits.mcap"
    p.write_bytes(bytes(bad))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogSalvageWarning)
        try:
            log = read_log(p)
        except EsuError:
            return  # a clear error (e.g. the magic or the config record was hit)
    if TOPIC_STABILIZER in log.topics:
        c = log.stabilizer["counter"].to_numpy()
        ref = frames[TOPIC_STABILIZER]["counter"]
        # what comes back is original data, in order: chunk data is covered by zstd checksums,
        # the summary by its CRC, so a damaged chunk is skipped, never decoded as garbage
        assert np.isin(c, ref).all() and np.all(np.diff(c.astype(np.int64)) > 0)
        np.testing.assert_array_equal(log.stabilizer["x_l"].to_numpy(), frames[TOPIC_STABILIZER]["x_l"][c.astype(np.int64)])


def test_broken_record_structure_without_summary_resynchronises(tmp_path, original):
    """A crashed writer's file (no summary) with a chunk whose record length is damaged: the walk
    skips to the next chunk, names the lost time span, and reads everything after it."""
    data, frames, chunks = original
    k = len(chunks) // 3
    start, end, n_stab, t0, t1 = chunks[k]
    bad = bytearray(data[: chunks[-1][1]])  # cut after the last chunk: no summary, no footer
    struct.pack_into("<Q", bad, start + 1, 0xFFFF_FFFF_0000)  # the chunk record's length field
    p = tmp_path / "resync.mcap"
    p.write_bytes(bytes(bad))
    with pytest.warns(LogSalvageWarning) as caught:
        log = read_log(p)
    messages = [str(w.message) for w in caught]
    prev_end, next_start = chunks[k - 1][4], chunks[k + 1][3]
    assert any(f"broken at byte {start}" in m and f"{prev_end * 1e-9:.3f} s and {next_start * 1e-9:.3f} s" in m
               for m in messages), messages
    before = sum(c[2] for c in chunks[:k])
    expected = np.r_[np.arange(before), np.arange(before + n_stab, sum(c[2] for c in chunks))]
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), expected)
    np.testing.assert_array_equal(log.stabilizer["x_l"].to_numpy(), frames[TOPIC_STABILIZER]["x_l"][expected])


def _patch_uncompressed_size(data: bytes, chunk_start: int, value: int) -> bytes:
    bad = bytearray(data)
    struct.pack_into("<Q", bad, chunk_start + 9 + 16, value)  # opcode, length, start, end, -> size
    return bytes(bad)


def test_absurd_uncompressed_size_refused_before_allocation(tmp_path, original):
    data, frames, chunks = original
    start, end, n_stab, *_ = chunks[3]
    # without a summary the chunk header is all the reader has: cut the file after the data
    bad = _patch_uncompressed_size(data[: chunks[-1][1]], start, 1 << 42)  # 4 TiB
    p = tmp_path / "absurd.mcap"
    p.write_bytes(bad)
    tracemalloc.start()
    with pytest.raises(LogSizeError, match="declares 4398046511104 uncompressed bytes"):
        read_log(p, salvage=False)
    with pytest.warns(LogSalvageWarning):
        log = read_log(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 64 * 2**20  # nothing near the declared size was allocated
    assert len(log.stabilizer) == sum(c[2] for c in chunks) - n_stab
    # with the summary intact, the header/index mismatch is caught the same way
    p2 = tmp_path / "absurd2.mcap"
    p2.write_bytes(_patch_uncompressed_size(data, start, 1 << 42))
    with pytest.warns(LogSalvageWarning, match="does not match the chunk index"):
        log2 = read_log(p2)
    assert len(log2.stabilizer) == sum(c[2] for c in chunks) - n_stab


def test_crashed_writer_loses_at_most_about_a_second(tmp_path):
    """The file of a writer that never closed (a crash) holds everything older than ~1 s."""
    frames = synthetic_frames(4.0, np.random.default_rng(11), truth=True)
    p = tmp_path / "crash.mcap"
    w = LogWriter(p, CONFIG).open()
    for k in range(40):  # 0.1 s blocks, as a recorder
        lo, hi = k * 100_000_000, (k + 1) * 100_000_000
        for topic, write in (("/esu/stabilizer", w.write_stabilizer), ("/esu/truth", w.write_truth),
                             ("/robot/state", w.write_robot_state)):
            fr = frames[topic]
            sel = (fr["log_time_ns"] >= lo) & (fr["log_time_ns"] < hi)
            write({c: v[sel] for c, v in fr.items()})
    snapshot = tmp_path / "snapshot.mcap"
    snapshot.write_bytes(p.read_bytes())  # what is on disk at the moment of the crash
    with pytest.warns(LogSalvageWarning, match="truncated"):
        log = read_log(snapshot)
    newest = frames[TOPIC_STABILIZER]["log_time_ns"][-1] * 1e-9
    for topic in ("/esu/stabilizer", "/esu/truth", "/robot/state"):
        df = log.topics[topic]
        assert newest - df["t"].iloc[-1] <= 1.0 + 0.1 + 1e-9, topic  # flush interval + one block
        np.testing.assert_array_equal(df["log_time_ns"].to_numpy(), frames[topic]["log_time_ns"][: len(df)])
    w.close()
    assert len(read_log(p).stabilizer) == 20000


def test_damaged_summary_is_detected_by_its_crc_and_read_linearly(tmp_path, original):
    from mcap.reader import make_reader

    data, frames, chunks = original
    with open(tmp_path / "x.mcap", "wb") as f:
        f.write(data)
    with open(tmp_path / "x.mcap", "rb") as f:
        summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)[0]
        assert make_reader(f).get_summary() is not None
    bad = bytearray(data)
    bad[summary_start + (len(data) - summary_start) // 2] ^= 0x04  # somewhere in the chunk indexes
    p = tmp_path / "summary.mcap"
    p.write_bytes(bytes(bad))
    with pytest.warns(LogSalvageWarning, match="summary unreadable .*CRC mismatch"):
        log = read_log(p)
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), frames[TOPIC_STABILIZER]["counter"])
    assert [f.severity for f in log.checks.of_kind("salvage")] == ["warning"]  # no data lost
