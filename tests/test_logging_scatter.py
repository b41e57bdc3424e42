"""The compiled one-pass chunk decode (``SchemaCollector.stage``) against the numpy gather path,
and the writer's zstd level."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
import zstandard

from logging_io import SCHEMAS, TOPIC_STABILIZER, LogArgumentError, LogWriter, read_log
from logging_io.chunks import ChunkDamage, gather_records
from logging_io.collect import SchemaCollector
from logging_io.frames import frame_to_records
from logging_io.synthetic import synthetic_frames

T0 = 7_000_000_000


def _records(topic: str, n_s: float = 0.2, seed: int = 4):
    """Message records of one channel laid out back to back, with NaN/inf/-0.0 in a float field."""
    schema = SCHEMAS[topic]
    frames = synthetic_frames(n_s, np.random.default_rng(seed), start_time_ns=T0)
    frame = dict(frames[topic])
    col = next(c for c in schema.columns if frame[c].dtype == np.float64)
    v = frame[col].copy()
    v[:4] = [np.nan, np.inf, -0.0, -np.inf]
    v[4] = np.frombuffer(np.uint64(0x7FF8_0000_DEAD_BEEF).tobytes(), np.float64)[0]  # a NaN payload
    frame[col] = v
    _, recs = frame_to_records(schema, frame, channel_id=3)
    return schema, recs


def _both(schema, buf, offsets, lo=0, hi=2**64):
    """Frames from the compiled path and from gather_records + add (the reference)."""
    fast = SchemaCollector(schema, offsets.shape[0], T0)
    k = fast.stage(buf, offsets, 3, lo, hi)
    assert k is not None
    fast.commit(k)
    ref = SchemaCollector(schema, offsets.shape[0], T0)
    recs = gather_records(buf, offsets, schema, 3)
    t = recs["log_time"]
    ref.add(recs[(t >= lo) & (t < hi)])
    return fast.frame(T0), ref.frame(T0)


@pytest.mark.parametrize("topic", list(SCHEMAS))
def test_stage_is_bit_exact_with_the_gather_path(topic):
    schema, recs = _records(topic)
    buf = np.frombuffer(recs.tobytes(), np.uint8)
    offsets = np.arange(recs.shape[0], dtype=np.uint64) * np.uint64(recs.dtype.itemsize)
    got, ref = _both(schema, buf, offsets)
    assert list(got.columns) == list(ref.columns) and len(got) == recs.shape[0]
    for c in ref.columns:
        assert got[c].dtype == ref[c].dtype, c
        assert got[c].to_numpy().tobytes() == ref[c].to_numpy().tobytes(), c  # raw bits, NaN payloads too
    # and against the values written: t = (log_time - t0) 1e-9, stamp = sec 1e9 + nanosec
    np.testing.assert_array_equal(got["t"].to_numpy(), (recs["log_time"].astype(np.int64) - T0) * 1e-9)
    np.testing.assert_array_equal(got["stamp_ns"].to_numpy(), recs["sec"].astype(np.int64) * 10**9 + recs["nanosec"])


def test_stage_window_gaps_and_unsorted_offsets():
    schema, recs = _records(TOPIC_STABILIZER)
    size = recs.dtype.itemsize
    # records with foreign bytes between them, and the index listing them out of order
    gap = 40
    buf = np.zeros(recs.shape[0] * (size + gap), np.uint8)
    offsets = np.arange(recs.shape[0], dtype=np.uint64) * np.uint64(size + gap)
    for i, o in enumerate(offsets):
        buf[int(o):int(o) + size] = np.frombuffer(recs[i:i + 1].tobytes(), np.uint8)
    shuffled = np.random.default_rng(0).permutation(offsets)
    lt = recs["log_time"].astype(np.int64)
    lo, hi = int(lt[100]), int(lt[300])
    got, ref = _both(schema, buf, shuffled, lo, hi)
    assert len(got) == 200 and got["log_time_ns"].iloc[0] == lo  # lo <= log_time < hi, in file order
    for c in ref.columns:
        assert got[c].to_numpy().tobytes() == ref[c].to_numpy().tobytes(), c
    for lo, hi in ((-5, 0), (hi, lo), (2**64, 2**65), (-(2**70), 2**70)):  # empty, reversed, beyond uint64, all
        got, ref = _both(schema, buf, shuffled, lo, hi)
        assert len(got) == len(ref) == (recs.shape[0] if hi > 2**64 and lo < 0 else 0)


def test_stage_refuses_what_gather_refuses():
    schema, recs = _records(TOPIC_STABILIZER)
    size = recs.dtype.itemsize
    buf = np.frombuffer(recs.tobytes(), np.uint8).copy()
    offsets = np.arange(recs.shape[0], dtype=np.uint64) * np.uint64(size)
    col = SchemaCollector(schema, recs.shape[0], T0)
    with pytest.raises(ChunkDamage, match="past the end"):
        col.stage(buf, np.r_[offsets[:-1], offsets[-1] + np.uint64(1)], 3, 0, 2**64)
    for overlapping in (np.r_[offsets[:5], offsets[4:10]], np.r_[offsets[:5], offsets[5:10] - np.uint64(1)]):
        with pytest.raises(ChunkDamage, match="overlapping or repeated"):
            col.stage(buf, overlapping, 3, 0, 2**64)
        with pytest.raises(ChunkDamage, match="overlapping or repeated"):
            gather_records(buf, overlapping, schema, 3)
    with pytest.raises(ChunkDamage, match="message 0 of channel 9 is not"):
        col.stage(buf, offsets, 9, 0, 2**64)  # wrong channel id
    for at, what in ((0, "opcode"), (1, "length"), (31, "CDR header")):
        bad = buf.copy()
        bad[7 * size + at] ^= 0x01
        with pytest.raises(ChunkDamage, match=r"message 7 of channel 3 is not .*\(opcode \d+, length \d+\)"):
            col.stage(bad, offsets, 3, 0, 2**64)
        with pytest.raises(ChunkDamage, match="message 7 of channel 3 is not"):
            gather_records(bad, offsets, schema, 3)
    assert col.n == 0  # nothing was counted
    assert col.stage(buf, offsets, 3, 0, 2**64) == recs.shape[0]
    assert SchemaCollector(schema, 10, T0).stage(buf, offsets, 3, 0, 2**64) is None  # over capacity
    assert SchemaCollector(schema, recs.shape[0]).stage(buf, offsets, 3, 0, 2**64) is None  # no t0


def test_writer_zstd_level(tmp_path):
    frames = synthetic_frames(2.0, np.random.default_rng(2), start_time_ns=T0)
    cfg = {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": T0}
    logs = {}
    for level in (3, -3, None):
        p = tmp_path / f"l{level}.mcap"
        with LogWriter(p, cfg, **({} if level is None else {"zstd_level": level})) as w:
            w.write_stabilizer(frames[TOPIC_STABILIZER])
        logs[level] = read_log(p)
        with open(p, "rb") as f:  # each chunk is a zstd frame of that level's making, checksummed
            from mcap.reader import make_reader

            ci = make_reader(f).get_summary().chunk_indexes[0]
            f.seek(ci.chunk_start_offset + ci.chunk_length - ci.compressed_size)
            assert zstandard.get_frame_parameters(f.read(ci.compressed_size)).has_checksum
    for c, v in frames[TOPIC_STABILIZER].items():
        for level in (3, -3, None):
            assert logs[level].stabilizer[c].to_numpy().tobytes() == v.tobytes(), (level, c)
    for bad in (23, -101, 2.0, True, "3"):
        with pytest.raises(LogArgumentError, match="zstd_level"):
            LogWriter(tmp_path / "x.mcap", cfg, zstd_level=bad).open()


def _read_both_ways(path, monkeypatch, **kw):
    """read_log with the compiled paths forced on and off (the threshold at 0 and out of reach)."""
    import warnings

    import logging_io.checks
    import logging_io.reader

    out = []
    for threshold in (0, 2**62):
        monkeypatch.setattr(logging_io.reader, "COMPILED_MIN_ROWS", threshold)
        monkeypatch.setattr(logging_io.checks, "COMPILED_MIN_ROWS", threshold)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                out.append(read_log(path, **kw))
            except Exception as exc:  # noqa: BLE001 - both ways must fail alike
                out.append(f"{type(exc).__name__}: {exc}")
    return out


def _assert_same(a, b):
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    assert list(a.topics) == list(b.topics)
    for topic in a.topics:
        x, y = a.topics[topic], b.topics[topic]
        assert list(x.columns) == list(y.columns) and len(x) == len(y), topic
        for c in x.columns:
            if x[c].dtype != object:
                assert x[c].to_numpy().tobytes() == y[c].to_numpy().tobytes(), (topic, c)
    assert a.checks == b.checks


@pytest.fixture(scope="module")
def three_channel_log(tmp_path_factory):
    """2 s, all three channels interleaved in 0.25 s blocks, 64 KiB chunks; path and chunk layout."""
    from mcap.reader import make_reader

    path = tmp_path_factory.mktemp("scatter") / "run.mcap"
    frames = synthetic_frames(2.0, np.random.default_rng(8), start_time_ns=T0)
    with LogWriter(path, {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": T0}, chunk_size=64 * 1024) as w:
        for k in range(8):
            lo, hi = T0 + k * 250_000_000, T0 + (k + 1) * 250_000_000
            for topic, write in ((TOPIC_STABILIZER, w.write_stabilizer), ("/esu/truth", w.write_truth),
                                 ("/robot/state", w.write_robot_state)):
                fr = frames[topic]
                sel = (fr["log_time_ns"] >= lo) & (fr["log_time_ns"] < hi)
                write({c: v[sel] for c, v in fr.items()})
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    return path, chunks


@pytest.mark.parametrize("kw", [{}, {"start": 0.3, "end": 1.7}, {"topics": ["/robot/state"]}, {"use_index": False}],
                         ids=["all", "window", "topic", "linear"])
def test_compiled_and_numpy_paths_agree(three_channel_log, monkeypatch, kw):
    path, _ = three_channel_log
    a, b = _read_both_ways(path, monkeypatch, **kw)
    _assert_same(a, b)
    assert a.checks.ok and all(len(df) > 0 for df in a.topics.values())


def test_compiled_and_numpy_paths_agree_on_damage(three_channel_log, tmp_path, monkeypatch):
    path, chunks = three_channel_log
    data = path.read_bytes()
    rng = np.random.default_rng(11)
    cases = {}
    ci = chunks[3]
    # a flipped byte inside one chunk's compressed records
    bad = bytearray(data)
    bad[ci.chunk_start_offset + ci.chunk_length - ci.compressed_size // 2] ^= 0x20
    cases["chunk"] = bad
    # a message index entry pointing one record too far: the records themselves are intact
    bad = bytearray(data)
    off = min(ci.message_index_offsets.values()) + 9 + 6 + 8  # first entry's offset field
    (o,) = struct.unpack_from("<Q", bad, off)
    struct.pack_into("<Q", bad, off, o + 132)
    cases["index"] = bad
    cases["cut"] = data[: chunks[-2].chunk_start_offset + 100]
    for k in range(12):
        bad = bytearray(data)
        bad[int(rng.integers(0, len(data)))] ^= 1 << int(rng.integers(0, 8))
        cases[f"flip{k}"] = bad
    for name, blob in cases.items():
        p = tmp_path / f"{name}.mcap"
        p.write_bytes(bytes(blob))
        a, b = _read_both_ways(p, monkeypatch)
        _assert_same(a, b)


def _read_with_workers(path, workers, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return read_log(path, workers=workers, **kw)
        except Exception as exc:  # noqa: BLE001 - both ways must fail alike
            return f"{type(exc).__name__}: {exc}"


@pytest.mark.parametrize("kw", [{}, {"start": 0.3, "end": 1.7}, {"topics": ["/robot/state"]}, {"use_index": False},
                                {"salvage": False}], ids=["all", "window", "topic", "linear", "no-salvage"])
def test_threaded_chunk_pipeline_is_bit_identical_to_one_thread(three_channel_log, tmp_path, kw):
    """read_log(workers=1) does everything in the calling thread; workers=2 and 4 decompress
    ahead in threads: same frames (every byte), same checks, same errors, damaged files too."""
    path, chunks = three_channel_log
    assert len(chunks) >= 8  # enough chunks for the threads to start
    data = path.read_bytes()
    ci = chunks[len(chunks) // 2]
    bad = bytearray(data)
    bad[ci.chunk_start_offset + ci.chunk_length - ci.compressed_size // 2] ^= 0x20  # one damaged chunk
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(bad))
    for p in (path, damaged):
        one = _read_with_workers(p, 1, **kw)
        for workers in (2, 4):
            _assert_same(one, _read_with_workers(p, workers, **kw))
