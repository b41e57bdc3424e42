"""Foreign MCAP / ROS 2 bag import: fixtures written by mcap-ros2-support and rosbags, values compared exactly."""

from __future__ import annotations

import numpy as np
import pytest

from esu.errors import EsuError
from logging_io import read_log
from logging_io.importers import (
    ImportOptions,
    MappingError,
    MissingChannelError,
    NonNumericDataError,
    TimeOrderError,
    convert,
    import_file,
    list_signals,
)

from foreign_bags import JOINTS, truth, write_bag

pytest.importorskip("mcap_ros2")

STAB = {"x_l": "/sensors/left.data[0]:mm", "x_r": "/sensors/right.reading.value:m",
        "counter": "/drive/currents.counter:", "mode": "/drive/currents.mode:",
        "i_des_l": "/drive/currents.i_l:A", "i_meas_r": "/drive/currents.i_r:A"}
ROBOT = {**{f"q_{k}": f"/joint_states.position[{JOINTS[k]}]:rad" for k in range(6)},
         **{f"tcp_pose_{k}": f"/robot/tcp_json.pose[{k}]:{'m' if k < 3 else 'rad'}" for k in range(6)}}


def _mapping(spec: dict) -> dict:
    out = {}
    for fld, s in spec.items():
        col, _, unit = s.rpartition(":")
        out[fld] = {"column": col, "unit": unit or None}
    return out


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    tr = truth()
    return write_bag(tmp_path_factory.mktemp("bag") / "bag.mcap", tr, late_topic=True), tr


def test_convert_gives_the_mapped_values_exactly(bag, tmp_path):
    path, tr = bag
    out = tmp_path / "ident.mcap"
    convert(path, out, mapping=_mapping({**STAB, **ROBOT}))
    log = read_log(out, salvage=False)
    s, r = log.stabilizer, log.robot
    np.testing.assert_array_equal(s["log_time_ns"].to_numpy(), tr["ns"])  # log_time kept to the ns
    np.testing.assert_array_equal(s["x_l"].to_numpy(), 0.001 * tr["x_l_mm"])  # mm -> m, as the CSV importer does
    np.testing.assert_array_equal(s["x_r"].to_numpy(), tr["x_r_m"])  # nested custom msg field
    np.testing.assert_array_equal(s["i_des_l"].to_numpy(), tr["i_l"])  # ros2idl channel
    np.testing.assert_array_equal(s["i_meas_r"].to_numpy(), tr["i_r"])
    np.testing.assert_array_equal(s["counter"].to_numpy(), tr["counter"])
    np.testing.assert_array_equal(s["mode"].to_numpy(), tr["mode"])
    np.testing.assert_array_equal(r["log_time_ns"].to_numpy(), tr["ns"])
    for k in range(6):
        np.testing.assert_array_equal(r[f"q_{k}"].to_numpy(), tr["q"][:, k])  # JointState by joint name
        np.testing.assert_array_equal(r[f"tcp_pose_{k}"].to_numpy(), tr["tcp"][:, k])  # JSON channel
    rec = log.config["import"]
    assert rec["format"] == "mcap" and log.config["start_time_ns"] == int(tr["ns"][0])
    assert rec["info"]["timestamp"] == "log_time"
    assert [a["method"] for a in rec["info"]["alignment"]] == ["exact", "exact"]
    assert rec["info"]["alignment"][0]["reference"] == "/sensors/left"
    assert {c["source"]: c["factor"] for c in rec["unit_conversions"]}["/sensors/left.data[0]"] == 0.001
    assert "i_des_r" in {f["field"] for f in rec["filled"]}


def test_header_stamps_as_time(bag):
    path, tr = bag
    imp = import_file(path, mapping=_mapping({"x_l": "/sensors/right.reading.spare[0]:m",
                                              "x_r": "/sensors/right.reading.value:m"}),
                      options=ImportOptions(mode="stabilizing"), timestamp="header")
    np.testing.assert_array_equal(imp.stabilizer["log_time_ns"].to_numpy(), tr["ns"] - tr["stamp_lag_ns"])
    np.testing.assert_array_equal(imp.stabilizer["x_l"].to_numpy(), tr["spare"][:, 0])
    imp = import_file(path, mapping=_mapping({"x_l": "/sensors/right.reading.spare[0]:m",
                                              "x_r": "/sensors/right.reading.value:m"}),
                      options=ImportOptions(mode="stabilizing"), timestamp="publish_time")
    np.testing.assert_array_equal(imp.stabilizer["log_time_ns"].to_numpy(), tr["ns"] + 11)
    with pytest.raises(MissingChannelError, match=r"--timestamp header needs header.stamp.*no field 'header'"):
        import_file(path, mapping=_mapping({"x_l": "/sensors/left.data[0]:mm", "x_r": "/sensors/left.data[1]:mm"}),
                    options=ImportOptions(mode="stabilizing"), timestamp="header")


def test_topics_with_other_stamps_are_aligned_as_asked(bag):
    """/sensors/late carries x_l 0.4 ms after /sensors/left's stamps: exact refuses, nearest/linear resample."""
    path, tr = bag
    m = _mapping({"x_l": "/sensors/left.data[0]:mm", "x_r": "/sensors/late.data[0]:mm"})
    opts = ImportOptions(mode="stabilizing")
    with pytest.raises(TimeOrderError, match="different time stamps.*--align nearest or --align linear"):
        import_file(path, mapping=m, options=opts)
    near = import_file(path, mapping=m, options=opts, align="nearest")
    # reference stamps ns[k], k >= 1 (inside the late topic's span); the late stamps around ns[k] are
    # ns[k] - 0.6 ms (sample k-1) and ns[k] + 0.4 ms (sample k): the nearest is sample k
    np.testing.assert_array_equal(near.stabilizer["log_time_ns"].to_numpy(), tr["ns"][1:])
    np.testing.assert_array_equal(near.stabilizer["x_r"].to_numpy(), 0.001 * tr["x_l_mm"][1:])
    lin = import_file(path, mapping=m, options=opts, align="linear")
    # x(t) between late samples k-1 (t - 0.6 ms) and k (t + 0.4 ms): x_{k-1} + 0.6 (x_k - x_{k-1})
    a, b = tr["x_l_mm"][:-1], tr["x_l_mm"][1:]
    np.testing.assert_allclose(lin.stabilizer["x_r"].to_numpy(), 0.001 * (a + 0.6 * (b - a)), rtol=0, atol=1e-15)
    rec = lin.record.info["alignment"][0]
    assert rec["method"] == "linear" and rec["cut_samples"] == 1 and rec["max_offset_s"] == pytest.approx(4e-4)


def test_list_shows_topics_types_and_fields(bag, capsys):
    from esu.cli.main import main

    path, _ = bag
    listing = list_signals(path)
    topics = {t["topic"]: t for t in listing["info"]["topics"]}
    assert topics["/joint_states"]["type"] == "sensor_msgs/msg/JointState" and topics["/joint_states"]["messages"] == 500
    assert topics["/drive/currents"]["schema_encoding"] == "ros2idl"
    assert topics["/robot/tcp_json"]["message_encoding"] == "json"
    paths = {f["path"]: f["type"] for f in topics["/sensors/right"]["fields"]}
    assert {"header.stamp.sec", "reading.value", "reading.spare[2]", "reading.count"} <= set(paths)
    assert paths["header.frame_id"] == "string"
    assert main(["convert", "--list", str(path)]) == 0
    out = capsys.readouterr().out
    assert "/joint_states [sensor_msgs/msg/JointState, cdr, 500 messages]" in out and "position[5]" in out


@pytest.mark.parametrize("spec, error, message", [
    ({"x_l": "/sensors/nowhere.data[0]:mm"}, MissingChannelError, r"names no topic of the file.*'/sensors/left'"),
    ({"x_l": "/sensors/left.values[0]:mm"}, MissingChannelError, r"no field 'values'.*fields \['layout', 'data'\]"),
    ({"x_l": "/sensors/left.data[5]:mm"}, MissingChannelError, r"index \[5\] is out of range.*2 elements"),
    ({"x_l": "/joint_states.name[0]:m"}, NonNumericDataError, r"a string \('shoulder_pan_joint'\); expected a number"),
    ({"x_l": "/sensors/left.data:mm"}, NonNumericDataError, r"an array of 2 float64; expected a number"),
    ({"x_l": "/sensors/right.reading:m"}, NonNumericDataError, r"a message with fields \['value', 'spare', 'count'\]"),
    ({"x_l": "/robot/tcp_json.label:m"}, NonNumericDataError, r"a string \('tcp'\)"),
    ({"x_l": "/joint_states.position[knee]:rad"}, MissingChannelError, r"no entry named 'knee'.*'elbow_joint'"),
    ({"x_l": "/sensors/left.data[0:mm"}, MappingError, r"malformed"),
    ({"t": "/sensors/left.data[1]:s"}, MappingError, r"--timestamp"),
])
def test_bad_mappings_say_what_was_expected_and_found(bag, spec, error, message):
    path, _ = bag
    with pytest.raises(error, match=message) as exc:
        import_file(path, mapping=_mapping({"x_r": "/sensors/right.reading.value:m", **spec}),
                    options=ImportOptions(mode="stabilizing"))
    assert isinstance(exc.value, EsuError) and isinstance(exc.value, ValueError)


#: the run config an import writes (what a native log says beyond it, e.g. the excitation design, the
#: bag cannot carry); the native log is identified with the same, so the two runs see the same information
_IMPORT_CONFIG_KEYS = ("schema_version", "fs_hz", "d_m", "actuator_arm_m", "force_constant_n_per_a", "mode",
                       "start_time_ns")


def test_a_converted_ros2_bag_identifies_like_the_native_log(tmp_path, capsys):
    """A shipped identification run re-recorded as a ROS 2 bag -> esu convert -> esu identify gives the
    model of the native run (same samples, same configuration information), to the last digit."""
    import json

    from datasets import path as dataset_path
    from esu.cli.main import main
    from foreign_bags import REPACK_MAPPING, repack_as_ros2_bag
    from logging_io import LogWriter

    native = read_log(dataset_path("ident_open_pose_a"))
    bag = repack_as_ros2_bag(native, tmp_path / "ident_bag.mcap")
    (tmp_path / "map.json").write_text(json.dumps({f: {"column": c, "unit": u} for f, (c, u) in REPACK_MAPPING.items()}))
    out = tmp_path / "ident.mcap"
    assert main(["convert", str(bag), str(out), "--mapping", str(tmp_path / "map.json"),
                 "--fs-hz", "5000"]) == 0
    conv = read_log(out, salvage=False)
    for ch in ("stabilizer", "robot"):
        a, b = getattr(native, ch), getattr(conv, ch)
        for col in a.columns.drop(["t"] + (["controller_time"] if ch == "robot" else [])):
            np.testing.assert_array_equal(b[col].to_numpy(), a[col].to_numpy(), err_msg=f"{ch}.{col}")
    plain = tmp_path / "native_plain.mcap"
    with LogWriter(plain, {k: native.config[k] for k in _IMPORT_CONFIG_KEYS} | {"source": "rig"}) as w:
        w.write_stabilizer(native.stabilizer)
        w.write_robot_state(native.robot)
    capsys.readouterr()
    models = []
    for log in (out, plain):
        assert main(["identify", str(log), "--json"]) == 0
        result = json.loads(capsys.readouterr().out)
        models.append({dof: result[dof] for dof in ("tau", "phi")})
    assert models[0] == models[1]
    truth_f = native.truth["plant"]["tau"]["platform"]["f_hz"]
    tau = models[0]["tau"]["platform"]
    assert abs(tau["f_hz"] - truth_f) < 5 * tau["f_hz_std"] + 0.005 * truth_f


def test_ros1_channels_convert_exactly(tmp_path):
    """An MCAP file with ROS 1 channels (ros1msg schema, ros1 encoding; rosbags serializes them)."""
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    js_t, h_t, t_t = (store.types[n] for n in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                               "builtin_interfaces/msg/Time"))
    rng = np.random.default_rng(1)
    x = rng.normal(0, 1e-5, (200, 2))
    ns = 1_600_000_000_000_000_000 + np.arange(200, dtype=np.int64) * 200_000
    path = tmp_path / "ros1.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros1", library="test")
        sid = w.register_schema("sensor_msgs/JointState", "ros1msg",
                                store.generate_msgdef("sensor_msgs/msg/JointState")[0].encode())
        cid = w.register_channel("/sensors", "ros1", sid)
        for k in range(200):
            t = int(ns[k])
            msg = js_t(header=h_t(seq=k, stamp=t_t(sec=t // 10**9, nanosec=t % 10**9), frame_id="rig"),
                       name=["left", "right"], position=x[k], velocity=np.zeros(0), effort=np.zeros(0))
            w.add_message(cid, t + 5000, bytes(store.serialize_ros1(msg, "sensor_msgs/msg/JointState")), t + 5000, k)
        w.finish()
    imp = import_file(path, mapping=_mapping({"x_l": "/sensors.position[left]:m", "x_r": "/sensors.position[1]:m"}),
                      options=ImportOptions(mode="blocked"), timestamp="header")
    np.testing.assert_array_equal(imp.stabilizer["log_time_ns"].to_numpy(), ns)
    np.testing.assert_array_equal(imp.stabilizer[["x_l", "x_r"]].to_numpy(), x)
