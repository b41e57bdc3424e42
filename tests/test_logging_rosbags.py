"""An independent reader (rosbags) opens a toolkit log and decodes identical values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from logging_io import SCHEMAS, TOPIC_ROBOT, TOPIC_STABILIZER, TOPIC_TRUTH, LogWriter, read_log
from logging_io.synthetic import synthetic_frames

rosbags = pytest.importorskip("rosbags", reason="rosbags (test extra) is the independent MCAP/CDR reader")


def test_rosbags_reads_toolkit_log(tmp_path):
    from rosbags.highlevel import AnyReader

    frames = synthetic_frames(0.2, np.random.default_rng(5), start_time_ns=123_456_789)
    p = tmp_path / "rb.mcap"
    with LogWriter(p, {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": 123_456_789}) as w:
        w.write_stabilizer(frames[TOPIC_STABILIZER])
        w.write_truth(frames[TOPIC_TRUTH])
        w.write_robot_state(frames[TOPIC_ROBOT])
    ours = read_log(p)
    with AnyReader([Path(p)]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {t: s.name for t, s in SCHEMAS.items()}
        got: dict[str, dict[str, list]] = {t: {} for t in SCHEMAS}
        for conn, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            cols = got[conn.topic]
            cols.setdefault("log_time_ns", []).append(timestamp)
            cols.setdefault("stamp_ns", []).append(msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec)
            for f in SCHEMAS[conn.topic].fields:
                v = getattr(msg, f.name)
                if f.count == 1:
                    cols.setdefault(f.name, []).append(v)
                else:
                    for k, c in enumerate(f.columns):
                        cols.setdefault(c, []).append(v[k])
    for topic, cols in got.items():
        df = ours.topics[topic]
        assert len(cols["log_time_ns"]) == len(df) == len(frames[topic]["log_time_ns"])
        for c, values in cols.items():
            a = np.asarray(values)
            b = df[c].to_numpy()
            assert np.array_equal(a.astype(b.dtype), b), (topic, c)  # identical, not approximately
            if c in frames[topic]:
                assert np.array_equal(b, frames[topic][c]), (topic, c)


def test_cdr_bytes_match_rosbags_serializer():
    """Our vectorised CDR layout equals rosbags' serializer byte for byte."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from logging_io.frames import frame_to_records
    from logging_io.schema import MESSAGE_HEADER_SIZE

    store = get_typestore(Stores.ROS2_HUMBLE)
    for schema in SCHEMAS.values():
        store.register(get_types_from_msg(schema.ros2msg.split("=" * 80)[0], schema.name))
    frames = synthetic_frames(0.01, np.random.default_rng(9), start_time_ns=3_000_000_001)
    Time = store.types["builtin_interfaces/msg/Time"]
    for topic, schema in SCHEMAS.items():
        frame = frames[topic]
        _, recs = frame_to_records(schema, frame)
        Msg = store.types[schema.name]
        for i in range(len(frame["log_time_ns"])):
            ns = int(frame["log_time_ns"][i])
            kw = {"stamp": Time(sec=ns // 10**9, nanosec=ns % 10**9)}
            for f in schema.fields:
                if f.count == 1:
                    kw[f.name] = frame[f.name][i]
                else:
                    kw[f.name] = np.array([frame[c][i] for c in f.columns])
            ref = bytes(store.serialize_cdr(Msg(**kw), schema.name))
            assert recs[i : i + 1].tobytes()[MESSAGE_HEADER_SIZE:] == ref, (topic, i)
