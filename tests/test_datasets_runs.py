"""Simulated runs and the shipped datasets: determinism, what must be visible, truth, CLI."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest
import scipy.optimize

import datasets
from datasets import Scenario, simulate
from datasets import _kernel as K
from datasets import physics as ph
from datasets.build import BUILD, TRUTH_SEED
from datasets.kinematics import POSES, pose_q
from esu.cli.main import main

REQUIRED = ["ident_open_pose_a", "ident_open_pose_b", "ident_open_pose_c", "ident_closed_loop",
            "horizontal_003mps_reference", "horizontal_003mps_stabilized", "horizontal_1mps_reference",
            "horizontal_1mps_stabilized", "push_reference", "push_stabilized"]
STABILIZED = ["horizontal_003mps_stabilized", "horizontal_1mps_stabilized", "push_stabilized"]
#: the stabilized runs must keep >= 0.5 mm (20 % of the +-2.5 mm stroke) clear of the hard stops
STROKE_BOUND_M = 2.0e-3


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
    """Every sample and every metadata value equal (file bytes also depend on the writer's version).

    Integer columns (times, counters, modes) must be identical. Float columns are compared to
    1e-13 of max(1, the column's largest magnitude) (SI units): numpy's SIMD sin/cos give last-bit differences
    between CPUs (the shipped logs were written on an AVX-512 machine; on an AVX2 one the
    robot's joint angles and TCP pose differ by at most 2.1e-15 rad / m, a few ulp), which is
    not a change of the simulation; a real change moves them by orders of magnitude more.
    """
    from logging_io import read_log

    e = datasets.info("horizontal_1mps_reference")
    res = simulate(e.scenario, e.seed, truth_seed=e.truth_seed)
    again = read_log(res.write(tmp_path / "again.mcap"))
    shipped = logs(e.name)
    assert set(again.topics) == set(shipped.topics)
    for topic, frame in again.topics.items():
        ref = shipped.topics[topic]
        assert list(frame.columns) == list(ref.columns) and frame.dtypes.equals(ref.dtypes), topic
        for col in frame.columns:
            a, b = frame[col].to_numpy(), ref[col].to_numpy()
            if a.dtype.kind == "f":
                scale = max(1.0, float(np.max(np.abs(b), initial=0.0)))
                np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-13 * scale, err_msg=f"{topic} {col}")
            else:
                assert np.array_equal(a, b), (topic, col)
    assert again.config == shipped.config
    assert again.truth.keys() == shipped.truth.keys()
    _assert_close_tree(again.truth, shipped.truth)


def _assert_close_tree(a, b, path="truth"):
    """Nested dicts/lists equal, floats to 1e-10 relative.

    The truth holds results of least-squares fits (``plant_fit``), which amplify the samples'
    last-bit CPU differences (see the test above): 1.9e-13 relative seen on an AVX2 machine.
    """
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            _assert_close_tree(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_close_tree(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=0.0, err_msg=path)
    else:
        assert a == b, path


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
    # standing at the move's end (pose b) from 3.3 s, pushed 4-6 s: the logged flange sits on the model's
    # static equilibria (without and with the push; the stop's ringing averages out over 0.2 s / 0.9 s)
    cfg = logs("push_reference").config
    truth = datasets.TruthParams.from_dict(logs("push_reference").truth["params"])
    p = ph.pack_params(truth, datasets.RigConfig.from_dict(cfg["rig"]), blocked=True)
    x_end = cfg["scenario_settings"]["trajectory"]["moves"][-1]["x_end_m"]
    push_n = cfg["scenario_settings"]["push_force_n"]
    assert x_end == POSES["b"] and push_n > 0
    start, stand, pushed = (_static_flange_tau(pose_q(x), p, F) for x, F in ((0.5, 0.0), (x_end, 0.0), (x_end, push_n)))
    before = f[(t >= 3.8) & (t < 4.0)].mean()
    during = f[(t >= 5.0) & (t < 5.9)].mean()
    np.testing.assert_allclose(before, stand - start, rtol=0.02)  # the sag retracted -> pose b (~0.69 mm)
    np.testing.assert_allclose(before - during, stand - pushed, rtol=0.02)  # the push alone (~0.2 mm)
    assert before - during > 1e-4  # the 40 N push on the elbow lowers the tool by > 100 um


def _static_flange_tau(q_cmd: np.ndarray, p: np.ndarray, push_n: float) -> float:
    """Height of the rigid tool's sensor midpoint [m] at the static equilibrium of the blocked model
    (``p``) holding ``q_cmd`` (3,) [rad] with ``push_n`` [N] down on the elbow: zero acceleration of
    links and motors with the robot's gravity feedforward, solved on the kernel's own dynamics."""
    u = np.zeros(K.NU)
    u[0:3] = q_cmd
    u[6:9] = ph.rigid_feedforward(q_cmd[None, :], np.zeros((1, 3)), np.zeros((1, 3)), p)[0]
    u[12] = push_n
    idx = np.array([0, 1, 2, 5, 6, 7])  # link and motor angles (the unit is blocked)
    x, dx = np.zeros(K.NX), np.zeros(K.NX)

    def resid(z: np.ndarray) -> np.ndarray:
        x[idx] = z
        K.accel(x, u, p, dx)
        return dx[idx + 8].copy()

    sol = scipy.optimize.root(resid, np.r_[q_cmd, q_cmd], method="hybr", options={"xtol": 1e-13})
    assert sol.success and np.max(np.abs(resid(sol.x))) < 1e-9
    yl, yr = K.sensor_points(x[0:5], p, True)
    return (yl + yr) / 2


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
    # the 0.1 m/s velocity steps (start at 0.5 s, stop at pose b at 3.3 s) and the 40 N push (4-6 s)
    # shake the flange; the rejection tuning (controller.tune default) attenuates the 12-16.5 Hz robot
    # motion ~76x, so the whole run stays within 20 um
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


@pytest.mark.parametrize("name", STABILIZED)
def test_stabilized_shipped_runs_stay_clear_of_the_stops(logs, name):
    """Stroke of the shipped stabilized runs (truth summary) < 2.0 mm, and the logged truth says the same."""
    stroke = datasets.info(name).truth["summary"]["stroke_max_m"]
    assert 0 < stroke < STROKE_BOUND_M < datasets.RigConfig().stroke_m
    # the platform's travel relative to the housing: true tool minus rigidly attached tool, at the
    # actuator points (r_a); the summary takes it from the simulator state (|s| + r_a |psi|)
    log = logs(name)
    tr = log.truth_samples
    s = tr["e_tau"].to_numpy() + tr["flange_tau"].to_numpy()
    psi = tr["e_phi"].to_numpy() + tr["flange_phi"].to_numpy()
    from_log = np.max(np.abs(s) + log.config["actuator_arm_m"] * np.abs(psi))
    assert abs(from_log - stroke) < 1e-6


def _soft_joints() -> datasets.TruthParams:
    """Nominal truth with every joint stiffness and joint damper at the low end of its documented range
    (the most sag, the least damping the ranges allow)."""
    low = {n: datasets.PARAM_RANGES[n] for n in ("joint_stiffness_nm_per_rad", "joint_damping_s",
                                                 "joint_damping_alpha_per_s")}
    return dataclasses.replace(datasets.TruthParams.nominal(), **{
        n: tuple(lo * v for v in nom) if isinstance(nom, tuple) else lo * nom for n, (nom, lo, *_) in low.items()})


# horizontal_1mps_stabilized is the worst case over 12 drawn rigs and the soft corner (1.59-1.91 mm,
# soft 1.96 mm; push_stabilized 1.08-1.31 mm: benchmarks/datasets_stroke_margin.py); 2.3 s covers its
# stroke peak (~2.1 s, the way back starting at full stretch), 6.2 s the push and its release
@pytest.mark.parametrize("name, seed, duration_s", [
    ("horizontal_1mps_stabilized", 0, 2.3), ("horizontal_1mps_stabilized", 4, 2.3),
    ("horizontal_1mps_stabilized", 10, 2.3), ("horizontal_1mps_stabilized", "soft", 2.3),
    ("push_stabilized", "soft", 6.2)])
def test_nominally_tuned_stabilizer_holds_20_um_clear_of_the_stops_on_drawn_rigs(logs, name, seed, duration_s):
    """Robustness over the truth ranges: the same controller on rigs drawn from other seeds and on the
    soft corner of the ranges keeps the tool within 20 um and the platform >= 0.5 mm off its stops."""
    from controller import ControllerConfig

    cfg = ControllerConfig.from_dict(logs("horizontal_1mps_stabilized").config["controller"])
    truth = _soft_joints() if seed == "soft" else None
    res = simulate(name, 0 if seed == "soft" else seed, truth=truth, controller_config=cfg, duration_s=duration_s)
    e = res.truth_samples["e_tau"].to_numpy()
    flange = res.truth_samples["flange_tau"].to_numpy()
    assert np.max(np.abs(flange)) > 2e-4  # the arm really moved and sagged
    assert np.max(np.abs(e)) < 20e-6
    assert res.truth["summary"]["stroke_max_m"] < STROKE_BOUND_M
