"""Hostile and damaged logs (issue 17): each test builds its bad input itself.

Denial of service (a chunk of 255 MiB of zeros, messages outside chunks), silent loss (a
flipped chunk opcode without a summary, index entries pointing elsewhere, log times past
int64), concurrent writers, unchecked records (data-section CRC), damaged metadata JSON, sizes
the file cannot hold.
"""

from __future__ import annotations

import json
import struct
import tracemalloc
import warnings
import zlib

import numpy as np
import pytest

from logging_io import (
    TOPIC_STABILIZER,
    LogDamagedError,
    LogFileError,
    LogSalvageWarning,
    LogWriter,
    read_log,
)
from logging_io.errors import LogArgumentError
from logging_io.frames import frame_to_records
from logging_io.metadata import encode_record
from logging_io.schema import MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING, STABILIZER
from logging_io.synthetic import synthetic_frames

CONFIG = {"fs_hz": 5000.0, "source": "rig", "start_time_ns": 0}
MAGIC = b"\x89MCAP0\r\n"


def _record(rec) -> bytes:
    from mcap.data_stream import RecordBuilder

    b = RecordBuilder()
    rec.write(b)
    return b.end()


def _head_records() -> list[bytes]:
    """Magic, header, the stabilizer's schema and channel and a config record (as a crashed writer leaves them)."""
    from mcap.records import Channel, Header, Metadata, Schema

    return [MAGIC, _record(Header(profile=PROFILE, library="test")),
            _record(Schema(id=1, name=STABILIZER.name, encoding=SCHEMA_ENCODING, data=STABILIZER.ros2msg.encode())),
            _record(Channel(id=1, topic=STABILIZER.topic, message_encoding=MESSAGE_ENCODING, schema_id=1,
                            metadata={"schema_version": "1.0"})),
            _record(Metadata(name="esu.config", metadata=encode_record({**CONFIG, "schema_version": "1.0"})))]


def _closed(records: list[bytes]) -> bytes:
    """The records with DataEnd (no CRC), a footer without summary and the closing magic."""
    from mcap.records import DataEnd, Footer

    return b"".join(records + [_record(DataEnd(data_section_crc=0)),
                               _record(Footer(summary_start=0, summary_offset_start=0, summary_crc=0)), MAGIC])


def _zstd_chunk(payload: bytes, t0: int = 0, t1: int = 0) -> bytes:
    import zstandard
    from mcap.records import Chunk

    comp = zstandard.ZstdCompressor(level=3, write_content_size=True, write_checksum=True).compress(payload)
    return _record(Chunk(message_start_time=t0, message_end_time=t1, uncompressed_size=len(payload),
                         uncompressed_crc=zlib.crc32(payload), compression="zstd", data=comp))


def _read(path, **kw):
    """read_log with the salvage warnings caught: (log, warning texts)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LogSalvageWarning)
        log = read_log(path, **kw)
    return log, [str(w.message) for w in caught if issubclass(w.category, LogSalvageWarning)]


def _stab_records(duration_s: float, seed: int = 3):
    fr = synthetic_frames(duration_s, np.random.default_rng(seed), truth=False)[TOPIC_STABILIZER]
    _, recs = frame_to_records(STABILIZER, fr, channel_id=1, sequence_start=0)
    return fr, recs


# ---------------------------------------------------------------- 1. a chunk of zeros

def test_chunk_of_zero_bytes_is_refused_at_its_first_record(tmp_path):
    """255 MiB of zeros (8 KB of zstd on disk) used to be walked as 28 M empty records (24 s CPU,
    603 MB here); now the first record (opcode 0) is refused, and the chunk is not copied."""
    p = tmp_path / "zeros.mcap"
    p.write_bytes(_closed(_head_records() + [_zstd_chunk(bytes(255 << 20))]))
    assert p.stat().st_size < 16_000
    tracemalloc.start()
    log, warned = _read(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(log.stabilizer) == 0
    assert any("record at +0 (opcode 0x00) cannot be in a chunk" in w for w in warned), warned
    assert peak < 300 * 2**20  # the decompressed chunk once (255 MiB), no copy of it for the walk
    with pytest.raises(LogDamagedError, match="cannot be in a chunk"):
        read_log(p, salvage=False)


def test_chunk_of_tiny_private_records_is_refused_after_the_record_limit(tmp_path):
    """Private records (opcode >= 0x80) are legal in a chunk, but 1.9 M empty ones are not plausible."""
    from logging_io.chunks import MAX_WALK_RECORDS

    n = 2 * MAX_WALK_RECORDS
    p = tmp_path / "private.mcap"
    p.write_bytes(_closed(_head_records() + [_zstd_chunk(struct.pack("<BQ", 0x80, 0) * n)]))
    _, warned = _read(p)
    assert any(f"more than {MAX_WALK_RECORDS} records" in w for w in warned), warned


# ---------------------------------------------------------------- 4. two writers on one path

def test_second_writer_on_the_same_path_is_refused(tmp_path):
    p = tmp_path / "run.mcap"
    fr = synthetic_frames(0.2, np.random.default_rng(1), truth=False)
    with LogWriter(p, CONFIG) as first:
        with pytest.raises(LogFileError, match="being written by another LogWriter"):
            LogWriter(p, CONFIG).open()
        first.write_stabilizer(fr[TOPIC_STABILIZER])
    log = read_log(p, salvage=False)  # the first writer's file is whole
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), fr[TOPIC_STABILIZER]["counter"])
    with LogWriter(p, CONFIG):  # once closed, the path can be written again
        pass


# ---------------------------------------------------------------- 7. sizes, times, indexes, chunk size

def _summary_records(data: bytes):
    """(offset, opcode, length) of the summary section's records."""
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)[0]
    out, pos = [], summary_start
    while pos < len(data) - 8 - 29:
        op, n = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, n))
        pos += 9 + n
    return out


def _unset_summary_crc(bad: bytearray) -> None:
    struct.pack_into("<I", bad, len(bad) - 8 - 4, 0)  # footer summary CRC 0 = not set


def _write_log(p, duration_s: float, seed: int, robot: bool = True):
    """A toolkit log in 64 KiB chunks: (its bytes, its frames)."""
    fr = synthetic_frames(duration_s, np.random.default_rng(seed), truth=False)
    with LogWriter(p, CONFIG, chunk_size=64 * 1024) as w:
        w.write_stabilizer(fr[TOPIC_STABILIZER])
        if robot:
            w.write_robot_state(fr["/robot/state"])
    return p.read_bytes(), fr


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    return _write_log(tmp_path_factory.mktemp("hostile") / "run.mcap", 0.6, 5)


def test_chunk_index_declaring_more_than_the_file_is_refused_before_reading(tmp_path, small_log):
    data, fr = small_log
    bad = bytearray(data)
    pos, _, n = next(r for r in _summary_records(data) if r[1] == 0x08)  # the first chunk index
    struct.pack_into("<Q", bad, pos + 9 + n - 16, 1 << 50)  # its compressed_size: 1 PiB
    _unset_summary_crc(bad)
    p = tmp_path / "huge.mcap"
    p.write_bytes(bytes(bad))
    tracemalloc.start()
    log, warned = _read(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert any("1125899906842624 compressed bytes" in w and "past the end" in w for w in warned), warned
    assert peak < 64 * 2**20
    assert 0 < len(log.stabilizer) < len(fr[TOPIC_STABILIZER]["counter"])  # the first chunk only is lost
    with pytest.raises(LogDamagedError, match="past the end"):
        read_log(p, salvage=False)


@pytest.mark.parametrize("chunked", [True, False], ids=["chunked", "loose"])
def test_log_times_past_int64_are_skipped_and_counted(tmp_path, chunked):
    """A foreign JSON channel and an ESU channel with log times >= 2^63 ns (used to wrap to negative)."""
    from mcap.writer import Writer

    fr, recs = _stab_records(0.01)
    raw, n = recs.tobytes(), recs.dtype.itemsize
    p = tmp_path / "late.mcap"
    late = [2**63, 2**63 + 5, 2**64 - 1]
    with open(p, "wb") as f:
        w = Writer(f, use_chunking=chunked)
        w.start()
        sid = w.register_schema(STABILIZER.name, SCHEMA_ENCODING, STABILIZER.ros2msg.encode())
        cid = w.register_channel(STABILIZER.topic, MESSAGE_ENCODING, sid, {"schema_version": "1.0"})
        jid = w.register_channel("/foreign", "json", 0)
        for i in range(recs.shape[0]):  # the last 10 messages after 2^63 ns
            t = int(recs["log_time"][i]) + (2**63 if i >= 40 else 0)
            w.add_message(cid, t, raw[i * n + 31:(i + 1) * n], t)
        for k, t in enumerate([1000, 2000, *late]):
            w.add_message(jid, t, json.dumps({"k": k}).encode(), t)
        w.finish()
    for kw in ({}, {"use_index": False}):
        log, warned = _read(p, **kw)
        np.testing.assert_array_equal(log.stabilizer["log_time_ns"].to_numpy(), fr["log_time_ns"][:40])
        assert log.topics["/foreign"]["log_time_ns"].tolist() == [1000, 2000]
        assert any("10 messages on '/esu/stabilizer' have log times >= 2^63 ns" in w for w in warned), warned
        assert any("3 messages on '/foreign' have log times >= 2^63 ns" in w for w in warned), warned
        with pytest.raises(LogDamagedError, match="2\\^63"):
            read_log(p, salvage=False, **kw)


def test_index_entry_pointing_at_another_record_is_reported_and_the_chunk_walked(tmp_path, small_log):
    """The entry of the first stabilizer message points at a robot message: nothing may vanish."""
    from mcap.reader import make_reader

    data, fr = small_log
    p = tmp_path / "idx.mcap"
    p.write_bytes(data)
    with open(p, "rb") as f:
        summary = make_reader(f).get_summary()
    stab = next(c.id for c in summary.channels.values() if c.topic == TOPIC_STABILIZER)
    robot = next(c.id for c in summary.channels.values() if c.topic == "/robot/state")
    ci = summary.chunk_indexes[0]
    bad = bytearray(data)
    first_robot = struct.unpack_from("<Q", bad, ci.message_index_offsets[robot] + 9 + 6 + 8)[0]
    struct.pack_into("<Q", bad, ci.message_index_offsets[stab] + 9 + 6 + 8, first_robot)
    p.write_bytes(bytes(bad))
    log, warned = _read(p)
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), fr[TOPIC_STABILIZER]["counter"])
    assert len(log.robot) == len(fr["/robot/state"]["log_time_ns"])
    assert any(f"chunk at byte {ci.chunk_start_offset}: its message index does not match its records" in w
               for w in warned), warned
    # nothing lost: warnings (the index damage, and the data-section CRC that covers message indexes)
    assert [f.severity for f in log.checks.of_kind("salvage")] == ["warning", "warning"]
    assert "data-section CRC mismatch" in log.checks.of_kind("salvage")[1].message


def test_tiny_chunk_size_is_refused():
    from logging_io.writer import MIN_CHUNK_SIZE

    for bad in (1024, MIN_CHUNK_SIZE - 1, True, 65536.0):
        with pytest.raises(LogArgumentError, match="chunk_size: expected an integer >= 65536"):
            LogWriter("never.mcap", CONFIG, chunk_size=bad).open()


# ---------------------------------------------------------------- 2. messages outside chunks

def _loose_log(path, fr, recs, *, with_robot: bool = False):
    """The stabilizer frames written by mcap's own writer without chunks (as other tools may)."""
    from mcap.writer import Writer

    raw, n = recs.tobytes(), recs.dtype.itemsize
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start(profile=PROFILE, library="another tool")
        sid = w.register_schema(STABILIZER.name, SCHEMA_ENCODING, STABILIZER.ros2msg.encode())
        cid = w.register_channel(STABILIZER.topic, MESSAGE_ENCODING, sid, {"schema_version": "1.0"})
        jid = w.register_channel("/note", "json", 0)
        w.add_metadata("esu.config", encode_record({**CONFIG, "schema_version": "1.0"}))
        lt = recs["log_time"]
        for i in range(recs.shape[0]):
            w.add_message(cid, int(lt[i]), raw[i * n + 31:(i + 1) * n], int(lt[i]), sequence=i)
            if i % 1000 == 0:
                w.add_message(jid, int(lt[i]), json.dumps({"i": i}).encode(), int(lt[i]))
        w.finish()


def test_messages_outside_chunks_are_read_vectorised_and_memory_bounded(tmp_path):
    """10 s of 5 kHz loose messages (6.6 MB): before, 150 s of them took 95 s CPU and 2.9 GB RSS
    here (one Python object each); now they are read in pseudo-chunks of at most 4 MiB."""
    from logging_io.pipeline import in_flight
    from logging_io.scan import LOOSE_RUN_BYTES

    fr, recs = _stab_records(10.0)
    p = tmp_path / "loose.mcap"
    _loose_log(p, fr, recs)
    for workers in (1, 2):
        tracemalloc.start()
        log, warned = _read(p, workers=workers)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert warned == []
        stab = log.stabilizer
        for c in ("counter", "x_l", "i_meas_r", "mode", "log_time_ns"):
            np.testing.assert_array_equal(stab[c].to_numpy(), np.asarray(fr[c]), err_msg=c)
        assert log.topics["/note"]["log_time_ns"].tolist() == fr["log_time_ns"][::1000].tolist()
        decoded = sum(a.nbytes for a in (stab[c].to_numpy() for c in stab.columns))
        # the columns and the frame built from them, the scan's read window, the reused read buffer
        # and the run being decoded (+ those read ahead), the index (16 B a message); one Python
        # object per message, as before, took ~3.9 kB a message (2.9 GB for 750 k)
        bound = 2 * decoded + (3 + in_flight(workers)) * LOOSE_RUN_BYTES + 16 * len(stab)
        assert peak < bound, (workers, peak, decoded)


# ---------------------------------------------------------------- 3. a flipped chunk opcode, no summary

@pytest.fixture(scope="module")
def crashed_log(tmp_path_factory):
    """A 1.2 s log cut after its last chunk (what a crashed writer leaves: no summary) and its chunks."""
    from mcap.reader import make_reader

    p = tmp_path_factory.mktemp("crashed") / "run.mcap"
    data, fr = _write_log(p, 1.2, 9, robot=False)
    with open(p, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    end = chunks[-1].chunk_start_offset + chunks[-1].chunk_length + chunks[-1].message_index_length
    return data[:end], fr[TOPIC_STABILIZER], chunks


@pytest.mark.parametrize("flip", [0x10, 0x40, 0x80, 0x08, 0x01, 0x04], ids=lambda b: f"xor{b:#04x}")
def test_flipped_chunk_opcode_without_summary_is_reported(tmp_path, crashed_log, flip):
    """0x06 ^ flip: an unknown, private, summary-only (0x0e), message-index (0x07) or footer (0x02)
    opcode. Before, the chunk vanished with no finding (0x16 here: 0.6 s of data)."""
    data, stab, chunks = crashed_log
    k = len(chunks) // 2
    ci = chunks[k]
    bad = bytearray(data)
    bad[ci.chunk_start_offset] ^= flip
    p = tmp_path / "flip.mcap"
    p.write_bytes(bytes(bad))
    log, warned = _read(p)
    got = log.stabilizer["counter"].to_numpy()
    n_lost = len(stab["counter"]) - len(got)
    assert n_lost > 0
    # what comes back is the file's data minus that chunk, in order, and the loss is named
    steps = np.diff(got.astype(np.int64))
    assert np.isin(got, stab["counter"]).all() and (steps >= 1).all() and (steps > 1).sum() <= 1
    errors = [f for f in log.checks.of_kind("salvage") if f.severity == "error"]
    assert errors, warned
    span = f"{ci.message_start_time * 1e-9:.3f} s"
    assert any(span in f.message or f"byte {ci.chunk_start_offset}" in f.message for f in errors), warned
    with pytest.raises(LogDamagedError):
        read_log(p, salvage=False)


# ---------------------------------------------------------------- 5. the data-section CRC

def _replace_once(data: bytes, old: bytes, new: bytes) -> bytes:
    assert data.count(old) == 1 and len(old) == len(new)
    return data.replace(old, new)


def test_altered_config_value_is_caught_by_the_data_section_crc(tmp_path, small_log):
    """fs_hz 5000.0 -> 5001.0 (one flipped bit, still valid JSON): before, silently read as 5001 Hz."""
    data, fr = small_log
    p = tmp_path / "fs.mcap"
    p.write_bytes(_replace_once(data, b'"fs_hz": 5000.0', b'"fs_hz": 5001.0'))
    log, warned = _read(p)
    assert log.config["fs_hz"] == 5001.0  # what the file says, now flagged
    assert len(log.stabilizer) == len(fr[TOPIC_STABILIZER]["counter"])
    crc = [f for f in log.checks.of_kind("salvage") if "data-section CRC mismatch" in f.message]
    assert len(crc) == 1 and crc[0].severity == "error", warned
    assert "metadata records ['esu.config']" in crc[0].message and "may be altered" in crc[0].message
    with pytest.raises(LogDamagedError, match="data-section CRC mismatch"):
        read_log(p, salvage=False)
    # intact: the CRC is checked and matches (no finding)
    q = tmp_path / "ok.mcap"
    q.write_bytes(data)
    assert read_log(q, salvage=False).checks.of_kind("salvage") == ()


def test_altered_loose_message_is_caught_by_the_data_section_crc(tmp_path):
    """A flipped bit in a message outside chunks, where no chunk CRC applies (mcap's writer with
    data CRCs on, as LogWriter writes them)."""
    from mcap.writer import Writer

    fr, recs = _stab_records(0.1)
    raw, n = recs.tobytes(), recs.dtype.itemsize
    p = tmp_path / "loose.mcap"
    with open(p, "wb") as f:
        w = Writer(f, use_chunking=False, enable_data_crcs=True)
        w.start()
        sid = w.register_schema(STABILIZER.name, SCHEMA_ENCODING, STABILIZER.ros2msg.encode())
        cid = w.register_channel(STABILIZER.topic, MESSAGE_ENCODING, sid, {"schema_version": "1.0"})
        for i in range(recs.shape[0]):
            w.add_message(cid, int(recs["log_time"][i]), raw[i * n + 31:(i + 1) * n], int(recs["log_time"][i]))
        w.finish()
    data = bytearray(p.read_bytes())
    x_l = fr["x_l"][100]
    at = bytes(data).index(np.float64(x_l).tobytes())
    data[at] ^= 0x01  # the last bit of x_l of message 100
    p.write_bytes(bytes(data))
    log, warned = _read(p)
    assert log.stabilizer["x_l"].to_numpy()[100] != x_l  # altered, but no longer silently
    assert any("data-section CRC mismatch" in w and "messages outside chunks" in w for w in warned), warned
    with pytest.raises(LogDamagedError, match="data-section CRC"):
        read_log(p, salvage=False)


# ---------------------------------------------------------------- 6. damaged metadata JSON

@pytest.mark.parametrize("record", ["esu.config", "esu.truth"])
def test_one_bad_byte_in_metadata_json_keeps_the_samples(tmp_path, record):
    fr = synthetic_frames(0.3, np.random.default_rng(2), truth=True)
    p = tmp_path / "meta.mcap"
    with LogWriter(p, {**CONFIG, "start_time_ns": 0}, truth={"params": {"f_hz": 22.0}}) as w:
        w.write_stabilizer(fr[TOPIC_STABILIZER])
    key = b'"fs_hz": 5000.0' if record == "esu.config" else b'"f_hz": 22.0'
    p.write_bytes(_replace_once(p.read_bytes(), key, key.replace(b":", b";")))  # one byte: invalid JSON
    log, warned = _read(p)
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), fr[TOPIC_STABILIZER]["counter"])
    assert log.damaged_metadata == (record,)
    assert record in log.metadata  # the raw text is kept
    if record == "esu.config":
        assert log.config == {} and log.truth == {"params": {"f_hz": 22.0}}
    else:
        assert log.config["fs_hz"] == 5000.0 and log.truth is None
    assert any(f"metadata record '{record}' is damaged" in w for w in warned), warned
    with pytest.raises(LogDamagedError, match=f"'{record}' is damaged"):
        read_log(p, salvage=False)


# ---------------------------------------------------------------- smaller: duplicates, lost samples

def test_duplicated_chunk_is_read_once_and_reported(tmp_path, crashed_log):
    data, stab, chunks = crashed_log
    ci = chunks[2]
    whole = data[ci.chunk_start_offset: ci.chunk_start_offset + ci.chunk_length + ci.message_index_length]
    at = chunks[3].chunk_start_offset
    p = tmp_path / "dup.mcap"
    p.write_bytes(_closed([data[:at], whole, data[at:]]))  # chunk 2 again after itself (no summary: linear read)
    log, warned = _read(p)
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), stab["counter"])
    assert any(f"repeats the chunk at byte {ci.chunk_start_offset}" in w for w in warned), warned
    with pytest.raises(LogDamagedError, match="repeats the chunk"):
        read_log(p, salvage=False)


def test_crashed_writer_warning_names_the_samples_not_only_bytes(tmp_path):
    """SIGKILL of a block writer leaves a file ending after a whole chunk: 0 bytes lost, ~1 s of
    samples gone; the warning says so (and how many samples a second holds)."""
    fr = synthetic_frames(3.0, np.random.default_rng(4), truth=False)[TOPIC_STABILIZER]
    p = tmp_path / "crash.mcap"
    w = LogWriter(p, CONFIG).open()
    for k in range(30):  # 0.1 s blocks, as a recorder
        sel = (fr["log_time_ns"] >= k * 100_000_000) & (fr["log_time_ns"] < (k + 1) * 100_000_000)
        w.write_stabilizer({c: v[sel] for c, v in fr.items()})
    snapshot = tmp_path / "snapshot.mcap"
    snapshot.write_bytes(p.read_bytes())
    w.close()
    log, warned = _read(snapshot)
    assert len(log.stabilizer) < len(fr["counter"])
    msg = next(m for m in warned if "truncated" in m)
    assert " 0 bytes (0.0%)" in msg and "flush_interval_s of log time, 1 s by default, about 5000 samples at 5000 Hz" in msg
    # cut inside a chunk: the cut chunk's span and samples are named
    cut = tmp_path / "cut.mcap"
    data = snapshot.read_bytes()
    cut.write_bytes(data[: len(data) - 20_000])
    _, warned = _read(cut)
    assert any("the cut chunk held t = " in m and "samples at 5000 Hz" in m for m in warned), warned
