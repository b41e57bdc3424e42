"""Truth parameters, trajectories and disturbances of the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from datasets import DatasetError, Move, Trajectory, TruthParams, UnknownDatasetError, get_scenario
from datasets.disturbances import GEAR_BAND_HZ, gear_noise, push_force, sensor_noise
from datasets.kinematics import PATH_Y_M, ik_wrist
from datasets.params import PARAM_RANGES, RigConfig
from datasets.robot import L_FORE_M, L_UPPER_M


def test_truth_draw_is_deterministic_within_ranges_and_round_trips():
    a = TruthParams.draw(np.random.default_rng(5))
    assert a == TruthParams.draw(np.random.default_rng(5))
    assert a != TruthParams.draw(np.random.default_rng(6))
    for name, (nom, lo, hi, kind, _) in PARAM_RANGES.items():
        vals = np.atleast_1d(getattr(a, name))
        noms = np.atleast_1d(nom)
        if kind == "common_scale":  # one factor for the whole vector (zeros stay zero)
            nz = noms > 0
            assert np.all(vals[~nz] == 0), name
            vals = vals[nz] / noms[nz]
            assert np.ptp(vals) < 1e-12 * vals[0], name
        elif kind == "scale":
            vals = vals / noms
        assert np.all((vals >= lo) & (vals <= hi)), name
    assert TruthParams.from_dict(a.to_dict()) == a
    nominal = TruthParams.nominal()
    # consistent with sysid.PlantModel.nominal(): 0.2 kg and 2e-4 kg m^2 at 22 Hz
    assert nominal.platform_mass_kg == 0.2 and nominal.platform_inertia_kg_m2 == 2e-4
    assert nominal.k_tau_n_per_m == pytest.approx(0.2 * (2 * math.pi * 22) ** 2)


def test_truth_schema_1_0_and_1_1_files_are_read_as_simulated():
    now = TruthParams.nominal().to_dict()
    assert now["schema_version"] == "1.2"
    assert now["joint_damping_alpha_per_s"] == TruthParams.nominal().joint_damping_alpha_per_s > 0
    before_1_2 = {k: v for k, v in now.items() if k != "joint_damping_alpha_per_s"}
    old = {**before_1_2, "schema_version": "1.0", "joint_damping_s": 4.5e-4}
    t = TruthParams.from_dict(old)
    assert t.joint_damping_s == (4.5e-4, 4.5e-4, 4.5e-4)
    assert t.joint_damping_alpha_per_s == 0.0  # those runs had no mass-proportional damper
    t11 = TruthParams.from_dict({**before_1_2, "schema_version": "1.1", "joint_damping_s": [4.05e-4, 4.6e-4, 0.0]})
    assert t11.joint_damping_s == (4.05e-4, 4.6e-4, 0.0) and t11.joint_damping_alpha_per_s == 0.0
    with pytest.raises(DatasetError, match="joint_damping_alpha_per_s"):
        TruthParams(joint_damping_alpha_per_s=-1.0)
    assert TruthParams.nominal().to_dict()["joint_damping_s"] == list(TruthParams.nominal().joint_damping_s)
    with pytest.raises(DatasetError, match="joint_damping_s needs 3 values"):
        TruthParams(joint_damping_s=(1e-4, 1e-4))
    with pytest.raises(DatasetError, match="joint_damping_s"):
        TruthParams(joint_damping_s=(1e-4, -1e-4, 0.0))


def test_bad_parameters_raise_clear_errors():
    with pytest.raises(DatasetError, match="platform_mass_kg"):
        TruthParams(platform_mass_kg=-1.0)
    with pytest.raises(DatasetError, match="3 values"):
        TruthParams(joint_stiffness_nm_per_rad=(1.0, 2.0))
    with pytest.raises(DatasetError, match="Generator"):
        TruthParams.draw(5)  # type: ignore[arg-type]
    with pytest.raises(DatasetError, match="schema_version"):
        TruthParams.from_dict({"schema_version": "2.0"})
    with pytest.raises(DatasetError, match="divide"):
        RigConfig(robot_state_rate_hz=3000.0)
    with pytest.raises(UnknownDatasetError, match="known"):
        get_scenario("nope")
    with pytest.raises(ValueError):  # DatasetError is a ValueError too
        Move(1.0, -1.0)


@pytest.mark.parametrize("profile", ["constant", "min_jerk"])
def test_trajectory_profiles(profile):
    tr = Trajectory(0.5, (Move(1.0, 0.5, profile, 0.2), Move(0.6, 0.5, profile, 0.2)), t_start_s=0.1)
    fs = 5000.0
    t = np.arange(int(tr.duration_s * fs)) / fs
    x, v, a = tr.wrist(t)
    assert x[0] == 0.5 and x[-1] == pytest.approx(0.6)
    assert np.max(np.abs(v)) == pytest.approx(0.5, rel=1e-3)  # the speed is the (peak) speed
    # velocity and acceleration are the derivatives of the position
    x_int = 0.5 + np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / fs])
    np.testing.assert_allclose(x_int, x, atol=0.5 / fs)  # one sample of a velocity step at most
    if profile == "min_jerk":
        assert tr.moves[0].duration(0.5) == pytest.approx(1.875 * 0.5 / 0.5)
        np.testing.assert_allclose(np.gradient(v, t)[5:-5], a[5:-5], atol=1e-2)
    ref = tr.joint_reference(t)
    # forward kinematics of the reference: wrist on the horizontal line, tool pointing down
    q = ref.q
    xw = L_UPPER_M * np.cos(q[:, 0]) + L_FORE_M * np.cos(q[:, 0] + q[:, 1])
    yw = L_UPPER_M * np.sin(q[:, 0]) + L_FORE_M * np.sin(q[:, 0] + q[:, 1])
    np.testing.assert_allclose(xw, x, atol=1e-12)
    np.testing.assert_allclose(yw, PATH_Y_M, atol=1e-12)
    np.testing.assert_allclose(q.sum(axis=1), -math.pi / 2, atol=1e-12)
    q_int = q[0] + np.concatenate([np.zeros((1, 3)), np.cumsum((ref.qd[1:] + ref.qd[:-1]) / 2, axis=0) / fs])
    np.testing.assert_allclose(q_int, q, atol=1e-6 if profile == "min_jerk" else 1e-3)  # velocity steps: dt/2 each


def test_ik_out_of_reach():
    with pytest.raises(DatasetError, match="reach"):
        ik_wrist(np.array([1.3]))


def test_gear_noise_rms_and_band():
    rng = np.random.default_rng(1)
    fs = 5000.0
    g = gear_noise(rng, 200_000, fs, 0.5)
    assert g.shape == (200_000, 3)
    np.testing.assert_allclose(np.sqrt(np.mean(g**2, axis=0)), 0.5, rtol=0.05)
    f, P = scipy.signal.welch(g[:, 0], fs, nperseg=4096)
    inband = P[(f > 20) & (f < 150)].mean()
    assert P[f > 1500].mean() < 0.01 * inband and P[(f > 0) & (f < 2.0)].mean() < 0.05 * inband
    assert GEAR_BAND_HZ[0] < GEAR_BAND_HZ[1]


def test_sensor_noise_white_and_coloured_parts():
    rng = np.random.default_rng(2)
    fs, n = 5000.0, 400_000
    w, c, fc = 2e-6, 1.5e-6, 5.0
    x = sensor_noise(rng, n, fs, w, c, fc)
    assert np.std(x[:, 0]) == pytest.approx(math.hypot(w, c), rel=0.05)
    # the coloured part dominates the low band: PSD at 1 Hz vs the white floor at 1 kHz
    f, P = scipy.signal.welch(x[:, 0], fs, nperseg=1 << 15)
    white_psd = w**2 / (fs / 2)
    coloured_psd_1hz = c**2 / (math.pi * fc) / (1 + (1 / fc) ** 2) * 1.0  # one-sided Lorentzian at 1 Hz
    lo = P[(f > 0.8) & (f < 1.2)].mean()
    hi = P[(f > 900) & (f < 1100)].mean()
    assert hi == pytest.approx(white_psd, rel=0.1)
    assert lo == pytest.approx(white_psd + coloured_psd_1hz, rel=0.2)
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 0.02  # independent sensors


def test_push_profile():
    t = np.linspace(0, 8, 8001)
    F = push_force(t, 40.0)
    assert F[t < 4.0].max() == 0 and F[(t > 4.05) & (t < 6.0)].min() == pytest.approx(40.0)
    assert F[t > 6.03].max() == pytest.approx(0.0, abs=1e-12)


def test_rig_config_round_trip_and_unknown_keys(tmp_path):
    from datasets.registry import read_manifest

    rig = RigConfig(payload_kg=2.0)
    assert RigConfig.from_dict(rig.to_dict()) == rig
    with pytest.raises(DatasetError, match="unknown rig setting"):
        RigConfig.from_dict({**rig.to_dict(), "sample_rate": 1.0})
    with pytest.raises(DatasetError, match="not found"):
        read_manifest(tmp_path / "manifest.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(DatasetError, match="not valid JSON"):
        read_manifest(tmp_path / "bad.json")
