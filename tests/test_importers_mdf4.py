"""ASAM MDF4 files written by asammdf: per-group time bases, units, header start time."""

from __future__ import annotations

import numpy as np
import pytest

from logging_io.importers import ImportOptions, detect_format, import_file, read_mdf4
from test_importers_helpers import MDF_START_NS, robot_truth, stabilizer_truth, write_mdf4

RTOL = 1e-12


def test_two_groups_converted_with_their_relative_timing(tmp_path):
    s = stabilizer_truth(n=150)
    r = robot_truth(n=12)
    path = write_mdf4(tmp_path / "run.mf4", s, r, robot_offset_s=0.01)
    assert detect_format(path) == "mdf4"
    log = import_file(path)
    st, rb = log.stabilizer, log.robot
    for name in ("x_l", "x_r", "i_meas_l", "i_meas_r"):
        np.testing.assert_allclose(st[name].to_numpy(), s[name], rtol=RTOL, atol=0)
    np.testing.assert_array_equal(st["counter"].to_numpy(), s["counter"].astype(np.uint64))
    assert (st["mode"] == 2).all() and log.config["mode"] == "ident_open"
    # desired currents are copies of the measured ones (the file has only those)
    np.testing.assert_array_equal(st["i_des_l"].to_numpy(), st["i_meas_l"].to_numpy())
    for k in range(6):
        np.testing.assert_allclose(rb[f"q_{k}"].to_numpy(), r[f"q_{k}"], rtol=RTOL)
        np.testing.assert_allclose(rb[f"tcp_pose_{k}"].to_numpy(), r[f"tcp_pose_{k}"], rtol=RTOL)
    # absolute start from the MDF header; the robot group starts 10 ms later
    assert log.config["start_time_ns"] == MDF_START_NS
    np.testing.assert_array_equal(st["log_time_ns"].to_numpy(), MDF_START_NS + np.rint(s["t"] * 1e9).astype(np.int64))
    expected_robot = MDF_START_NS + np.rint((0.01 + np.arange(12) / 500.0) * 1e9).astype(np.int64)
    np.testing.assert_array_equal(rb["log_time_ns"].to_numpy(), expected_robot)
    np.testing.assert_allclose(rb["t"].to_numpy(), 0.01 + np.arange(12) / 500.0, atol=1e-9)
    assert [g["comment"] for g in log.record.info["groups"]] == ["stabilizer", "robot"]


def test_start_time_option_overrides_the_header(tmp_path):
    s = stabilizer_truth(n=20)
    log = import_file(write_mdf4(tmp_path / "a.mf4", s, None), options=ImportOptions(start_time_ns=42))
    assert log.stabilizer["log_time_ns"].iloc[0] == 42 and log.config["start_time_ns"] == 42


def test_duplicate_channel_names_are_keyed_by_group(tmp_path):
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    t = np.arange(10) / 5000.0
    mdf.append([Signal(np.ones(10), t, name="x_l", unit="mm"), Signal(np.ones(10), t, name="x_r", unit="mm")])
    mdf.append([Signal(np.full(10, 2.0), t, name="x_l", unit="mm"), Signal(np.full(10, 3.0), t, name="x_r", unit="um")])
    path = tmp_path / "dup.mf4"
    mdf.save(str(path), overwrite=True)
    mdf.close()
    table = read_mdf4(path)
    assert {"x_l@0", "x_l@1", "x_r@0", "x_r@1"} <= set(table.signals)
    log = import_file(path, mapping={"x_l": "x_l@1", "x_r": "x_r@1"}, options=ImportOptions(mode="off"))
    np.testing.assert_allclose(log.stabilizer["x_l"].to_numpy(), 2e-3, rtol=RTOL)
    np.testing.assert_allclose(log.stabilizer["x_r"].to_numpy(), 3e-6, rtol=RTOL)
    # signals of two groups (two time bases) cannot form one channel
    from logging_io.importers import TimeOrderError

    with pytest.raises(TimeOrderError, match="one time base"):
        import_file(path, mapping={"x_l": "x_l@1", "x_r": "x_r@0"}, options=ImportOptions(mode="off"))


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
def test_not_an_mdf_file(tmp_path):
    """A broken file is a clear error; asammdf's half-built object is released quietly, hook restored."""
    import gc
    import sys

    from logging_io.importers import UnknownFormatError

    hook = sys.unraisablehook
    bad = tmp_path / "bad.mf4"
    bad.write_bytes(b"MDF     4.10    " + b"\x00" * 20)
    with pytest.raises(UnknownFormatError, match="asammdf cannot read"):
        read_mdf4(bad)
    gc.collect()
    assert sys.unraisablehook is hook


def test_reading_is_lazy_only_mapped_signals_are_loaded(tmp_path):
    s = stabilizer_truth(n=30)
    table = read_mdf4(write_mdf4(tmp_path / "lazy.mf4", s, robot_truth(n=5)))
    assert all(sig.values is None for sig in table.signals.values())
    assert table.signals["x_l"].unit == "mm" and table.signals["t@0"].unit == "s"
    part = table.loaded(["x_l"])
    np.testing.assert_allclose(part.signals["x_l"].values, s["x_l"] * 1e3, rtol=RTOL)
    np.testing.assert_allclose(part.signals["t@0"].values, s["t"], rtol=0, atol=1e-15)
    assert part.signals["x_r"].values is None and part.signals["q_0"].values is None
    only_time = table.loaded(["t@1"])  # a time base alone comes from the group's master channel
    np.testing.assert_allclose(only_time.signals["t@1"].values, 0.01 + np.arange(5) / 500.0, atol=1e-15)
