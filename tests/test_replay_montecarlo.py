"""Monte Carlo prediction: each draw equals a plain single replay with the same streams, draws are
reproducible from the run's identity, plant draws follow the model's standard deviations, and the
verdict is the fraction of draws over the limit against the risk level."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from replay.disturbance import Disturbance
from replay.metrics import Spec
from replay.montecarlo import Draws, _drawn_w
from replay.predict import predict
from replay.seeding import content_hash, seed_sequence, stream_rng
from replay.sensor import SensorModel
from replay.uncertainty import draw_plant, has_uncertainty
from sysid.model import PlantModel

FS = 5000.0


def _case(n_s: float = 1.2, seed: int = 5):
    from test_replay_kernel import paper_config

    model = PlantModel.nominal()
    n = int(n_s * FS)
    t = np.arange(n) / FS
    rng = np.random.default_rng(seed)
    d = np.c_[300e-6 * np.sin(2 * math.pi * 2 * t) + 5e-6 * np.sin(2 * math.pi * 31 * t),
              1e-3 * np.sin(2 * math.pi * 1.5 * t)] + 0.5e-6 * rng.standard_normal((n, 2))
    sensor = SensorModel(noise_std_m=2.5e-6, coloured_std_m=1.5e-6, coloured_corner_hz=5.0, quantization_m=1e-7)
    dist = Disturbance(t, d.copy(), d, FS, True, sensor, (1.0, 1.0), "sines")
    return model, paper_config(model), dist


def _uncertain(model: PlantModel, rel: float = 0.02) -> PlantModel:
    def dof(x):
        p = dataclasses.replace(x.platform, f_hz_std=rel * x.platform.f_hz, zeta_std=0.2 * x.platform.zeta,
                                gain_std=rel * x.platform.gain)
        pairs = tuple(dataclasses.replace(r, pole_f_hz_std=rel * r.pole_f_hz, zero_f_hz_std=rel * r.zero_f_hz)
                      for r in x.robot_pairs)
        return dataclasses.replace(x, platform=p, robot_pairs=pairs)

    return dataclasses.replace(model, tau=dof(model.tau), phi=dof(model.phi))


def test_each_noise_draw_equals_a_single_replay_with_its_stream():
    """The compiled per-draw metrics (one pass, no arrays) equal the statistics that ``predict``
    computes with numpy on the full signals of the same draw, to the last bit for max and p99."""
    model, cfg, dist = _case()
    spec = Spec(max_abs_e_tau_m=3e-6)
    p = predict(dist, model, cfg, spec=spec, seed=11, draws=Draws(6, 1))
    mc = p.mc
    assert mc.draws == Draws(6, 1) and mc.identity == dist.run_identity
    for i in range(6):
        rng = stream_rng(dist.run_identity, 11, "noise", int(mc.noise_index[i]))
        q = predict(dist, model, cfg, spec=spec, rng=rng, draws=None)
        s = q.stats
        assert mc.values["max_abs_e_tau_um"][i] == s["tau_true"].max_abs
        assert mc.values["p99_e_tau_um"][i] == s["tau_true"].p99
        assert mc.values["t_max_e_tau_s"][i] == pytest.approx(s["tau_true"].t_max_s, abs=1e-12)
        assert mc.values["rms_e_tau_um"][i] == pytest.approx(s["tau_true"].rms, rel=1e-12)
        assert mc.values["sensed_max_abs_e_tau_um"][i] == s["tau_sensed"].max_abs
        assert mc.values["sensed_rms_e_tau_um"][i] == pytest.approx(s["tau_sensed"].rms, rel=1e-12)
        assert mc.values["max_abs_e_phi_urad"][i] == s["phi_true"].max_abs
        assert mc.values["peak_force_n"][i] == max(q.peak_force_n)
        assert mc.values["rms_force_n"][i] == pytest.approx(max(q.rms_force_n), rel=1e-12)
        assert mc.values["max_continuous_rms_force_n"][i] == pytest.approx(max(q.max_continuous_rms_force_n), rel=1e-12)
        # first violation of the e_tau limit = the single run's check
        chk = next(c for c in q.verdict.checks if c.name == "max |e_tau|")
        fv = mc.first_violation_s["max |e_tau|"][i]
        assert (chk.first_violation_s is None) == (not math.isfinite(fv))
        if chk.first_violation_s is not None:
            assert fv == pytest.approx(chk.first_violation_s, abs=1e-12)
    # the nominal draw the figures show is noise stream 0
    assert p.stats["tau_true"].max_abs == mc.values["max_abs_e_tau_um"][0]


def test_draws_do_not_depend_on_threads_and_follow_the_run_identity():
    model, cfg, dist = _case()
    model = _uncertain(model)
    a = predict(dist, model, cfg, seed=3, draws=Draws(4, 3), workers=1).mc
    b = predict(dist, model, cfg, seed=3, draws=Draws(4, 3), workers=2).mc
    for k in a.values:
        np.testing.assert_array_equal(a.values[k], b.values[k])
    np.testing.assert_array_equal(a.env_abs_e_tau_um, b.env_abs_e_tau_um)
    # another seed, or another run content, gives other draws
    c = predict(dist, model, cfg, seed=4, draws=Draws(4, 3)).mc
    assert not np.array_equal(a.values["max_abs_e_tau_um"], c.values["max_abs_e_tau_um"])
    w2 = dist.w.copy()
    w2[0, 0] += 1e-12
    other = dataclasses.replace(dist, w=w2, d=w2)
    assert other.run_identity != dist.run_identity
    # the streams: SeedSequence of (seed, hash words) with spawn key (kind, index)
    ss = seed_sequence(dist.run_identity, 3, "plant", 2)
    assert ss.spawn_key == (1, 2) and ss.entropy[0] == 3
    assert dist.run_identity == content_hash(dist.w, tag=f"w;fs={FS!r}")


def test_plant_draws_follow_the_model_standard_deviations():
    """Sample mean and std of drawn parameters match the model's value and std (4 sigma of the
    sampling error, 4000 draws)."""
    model = _uncertain(PlantModel.nominal(), rel=0.03)
    assert has_uncertainty(model) and not has_uncertainty(PlantModel.nominal())
    rng = np.random.default_rng(0)
    n = 4000
    f = np.array([draw_plant(model, rng).tau.platform.f_hz for _ in range(n)])
    mu, s = model.tau.platform.f_hz, model.tau.platform.f_hz_std
    assert abs(f.mean() - mu) < 4 * s / math.sqrt(n)
    assert abs(f.std(ddof=1) / s - 1) < 4 / math.sqrt(2 * n)


def test_plant_draw_changes_the_open_loop_motion_through_T():
    """Reference run: w_m = w + (T_m - T) d, checked against scipy's ZOH (cont2discrete) and dlsim of
    the transmissibility T = (1 + 2 zeta s / w_p) P(s) / P(0) of both plants; the nominal plant as
    the draw leaves w unchanged, phi's draw moves only phi."""
    import scipy.signal

    from replay.plant import transmissibility_ss

    model, _, dist = _case(n_s=1.0)
    np.testing.assert_allclose(_drawn_w(dist, model, model, FS), dist.w, rtol=0, atol=1e-18)
    hi = dataclasses.replace(model, tau=dataclasses.replace(
        model.tau, platform=dataclasses.replace(model.tau.platform, f_hz=1.05 * model.tau.platform.f_hz)))
    diff = _drawn_w(dist, model, hi, FS) - dist.w
    assert np.abs(diff[:, 1]).max() == 0.0

    def sim(dof):
        ss = transmissibility_ss(dof)
        sysd = scipy.signal.cont2discrete((ss.A, ss.B, ss.C, ss.D), 1.0 / FS, method="zoh")
        return scipy.signal.dlsim(sysd[:4] + (1.0 / FS,), dist.d[:, 0])[1][:, 0]

    expected = sim(hi.tau) - sim(model.tau)
    assert np.abs(expected).max() > 1e-7  # the draw matters at this size
    np.testing.assert_allclose(diff[:, 0], expected, rtol=0, atol=1e-9 * np.abs(expected).max())


def test_verdict_is_the_fraction_of_draws_over_the_limit_against_the_risk_level():
    model, cfg, dist = _case()
    p = predict(dist, model, cfg, draws=Draws(20, 1))
    v = np.sort(p.mc.values["max_abs_e_tau_um"])
    limit_um = float(0.5 * (v[15] + v[16]))  # 4 of 20 draws above
    for risk, passed in ((0.25, True), (0.2, True), (0.15, False), (0.0, False)):
        q = predict(dist, model, cfg, spec=Spec(max_abs_e_tau_m=limit_um / 1e6), draws=Draws(20, 1), max_risk=risk)
        assert q.mc.p_exceed("max |e_tau|") == pytest.approx(0.2)
        assert q.verdict.passed is passed
        chk = q.verdict.checks[0]
        assert chk.value == pytest.approx(0.2) and chk.limit == risk
        assert "in 4 of 20 draws" in chk.describe()
        s = q.summary()
        assert s["p_exceed_e_tau"] == pytest.approx(0.2) and s["limits"]["max_risk"] == risk
        assert len(s["monte_carlo"]["failing_draws"]) == 4
        assert all(r["max_abs_e_tau_um"] > limit_um for r in s["monte_carlo"]["failing_draws"])
    med, lo, hi = q.band("max_abs_e_tau_um")
    assert lo <= med <= hi and med == pytest.approx(np.median(v))
