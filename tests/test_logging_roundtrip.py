"""Round trip LogWriter -> read_log: bit-exact for every field, metadata, errors."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from esu.core.errors import ModeError
from logging_io import (
    SCHEMAS,
    TOPIC_ROBOT,
    TOPIC_STABILIZER,
    TOPIC_TRUTH,
    LogArgumentError,
    LogChannelError,
    LogFileError,
    LogFrameError,
    LogSchemaError,
    LogWriter,
    Mode,
    read_log,
)
from logging_io.synthetic import synthetic_frames

CONFIG = {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": 5_000_000_000, "mode": "stabilizing"}


def _write(path, frames, config=CONFIG, truth=None, block_s=0.5, **kw):
    """Write in time blocks, interleaving the channels as a recorder does."""
    t0 = config["start_time_ns"]
    end = max(int(f["log_time_ns"][-1]) for f in frames.values())
    with LogWriter(path, config, truth=truth, **kw) as w:
        writers = {TOPIC_STABILIZER: w.write_stabilizer, TOPIC_TRUTH: w.write_truth, TOPIC_ROBOT: w.write_robot_state}
        lo = t0
        while lo <= end:
            hi = lo + int(block_s * 1e9)
            for topic, frame in frames.items():
                sel = (frame["log_time_ns"] >= lo) & (frame["log_time_ns"] < hi)
                writers[topic]({c: v[sel] for c, v in frame.items()})
            lo = hi


@pytest.fixture
def frames():
    return synthetic_frames(2.0, np.random.default_rng(1), start_time_ns=CONFIG["start_time_ns"])


def test_round_trip_bit_exact(tmp_path, frames):
    p = tmp_path / "run.mcap"
    truth = {"params": {"zeta": 0.01, "f_hz": np.float64(22.3)}, "plant": {"tau": {"platform": {"f_hz": 22.3}}},
             "std": float("nan")}
    _write(p, frames, truth=truth)
    log = read_log(p)
    assert set(log.topics) == {TOPIC_STABILIZER, TOPIC_ROBOT, TOPIC_TRUTH}
    for topic, frame in frames.items():
        df = log.topics[topic]
        assert list(df.columns) == ["t", "log_time_ns", "stamp_ns", *SCHEMAS[topic].columns]
        for col, values in frame.items():
            got = df[col].to_numpy()
            assert got.dtype == values.dtype or col == "log_time_ns", (topic, col, got.dtype)
            # bit-exact: compare the raw bytes, not approximately
            assert got.astype(values.dtype).tobytes() == values.tobytes(), (topic, col)
        np.testing.assert_array_equal(df["stamp_ns"].to_numpy(), frame["log_time_ns"])
        t_expected = (frame["log_time_ns"] - CONFIG["start_time_ns"]) * 1e-9
        np.testing.assert_array_equal(df["t"].to_numpy(), t_expected)
    assert log.config["fs_hz"] == 5000.0 and log.config["schema_version"] == "1.0"
    assert log.config["mode"] == "stabilizing" and log.start_time_ns == CONFIG["start_time_ns"]
    assert log.truth == {"params": {"zeta": 0.01, "f_hz": 22.3}, "plant": {"tau": {"platform": {"f_hz": 22.3}}},
                         "std": None}
    assert json.loads(log.metadata["esu.truth"]["json"]) == log.truth
    assert log.checks.ok and log.checks.findings == ()
    stats = {c.topic: c for c in log.checks.channels}
    assert stats[TOPIC_STABILIZER].rate_hz == pytest.approx(5000.0, rel=1e-9)
    assert stats[TOPIC_ROBOT].rate_hz == pytest.approx(500.0, rel=1e-9)
    assert log.stabilizer is log.topics[TOPIC_STABILIZER]
    assert log.robot is log.topics[TOPIC_ROBOT] and log.truth_samples is log.topics[TOPIC_TRUTH]


def test_dataframe_input_and_vector_columns(tmp_path, frames):
    p = tmp_path / "df.mcap"
    robot = frames[TOPIC_ROBOT]
    q = np.stack([robot[f"q_{k}"] for k in range(6)], axis=1)
    pose = np.stack([robot[f"tcp_pose_{k}"] for k in range(6)], axis=1)
    stab = pd.DataFrame(frames[TOPIC_STABILIZER])
    stab.insert(0, "t", 0.0)  # ignored
    with LogWriter(p, CONFIG) as w:
        w.write_stabilizer(stab)
        w.write_robot_state({"log_time_ns": robot["log_time_ns"], "controller_time": robot["controller_time"],
                             "q": q, "tcp_pose": pose})
    log = read_log(p)
    np.testing.assert_array_equal(log.robot[[f"q_{k}" for k in range(6)]].to_numpy(), q)
    np.testing.assert_array_equal(log.stabilizer["x_l"].to_numpy(), frames[TOPIC_STABILIZER]["x_l"])
    with pytest.raises(LogChannelError, match="/esu/stabilizer"):
        _ = log.truth_samples


def test_topics_and_time_window(tmp_path, frames):
    p = tmp_path / "w.mcap"
    _write(p, frames)
    log = read_log(p, topics=[TOPIC_STABILIZER], start=0.5, end=1.25)
    assert list(log.topics) == [TOPIC_STABILIZER]
    t = (frames[TOPIC_STABILIZER]["log_time_ns"] - CONFIG["start_time_ns"]) * 1e-9
    keep = (t >= 0.5 - 1e-12) & (t < 1.25 - 1e-12)
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), frames[TOPIC_STABILIZER]["counter"][keep])
    with pytest.raises(LogChannelError, match="the log has"):
        read_log(p, topics=["/nope"])
    with pytest.raises(LogArgumentError, match="start < end"):
        read_log(p, start=2.0, end=1.0)
    with pytest.raises(LogArgumentError, match="expected a number of seconds"):
        read_log(p, start="1s")


def test_time_order_across_channels(tmp_path, frames):
    """Messages are written in log-time order across channels (the log format requires it)."""
    from mcap.reader import make_reader

    p = tmp_path / "o.mcap"
    _write(p, frames)
    with open(p, "rb") as f:
        times = [m.log_time for _s, _c, m in make_reader(f).iter_messages(log_time_order=False)]
    assert np.all(np.diff(times) >= 0)
    n = sum(len(fr["log_time_ns"]) for fr in frames.values())
    assert len(times) == n


def test_bulk_writes_channel_after_channel_are_merged_in_time_order(tmp_path, frames):
    """A simulator hands over whole channels one after the other: the file is still in time order."""
    from mcap.reader import make_reader

    p = tmp_path / "bulk.mcap"
    with LogWriter(p, CONFIG) as w:
        w.write_stabilizer(frames[TOPIC_STABILIZER])
        w.write_robot_state(frames[TOPIC_ROBOT])
        w.write_truth(frames[TOPIC_TRUTH])
    with open(p, "rb") as f:
        times = [m.log_time for _s, _c, m in make_reader(f).iter_messages(log_time_order=False)]
    assert np.all(np.diff(times) >= 0) and len(times) == sum(len(fr["log_time_ns"]) for fr in frames.values())
    log = read_log(p)
    for topic, frame in frames.items():
        np.testing.assert_array_equal(log.topics[topic]["log_time_ns"].to_numpy(), frame["log_time_ns"])


def test_writer_refuses_bad_frames(tmp_path, frames):
    stab = dict(frames[TOPIC_STABILIZER])
    with LogWriter(tmp_path / "bad.mcap", CONFIG) as w:
        with pytest.raises(LogFrameError, match="missing \\['x_l'\\]"):
            w.write_stabilizer({k: v for k, v in stab.items() if k != "x_l"})
        with pytest.raises(LogFrameError, match="unknown \\['x_mm'\\]"):
            w.write_stabilizer({**stab, "x_mm": stab["x_l"]})
        with pytest.raises(LogFrameError, match="int64"):
            w.write_stabilizer({**stab, "log_time_ns": stab["log_time_ns"] * 1.0})
        with pytest.raises(LogFrameError, match="equal-length"):
            w.write_stabilizer({**stab, "x_l": stab["x_l"][:-1]})
        with pytest.raises(LogFrameError, match="unit mode"):
            w.write_stabilizer({**stab, "mode": np.full(len(stab["mode"]), 9, np.uint8)})
        with pytest.raises(ValueError):  # the builtin is inherited
            w.write_stabilizer({k: v for k, v in stab.items() if k != "log_time_ns"})
    with pytest.raises(LogFrameError, match="source"):
        LogWriter(tmp_path / "c.mcap", {"fs_hz": 5000.0}).open()
    assert read_log(tmp_path / "bad.mcap").topics == {}


def test_reader_errors(tmp_path):
    with pytest.raises(LogFileError, match="not found"):
        read_log(tmp_path / "missing.mcap")
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="expected an MCAP file"):
        read_log(tmp_path / "x.csv")
    with pytest.raises(LogSchemaError, match="2.0 is not readable"):
        LogWriter(tmp_path / "v2.mcap", {**CONFIG, "schema_version": "2.0"}).open()
    # a log from a future major version is refused with a clear message
    from mcap.writer import Writer

    p2 = tmp_path / "future.mcap"
    with open(p2, "wb") as f:
        wr = Writer(f)
        wr.start(profile="ros2", library="future")
        wr.add_metadata("esu.config", {"json": json.dumps({"schema_version": "2.0", "fs_hz": 5000.0})})
        wr.finish()
    with pytest.raises(LogSchemaError, match="2.0 is not readable"):
        read_log(p2)


def test_mode_enum():
    assert [m.name for m in Mode] == ["off", "stabilizing", "ident_open", "ident_closed", "blocked"]
    assert Mode.parse("blocked") is Mode.blocked and Mode.parse(2) is Mode.ident_open
    with pytest.raises(ModeError, match="0 off"):  # the one Mode of esu.core; also a ValueError
        Mode.parse("on")
    with pytest.raises(LogFrameError, match="0 off"):
        Mode.parse("on", LogFrameError)


def test_file_is_valid_mcap_with_indexes_and_crcs(tmp_path, frames):
    """mcap's own readers accept the file: CRCs (chunks, data section), statistics, indexes."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, DataEnd, MessageIndex
    from mcap.stream_reader import StreamReader

    p = tmp_path / "v.mcap"
    _write(p, frames, truth={"params": {}})
    with open(p, "rb") as f:
        records = list(StreamReader(f, validate_crcs=True, emit_chunks=True).records)  # raises on a bad CRC
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert all(c.compression == "zstd" and c.uncompressed_crc != 0 for c in chunks)
    assert [r for r in records if isinstance(r, DataEnd)][0].data_section_crc != 0
    assert sum(isinstance(r, MessageIndex) for r in records) >= len(chunks)
    counts = {t: len(fr["log_time_ns"]) for t, fr in frames.items()}
    with open(p, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        topic_of = {c.id: c.topic for c in summary.channels.values()}
        assert {topic_of[k]: v for k, v in summary.statistics.channel_message_counts.items()} == counts
        assert len(summary.chunk_indexes) == summary.statistics.chunk_count == len(chunks)
        assert {m.name for m in summary.metadata_indexes} == {"esu.config", "esu.truth"}
        seen = {}
        for _schema, channel, message in reader.iter_messages():
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            assert message.publish_time == message.log_time
        assert seen == counts
        assert reader.get_header().profile == "ros2"


def test_chunks_are_flushed_about_once_a_second(tmp_path):
    """A crashed writer loses at most about flush_interval_s of data: chunks span <= ~1 s."""
    from mcap.reader import make_reader

    frames = synthetic_frames(5.0, np.random.default_rng(2), truth=False, start_time_ns=CONFIG["start_time_ns"])
    p = tmp_path / "f.mcap"
    _write(p, frames, block_s=0.1)
    with open(p, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    spans = np.array([c.message_end_time - c.message_start_time for c in chunks]) * 1e-9
    assert spans.max() <= 1.0 + 1e-9 and len(chunks) >= 5
    assert max(c.uncompressed_size for c in chunks) <= (1 << 20) + 200


def test_finish_runs_when_the_block_raises_and_empty_logs_read(tmp_path, frames):
    p = tmp_path / "raised.mcap"
    with pytest.raises(RuntimeError, match="controller crashed"):
        with LogWriter(p, CONFIG) as w:
            w.write_stabilizer({c: v[:3000] for c, v in frames[TOPIC_STABILIZER].items()})
            raise RuntimeError("controller crashed")
    log = read_log(p)  # complete file: summary and footer were written, no salvage needed
    assert len(log.stabilizer) == 3000 and log.checks.findings == ()
    empty = tmp_path / "empty.mcap"
    with LogWriter(empty, CONFIG):
        pass
    log = read_log(empty)
    assert log.topics == {} and log.config["fs_hz"] == 5000.0 and log.duration_s == 0.0
