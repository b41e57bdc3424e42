"""convert -> MCAP (LogWriter) -> read_log gives back exactly what the importer produced, for every format."""

from __future__ import annotations

import numpy as np
import pytest

from logging_io.importers import ImportOptions, convert
from test_importers_helpers import (
    DEG,
    MM,
    MS,
    dspace_measurement,
    robot_truth,
    stabilizer_truth,
    write_dspace_mat_v5,
    write_dspace_mat_v73,
    write_mdf4,
    write_text_table,
)

try:  # the package-level name once logging_io re-exports it
    from logging_io import read_log
except ImportError:  # pragma: no cover
    from logging_io.reader import read_log


def _csv(tmp_path):
    s = stabilizer_truth(n=400)
    return write_text_table(tmp_path / "in.csv", {
        "time [ms]": s["t"] / MS, "x_l [mm]": s["x_l"] / MM, "x_r [mm]": s["x_r"] / MM,
        "i_des_l [A]": s["i_des_l"], "mode": s["mode"],
    })


def _rtde(tmp_path):
    r = robot_truth(n=60)
    cols = {"timestamp": r["controller_time"]}
    cols.update({f"actual_q_{k}": r[f"q_{k}"] for k in range(6)})
    cols.update({f"actual_TCP_pose_{k}": r[f"tcp_pose_{k}"] for k in range(6)})
    return write_text_table(tmp_path / "in.csv", cols, sep=" ")


def _robot_csv_deg(tmp_path):
    r = robot_truth(n=20)
    cols = {"t [s]": r["controller_time"]}
    cols.update({f"q_{k} [deg]": r[f"q_{k}"] / DEG for k in range(6)})
    cols.update({f"tcp_pose_{k} [{'m' if k < 3 else 'rad'}]": r[f"tcp_pose_{k}"] for k in range(6)})
    return write_text_table(tmp_path / "in.csv", cols)


BUILDERS = {
    "csv": _csv,
    "rtde_csv": _rtde,
    "csv_robot": _robot_csv_deg,
    "mat_v5": lambda p: write_dspace_mat_v5(p / "in.mat", dspace_measurement(stabilizer_truth(n=300))),
    "mat_v73": lambda p: write_dspace_mat_v73(p / "in.mat", dspace_measurement(stabilizer_truth(n=300))),
    "mdf4": lambda p: write_mdf4(p / "in.mf4", stabilizer_truth(n=500), robot_truth(n=50)),
}


@pytest.mark.parametrize("kind", list(BUILDERS))
def test_convert_then_read_log_is_exact(tmp_path, kind):
    source = BUILDERS[kind](tmp_path)
    out = tmp_path / "out.mcap"
    imported = convert(source, out, options=ImportOptions(mode="stabilizing"))
    log = read_log(out)
    frames = {"stabilizer": log.stabilizer if imported.stabilizer is not None else None,
              "robot": log.robot if imported.robot is not None else None}
    for channel, mine in imported.channels.items():
        theirs = frames[channel]
        assert len(theirs) == len(mine)
        for column in mine.columns:
            if column == "t":
                np.testing.assert_allclose(theirs["t"].to_numpy(), mine["t"].to_numpy(), rtol=0, atol=1e-9)
            else:  # bit-exact: float64 and integers go through CDR unchanged
                np.testing.assert_array_equal(theirs[column].to_numpy(), mine[column].to_numpy(), err_msg=column)
    assert log.config["source"] == "import"
    assert log.config["import"] == imported.record.to_dict()
    assert log.config["start_time_ns"] == imported.config["start_time_ns"]
    assert log.config["fs_hz"] == imported.config["fs_hz"]
