"""Generic CSV import: units from headers and mappings, converted to SI against known inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from logging_io.importers import ColumnMapping, ImportOptions, import_file
from test_importers_helpers import DEG, FS_HZ, MA, MM, MS, UM, robot_truth, stabilizer_truth, write_text_table

RTOL = 1e-12  # a scale factor and one float rounding


def test_header_units_are_converted_to_si(tmp_path):
    s = stabilizer_truth()
    path = write_text_table(tmp_path / "rig.csv", {
        "time [ms]": s["t"] / MS,
        "x_l [mm]": s["x_l"] / MM,
        "x_r [µm]": s["x_r"] / UM,
        "i_des_l (mA)": s["i_des_l"] / MA,
        "i_des_r [mA]": s["i_des_r"] / MA,
        "phi_d [deg]": s["phi_d"] / DEG,
        "counter": s["counter"],
        "mode": s["mode"],
    })
    log = import_file(path)
    st = log.stabilizer
    for name in ("x_l", "x_r", "i_des_l", "i_des_r", "phi_d"):
        np.testing.assert_allclose(st[name].to_numpy(), s[name], rtol=RTOL, atol=0)
    np.testing.assert_array_equal(st["counter"].to_numpy(), s["counter"].astype(np.uint64))
    assert st["counter"].dtype == np.uint64 and st["mode"].dtype == np.uint8
    assert set(st["mode"]) == {2}
    # time: ms -> s, then integer ns from the first sample
    np.testing.assert_array_equal(st["log_time_ns"].to_numpy(), np.rint(s["t"] * 1e9).astype(np.int64))
    assert log.config["fs_hz"] == pytest.approx(FS_HZ, rel=1e-9)
    assert log.config["source"] == "import" and log.config["mode"] == "ident_open"
    conv = {c["field"]: c for c in log.config["import"]["unit_conversions"]}
    assert conv["x_r"]["unit"] == "µm" and conv["x_r"]["factor"] == pytest.approx(1e-6, rel=1e-15)
    assert conv["t"]["factor"] == pytest.approx(1e-3) and conv["phi_d"]["factor"] == pytest.approx(np.pi / 180)
    filled = {f["field"]: f["how"] for f in log.config["import"]["filled"]}
    # measured currents copy the desired ones; setpoint tau_d and excitation are zero
    assert "copy of i_des_l" in filled["i_meas_l"]
    np.testing.assert_array_equal(st["i_meas_l"].to_numpy(), st["i_des_l"].to_numpy())
    assert set(filled) == {"i_meas_l", "i_meas_r", "tau_d", "exc_l", "exc_r"}
    assert (st[["tau_d", "exc_l", "exc_r"]].to_numpy() == 0).all()
    assert log.config["import"]["source_file"] == "rig.csv"


def test_mapping_strings_and_json_file(tmp_path):
    s = stabilizer_truth(n=50)
    path = write_text_table(tmp_path / "daq.csv", {
        "zeit": s["t"] / MS, "sensL": s["x_l"] / MM, "sensR": s["x_r"] / MM, "extra": s["x_l"],
    }, sep=";")
    mapping_file = tmp_path / "map.json"
    mapping_file.write_text(json.dumps({"x_r": {"column": "sensR", "unit": "mm", "scale": -1}}))
    mapping = ColumnMapping.load(mapping_file).merged(ColumnMapping.parse(["t=zeit:ms", "x_l=sensL:mm"]))
    log = import_file(path, mapping=mapping, options=ImportOptions(mode="blocked", start_time_ns=5_000_000_000))
    st = log.stabilizer
    np.testing.assert_allclose(st["x_l"].to_numpy(), s["x_l"], rtol=RTOL)
    np.testing.assert_allclose(st["x_r"].to_numpy(), -s["x_r"], rtol=RTOL)  # scale -1: sensor mounted reversed
    assert st["log_time_ns"].iloc[0] == 5_000_000_000
    np.testing.assert_allclose(st["t"].to_numpy(), s["t"], atol=1e-9)
    assert (st["mode"] == 4).all() and log.config["mode"] == "blocked"
    assert log.config["start_time_ns"] == 5_000_000_000
    np.testing.assert_array_equal(st["counter"].to_numpy(), np.arange(50, dtype=np.uint64))
    assert log.record.unused_columns == ("extra",)
    assert log.record.info["delimiter"] == ";"
    assert log.record.mapping["x_r"] == {"column": "sensR", "unit": "mm", "scale": -1.0}


def test_decimal_comma(tmp_path):
    path = tmp_path / "de.csv"
    path.write_text("t [s];x_l [mm];x_r [mm]\n0,0;1,5;-2,25\n0,0002;1,75;-2,5\n", encoding="utf-8")
    log = import_file(path, options=ImportOptions(mode="off"), decimal=",")
    np.testing.assert_allclose(log.stabilizer["x_l"].to_numpy(), [1.5e-3, 1.75e-3], rtol=RTOL)
    np.testing.assert_allclose(log.stabilizer["x_r"].to_numpy(), [-2.25e-3, -2.5e-3], rtol=RTOL)


def test_robot_channel_from_generic_csv(tmp_path):
    r = robot_truth(n=30)
    cols = {"time [s]": r["controller_time"]}
    cols.update({f"q_{k} [deg]": r[f"q_{k}"] / DEG for k in range(6)})
    cols.update({f"tcp_pose_{k} [mm]": r[f"tcp_pose_{k}"] / MM for k in range(3)})
    cols.update({f"tcp_pose_{k} [rad]": r[f"tcp_pose_{k}"] for k in range(3, 6)})
    log = import_file(write_text_table(tmp_path / "robot.csv", cols))
    assert log.stabilizer is None
    rb = log.robot
    for k in range(6):
        np.testing.assert_allclose(rb[f"q_{k}"].to_numpy(), r[f"q_{k}"], rtol=RTOL)
        np.testing.assert_allclose(rb[f"tcp_pose_{k}"].to_numpy(), r[f"tcp_pose_{k}"], rtol=RTOL)
    # controller_time filled from the source time; log time starts at 0
    np.testing.assert_allclose(rb["controller_time"].to_numpy(), r["controller_time"], rtol=RTOL)
    assert rb["log_time_ns"].iloc[0] == 0
    assert log.config["robot_rate_hz"] == pytest.approx(500.0, rel=1e-6)
    assert log.config["mode"] == "off"


def test_several_modes_take_the_most_common_and_are_noted(tmp_path):
    path = tmp_path / "modes.csv"
    rows = "\n".join(f"{k * 0.0002!r},1,2,{1 if k < 7 else 3}" for k in range(10))
    path.write_text("t [s],x_l [mm],x_r [mm],mode\n" + rows + "\n", encoding="utf-8")
    log = import_file(path)
    assert log.config["mode"] == "stabilizing"
    np.testing.assert_array_equal(log.stabilizer["mode"].to_numpy(), [1] * 7 + [3] * 3)
    assert log.record.notes == ("several modes in the record: {'stabilizing': 7, 'ident_closed': 3}",)


def test_iso_datetime_time_column_gives_the_start_time(tmp_path):
    import pandas as pd

    start = pd.Timestamp("2026-12-12T10:00:00.000100Z")
    stamps = [(start + pd.Timedelta(microseconds=200 * k)).strftime("%Y-%m-%dT%H:%M:%S.%fZ") for k in range(6)]
    rows = "\n".join(f"{ts},{k},{-k}" for k, ts in enumerate(stamps))
    path = tmp_path / "dt.csv"
    path.write_text("time,x_l [um],x_r [um]\n" + rows + "\n", encoding="utf-8")
    log = import_file(path, options=ImportOptions(mode="off"))
    st = log.stabilizer
    assert log.config["start_time_ns"] == start.value
    np.testing.assert_array_equal(st["log_time_ns"].to_numpy(), start.value + 200_000 * np.arange(6))
    np.testing.assert_allclose(st["x_r"].to_numpy(), -1e-6 * np.arange(6), rtol=RTOL)
    assert log.record.conversions[0].unit.startswith("ISO 8601")


def test_conversion_record_json_round_trip(tmp_path):
    from logging_io.importers import ConversionRecord

    s = stabilizer_truth(n=10)
    log = import_file(write_text_table(tmp_path / "a.csv", {"t [s]": s["t"], "x_l [mm]": s["x_l"], "x_r [mm]": s["x_r"]}),
                      options=ImportOptions(mode="off"))
    again = ConversionRecord.from_dict(json.loads(log.record.to_json()))
    assert again == log.record
    with pytest.raises(ValueError, match="schema version 1.x expected"):
        ConversionRecord.from_dict({**log.record.to_dict(), "schema_version": "2.0"})


def test_mode_column_may_hold_mode_names(tmp_path):
    path = tmp_path / "names.csv"
    path.write_text("t [s],x_l [mm],x_r [mm],mode\n0,1,2,blocked\n0.0002,1,2,stabilizing\n0.0004,1,2,off\n")
    st = import_file(path).stabilizer
    np.testing.assert_array_equal(st["mode"].to_numpy(), np.array([4, 1, 0], dtype=np.uint8))
    path.write_text("t [s],x_l [mm],x_r [mm],mode\n0,1,2,blocked\n0.0002,1,2,flying\n")
    from logging_io.importers import NonNumericDataError

    with pytest.raises(NonNumericDataError, match="'flying'"):
        import_file(path)


def test_wrapping_16_bit_counter_is_unwrapped_and_noted(tmp_path):
    raw = (np.arange(65530, 65530 + 12) % 65536).astype(float)  # wraps after 65535
    raw = np.delete(raw, 8)  # one dropped sample after the wrap stays a gap of 2
    t = np.arange(raw.size) / FS_HZ
    path = write_text_table(tmp_path / "wrap.csv", {"t [s]": t, "x_l [m]": 0 * t, "x_r [m]": 0 * t, "counter": raw})
    log = import_file(path, options=ImportOptions(mode="off"))
    expected = np.delete(np.arange(65530, 65530 + 12), 8).astype(np.uint64)
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), expected)
    assert log.record.notes == ("counter 'counter' wrapped as a 16-bit counter; unwrapped",)
    # a counter that jumps back by other amounts is left for the log checks to report
    bad = write_text_table(tmp_path / "back.csv", {"t [s]": t[:3], "x_l [m]": 0 * t[:3], "x_r [m]": 0 * t[:3],
                                                   "counter": np.array([5.0, 6.0, 2.0])})
    np.testing.assert_array_equal(import_file(bad, options=ImportOptions(mode="off")).stabilizer["counter"], [5, 6, 2])


def test_counter_reset_is_not_taken_for_a_wrap(tmp_path):
    t = np.arange(6) / FS_HZ
    reset = np.array([198.0, 199.0, 200.0, 0.0, 1.0, 2.0])  # 8-bit range, but a reset, not a wrap at 255
    path = write_text_table(tmp_path / "reset.csv", {"t [s]": t, "x_l [m]": 0 * t, "x_r [m]": 0 * t, "counter": reset})
    log = import_file(path, options=ImportOptions(mode="off"))
    np.testing.assert_array_equal(log.stabilizer["counter"].to_numpy(), reset.astype(np.uint64))
    assert log.record.notes == ()
    assert [f.count for f in log.checks().of_kind("counter")] == [1]  # the log checks report the jump


def test_empty_datetime_cell_is_refused(tmp_path):
    from logging_io.importers import NonFiniteDataError

    path = tmp_path / "dt_gap.csv"
    path.write_text("time,x_l [um],x_r [um]\n2026-12-12T10:00:00Z,1,2\n,1,2\n2026-12-12T10:00:00.0004Z,1,2\n")
    with pytest.raises(NonFiniteDataError, match="1 empty values, the first at sample 1 \\(file line 3\\)"):
        import_file(path, options=ImportOptions(mode="off"))
