"""Fixed-gain Kalman filter/smoother vs filterpy, and disturbance extraction vs simulated truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from replay.disturbance import extract_disturbance
from replay.errors import ReplayDataError, ReplayInputError
from replay.kalman import _initial_state, fixed_gain_filter, fixed_gain_smoother, kalman_model, steady_state
from replay.loop import run_closed_loop, simulate_linear
from replay.plant import loop_plant, transmissibility_discrete
from replay.sensor import SensorModel, ar_fit, estimate_quantization, noise_floor_std
from sysid.model import PlantModel

FS = 5000.0


def _simulate_model(km, n, sigma, rng):
    """Draw a record from the Kalman model itself (white jerk + white measurement noise)."""
    z = np.zeros(km.F.shape[0])
    L = np.linalg.cholesky(km.Q[-3:, -3:])
    y = np.empty(n)
    for k in range(n):
        y[k] = km.H[0] @ z + sigma * rng.standard_normal()
        z = km.F @ z
        z[-3:] += L @ rng.standard_normal(3)
    return y


@pytest.mark.parametrize("blocked,k0", [(False, 6000), (True, 1000)])
def test_fixed_gain_filter_and_smoother_match_filterpy_after_transient(blocked, k0):
    filterpy = pytest.importorskip("filterpy.kalman")
    dof = PlantModel.nominal().tau
    km = kalman_model(dof, FS, q=1e-6, r=25.0, blocked=blocked)
    ss = steady_state(km)
    n = 11000
    y = _simulate_model(km, n, 5.0, np.random.default_rng(0))
    z_f, _ = fixed_gain_filter(km, ss, y)
    z_s = fixed_gain_smoother(km, ss, y)
    nx = km.F.shape[0]
    kf = filterpy.KalmanFilter(dim_x=nx, dim_z=1)
    kf.F, kf.H, kf.Q, kf.R = km.F, km.H, km.Q, km.R
    kf.x = _initial_state(km, y[0])[:, None]
    kf.P = np.eye(nx) * 1e4
    mu, cov, _, _ = kf.batch_filter(y.reshape(-1, 1, 1))  # filterpy 2.0.0 needs (n, dim_z, 1)
    xs, _, _, _ = filterpy.rts_smoother(mu, cov, np.repeat(km.F[None], n, 0), np.repeat(km.Q[None], n, 0))
    mu, xs = mu[:, :, 0], xs[:, :, 0]
    sl = slice(k0, n - 1000)
    rows = [km.d_row[0]] if km.w_row is None else [km.w_row[0], km.d_row[0]]
    for row in rows:
        ref_f, ref_s = mu @ row, xs @ row
        assert np.max(np.abs(z_f @ row - ref_f)[sl]) < 1e-6 * np.std(ref_f)
        assert np.max(np.abs(z_s @ row - ref_s)[sl]) < 1e-6 * np.std(ref_s)
    # at the start the time-varying filter differs (that is the transient the fixed gain skips)
    assert np.max(np.abs(z_f @ km.d_row[0] - mu @ km.d_row[0])[:50]) > 1e-6 * np.std(mu @ km.d_row[0])


def _robot_motion(n):
    t = np.arange(n) / FS
    burst = np.exp(-(((t - 5.0) / 1.5) ** 2))
    return np.c_[1e-3 * np.sin(2 * math.pi * 0.3 * t) + 50e-6 * np.sin(2 * math.pi * 14 * t) * burst,
                 2e-3 * np.sin(2 * math.pi * 0.2 * t) + 300e-6 * np.sin(2 * math.pi * 14 * t) * burst]


def _through_T(model, d):
    out = []
    for j, dof in enumerate((model.tau, model.phi)):
        T = transmissibility_discrete(dof, FS)
        out.append(simulate_linear(T.A, T.B, T.C, T.D, d[:, j : j + 1])[:, 0])
    return np.c_[out[0], out[1]]


def test_extraction_from_reference_and_stabilized_runs_recovers_simulated_truth():
    from controller.matrices import stabilizer_matrices
    from test_replay_kernel import paper_config

    model = PlantModel.nominal()
    n = int(10 * FS)
    d = _robot_motion(n)
    w = _through_T(model, d)
    sensor = SensorModel(noise_std_m=10e-6)
    Phi_inv = np.array([[1.0, 0.03], [1.0, -0.03]])
    x_ref = d @ Phi_inv.T + sensor.noise(n, np.random.default_rng(1))
    ref = extract_disturbance(x_ref, FS, model, d_m=0.06, blocked=True)
    # the robot motion itself comes back to within a tenth of the sensor noise
    assert np.std(ref.d[:, 0] - d[:, 0]) < 1e-6
    assert abs(ref.sensor.noise_std_m / 10e-6 - 1) < 0.03
    # a stabilized run of the same motion: remove P u, smooth, get w back
    m = stabilizer_matrices(paper_config(model))
    run = run_closed_loop(loop_plant(model, FS), m, w, sensor, rng=np.random.default_rng(2))
    u = np.c_[run.force.sum(1), 0.03 * (run.force[:, 0] - run.force[:, 1])]
    stab = extract_disturbance(run.y_meas @ Phi_inv.T, FS, model, d_m=0.06, blocked=False, u=u)
    assert np.std(stab.w[:, 0] - w[:, 0]) < 0.01 * np.std(w[:, 0])
    assert abs(stab.sensor.noise_std_m / 10e-6 - 1) < 0.03
    # replaying either disturbance (same noise draw) predicts the true closed-loop max error within 5 %
    truth = np.max(np.abs(run.y_true[:, 0]))
    for dist in (ref, stab):
        pred = run_closed_loop(loop_plant(model, FS), m, dist.w, sensor, rng=np.random.default_rng(2))
        assert abs(np.max(np.abs(pred.y_true[:, 0])) / truth - 1) < 0.05


def test_sensor_estimators_on_known_noise():
    rng = np.random.default_rng(4)
    s = SensorModel(noise_std_m=8e-6, noise_ar=(0.6, -0.2))
    x = s.noise(200_000, rng)
    a, std = ar_fit(x[:, 0], 2)
    assert abs(std / 8e-6 - 1) < 0.02
    np.testing.assert_allclose(a, (0.6, -0.2), atol=0.01)
    white = SensorModel(noise_std_m=8e-6).noise(100_000, rng)[:, 0]
    assert abs(noise_floor_std(white, FS) / 8e-6 - 1) < 0.03
    q = 0.25e-6
    assert estimate_quantization(q * np.round(white / q)) == pytest.approx(q, rel=1e-9)
    assert estimate_quantization(white) == 0.0
    # PSD of the AR model integrates to its variance
    f = np.linspace(0, FS / 2, 20001)
    assert np.trapezoid(s.psd(f, FS), f) == pytest.approx(8e-6**2, rel=1e-3)


def test_bad_input_is_refused_clearly():
    model = PlantModel.nominal()
    with pytest.raises(ReplayDataError, match=r"shape \(N, 2\)"):
        extract_disturbance(np.zeros((100, 3)), FS, model, d_m=0.06, blocked=True)
    x = np.zeros((1000, 2)); x[10, 0] = np.nan
    with pytest.raises(ReplayDataError, match="NaN"):
        extract_disturbance(x, FS, model, d_m=0.06, blocked=True)
    with pytest.raises(ReplayInputError, match="q and measurement noise"):
        kalman_model(model.tau, FS, q=0.0, r=1.0, blocked=True)
    with pytest.raises(ReplayInputError, match="not a stable AR"):
        SensorModel(noise_ar=(1.5,))


def test_slow_noise_component_and_quiet_segment():
    import pandas as pd

    from replay.disturbance import quiet_segment
    from replay.sensor import fit_slow_component

    s = SensorModel(noise_std_m=2.3e-6, coloured_std_m=1.5e-6, coloured_corner_hz=5.0)
    x = s.noise(200_000, np.random.default_rng(7), FS)
    std_c, f_c = fit_slow_component(x, FS)
    assert abs(std_c / 1.5e-6 - 1) < 0.05 and abs(f_c / 5.0 - 1) < 0.15
    assert fit_slow_component(SensorModel(noise_std_m=2e-6).noise(50_000, np.random.default_rng(8)), FS) == (0.0, 0.0)
    # robot still for 0.6 s, moves, stops at 2.0 s: the interval at the start is preferred
    t = np.arange(0, 4.0, 1 / 500)
    xm = np.clip(t - 0.6, 0, 1.4) * 0.1
    robot = pd.DataFrame({"t": t, "tcp_pose_0": xm, "tcp_pose_1": 0 * t, "tcp_pose_2": 0 * t})
    t0, t1 = quiet_segment(robot)
    assert t0 == pytest.approx(0.05) and t1 == pytest.approx(0.55, abs=0.01)
    late = robot.assign(tcp_pose_0=np.clip(t - 0.1, 0, 1.4) * 0.1)  # no still start: after the stop + ring-down
    t0, t1 = quiet_segment(late)
    assert t0 == pytest.approx(1.5 + 1.0, abs=0.01) and t1 == pytest.approx(3.998 - 0.05, abs=0.01)


def test_sensor_model_json_round_trip():
    s = SensorModel(noise_std_m=2e-6, noise_ar=(0.3,), quantization_m=1e-7, delay_samples=1, source="x",
                    coloured_std_m=1e-6, coloured_corner_hz=4.0)
    assert SensorModel.from_json(s.to_json()) == s
    with pytest.raises(ReplayInputError, match=r"found unknown key\(s\) \[.sigma.\]"):
        SensorModel.from_dict({"schema_version": "1.0", "sigma": 1.0})
    with pytest.raises(ReplayInputError, match="schema_version"):
        SensorModel.from_dict({"schema_version": "2.0"})


def test_noise_fit_recovers_white_and_slow_part_within_its_sigma_despite_a_ringing_robot_mode():
    """Whittle fit (replay.noise_model) of 24 synthetic quiet records of 1 s (white 2 µm + slow 1.5 µm at
    5 Hz + a 14 Hz robot ringing inside the left-out band): each parameter within 2 sigma of the truth
    in >= 80 % of the records (95 % expected for a calibrated sigma), within 3 sigma in >= 90 %."""
    from replay.noise_model import NoiseRecord, _keep, _periodogram, fit_noise

    s = SensorModel(noise_std_m=2.0e-6, coloured_std_m=1.5e-6, coloured_corner_hz=5.0)
    n = 5000
    t = np.arange(n) / FS
    truth = np.array([2.0e-6, 1.5e-6, 5.0])
    z = []
    for seed in range(24):
        rng = np.random.default_rng(100 + seed)
        x = s.noise(n, rng, FS) + 1.0e-6 * np.sin(2 * math.pi * 14.0 * t + seed)[:, None]
        f, I = _periodogram(x, FS)
        k = _keep(f, ((7.0, 35.0),), FS / 2)
        fit = fit_noise([NoiseRecord(f[k], I[k], 1.0, "quiet")], FS)
        est = np.array([fit.white_std_m, fit.coloured_std_m, fit.corner_hz])
        sd = np.array([fit.white_std_m_std, fit.coloured_std_m_std, fit.corner_hz_std])
        z.append((est - truth) / sd)
    z = np.abs(np.array(z))
    assert np.all(np.mean(z <= 2, axis=0) >= 0.8), np.mean(z <= 2, axis=0)
    assert np.all(np.mean(z <= 3, axis=0) >= 0.9), np.mean(z <= 3, axis=0)

