"""Stabilizer from one file (dSPACE MAT), robot from another (RTDE CSV): one run on one clock."""

from __future__ import annotations

import numpy as np
import pytest

from logging_io.importers import ImportOptions, MappingError, combine, import_file, write_imported
from test_importers_helpers import (
    dspace_measurement,
    robot_truth,
    stabilizer_truth,
    write_dspace_mat_v5,
    write_mdf4,
    write_text_table,
)


def _rtde(tmp_path, r):
    cols = {"timestamp": r["controller_time"]}
    cols.update({f"actual_q_{k}": r[f"q_{k}"] for k in range(6)})
    cols.update({f"actual_TCP_pose_{k}": r[f"tcp_pose_{k}"] for k in range(6)})
    return write_text_table(tmp_path / "robot.csv", cols, sep=" ")


@pytest.fixture
def pair(tmp_path):
    s, r = stabilizer_truth(n=200), robot_truth(n=20)
    stab = import_file(write_dspace_mat_v5(tmp_path / "esu.mat", dspace_measurement(s)),
                       options=ImportOptions(mode="stabilizing"))
    rob = import_file(_rtde(tmp_path, r))
    return s, r, stab, rob


@pytest.mark.parametrize("offset_ns", [3_000_000, -7_000_000])
def test_given_offset_places_the_robot_record(pair, offset_ns):
    s, r, stab, rob = pair
    run = combine(stab, rob, robot_offset_ns=offset_ns)
    shift = max(0, -offset_ns)  # a robot record starting first moves both so the run starts at 0
    np.testing.assert_array_equal(run.stabilizer["log_time_ns"].to_numpy(), shift + np.rint(s["t"] * 1e9).astype(np.int64))
    robot_src = np.rint((r["controller_time"] - r["controller_time"][0]) * 1e9).astype(np.int64)
    np.testing.assert_array_equal(run.robot["log_time_ns"].to_numpy(), shift + offset_ns + robot_src)
    assert run.config["start_time_ns"] == 0 and run.robot["t"].iloc[0] == pytest.approx((shift + offset_ns) / 1e9)
    np.testing.assert_array_equal(run.robot["q_2"].to_numpy(), r["q_2"])
    assert run.config["clocks"]["robot_offset_ns"] == offset_ns
    assert run.config["import"]["source_file"] == "esu.mat"
    assert run.config["import_robot"]["source_file"] == "robot.csv"


def test_without_offset_absolute_start_times_are_needed(pair, tmp_path):
    s, r, stab, rob = pair
    with pytest.raises(MappingError, match="--robot-offset-s"):
        combine(stab, rob)
    stab_abs = import_file(write_mdf4(tmp_path / "esu.mf4", s, None))  # MDF header: absolute start
    rob_abs = import_file(tmp_path / "robot.csv", options=ImportOptions(start_time_ns=stab_abs.config["start_time_ns"] + 2_500_000))
    run = combine(stab_abs, rob_abs)
    assert run.config["clocks"]["robot_offset_ns"] == 2_500_000
    assert run.robot["log_time_ns"].iloc[0] - run.stabilizer["log_time_ns"].iloc[0] == 2_500_000


def test_records_with_both_channels_are_refused(pair, tmp_path):
    s, r, stab, rob = pair
    both = import_file(write_mdf4(tmp_path / "both.mf4", s, r))
    with pytest.raises(MappingError, match="only a stabilizer channel"):
        combine(both, rob, 0)
    with pytest.raises(MappingError, match="only a robot channel"):
        combine(stab, both, 0)


def test_combined_run_round_trips_through_the_log(pair, tmp_path):
    from logging_io import read_log

    s, r, stab, rob = pair
    run = combine(stab, rob, robot_offset_ns=1_000_000)
    write_imported(run, tmp_path / "run.mcap")
    log = read_log(tmp_path / "run.mcap")
    np.testing.assert_array_equal(log.robot["log_time_ns"].to_numpy(), run.robot["log_time_ns"].to_numpy())
    np.testing.assert_array_equal(log.stabilizer["x_l"].to_numpy(), run.stabilizer["x_l"].to_numpy())
    assert log.config["clocks"] == run.config["clocks"]
