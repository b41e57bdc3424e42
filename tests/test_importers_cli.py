"""``esu convert``: the thin CLI over the importers (summary, --json, --dry-run, errors as one line)."""

from __future__ import annotations

import json

import numpy as np

from esu.cli.main import main
from logging_io.importers.fields import QUANTITY, ROBOT_FIELDS, STABILIZER_FIELDS, TIME_FIELD
from test_importers_helpers import MM, MS, stabilizer_truth, write_text_table


def _source(tmp_path):
    s = stabilizer_truth(n=100)
    path = write_text_table(tmp_path / "rig.csv", {
        "ms": s["t"] / MS, "left": s["x_l"] / MM, "right": s["x_r"] / MM, "noise": s["exc_l"],
    })
    return s, path


def test_convert_writes_a_readable_log_and_json(tmp_path, capsys):
    from logging_io import read_log

    s, path = _source(tmp_path)
    out = tmp_path / "run.mcap"
    code = main(["convert", str(path), str(out), "--map", "t=ms:ms", "--map", "x_l=left:mm",
                 "--map", "x_r=right:mm", "--mode", "blocked", "--d-m", "0.05", "--force-constant", "9", "11",
                 "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["output"] == str(out)
    assert report["config"]["d_m"] == 0.05 and report["config"]["force_constant_n_per_a"] == [9.0, 11.0]
    log = read_log(out)
    np.testing.assert_allclose(log.stabilizer["x_l"].to_numpy(), s["x_l"], rtol=1e-12)
    assert (log.stabilizer["mode"] == 4).all()
    assert log.config["import"]["unused_columns"] == ["noise"]


def test_dry_run_writes_nothing_and_prints_the_summary(tmp_path, capsys):
    _, path = _source(tmp_path)
    out = tmp_path / "never.mcap"
    code = main(["convert", str(path), str(out), "--map", "t=ms:ms", "--map", "x_l=left:mm",
                 "--map", "x_r=right:um", "--mode", "off", "--dry-run"])
    assert code == 0 and not out.exists()
    text = capsys.readouterr().out
    assert "stabilizer: 100 samples" in text
    assert "stabilizer.x_r <- 'right' [um] x1e-06 -> [m]" in text
    assert "not imported from rig.csv: noise" in text
    assert "checks: ok" in text


def test_bad_input_is_one_line_with_exit_code_2(tmp_path, capsys):
    _, path = _source(tmp_path)
    code = main(["convert", str(path), str(tmp_path / "x.mcap"), "--map", "t=ms:ms", "--map", "x_l=left:furlong",
                 "--map", "x_r=right:mm", "--mode", "off"])
    err = capsys.readouterr().err
    assert code == 2 and "esu convert: error:" in err and "furlong" in err
    assert not (tmp_path / "x.mcap").exists()


def test_every_schema_field_has_a_quantity():
    """The importer knows the quantity (and so the units) of every field the log schema has."""
    assert set(QUANTITY) == {TIME_FIELD, *STABILIZER_FIELDS, *ROBOT_FIELDS}


def test_convert_joins_a_robot_file_with_a_clock_offset(tmp_path, capsys):
    from logging_io import read_log
    from test_importers_helpers import robot_truth

    s, path = _source(tmp_path)
    r = robot_truth(n=10)
    cols = {"timestamp": r["controller_time"]}
    cols.update({f"actual_q_{k}": r[f"q_{k}"] for k in range(6)})
    cols.update({f"actual_TCP_pose_{k}": r[f"tcp_pose_{k}"] for k in range(6)})
    robot_csv = write_text_table(tmp_path / "robot.csv", cols, sep=",")
    out = tmp_path / "joined.mcap"
    code = main(["convert", str(path), str(out), "--map", "t=ms:ms", "--map", "x_l=left:mm", "--map", "x_r=right:mm",
                 "--mode", "stabilizing", "--robot", str(robot_csv), "--robot-offset-s", "0.005"])
    assert code == 0
    text = capsys.readouterr().out
    assert "rig.csv (csv) + robot.csv (rtde_csv)" in text and "robot clock offset 0.005000 s (given)" in text
    log = read_log(out)
    assert log.robot["log_time_ns"].iloc[0] == 5_000_000
    np.testing.assert_array_equal(log.robot["q_1"].to_numpy(), r["q_1"])
    assert log.config["import_robot"]["format"] == "rtde_csv"


def test_checks_flag_values_implausible_in_si_and_strict_refuses(tmp_path, capsys):
    path = tmp_path / "wrong_unit.csv"
    # millimetre values declared as metres: the log checks see 1.5 m displacements
    path.write_text("t [s],x_l [m],x_r [m]\n0,1.5,1.6\n0.0002,1.5,1.6\n0.0004,1.5,1.6\n", encoding="utf-8")
    out = tmp_path / "o.mcap"
    assert main(["convert", str(path), str(out), "--mode", "off"]) == 0
    text = capsys.readouterr().out
    assert "error: /esu/stabilizer x_l: 3 values beyond" in text and "wrong units?" in text
    out.unlink()
    assert main(["convert", str(path), str(out), "--mode", "off", "--strict"]) == 2
    assert "fail the log checks" in capsys.readouterr().err and not out.exists()


def test_list_shows_signals_units_and_their_fields(tmp_path, capsys):
    from test_importers_helpers import dspace_measurement, write_dspace_mat_v73

    s = stabilizer_truth(n=20)
    path = write_dspace_mat_v73(tmp_path / "exp.mat", dspace_measurement(s))
    assert main(["convert", str(path), "--list"]) == 0
    text = capsys.readouterr().out
    assert "exp.mat (dspace_mat): 7 signals" in text
    assert "Model Root/Sensors/x_r [µm] on Time  -> x_r" in text
    assert "Model Root/Diag/temperature [degC] on Time\n" in text
    assert main(["convert", str(path), "--list", "--json", "--no-isolate", "--map", "x_l=Model Root/Diag/temperature"]) == 0
    listing = json.loads(capsys.readouterr().out)
    fields = {sig["name"]: sig["field"] for sig in listing["signals"]}
    assert fields["Model Root/Diag/temperature"] == "x_l" and fields["Model Root/Sensors/x_l"] is None
    assert main(["convert", str(path)]) == 2 and "expected an output file" in capsys.readouterr().err
