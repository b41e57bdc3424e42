"""Foreign MCAP fixtures for the importer tests, written with mcap-ros2-support and rosbags (not by the toolkit)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

T0_NS = 1_700_000_000_123_456_789
READING_MSG = "float64 value\nfloat64[3] spare\nuint32 count"
SENSOR_MSG = (
    "std_msgs/Header header\nrig_msgs/Reading reading\n" + "=" * 80 + "\nMSG: rig_msgs/Reading\n" + READING_MSG
    + "\n" + "=" * 80 + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
)
F64MA_MSG = (
    "std_msgs/MultiArrayLayout layout\nfloat64[] data\n" + "=" * 80 + "\nMSG: std_msgs/MultiArrayLayout\n"
    "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n" + "=" * 80
    + "\nMSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride"
)
JOINT_STATE_MSG = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n" + "=" * 80
    + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n" + "=" * 80
    + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
)
CURRENTS_IDL = (
    "module rig_msgs {\n  module msg {\n    struct Currents {\n      double i_l;\n      double i_r;\n"
    "      uint8 mode;\n      uint32 counter;\n    };\n  };\n};\n"
)
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def truth(n: int = 500, fs_hz: float = 1000.0, seed: int = 0) -> dict:
    """The values the fixture bag carries (source units: mm for x_l, m for x_r)."""
    rng = np.random.default_rng(seed)
    ns = T0_NS + np.arange(n, dtype=np.int64) * int(round(1e9 / fs_hz))
    return {
        "ns": ns,
        "x_l_mm": rng.normal(0, 0.05, n),
        "x_r_m": rng.normal(0, 5e-5, n),
        "spare": rng.normal(0, 1e-5, (n, 3)),
        "i_l": rng.normal(0, 0.3, n),
        "i_r": rng.normal(0, 0.3, n),
        "counter": np.arange(n, dtype=np.int64) + 7,
        "mode": np.full(n, 2, dtype=np.int64),
        "q": rng.normal(0, 0.5, (n, 6)),
        "tcp": rng.normal(0, 0.3, (n, 6)),
        "stamp_lag_ns": 300_000,
    }


def _header(ns: int) -> dict:
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": "rig"}


def write_bag(path: Path, tr: dict, *, late_topic: bool = False) -> Path:
    """A ROS 2 style MCAP: Float64MultiArray, a custom nested msg with header, JointState (mcap-ros2-support
    writer), a ros2idl channel (rosbags serializer) and a JSON channel, all in one file."""
    from mcap.writer import Writer as McapWriter
    from mcap_ros2.writer import Writer
    from rosbags.typesys import Stores, get_typestore, get_types_from_idl

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_idl(CURRENTS_IDL))
    currents = store.types["rig_msgs/msg/Currents"]
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=32 * 1024)
        left = w.register_msgdef("std_msgs/msg/Float64MultiArray", F64MA_MSG)
        right = w.register_msgdef("rig_msgs/msg/Sensor", SENSOR_MSG)
        joints = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSG)
        raw: McapWriter = w._writer  # the same file: add an IDL and a JSON channel with mcap's own writer
        idl = raw.register_channel("/drive/currents", "cdr", raw.register_schema("rig_msgs/msg/Currents", "ros2idl",
                                                                                 CURRENTS_IDL.encode()))
        js = raw.register_channel("/robot/tcp_json", "json", raw.register_schema("", "", b""))
        for k, ns in enumerate(tr["ns"].tolist()):
            w.write_message("/sensors/left", left, {"layout": {"dim": [], "data_offset": 0},
                                                    "data": [float(tr["x_l_mm"][k]), -1.0]}, ns, ns, k)
            w.write_message("/sensors/right", right, {
                "header": _header(ns - tr["stamp_lag_ns"]),
                "reading": {"value": float(tr["x_r_m"][k]), "spare": [float(v) for v in tr["spare"][k]],
                            "count": k}}, ns, ns + 11, k)
            w.write_message("/joint_states", joints, {
                "header": _header(ns), "name": JOINTS, "position": [float(v) for v in tr["q"][k]],
                "velocity": [], "effort": []}, ns, ns, k)
            msg = currents(i_l=float(tr["i_l"][k]), i_r=float(tr["i_r"][k]), mode=int(tr["mode"][k]),
                           counter=int(tr["counter"][k]))
            raw.add_message(idl, ns, bytes(store.serialize_cdr(msg, "rig_msgs/msg/Currents")), ns, k)
            raw.add_message(js, ns, json.dumps({"pose": tr["tcp"][k].tolist(), "label": "tcp"}).encode(), ns, k)
            if late_topic:
                w.write_message("/sensors/late", left, {"layout": {"dim": [], "data_offset": 0},
                                                        "data": [float(tr["x_l_mm"][k])]}, ns + 400_000, ns, k)
        w.finish()
    return path


SAMPLE_MSG = (
    "std_msgs/Header header\nuint64 counter\nfloat64 x_l\nfloat64 x_r\nfloat64[4] currents\nfloat64[2] excitation\n"
    "float64[2] setpoint\nuint8 mode\n" + "=" * 80 + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
)
#: the mapping that turns :func:`repack_as_ros2_bag`'s bag back into the log schema (all in SI units)
REPACK_MAPPING = {
    "counter": ("/rig/sample.counter", None), "mode": ("/rig/sample.mode", None),
    "x_l": ("/rig/sample.x_l", "m"), "x_r": ("/rig/sample.x_r", "m"),
    "i_des_l": ("/rig/sample.currents[0]", "A"), "i_des_r": ("/rig/sample.currents[1]", "A"),
    "i_meas_l": ("/rig/sample.currents[2]", "A"), "i_meas_r": ("/rig/sample.currents[3]", "A"),
    "exc_l": ("/rig/sample.excitation[0]", "A"), "exc_r": ("/rig/sample.excitation[1]", "A"),
    "tau_d": ("/rig/sample.setpoint[0]", "m"), "phi_d": ("/rig/sample.setpoint[1]", "rad"),
    **{f"q_{k}": (f"/joint_states.position[{JOINTS[k]}]", "rad") for k in range(6)},
    **{f"tcp_pose_{k}": (f"/tcp_pose.data[{k}]", "m" if k < 3 else "rad") for k in range(6)},
}


def repack_as_ros2_bag(log, path: Path) -> Path:
    """A native ESU log re-recorded as a ROS 2 bag would be: a custom per-sample msg with header stamps and
    fixed arrays, the robot as JointState + Float64MultiArray (mcap-ros2-support writer)."""
    from mcap_ros2.writer import Writer

    s, r = log.stabilizer, log.robot
    with open(path, "wb") as fh:
        w = Writer(fh)
        sample = w.register_msgdef("rig_msgs/msg/EsuSample", SAMPLE_MSG)
        f64 = w.register_msgdef("std_msgs/msg/Float64MultiArray", F64MA_MSG)
        joints = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSG)
        cols = {c: s[c].to_numpy().tolist() for c in s.columns}
        for k, ns in enumerate(cols["log_time_ns"]):
            w.write_message("/rig/sample", sample, {
                "header": _header(ns), "counter": cols["counter"][k], "x_l": cols["x_l"][k], "x_r": cols["x_r"][k],
                "currents": [cols[c][k] for c in ("i_des_l", "i_des_r", "i_meas_l", "i_meas_r")],
                "excitation": [cols["exc_l"][k], cols["exc_r"][k]], "setpoint": [cols["tau_d"][k], cols["phi_d"][k]],
                "mode": cols["mode"][k]}, ns, ns, k)
        rc = {c: r[c].to_numpy().tolist() for c in r.columns}
        for k, ns in enumerate(rc["log_time_ns"]):
            w.write_message("/joint_states", joints, {
                "header": _header(ns), "name": JOINTS, "position": [rc[f"q_{j}"][k] for j in range(6)],
                "velocity": [], "effort": []}, ns, ns, k)
            w.write_message("/tcp_pose", f64, {"layout": {"dim": [], "data_offset": 0},
                                               "data": [rc[f"tcp_pose_{j}"][k] for j in range(6)]}, ns, ns, k)
        w.finish()
    return path
