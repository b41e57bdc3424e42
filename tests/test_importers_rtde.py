"""UR RTDE CSV recordings in both dialects land on /robot/state with the RTDE (SI) units."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from logging_io.importers import detect_format, import_file
from test_importers_helpers import robot_truth, write_text_table


def _rtde_columns(r, extra: bool = True) -> dict[str, np.ndarray]:
    cols = {"timestamp": r["controller_time"]}
    if extra:
        cols.update({f"target_q_{k}": r[f"q_{k}"] + 0.5 for k in range(6)})
    cols.update({f"actual_q_{k}": r[f"q_{k}"] for k in range(6)})
    cols.update({f"actual_TCP_pose_{k}": r[f"tcp_pose_{k}"] for k in range(6)})
    if extra:
        cols.update({f"actual_qd_{k}": np.zeros_like(r["controller_time"]) for k in range(6)})
        cols["runtime_state"] = np.ones_like(r["controller_time"])
    return cols


@pytest.mark.parametrize("sep, dialect", [(" ", "UR record.py (space)"), (",", "ur_rtde (comma)")])
def test_both_dialects_give_the_truth(tmp_path, sep, dialect):
    r = robot_truth()
    path = write_text_table(tmp_path / "robot_data.csv", _rtde_columns(r), sep=sep)
    assert detect_format(path) == "rtde_csv"
    log = import_file(path)
    assert log.stabilizer is None
    rb = log.robot
    np.testing.assert_array_equal(rb["controller_time"].to_numpy(), r["controller_time"])
    for k in range(6):
        np.testing.assert_array_equal(rb[f"q_{k}"].to_numpy(), r[f"q_{k}"])  # rad: no conversion at all
        np.testing.assert_array_equal(rb[f"tcp_pose_{k}"].to_numpy(), r[f"tcp_pose_{k}"])
    # log time counts from the first controller timestamp (1234.5 s) in ns
    expected_ns = np.rint((r["controller_time"] - r["controller_time"][0]) * 1e9).astype(np.int64)
    np.testing.assert_array_equal(rb["log_time_ns"].to_numpy(), expected_ns)
    assert log.record.time_origin_s == r["controller_time"][0]
    assert log.record.info["dialect"] == dialect
    assert log.config["fs_hz"] == pytest.approx(500.0, rel=1e-6)
    assert "runtime_state" in log.record.unused_columns and "target_q_0" in log.record.unused_columns
    units = {c.field: c.unit for c in log.record.conversions}
    assert units["q_0"] == "rad" and units["tcp_pose_0"] == "m" and units["tcp_pose_3"] == "rad"


def test_dialects_agree_and_targets_can_be_mapped(tmp_path):
    r = robot_truth(n=25)
    a = import_file(write_text_table(tmp_path / "a.csv", _rtde_columns(r), sep=" ")).robot
    b = import_file(write_text_table(tmp_path / "b.csv", _rtde_columns(r), sep=",")).robot
    pd.testing.assert_frame_equal(a, b)
    mapping = {f"q_{k}": f"target_q_{k}" for k in range(6)}
    t = import_file(tmp_path / "a.csv", mapping=mapping).robot
    np.testing.assert_allclose(t["q_3"].to_numpy(), r["q_3"] + 0.5, rtol=1e-15)


def test_missing_pose_is_an_error(tmp_path):
    r = robot_truth(n=5)
    cols = {k: v for k, v in _rtde_columns(r, extra=False).items() if not k.startswith("actual_TCP")}
    path = write_text_table(tmp_path / "q_only.csv", cols, sep=" ")
    from logging_io.importers import MissingChannelError

    with pytest.raises(MissingChannelError, match="tcp_pose_0"):
        import_file(path)


def test_trailing_delimiter_and_crlf_lines(tmp_path):
    """Loggers that end each line with a delimiter and CRLF give the same table."""
    r = robot_truth(n=8)
    cols = _rtde_columns(r, extra=False)
    names = list(cols)
    lines = [",".join(names) + ","] + [",".join(repr(float(cols[c][i])) for c in names) + "," for i in range(8)]
    path = tmp_path / "crlf.csv"
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode())
    rb = import_file(path).robot
    np.testing.assert_array_equal(rb["q_4"].to_numpy(), r["q_4"])
    np.testing.assert_array_equal(rb["tcp_pose_5"].to_numpy(), r["tcp_pose_5"])


@pytest.mark.parametrize("suffix", [".gz", ".bz2", ".xz"])
def test_compressed_recording(tmp_path, suffix):
    import bz2
    import gzip
    import lzma

    opener = {".gz": gzip.open, ".bz2": bz2.open, ".xz": lzma.open}[suffix]
    r = robot_truth(n=12)
    plain = write_text_table(tmp_path / "plain.csv", _rtde_columns(r), sep=" ")
    packed = tmp_path / f"robot_data.csv{suffix}"
    with opener(packed, "wb") as fh:
        fh.write(plain.read_bytes())
    assert detect_format(packed) == "rtde_csv"
    pd.testing.assert_frame_equal(import_file(packed).robot, import_file(plain).robot)


def test_truncated_gzip_is_a_clear_error(tmp_path):
    import gzip

    from logging_io.importers import SourceFileError

    r = robot_truth(n=400)
    plain = write_text_table(tmp_path / "plain.csv", _rtde_columns(r), sep=" ")
    packed = tmp_path / "cut.csv.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes())[:-200])
    with pytest.raises(SourceFileError, match="check the file is complete"):
        import_file(packed)


def test_file_written_like_urs_csv_writer(tmp_path):
    """UR's ``rtde/csv_writer.py``: ``csv.writer(delimiter=" ")``, default ``\\r\\n`` line ends, vectors as
    ``name_0..name_5``, integers as integers."""
    import csv

    r = robot_truth(n=9)
    path = tmp_path / "robot_data.csv"
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh, delimiter=" ")
        writer.writerow(["timestamp", "robot_mode"] + [f"actual_q_{k}" for k in range(6)]
                        + [f"actual_TCP_pose_{k}" for k in range(6)])
        for i in range(9):
            writer.writerow([r["controller_time"][i], 7] + [r[f"q_{k}"][i] for k in range(6)]
                            + [r[f"tcp_pose_{k}"][i] for k in range(6)])
    assert path.read_bytes().count(b"\r\n") == 10
    log = import_file(path)
    np.testing.assert_array_equal(log.robot["q_5"].to_numpy(), r["q_5"])
    np.testing.assert_array_equal(log.robot["controller_time"].to_numpy(), r["controller_time"])
    assert log.record.unused_columns == ("robot_mode",)
