"""The excitation from the measured channels: period detection, and a converted rig export identified without a description."""

from __future__ import annotations

import json

import numpy as np
import scipy.signal

from sysid import log_chirp, multisine, prbs
from sysid.measured import detect_period

FS = 5000.0


def test_detect_period_finds_the_period_of_periodic_excitations_and_none_for_the_others():
    rng = np.random.default_rng(0)
    ms = multisine(FS, 2.0, 10, 3.0, 80.0, rng=rng, phase="random").signal
    assert detect_period(ms) == 10_000
    assert detect_period(ms + 0.1 * ms.std() * rng.standard_normal(ms.size)) == 10_000  # a measured, noisy copy
    assert detect_period(log_chirp(FS, 10.0, 2.0, 100.0, amplitude=0.5, n_periods=3).signal) == 50_000
    e = prbs(FS, 12, 50, clock_divider=10, amplitude=0.2)
    assert detect_period(e.signal) == e.description["period_samples"]
    t = np.arange(int(40 * FS)) / FS
    assert detect_period(rng.standard_normal(t.size)) is None  # white noise
    assert detect_period(scipy.signal.chirp(t, 1.0, t[-1], 100.0, method="logarithmic")) is None  # one sweep
    assert detect_period(ms[: 15_000]) is None  # 1.5 periods: not two whole ones
    assert detect_period(np.zeros(1000)) is None


def test_a_converted_rig_export_is_identified_from_its_measured_excitation(tmp_path, capsys):
    """Shipped open-loop run -> CSV export (no excitation description) -> esu convert -> esu identify."""
    import datasets
    from esu.cli.main import main
    from logging_io import read_log

    log = datasets.load("ident_open_pose_b")  # the case
    truth = log.truth["plant_model"]
    st = log.stabilizer
    units = {"t": "s", "x_l": "m", "x_r": "m", "i_des_l": "A", "i_des_r": "A", "exc_l": "A", "exc_r": "A"}
    out = st[list(units) + ["mode"]].copy()
    out["t"] -= out["t"].iloc[0]
    out.columns = [f"{c} [{units[c]}]" if c in units else c for c in out.columns]
    out.to_csv(tmp_path / "rig.csv", index=False)
    assert main(["convert", str(tmp_path / "rig.csv"), str(tmp_path / "ident.mcap")]) == 0
    cfg = read_log(tmp_path / "ident.mcap").config
    assert "excitation" not in cfg and cfg["excitation_channels"] == ["exc_l", "exc_r"]
    assert cfg["fs_hz"] == FS and cfg["mode"] == "ident_open"
    capsys.readouterr()
    assert main(["identify", str(tmp_path / "ident.mcap"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    for dof in ("tau", "phi"):
        s, t = res[dof], truth[dof]["platform"]
        assert s["estimator"] == "periodic" and s["excitation"]["kind"] == "measured"
        # measured: tau 23.1882 +- 0.0008 Hz (truth 23.1888; Welch H1, the former fallback: 23.874 +- 0.213 with a
        # spurious 22.07 Hz pair), phi 22.0475 +- 0.0013 (truth 22.0480; H1 22.029 +- 0.056)
        assert abs(s["platform"]["f_hz"] - t["f_hz"]) < 3 * s["platform"]["f_hz_std"]
        assert abs(s["platform"]["f_hz"] / t["f_hz"] - 1) < 2e-4
        assert abs(s["platform"]["zeta"] / t["zeta"] - 1) < 0.05


def _converted_single_actuator_log(tmp_path, u_tau, seed=9):
    """A foreign-looking CSV export where both actuators carry the same current (tau only), converted to MCAP."""
    from esu.cli.main import main
    from sysid import PlantModel
    from sysid.synthetic import stabilizer_frame

    plant = PlantModel.nominal()
    frame = stabilizer_frame(plant, u_tau, np.zeros_like(u_tau), FS, np.random.default_rng(seed), sensor_white_std=1e-7)
    units = {"t": "s", "x_l": "m", "x_r": "m", "i_des_l": "A", "i_des_r": "A"}
    out = frame[list(units)].copy()
    out.columns = [f"{c} [{units[c]}]" for c in out.columns]
    out.to_csv(tmp_path / "export.csv", index=False)
    assert main(["convert", str(tmp_path / "export.csv"), str(tmp_path / "run.mcap"), "--mode", "ident_open"]) == 0
    return plant, tmp_path / "run.mcap"


def test_identify_one_column_to_another_with_cli_options(tmp_path, capsys):
    from esu.cli.main import main

    rng = np.random.default_rng(10)
    plant, path = _converted_single_actuator_log(tmp_path, 0.5 * rng.standard_normal(int(30 * FS)))
    capsys.readouterr()
    model_path = tmp_path / "siso.json"
    assert main(["identify", str(path), "--input", "i_des_l", "--output-channel", "x_l", "--band", "5", "60",
                 "--json", "-o", str(model_path)]) == 0
    res = json.loads(capsys.readouterr().out)
    t = plant.tau
    p = res["platform"]
    assert res["estimator"] == "lpm" and (res["input"], res["output"]) == ("i_des_l", "x_l")
    assert abs(p["f_hz"] - t.platform.f_hz) < 3.5 * p["f_hz_std"] < 0.01
    # i_l = u_tau / (2 k_f): the gain from one actuator's current is 2 k_f = 20 N/A times the compliance
    assert abs(p["gain"] / (20.0 * t.platform.gain) - 1) < 0.01
    saved = json.loads(model_path.read_text())
    assert saved["schema"] == "esu.DofModel" and saved["platform"]["f_hz"] == p["f_hz"]
    # a column that is not there: the columns that are
    assert main(["identify", str(path), "--input", "i_des_l", "--output-channel", "x_q"]) == 2
    assert "no column x_q" in capsys.readouterr().err


def test_periodic_refusal_speaks_the_cli_options(tmp_path, capsys):
    from esu.cli.main import main

    rng = np.random.default_rng(11)
    _, path = _converted_single_actuator_log(tmp_path, 0.5 * rng.standard_normal(int(20 * FS)))
    capsys.readouterr()
    assert main(["identify", str(path), "--estimator", "periodic"]) == 2
    err = capsys.readouterr().err
    assert "--periods N" in err and "--estimator lpm" in err
    assert "excitation=" not in err and "n_periods" not in err and "estimator='" not in err


def test_periods_option_when_the_period_cannot_be_detected(tmp_path, capsys):
    """A multisine measured with 80 % current noise: no detectable period (rho < 0.95); --periods 10 says it."""
    import pandas as pd

    from esu.cli.main import main
    from sysid import PlantModel
    from sysid.synthetic import simulate_open_loop

    rng = np.random.default_rng(12)
    plant = PlantModel.nominal().tau
    e = multisine(FS, 2.0, 10, 3.0, 80.0, rng=rng, phase="random", amplitude=1.0)
    y = simulate_open_loop(plant, e.signal, FS, rng, white_std=1e-7)
    i_meas = e.signal / 20.0 + 0.8 * np.std(e.signal / 20.0) * rng.standard_normal(e.signal.size)
    assert detect_period(i_meas) is None
    frame = pd.DataFrame({"t [s]": np.arange(y.size) / FS, "x_l [m]": y, "x_r [m]": y, "i_meas_l [A]": i_meas,
                          "i_meas_r [A]": i_meas})
    frame.to_csv(tmp_path / "noisy.csv", index=False)
    assert main(["convert", str(tmp_path / "noisy.csv"), str(tmp_path / "noisy.mcap"), "--mode", "ident_open"]) == 0
    capsys.readouterr()
    args = ["identify", str(tmp_path / "noisy.mcap"), "--input", "i_meas_l", "--output-channel", "x_l",
            "--band", "5", "60", "--settle", "0", "--json"]
    assert main(args + ["--periods", "10"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["estimator"] == "periodic" and res["excitation"]["period_samples"] == 10_000
    p = res["platform"]
    assert abs(p["f_hz"] - plant.platform.f_hz) < 3.5 * p["f_hz_std"]
