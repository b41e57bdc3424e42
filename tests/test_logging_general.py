"""The general path: files from other writers (no chunks, no indexes, JSON, foreign schemas)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from logging_io import SCHEMAS, TOPIC_STABILIZER, LogSalvageWarning, LogWriter, read_log
from logging_io.frames import frame_to_records
from logging_io.schema import MESSAGE_HEADER_SIZE
from logging_io.synthetic import synthetic_frames


def _foreign_file(path, frames, **writer_kw):
    """Our stabilizer schema plus a JSON and a foreign CDR channel, written by mcap's own Writer."""
    from mcap.writer import Writer

    schema = SCHEMAS[TOPIC_STABILIZER]
    _, recs = frame_to_records(schema, frames[TOPIC_STABILIZER])
    with open(path, "wb") as f:
        w = Writer(f, **writer_kw)
        w.start(profile="ros2", library="someone else")
        sid = w.register_schema(schema.name, "ros2msg", schema.ros2msg.encode())
        cid = w.register_channel(TOPIC_STABILIZER, "cdr", sid)
        jid = w.register_channel("/events", "json", 0)
        oid = w.register_channel("/other", "cdr", w.register_schema("pkg/msg/Other", "ros2msg", b"float32 a"))
        for i, rec in enumerate(recs[:2000]):
            t = int(rec["log_time"])
            w.add_message(cid, t, rec.tobytes()[MESSAGE_HEADER_SIZE:], t, i)
            if i == 1000:  # one message of the wrong size on our channel
                w.add_message(cid, t, rec.tobytes()[MESSAGE_HEADER_SIZE:-1], t, 99999)
            if i % 500 == 0:
                w.add_message(jid, t, json.dumps({"event": "tick", "n": i, "pos": {"x": i * 0.5}}).encode(), t + 1, i)
                w.add_message(oid, t, b"\x00\x01\x00\x00\x00\x00\x80\x3f", t, i)
        w.finish()


@pytest.mark.parametrize("writer_kw", [
    {},  # chunked and fully indexed
    {"use_chunking": False},  # loose messages, no chunks
    {"index_types": __import__("mcap.writer", fromlist=["IndexType"]).IndexType.NONE},  # chunks, no indexes
    {"compression": __import__("mcap.writer", fromlist=["CompressionType"]).CompressionType.LZ4},
    {"compression": __import__("mcap.writer", fromlist=["CompressionType"]).CompressionType.NONE},
], ids=["indexed", "unchunked", "unindexed", "lz4", "uncompressed"])
def test_foreign_writer_files(tmp_path, writer_kw):
    frames = synthetic_frames(0.4, np.random.default_rng(4), truth=False)
    p = tmp_path / "foreign.mcap"
    _foreign_file(p, frames, **writer_kw)
    with pytest.warns(LogSalvageWarning, match="1 messages on '/esu/stabilizer' do not match their schema"):
        log = read_log(p)
    assert log.config == {} and log.truth is None
    assert [f.severity for f in log.checks.of_kind("salvage")] == ["error"]
    stab = log.stabilizer
    for col, values in frames[TOPIC_STABILIZER].items():
        np.testing.assert_array_equal(stab[col].to_numpy(), values)
    np.testing.assert_array_equal(stab["t"].to_numpy(), (values := frames[TOPIC_STABILIZER]["log_time_ns"]) * 1e-9 - values[0] * 1e-9)
    ev = log.topics["/events"]
    assert log.channels["/events"].decoded
    assert ev["event"].tolist() == ["tick"] * 4 and ev["n"].tolist() == [0, 500, 1000, 1500]
    assert ev["pos.x"].tolist() == [0.0, 250.0, 500.0, 750.0]
    assert (ev["publish_time_ns"] - ev["log_time_ns"]).tolist() == [1] * 4
    other = log.topics["/other"]
    assert not log.channels["/other"].decoded
    assert other["data"].tolist() == [b"\x00\x01\x00\x00\x00\x00\x80\x3f"] * 4
    assert other["sequence"].tolist() == [0, 500, 1000, 1500]


def test_linear_and_indexed_paths_agree(tmp_path):
    """A toolkit file read through its indexes and, without its summary, by the linear walk."""
    frames = synthetic_frames(0.6, np.random.default_rng(8))
    p = tmp_path / "a.mcap"
    with LogWriter(p, {"fs_hz": 5000.0, "source": "rig"}, chunk_size=64 * 1024, flush_interval_s=0.1) as w:
        for k in range(6):
            lo, hi = k * 100_000_000, (k + 1) * 100_000_000
            for topic, fr in frames.items():
                sel = (fr["log_time_ns"] >= lo) & (fr["log_time_ns"] < hi)
                {"/esu/stabilizer": w.write_stabilizer, "/esu/truth": w.write_truth,
                 "/robot/state": w.write_robot_state}[topic]({c: v[sel] for c, v in fr.items()})
    full = read_log(p)
    from mcap.reader import make_reader

    with open(p, "rb") as f:
        summary_start = make_reader(f).get_summary().chunk_indexes[-1]
    data = p.read_bytes()
    cut = summary_start.chunk_start_offset + summary_start.chunk_length + summary_start.message_index_length
    q = tmp_path / "b.mcap"
    q.write_bytes(data[:cut])  # everything but DataEnd, summary and footer
    with pytest.warns(UserWarning):
        linear = read_log(q)
    for topic, df in full.topics.items():
        assert df.equals(linear.topics[topic]), topic


def test_channel_of_a_future_schema_version_is_refused(tmp_path):
    from mcap.writer import Writer

    from logging_io import LogSchemaError

    p = tmp_path / "future.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="esu-toolkit 9")
        sid = w.register_schema("esu_msgs/msg/StabilizerSample", "ros2msg", b"float64 new_field\n")
        cid = w.register_channel(TOPIC_STABILIZER, "cdr", sid, {"schema_version": "2.1"})
        w.add_message(cid, 1, b"\x00\x01\x00\x00" + bytes(8), 1, 0)
        w.finish()
    with pytest.raises(LogSchemaError, match="2.1 is not readable by this toolkit"):
        read_log(p)
