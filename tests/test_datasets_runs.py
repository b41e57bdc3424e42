"""Simulated runs and the shipped datasets: determinism, what must be visible, truth, CLI."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

import datasets
from datasets import Scenario, simulate
from datasets.build import BUILD, TRUTH_SEED
from esu.cli.main import main

REQUIRED = ["ident_open_pose_a", "ident_open_pose_b", "ident_open_pose_c", "ident_closed_loop",
            "horizontal_003mps_reference", "horizontal_003mps_stabilized", "horizontal_1mps_reference",
            "horizontal_1mps_stabilized", "push_reference", "push_stabilized"]


@pytest.fixture(scope="module")
def logs():
    cache: dict = {}

    def get(name):
        if name not in cache:
            cache[name] = datasets.load(name)
        return cache[name]

    return get


def test_manifest_lists_every_dataset_with_truth_and_files_match():
    infos = {e.name: e for e in datasets.list()}
    assert set(REQUIRED) <= set(infos)
    total = 0
    for name, e in infos.items():
        p = datasets.path(name)
        data = p.read_bytes()
        total += len(data)
        assert hashlib.sha256(data).hexdigest() == e.sha256
        assert (e.scenario, e.seed, e.truth_seed) == (BUILD[name][0], BUILD[name][1], TRUTH_SEED)
        assert e.truth["plant"]["tau"]["platform"]["f_hz"] > 0
    assert total <= 30e6
    with pytest.raises(datasets.UnknownDatasetError, match="shipped"):
        datasets.path("no_such_dataset")


def test_log_metadata_carries_config_and_truth(logs):
    from sysid import PlantModel

    log = logs("ident_open_pose_b")
    cfg, truth = log.config, log.truth
    assert cfg["source"] == "simulator" and cfg["mode"] == "ident_open" and cfg["scenario"] == "ident_open_pose_b"
    assert cfg["fs_hz"] == 5000.0 and cfg["d_m"] == 0.06
    assert {"tau", "phi"} <= set(cfg["excitation"]) and cfg["excitation"]["tau"]["period_samples"] == 10000
    model = PlantModel.from_dict(truth["plant_model"])
    for dof in ("tau", "phi"):
        keys = truth["plant"][dof]
        assert set(keys["platform"]) == {"f_hz", "zeta"}
        for pair in keys["robot_pairs"]:
            assert set(pair) == {"pole_f_hz", "pole_zeta", "zero_f_hz", "zero_zeta"}
        assert keys["platform"]["f_hz"] == model.dof(dof).platform.f_hz
    assert truth["plant_fit"]["tau_max_rel_error"] < 0.005 and truth["plant_fit"]["phi_max_rel_error"] < 0.005
    assert truth["params"] == datasets.TruthParams.draw(
        np.random.default_rng(np.random.SeedSequence(TRUTH_SEED).spawn(3)[0])).to_dict()


def test_regenerating_a_shipped_dataset_is_bit_exact(tmp_path, logs):
    """Every sample and every metadata value equal (file bytes also depend on the writer's version)."""
    from logging_io import read_log

    e = datasets.info("horizontal_1mps_reference")
    res = simulate(e.scenario, e.seed, truth_seed=e.truth_seed)
    again = read_log(res.write(tmp_path / "again.mcap"))
    shipped = logs(e.name)
    assert set(again.topics) == set(shipped.topics)
    for topic, frame in again.topics.items():
        assert frame.equals(shipped.topics[topic]), topic
    assert again.config == shipped.config and again.truth == shipped.truth


def test_same_seed_same_run_other_seed_other_run():
    a = simulate("standstill_off", 3, duration_s=0.1)
    b = simulate("standstill_off", 3, duration_s=0.1)
    c = simulate("standstill_off", 4, duration_s=0.1)
    assert a.stabilizer.equals(b.stabilizer) and a.truth_samples.equals(b.truth_samples)
    assert not np.array_equal(a.stabilizer["x_l"], c.stabilizer["x_l"])
    assert a.truth["params"] != c.truth["params"]


def test_reference_runs_drop_tilt_and_vibrate(logs):
    log = logs("horizontal_1mps_reference")
    tr, rob = log.truth_samples, log.robot
    drop = -tr["flange_tau"].to_numpy()
    assert 3e-4 < drop.max() < 2e-3  # hundreds of um to about a millimetre
    # the drop follows the arm's stretch: correlate with the commanded TCP x
    x_tcp = np.interp(tr["t"], rob["t"], rob["tcp_pose_0"])
    assert np.corrcoef(x_tcp, drop)[0, 1] > 0.95
    assert np.max(np.abs(tr["flange_phi"])) > 2e-4  # the tool tilts [rad]
    # e_tau == -flange_tau with the springs blocked (the tool moves with the flange)
    np.testing.assert_allclose(tr["e_tau"], -tr["flange_tau"], atol=1e-9)

    push = logs("push_reference").truth_samples
    t, f = push["t"].to_numpy(), push["flange_tau"].to_numpy()
    hp = f - np.convolve(f, np.ones(250) / 250, mode="same")  # remove the slow sag (50 ms mean)
    quiet = np.std(hp[(t > 0.1) & (t < 0.45)])
    start = np.std(hp[(t > 0.55) & (t < 1.0)])
    assert start > 20 * quiet  # vibration excited by the velocity step at 0.5 s (nominal 36x, ~20 um rms)
    # ... at one of the robot's modes of the start pose (the truth): 25 Hz, mode 2 at x = 0.5 m
    w = (t > 0.55) & (t < 1.0)
    spec = np.abs(np.fft.rfft(hp[w] * np.hanning(w.sum()), n=1 << 16))
    f_peak = np.fft.rfftfreq(1 << 16, t[1] - t[0])[np.argmax(spec)]
    f_modes = np.asarray(logs("push_reference").truth["robot_modes"]["f_hz"])
    assert np.min(np.abs(f_modes - f_peak)) < 1.0, (f_peak, f_modes)
    before = f[(t > 3.85) & (t < 3.95)].mean()
    during = f[(t > 4.15) & (t < 4.25)].mean()
    assert before - during > 1e-4  # the 40 N push on the elbow lowers the tool by > 100 um


def _max_abs(log, t0=0.0):
    tr = log.truth_samples
    m = tr["t"].to_numpy() >= t0
    return float(np.max(np.abs(tr["e_tau"].to_numpy()[m]))), float(np.max(np.abs(tr["e_phi"].to_numpy()[m])))


@pytest.mark.parametrize("speed", ["003mps", "1mps"])
def test_stabilized_horizontal_runs_stay_within_20_um(logs, speed):
    e_tau, e_phi = _max_abs(logs(f"horizontal_{speed}_stabilized"))
    ref_tau, _ = _max_abs(logs(f"horizontal_{speed}_reference"))
    assert e_tau < 20e-6
    assert e_phi * 0.03 < 20e-6  # the tilt error at the sensor spots (d/2 = 30 mm)
    assert ref_tau / e_tau > 20


def test_stabilized_push_run(logs):
    log = logs("push_stabilized")
    e_all, _ = _max_abs(log)
    e_late, _ = _max_abs(log, 1.5)
    # the 0.1 m/s velocity step at 0.5 s excites ~0.4 mm at the 14-16 Hz robot modes; the
    # rejection tuning (controller.tune default) attenuates them ~76x there (the paper's fixed
    # choices: ~10x, which peaked at 53 um), so the whole run stays within 20 um
    assert e_late < 20e-6
    assert e_all < 20e-6


def test_stabilizer_in_the_loop_is_controller_stabilizer_with_one_sample_delay(logs):
    from controller import ControllerConfig, Stabilizer

    log = logs("horizontal_1mps_stabilized")
    st = log.stabilizer.iloc[:3000]
    stab = Stabilizer(ControllerConfig.from_dict(log.config["controller"]))
    assert stab.config.delay_samples == 1
    lsb = log.config["rig"]["current_lsb_a"]
    out = np.array([stab.step(a, b) for a, b in zip(st["x_l"], st["x_r"])])
    np.testing.assert_array_equal(np.round(out / lsb) * lsb, st[["i_des_l", "i_des_r"]].to_numpy())
    assert out[0, 0] == 0.0  # the first output is the empty delay line


def test_open_loop_data_match_the_truth_plant(logs):
    """Leakage-free FRF of the logged periods at the excited lines vs the exact linearized plant."""
    from sysid import PlantModel

    log = logs("ident_open_pose_b")
    cfg = log.config
    st = log.stabilizer
    N = cfg["excitation"]["tau"]["period_samples"]
    n = (len(st) // N) * N
    kf, ra, d = cfg["force_constant_n_per_a"][0], cfg["actuator_arm_m"], cfg["d_m"]
    il, ir = st["i_des_l"].to_numpy()[:n], st["i_des_r"].to_numpy()[:n]
    xl, xr = st["x_l"].to_numpy()[:n], st["x_r"].to_numpy()[:n]
    u = {"tau": kf * (il + ir), "phi": kf * ra * (il - ir)}
    y = {"tau": (xl + xr) / 2, "phi": (xl - xr) / d}
    model = PlantModel.from_dict(log.truth["plant_model"])
    P = n // N
    for dof in ("tau", "phi"):
        lines = np.array(cfg["excitation"][dof]["lines"])
        f = lines * cfg["fs_hz"] / N
        sel = (f > 3) & (f < 80)
        U = np.fft.rfft(u[dof])[lines[sel] * P]
        Y = np.fft.rfft(y[dof])[lines[sel] * P]
        H = Y / U
        Hm = model.dof(dof).frequency_response(f[sel])
        # sample-and-hold + sampling of the measurement: ZOH half-sample delay
        Hm = Hm * np.exp(-1j * np.pi * f[sel] / cfg["fs_hz"])
        rel = np.abs(H / Hm - 1)
        assert np.median(rel) < 0.03, dof
        assert np.percentile(rel, 90) < 0.15, dof


def test_hard_stops_limit_the_stroke():
    sc = Scenario("overdrive", "ident_open", 0.6, pose="b", excitation_peak_n=60.0, excitation_period_s=0.2,
                  excitation_band_hz=(15.0, 40.0), gear_noise=False)
    res = simulate(sc, 1)
    stroke = res.truth["summary"]["stroke_max_m"]
    rig = datasets.RigConfig()
    free = simulate(sc, 1, rig=datasets.RigConfig(stroke_m=1.0))  # same drive, no stops in reach
    assert free.truth["summary"]["stroke_max_m"] > 2 * stroke
    # penetration into the stop: kinetic energy at impact into the contact spring, plus the static
    # push of both actuators at peak force: delta <= v sqrt(m / k) + 2 F_peak / k
    X = res.states
    v = np.max(np.abs(X[:, 11]) + rig.actuator_arm_m * np.abs(X[:, 12]))
    m = res.truth["params"]["platform_mass_kg"]
    bound = v * np.sqrt(m / rig.stop_stiffness_n_per_m) + 2 * rig.f_peak_n / rig.stop_stiffness_n_per_m
    assert 2.5e-3 < stroke < 2.5e-3 + bound
    assert np.max(np.abs(res.stabilizer["i_meas_l"])) <= 3.5 + 1e-9  # drive current limit 35 N / 10 N/A


def test_cli_simulate_plot_and_errors(tmp_path, capsys):
    out = tmp_path / "run.mcap"
    assert main(["simulate", "standstill_off", "-o", str(out), "--seed", "2", "--duration", "0.1", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["summary"]["e_tau_max_abs_m"] < 1e-3 and out.stat().st_size > 0
    png = tmp_path / "run.png"
    assert main(["plot", str(out), "-o", str(png)]) == 0 and png.stat().st_size > 10_000
    assert main(["simulate", "nope", "-o", str(out)]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    assert main(["simulate", "--list"]) == 0


def test_cli_controller_option_runs_the_logged_stabilizer(tmp_path):
    from controller import ControllerConfig
    from logging_io import read_log

    src = datasets.path("horizontal_1mps_stabilized")
    out = tmp_path / "short.mcap"
    assert main(["simulate", "horizontal_1mps_stabilized", "-o", str(out), "--seed", "5", "--duration", "0.2",
                 "--controller", str(src)]) == 0
    cfg = ControllerConfig.from_dict(read_log(src, topics=[]).config["controller"])
    direct = simulate("horizontal_1mps_stabilized", 5, duration_s=0.2, controller_config=cfg)
    log = read_log(out)
    np.testing.assert_array_equal(log.stabilizer["i_des_l"], direct.stabilizer["i_des_l"])
    assert log.config["controller"] == cfg.to_dict()
    assert main(["simulate", "horizontal_1mps_stabilized", "-o", str(out), "--controller", str(tmp_path / "x.json")]) == 2


@pytest.mark.parametrize("seed", [0, 4])
def test_nominally_tuned_stabilizer_holds_20_um_on_other_drawn_rigs(logs, seed):
    """Robustness over the truth ranges: the same controller on rigs drawn from other seeds."""
    from controller import ControllerConfig

    cfg = ControllerConfig.from_dict(logs("horizontal_1mps_stabilized").config["controller"])
    res = simulate("horizontal_1mps_stabilized", seed, controller_config=cfg, duration_s=1.3)
    e = res.truth_samples["e_tau"].to_numpy()
    flange = res.truth_samples["flange_tau"].to_numpy()
    assert np.max(np.abs(flange)) > 2e-4  # the arm really moved and sagged
    assert np.max(np.abs(e)) < 20e-6
