"""Open-loop identification against the closed-form truth of synthetic data from PlantModel."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from sysid import (
    DofIdentifier,
    DofModel,
    PlantIdentifier,
    PlantModel,
    PlatformMode,
    SysidError,
    SysidWarning,
    multisine,
    scale_to_limits,
)
from sysid.synthetic import simulate_open_loop, stabilizer_frame

FS = 5000.0
TRUTH = PlantModel.nominal()


def open_loop_data(model: DofModel, seed: int, *, duration_s: float = 60.0, period_s: float = 2.0,
                   white: float = 1e-6, coloured: float = 2e-6, band=(3.0, 80.0), stroke: float = 2.5e-3,
                   force_limit: float = 10.0):
    rng = np.random.default_rng(seed)
    exc = multisine(FS, period_s, int(duration_s / period_s), *band, phase="random", rng=rng)
    exc = scale_to_limits(exc, model, force_limit=force_limit, stroke_m=stroke)
    y = simulate_open_loop(model, exc.signal, FS, rng, white_std=white, coloured_std=coloured)
    return exc, y


def rel_err(est: float, true: float) -> float:
    return abs(est - true) / true


@pytest.mark.parametrize("dof", ["tau", "phi"])
def test_open_loop_accuracy_meets_the_targets(dof):
    truth = TRUTH.dof(dof)
    # phi: sensor noise maps to sqrt(2) sigma / d [rad]; the stroke to 2.5 mm / (d/2); force to r_a 2 F
    scale = 1.0 if dof == "tau" else math.sqrt(2) / 0.06
    stroke = 2.5e-3 if dof == "tau" else 2.5e-3 / 0.03
    exc, y = open_loop_data(truth, seed=11, white=1e-6 * scale, coloured=2e-6 * scale, stroke=stroke,
                            force_limit=10.0 if dof == "tau" else 0.6)
    idf = DofIdentifier().fit(exc.signal, y, FS, excitation=exc.description)
    m, t = idf.model_, truth
    assert idf.order_ == 1
    assert rel_err(m.platform.f_hz, t.platform.f_hz) < 1e-3        # 0.1 %
    assert rel_err(m.platform.zeta, t.platform.zeta) < 0.10        # 10 %
    assert rel_err(m.platform.gain, t.platform.gain) < 0.01
    p, q = m.robot_pairs[0], t.robot_pairs[0]
    assert rel_err(p.pole_f_hz, q.pole_f_hz) < 0.01 and rel_err(p.zero_f_hz, q.zero_f_hz) < 0.01
    assert m.delay_s < 0.5 / FS
    # every quantity has a finite standard deviation
    for v in (m.platform.f_hz_std, m.platform.zeta_std, m.platform.gain_std, p.pole_f_hz_std, p.zero_f_hz_std,
              p.pole_zeta_std, p.zero_zeta_std):
        assert math.isfinite(v) and v > 0
    assert "lowest BIC" in idf.order_reason_


def test_true_values_inside_3_sigma_in_at_least_95_percent_of_seeds():
    truth = TRUTH.tau
    q = truth.robot_pairs[0]
    inside, total = 0, 0
    for seed in range(20):
        exc, y = open_loop_data(truth, seed=100 + seed, duration_s=24.0, white=3e-6, coloured=3e-6)
        m = DofIdentifier(settle_s=6.0, holdout_fraction=0.0, n_pairs=1, subspace_check=False).fit(
            exc.signal, y, FS, excitation=exc.description).model_
        p = m.robot_pairs[0]
        checks = [
            (m.platform.f_hz, m.platform.f_hz_std, truth.platform.f_hz),
            (m.platform.zeta, m.platform.zeta_std, truth.platform.zeta),
            (p.pole_f_hz, p.pole_f_hz_std, q.pole_f_hz),
            (p.zero_f_hz, p.zero_f_hz_std, q.zero_f_hz),
            (p.pole_zeta, p.pole_zeta_std, q.pole_zeta),
        ]
        for est, sd, true in checks:
            inside += abs(est - true) <= 3 * sd
            total += 1
    assert inside / total >= 0.95, f"{inside}/{total} inside 3 sigma"


def test_order_selection_finds_zero_and_two_pairs():
    bare = DofModel(PlatformMode(22.0, 0.008, 2.6e-4))
    exc, y = open_loop_data(bare, seed=3, duration_s=30.0)
    idf = DofIdentifier().fit(exc.signal, y, FS, excitation=exc.description)
    assert idf.order_ == 0 and rel_err(idf.model_.platform.f_hz, 22.0) < 1e-3
    from sysid import RobotPair

    two = DofModel(PlatformMode(22.0, 0.008, 2.6e-4), (RobotPair(9.0, 0.03, 9.6, 0.03),
                                                      RobotPair(35.0, 0.02, 37.0, 0.02)))
    exc, y = open_loop_data(two, seed=4, duration_s=40.0)
    idf = DofIdentifier(max_pairs=3).fit(exc.signal, y, FS, excitation=exc.description)
    assert idf.order_ == 2, idf.order_reason_
    got = sorted((p.pole_f_hz, p.zero_f_hz) for p in idf.model_.robot_pairs)
    for (gp, gz), (tp, tz) in zip(got, [(9.0, 9.6), (35.0, 37.0)]):
        assert rel_err(gp, tp) < 0.01 and rel_err(gz, tz) < 0.01


def test_validation_nrmse_matches_the_noise_level():
    truth = TRUTH.tau
    exc, y = open_loop_data(truth, seed=7, duration_s=40.0, white=5e-6, coloured=0.0)
    idf = DofIdentifier().fit(exc.signal, y, FS, excitation=exc.description)
    v = idf.validation_
    n = v.n_samples
    y_hold = y[-n:]
    # output-error model close to truth: NRMSE ~ noise std / output std (closed form for white noise)
    expected = 100 * 5e-6 / np.std(y_hold)
    assert v.nrmse_percent == pytest.approx(expected, rel=0.1)
    # white output noise: residual autocorrelation and input cross-correlation mostly inside the 99 % band
    assert v.frac_auto_outside < 0.05 and v.frac_cross_outside < 0.05


def test_plant_identifier_on_a_stabilizer_frame_both_dof():
    rng = np.random.default_rng(21)
    e_tau = scale_to_limits(multisine(FS, 2.0, 25, 3.0, 80.0, phase="random", rng=rng), TRUTH.tau, force_limit=10.0)
    e_phi = scale_to_limits(multisine(FS, 2.0, 25, 3.0, 80.0, phase="random", rng=rng), TRUTH.phi,
                            force_limit=0.6, stroke_m=2.5e-3 / 0.03)
    frame = stabilizer_frame(TRUTH, e_tau.signal, e_phi.signal, FS, rng, sensor_white_std=1e-6)
    pid = PlantIdentifier().fit(frame, fs_hz=FS, excitation=e_tau.description, sources=("synthetic",))
    for dof in ("tau", "phi"):
        m, t = pid.model_.dof(dof), TRUTH.dof(dof)
        assert rel_err(m.platform.f_hz, t.platform.f_hz) < 1e-3
        assert rel_err(m.platform.zeta, t.platform.zeta) < 0.1
        assert rel_err(m.robot_pairs[0].zero_f_hz, t.robot_pairs[0].zero_f_hz) < 0.01
    back = PlantModel.from_json(pid.model_.to_json())
    assert back == pid.model_
    assert pid.model_.provenance.order == 1 and pid.model_.provenance.sources == ("synthetic",)


def test_refusals_name_the_problem():
    truth = TRUTH.tau
    exc, y = open_loop_data(truth, seed=5, duration_s=20.0)
    # noise far above the response: coherence too low
    noisy = y + 1e-2 * np.random.default_rng(0).standard_normal(y.size)
    with pytest.raises(SysidError, match="coherence"):
        DofIdentifier().fit(exc.signal, noisy, FS, excitation=exc.description)
    # excitation only 30-80 Hz but band 4-60 Hz requested... wider than covered
    e2, y2 = open_loop_data(truth, seed=5, duration_s=20.0, band=(40.0, 80.0))
    with pytest.raises(SysidError, match="does not cover"):
        DofIdentifier(band_hz=(2.0, 60.0)).fit(e2.signal, y2, FS, excitation=e2.description)
    # resolution request beyond the record
    with pytest.raises(SysidError, match="too short"):
        DofIdentifier(estimator="H1", resolution_hz=0.01).fit(exc.signal, y, FS)
    # partial coverage is a warning, not a silent change
    e3, y3 = open_loop_data(truth, seed=6, duration_s=20.0, band=(3.0, 45.0))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        idf = DofIdentifier(band_hz=(3.0, 60.0)).fit(e3.signal, y3, FS, excitation=e3.description)
    assert any(issubclass(x.category, SysidWarning) and "covers only" in str(x.message) for x in w)
    assert idf.band_hz_[1] <= 45.0


def test_analytic_jacobian_matches_central_differences():
    from sysid.ml import model_response, model_response_jac, pack

    th = pack(TRUTH.tau, 1 / FS)
    th[-1] = 1.3
    f = np.linspace(3.0, 80.0, 40)
    _, J = model_response_jac(th, f, 1 / FS)
    for i in range(th.size):
        d = np.zeros_like(th)
        d[i] = 1e-7
        Jn = (model_response(th + d, f, 1 / FS) - model_response(th - d, f, 1 / FS)) / 2e-7
        np.testing.assert_allclose(J[:, i], Jn, rtol=1e-5, atol=1e-9 * np.max(np.abs(J)))


@pytest.mark.parametrize("kind", ["chirp", "prbs", "noise", "fs2000"])
def test_other_excitations_and_sample_rates(kind):
    from sysid import log_chirp, prbs

    truth = TRUTH.tau
    rng = np.random.default_rng(12)
    fs, desc, nperseg = FS, None, None
    if kind == "chirp":  # repeated sweep, described as periodic
        e = log_chirp(FS, 10.0, 2.0, 100.0, amplitude=0.5, n_periods=5)
        x, desc = e.signal, e.description
    elif kind == "prbs":
        e = prbs(FS, 12, 50, clock_divider=10, amplitude=0.2)
        x, desc = e.signal[: int(45 * FS)], e.description
    elif kind == "noise":  # non-periodic: local polynomial method
        x, nperseg = 0.3 * rng.standard_normal(int(60 * FS)), int(20 * FS)
    else:  # another sample rate
        fs = 2000.0
        e = multisine(fs, 2.0, 25, 3.0, 80.0, phase="random", rng=rng, amplitude=0.5)
        x, desc = e.signal, e.description
    y = simulate_open_loop(truth, x, fs, rng, white_std=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        idf = DofIdentifier(nperseg=nperseg).fit(x, y, fs, excitation=desc)
    m, q = idf.model_, truth.robot_pairs[0]
    assert idf.estimator_ == ("lpm" if kind == "noise" else "periodic")
    assert idf.order_ == 1, idf.order_reason_
    assert rel_err(m.platform.f_hz, truth.platform.f_hz) < 1e-3
    assert rel_err(m.platform.zeta, truth.platform.zeta) < 0.1
    assert rel_err(m.robot_pairs[0].pole_f_hz, q.pole_f_hz) < 0.01
    assert rel_err(m.robot_pairs[0].zero_f_hz, q.zero_f_hz) < 0.01


def test_bootstrap_over_periods_agrees_with_the_ml_covariance():
    from sysid import bootstrap_periods

    exc, y = open_loop_data(TRUTH.tau, seed=3, duration_s=30.0, white=3e-6, coloured=3e-6)
    idf = DofIdentifier(holdout_fraction=0.0, subspace_check=False).fit(exc.signal, y, FS, excitation=exc.description)
    b = bootstrap_periods(idf, exc.signal, y, n_boot=60, rng=np.random.default_rng(0))
    m, p = idf.model_, idf.model_.robot_pairs[0]
    assert b.n_periods == 12 and b.samples.shape[0] >= 55
    # two independent uncertainty estimates of the same fit agree within a factor 2
    for boot, ml in ((b.std["platform_f_hz"], m.platform.f_hz_std), (b.std["platform_zeta"], m.platform.zeta_std),
                     (b.std["pair0_pole_f_hz"], p.pole_f_hz_std), (b.std["pair0_zero_f_hz"], p.zero_f_hz_std)):
        assert 0.5 < boot / ml < 2.0, (boot, ml)
    from sysid import SysidError

    short = DofIdentifier().fit(exc.signal[:40000], y[:40000], FS, excitation=exc.description)
    with pytest.raises(SysidError, match="at least 4"):
        bootstrap_periods(short, exc.signal[:40000], y[:40000], rng=np.random.default_rng(0))
