"""Metrics and verdict against closed forms; the prediction summary end to end on a known run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from replay.disturbance import Disturbance
from replay.errors import ReplayInputError
from replay.metrics import Spec, error_stats, verdict
from replay.predict import predict
from replay.sensor import SensorModel
from sysid.model import PlantModel

FS = 5000.0


def test_error_stats_of_a_sine_match_closed_forms():
    t = np.arange(200_000) / FS
    e = 7e-6 * np.sin(2 * math.pi * 3.1 * t)
    s = error_stats(t, e)
    assert s.max_abs == pytest.approx(7.0, rel=1e-6)
    assert s.rms == pytest.approx(7.0 / math.sqrt(2), rel=1e-4)
    # P(|sin| <= x) = (2/pi) arcsin(x)  =>  p99 = sin(0.99 pi/2)
    assert s.p99 == pytest.approx(7.0 * math.sin(0.99 * math.pi / 2), rel=1e-3)


def test_verdict_names_the_failed_limit_and_when():
    t = np.arange(10_000) / FS
    e = np.zeros((t.size, 2))
    e[6000:6100, 0] = 25e-6  # 100 samples above 20 µm from t = 1.2 s
    f = np.full((t.size, 2), 5.0)
    f[8000:, 1] = 21.0
    v = verdict(Spec(), t, e, f, np.zeros(t.size, bool))
    assert not v.passed and v.label == "fail"
    tau, force = v.checks
    assert not tau.passed and tau.first_violation_s == pytest.approx(1.2) and tau.violation_s == pytest.approx(0.02)
    assert tau.value == pytest.approx(25.0)
    assert not force.passed and force.first_violation_s == pytest.approx(1.6)
    assert "exceeds 20 µm first at t = 1.200 s" in v.failed[0]
    ok = verdict(Spec(rms_force_n=None), t, e * 0.5, f, np.zeros(t.size, bool))
    assert ok.passed and len(ok.checks) == 1


def test_spec_json_round_trip_and_validation():
    s = Spec(max_abs_e_tau_m=15e-6, max_abs_e_phi_rad=1e-4, max_saturation_s=0.0)
    assert Spec.from_json(s.to_json()) == s
    with pytest.raises(ReplayInputError, match=r"replay spec: max_abs_e_tau: expected only the keys .*found unknown key"):
        Spec.from_dict({"max_abs_e_tau": 1})
    with pytest.raises(ReplayInputError, match="must be a number >= 0"):
        Spec(max_abs_e_tau_m=-1.0)


def test_predict_zero_disturbance_noise_free_gives_zero_error_and_infinite_reduction():
    from test_replay_kernel import paper_config

    model = PlantModel.nominal()
    n = 5000
    z = np.zeros((n, 2))
    dist = Disturbance(np.arange(n) / FS, z, z, FS, True, SensorModel(noise_std_m=0.0), (1.0, 1.0), "zeros")
    p = predict(dist, model, paper_config(model))
    assert p.stats["tau_true"].max_abs == 0.0 and p.peak_force_n == (0.0, 0.0)
    assert p.summary()["verdict"] == "pass"


def test_predict_static_offset_needs_the_static_spring_force():
    """A constant open-loop offset w0 is cancelled by the integrator with force u = -w0 / K (closed form)."""
    from test_replay_kernel import paper_config

    model = PlantModel.nominal()
    n = int(3 * FS)
    w = np.zeros((n, 2)); w[:, 0] = 100e-6
    dist = Disturbance(np.arange(n) / FS, w, w, FS, True, SensorModel(noise_std_m=0.0), (1.0, 1.0), "step")
    p = predict(dist, model, paper_config(model), spec=Spec(settle_s=2.5))
    u_tau = p.signals.force[-1].sum()
    assert u_tau == pytest.approx(-100e-6 / model.tau.platform.gain, rel=1e-3)
    assert p.stats["tau_true"].max_abs < 0.05  # µm: the integrator has removed the offset
    s = p.summary()
    for key in ("verdict", "max_abs_e_tau_um", "rms_e_tau_um", "max_abs_e_phi_urad", "reduction_factor",
                "peak_force_n", "rms_force_n"):
        assert key in s
    assert s["reduction_factor"] == pytest.approx(100.0 / s["max_abs_e_tau_um"])


def test_band_rms_of_white_noise_matches_closed_form():
    """White noise of std s at fs: one-sided PSD 2 s^2/fs, so the RMS in [f1, f2) is s sqrt(2 (f2 - f1)/fs)."""
    from replay.validation import band_rms, error_psd

    rng = np.random.default_rng(5)
    e = 3e-6 * rng.standard_normal(400_000)
    f, p = error_psd(e, FS)
    for lo, hi in ((10.0, 50.0), (200.0, 2500.0)):
        assert band_rms(f, p, (lo, hi)) == pytest.approx(3e-6 * math.sqrt(2 * (hi - lo) / FS), rel=0.03)


@pytest.mark.parametrize("with_setpoint", [False, True])
def test_predict_statistics_equal_plain_numpy_on_the_signals(with_setpoint):
    """The prediction's numbers (computed on views of the evaluated span) equal the textbook
    formulas applied with a boolean mask to the run's signals (the previous implementation)."""
    from test_replay_kernel import paper_config

    model = PlantModel.nominal()
    n = int(1.5 * FS)
    t = np.arange(n) / FS
    rng = np.random.default_rng(12)
    w = np.c_[400e-6 * np.sin(2 * math.pi * 3 * t), 2e-3 * np.sin(2 * math.pi * 2 * t)]
    w = w + 1e-6 * rng.standard_normal((n, 2))
    d = 1.3 * w
    sensor = SensorModel(noise_std_m=3e-6, coloured_std_m=1e-6, coloured_corner_hz=5.0)
    dist = Disturbance(t, w, d, FS, True, sensor, (1.0, 1.0), "sines")
    sp = np.c_[np.full(n, 5e-6), np.zeros(n)] if with_setpoint else None
    config = paper_config(model, f_peak_n=0.6, f_rms_n=0.4, thermal_time_constant_s=0.1)
    spec = Spec(settle_s=0.3, max_saturation_s=0.01)
    p = predict(dist, model, config, spec=spec, setpoint=sp, rng=np.random.default_rng(3))
    s = p.signals
    keep = s.t >= spec.settle_s
    spk = np.zeros((n, 2)) if sp is None else sp
    e = (spk - s.y_true)[keep]
    es = (spk - s.y_meas)[keep]
    for key, col in (("tau_true", e[:, 0]), ("phi_true", e[:, 1]), ("tau_sensed", es[:, 0]),
                     ("tau_unstabilized", d[keep, 0])):
        a = np.abs(col)
        st = p.stats[key]
        assert st.max_abs == pytest.approx(a.max() * 1e6, rel=1e-12)
        assert st.rms == pytest.approx(math.sqrt(np.mean(col**2)) * 1e6, rel=1e-12)
        assert st.p99 == pytest.approx(np.percentile(a, 99) * 1e6, rel=1e-12)
        assert st.t_max_s == s.t[keep][np.argmax(a)]
    f = s.force[keep]
    assert s.saturated[keep].mean() > 0.01, "the case must saturate"
    np.testing.assert_allclose(p.peak_force_n, np.abs(f).max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(p.rms_force_n, np.sqrt(np.mean(f**2, axis=0)), rtol=1e-12)
    np.testing.assert_allclose(p.max_continuous_rms_force_n, np.sqrt(s.p_thermal[keep]).max(axis=0), rtol=1e-12)
    assert p.saturation_s == pytest.approx(s.saturated[keep].sum() / FS, rel=1e-12)
    ref = verdict(spec, s.t[keep], e, np.sqrt(s.p_thermal[keep]), s.saturated[keep])
    assert p.single_verdict == ref and not p.single_verdict.passed
