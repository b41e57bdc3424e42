"""dSPACE ControlDesk MAT exports (v5 written by scipy, v7.3 written by h5py in MATLAB's layout)."""

from __future__ import annotations

import numpy as np
import pytest

from logging_io.importers import UnknownFormatError, detect_format, import_file, read_dspace_mat
from logging_io.importers import ImportOptions
from test_importers_helpers import (
    DEG,
    FS_HZ,
    MM,
    dspace_measurement,
    robot_truth,
    stabilizer_truth,
    write_dspace_mat_v5,
    write_dspace_mat_v73,
)

RTOL = 1e-12
WRITERS = {"5": write_dspace_mat_v5, "7.3": write_dspace_mat_v73}


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_measurement_struct_converted_to_si(tmp_path, version):
    s = stabilizer_truth(n=120)
    path = WRITERS[version](tmp_path / "exp_001.mat", dspace_measurement(s))
    assert detect_format(path) == "dspace_mat"
    log = import_file(path, options=ImportOptions(mode="ident_open"))
    st = log.stabilizer
    for name in ("x_l", "x_r", "i_des_l", "i_des_r", "phi_d"):
        np.testing.assert_allclose(st[name].to_numpy(), s[name], rtol=RTOL, atol=0)
    np.testing.assert_array_equal(st["log_time_ns"].to_numpy(), np.rint(s["t"] * 1e9).astype(np.int64))
    info = log.record.info
    assert info["mat_version"] == version and info["measurement"] == "exp_001"
    assert info["sampling_period_s"] == pytest.approx(1 / FS_HZ)
    assert log.config["fs_hz"] == pytest.approx(FS_HZ)
    conv = {c.field: c for c in log.record.conversions}
    assert conv["x_r"].unit == "µm" and conv["x_r"].factor == pytest.approx(1e-6)
    assert conv["x_l"].source == "Model Root/Sensors/x_l"  # matched by the last path component
    assert log.record.unused_columns == ("Model Root/Diag/temperature",)
    assert (st["mode"] == 2).all()


def test_v5_and_v73_give_identical_tables(tmp_path):
    s = stabilizer_truth(n=64, seed=3)
    meas = dspace_measurement(s)
    a = import_file(write_dspace_mat_v5(tmp_path / "a.mat", meas), options=ImportOptions(mode="off"))
    b = import_file(write_dspace_mat_v73(tmp_path / "b.mat", meas), options=ImportOptions(mode="off"))
    assert a.stabilizer.equals(b.stabilizer)


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_two_rasters_keep_their_own_time(tmp_path, version):
    s = stabilizer_truth(n=100)
    r = robot_truth(n=10)
    meas = dspace_measurement(s)
    t_robot = 0.004 + np.arange(10) / 500.0  # robot raster starts 4 ms after the stabilizer's
    meas["X"] = meas["X"] + [{"Name": "Time", "Type": "Time", "Data": t_robot[None, :], "Unit": "s"}]
    for k in range(6):
        meas["Y"].append({"Name": f"Model Root/UR/q_{k}", "Type": "Signal", "Data": (r[f"q_{k}"] / DEG)[None, :],
                          "Unit": "deg", "XIndex": 2.0, "Raster": "Task 2"})
        unit, factor = ("mm", MM) if k < 3 else ("rad", 1.0)
        meas["Y"].append({"Name": f"Model Root/UR/tcp_pose_{k}", "Type": "Signal",
                          "Data": (r[f"tcp_pose_{k}"] / factor)[None, :], "Unit": unit, "XIndex": 2.0,
                          "Raster": "Task 2"})
    log = import_file(WRITERS[version](tmp_path / "two.mat", meas), options=ImportOptions(mode="stabilizing"))
    rb = log.robot
    for k in range(6):
        np.testing.assert_allclose(rb[f"q_{k}"].to_numpy(), r[f"q_{k}"], rtol=RTOL)
        np.testing.assert_allclose(rb[f"tcp_pose_{k}"].to_numpy(), r[f"tcp_pose_{k}"], rtol=RTOL)
    np.testing.assert_array_equal(rb["log_time_ns"].to_numpy(), np.rint(t_robot * 1e9).astype(np.int64))
    assert log.stabilizer["log_time_ns"].iloc[0] == 0
    assert log.record.info["time_bases"] == ["Time", "Time#X(2)"]


def test_mixing_rasters_in_one_channel_is_refused(tmp_path):
    from logging_io.importers import TimeOrderError

    s = stabilizer_truth(n=20)
    meas = dspace_measurement(s)
    meas["X"] = meas["X"] + [{"Name": "Time2", "Type": "Time", "Data": s["t"][None, ::2], "Unit": "s"}]
    meas["Y"][1] = {**meas["Y"][1], "Data": meas["Y"][1]["Data"][:, ::2], "XIndex": 2.0}
    with pytest.raises(TimeOrderError, match="one time base"):
        import_file(write_dspace_mat_v5(tmp_path / "mix.mat", meas), options=ImportOptions(mode="off"))


def test_file_without_measurement_struct(tmp_path):
    import scipy.io

    path = tmp_path / "plain.mat"
    scipy.io.savemat(str(path), {"a": np.arange(3.0), "b": {"c": 1.0}})
    with pytest.raises(UnknownFormatError, match="exactly one struct with fields X and Y"):
        read_dspace_mat(path)
    two = tmp_path / "two.mat"
    meas = dspace_measurement(stabilizer_truth(n=5))
    import scipy.io as sio
    from test_importers_helpers import _struct_array

    data = {k: (_struct_array(v) if isinstance(v, list) else v) for k, v in meas.items()}
    sio.savemat(str(two), {"exp_a": data, "exp_b": data})
    with pytest.raises(UnknownFormatError, match="variable=NAME"):
        read_dspace_mat(two)
    assert read_dspace_mat(two, variable="exp_b").info["measurement"] == "exp_b"


def test_v73_fixture_is_what_scipy_refuses_and_hdf5_opens(tmp_path):
    """The v7.3 fixture carries MATLAB's 512-byte header before HDF5 data (as MATLAB writes it)."""
    import h5py
    import scipy.io

    path = write_dspace_mat_v73(tmp_path / "v73.mat", dspace_measurement(stabilizer_truth(n=5)))
    with pytest.raises(NotImplementedError):
        scipy.io.loadmat(str(path))
    with h5py.File(path, "r") as f:
        assert f.userblock_size == 512 and "exp_001" in f
    assert path.read_bytes()[:10] == b"MATLAB 7.3"


def test_time_base_without_unit_is_taken_as_seconds_and_recorded(tmp_path):
    s = stabilizer_truth(n=30)
    meas = dspace_measurement(s)
    meas["X"] = [{**meas["X"][0], "Unit": ""}]
    log = import_file(write_dspace_mat_v5(tmp_path / "nounit.mat", meas), options=ImportOptions(mode="off"))
    assert log.record.info["time_unit_assumed_s"] == ["Time"]
    np.testing.assert_array_equal(log.stabilizer["log_time_ns"].to_numpy(), np.rint(s["t"] * 1e9).astype(np.int64))


def test_declared_rate_wins_but_a_mismatch_is_noted(tmp_path):
    s = stabilizer_truth(n=30)
    meas = dspace_measurement(s)
    meas["Capture"] = {**meas["Capture"], "SamplingPeriod": 1e-4}  # declares 10 kHz, data are 5 kHz
    log = import_file(write_dspace_mat_v5(tmp_path / "rate.mat", meas), options=ImportOptions(mode="off"))
    assert log.config["fs_hz"] == pytest.approx(10_000.0)
    assert any("10000 Hz differs" in n and "5000 Hz" in n for n in log.record.notes)


def test_struct_array_stored_field_wise_as_cells_reads_the_same(tmp_path):
    """Some writers store a struct array's fields as cell arrays; both layouts give the same table."""
    s = stabilizer_truth(n=40)
    meas = dspace_measurement(s)
    by_element = import_file(write_dspace_mat_v73(tmp_path / "a.mat", meas), options=ImportOptions(mode="off"))
    field_wise = dict(meas)
    for key in ("X", "Y"):
        field_wise[key] = {f: [rec[f] for rec in meas[key]] for f in meas[key][0]}
    b = import_file(write_dspace_mat_v73(tmp_path / "b.mat", field_wise), options=ImportOptions(mode="off"))
    assert b.stabilizer.equals(by_element.stabilizer)


def test_a_mapping_unit_overriding_the_files_is_noted(tmp_path):
    s = stabilizer_truth(n=20)
    meas = dspace_measurement(s)
    path = write_dspace_mat_v5(tmp_path / "override.mat", meas)
    log = import_file(path, mapping={"x_l": {"column": "Model Root/Sensors/x_l", "unit": "um"}},
                      options=ImportOptions(mode="off"))
    np.testing.assert_allclose(log.stabilizer["x_l"].to_numpy(), s["x_l"] / MM * 1e-6, rtol=RTOL)
    assert log.record.notes == (
        "stabilizer.x_l: the mapping's unit 'um' overrides the file's 'mm' for 'Model Root/Sensors/x_l'",)


def test_v73_reads_only_the_mapped_signals_data(tmp_path):
    s = stabilizer_truth(n=25)
    table = read_dspace_mat(write_dspace_mat_v73(tmp_path / "lazy.mat", dspace_measurement(s)))
    assert all(sig.values is None for sig in table.signals.values())
    part = table.loaded(["Model Root/Sensors/x_l"])
    np.testing.assert_allclose(part.signals["Model Root/Sensors/x_l"].values, s["x_l"] / MM, rtol=0)
    np.testing.assert_array_equal(part.signals["Time"].values, s["t"])
    assert part.signals["Model Root/Diag/temperature"].values is None
    v5 = read_dspace_mat(write_dspace_mat_v5(tmp_path / "eager.mat", dspace_measurement(s)))
    assert v5.loader is None and all(sig.values is not None for sig in v5.signals.values())


def test_truncated_v73_header_says_so(tmp_path):
    full = write_dspace_mat_v73(tmp_path / "full.mat", dspace_measurement(stabilizer_truth(n=5)))
    cut = tmp_path / "cut.mat"
    cut.write_bytes(full.read_bytes()[:300])
    with pytest.raises(UnknownFormatError, match="MATLAB 7.3 header but no HDF5 data"):
        import_file(cut, options=ImportOptions(mode="off"))
