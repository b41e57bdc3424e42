"""Exact zero-order-hold sampled response (sysid.zoh) and the ML fit on it, against scipy's ZOH discretization."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.signal

from sysid import DofIdentifier, multisine
from sysid.frf import Frf
from sysid.ml import ml_fit, model_response, model_response_jac, pack
from sysid.model import DofModel, PlatformMode, RobotPair
from sysid.synthetic import simulate_open_loop
from sysid.zoh import zoh_response

FS = 2000.0
#: three modes at 160-410 Hz sampled at 2 kHz (the issue's case: the half-sample lag is 1-8 % off there)
TRUTH = DofModel(PlatformMode(300.0, 0.02, 1e-6),
                 (RobotPair(160.0, 0.015, 175.0, 0.015), RobotPair(410.0, 0.02, 380.0, 0.02)))
F = np.linspace(100.0, 600.0, 501)


def discrete_response(model: DofModel, f_hz: np.ndarray, fs_hz: float) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` of the ZOH state space (solved per line, no polynomial round trip)."""
    A, B, C, D, _ = (*model.to_discrete(fs_hz), None)
    z = np.exp(2j * np.pi * f_hz / fs_hz)
    return np.array([(C @ np.linalg.solve(zk * np.eye(A.shape[0]) - A, B) + D)[0, 0] for zk in z])


@pytest.mark.parametrize("n_delay", [0, 2])
def test_model_response_is_the_exact_zoh_response_of_to_discrete(n_delay):
    m = DofModel(TRUTH.platform, TRUTH.robot_pairs, delay_s=n_delay / FS)
    Hd = discrete_response(m, F, FS)
    H = model_response(pack(m, 1 / FS), F, 1 / FS)
    assert np.max(np.abs(H - Hd) / np.abs(Hd)) < 1e-7
    # the former half-sample approximation misses by more than 1 % in this band (the test can fail)
    H_half = m.frequency_response(F) * np.exp(-1j * np.pi * F / FS)
    assert np.max(np.abs(H_half - Hd) / np.abs(Hd)) > 0.01


def test_biproper_and_real_pole_zoh_matches_scipy_cont2discrete():
    # relative degree 0 with a real pole and a right-half-plane real zero: P = 3 (s - 400)(s^2 + 2 .05 w s + w^2)
    #   / ((s + 900)(s^2 + 2 .03 v s + v^2) ...) made biproper with a second real zero
    w, v = 2 * np.pi * 120.0, 2 * np.pi * 250.0
    zeros = np.concatenate([[400.0, -50.0], np.roots([1, 2 * 0.05 * w, w * w])])
    poles = np.concatenate([[-900.0, -30.0], np.roots([1, 2 * 0.03 * v, v * v])])
    g = -3.0
    num, den = g * np.poly(zeros).real, np.poly(poles).real
    bd, ad, _ = scipy.signal.cont2discrete((num, den), 1 / FS, method="zoh")
    for nd in (0, 3):
        _, Hd = scipy.signal.freqz(bd.ravel(), ad, worN=2 * np.pi * F / FS)
        Hd = Hd * np.exp(-2j * np.pi * F / FS * nd)
        H, _ = zoh_response(poles, zeros, g, F, 1 / FS, float(nd), jac=False)
        assert np.max(np.abs(H - Hd) / np.abs(Hd)) < 1e-8


def test_jacobian_and_delay_derivative_match_central_differences():
    th = pack(TRUTH, 1 / FS)
    th[-1] = 1.37  # fractional delay
    _, J = model_response_jac(th, F, 1 / FS)
    for i in range(th.size):
        d = np.zeros_like(th)
        d[i] = 1e-6
        Jn = (model_response(th + d, F, 1 / FS) - model_response(th - d, F, 1 / FS)) / 2e-6
        assert np.max(np.abs(Jn - J[:, i])) < 1e-5 * np.max(np.abs(J[:, i]))
    # continuous across a whole sample
    a, b = th.copy(), th.copy()
    a[-1], b[-1] = 1.0 - 1e-9, 1.0 + 1e-9
    assert np.max(np.abs(model_response(a, F, 1 / FS) - model_response(b, F, 1 / FS))) < 1e-9 * 1e-6 * 1e3


def test_noise_free_fit_recovers_the_truth_exactly():
    # the exact sampled FRF of to_discrete (noise-free), a nominal 1e-4 relative sigma per line
    m = DofModel(TRUTH.platform, TRUTH.robot_pairs, delay_s=1 / FS)
    H = discrete_response(m, F, FS)
    frf = Frf(F, H, (1e-4 * np.abs(H)) ** 2, np.ones(F.size), 1, "periodic", FS, np.ones(F.size))
    init = DofModel(PlatformMode(295.0, 0.03, 1.1e-6),
                    (RobotPair(162.0, 0.02, 173.0, 0.02), RobotPair(405.0, 0.03, 385.0, 0.03)), delay_s=0.5 / FS)
    fit = ml_fit(frf, init)
    est = fit.model
    got = [est.platform.f_hz, est.platform.zeta, est.platform.gain, est.delay_s * FS]
    want = [300.0, 0.02, 1e-6, 1.0]
    for p, q in zip(est.robot_pairs, m.robot_pairs):
        got += [p.pole_f_hz, p.pole_zeta, p.zero_f_hz, p.zero_zeta]
        want += [q.pole_f_hz, q.pole_zeta, q.zero_f_hz, q.zero_zeta]
    np.testing.assert_allclose(got, want, rtol=1e-7)
    assert fit.chi2 < 1e-10


@pytest.mark.parametrize("kind", ["white", "multisine"])
def test_noisy_3_mode_plant_at_2_khz_inside_3_sigma(kind):
    z = []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        if kind == "white":
            u, desc = rng.standard_normal(int(60 * FS)), None
        else:
            e = multisine(FS, 1.0, 30, 50.0, 700.0, phase="random", rng=rng)
            u, desc = e.signal / np.std(e.signal), e.description
        y = simulate_open_loop(TRUTH, u, FS, rng, white_std=1e-8)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = DofIdentifier(band_hz=(100, 600), n_pairs=2, settle_s=1.0,
                              subspace_check=False).fit(u, y, FS, excitation=desc).model_
        p = m.platform
        z += [(p.f_hz - 300.0) / p.f_hz_std, (p.zeta - 0.02) / p.zeta_std]
        for e_, t in zip(m.robot_pairs, TRUTH.robot_pairs):
            z += [(e_.pole_f_hz - t.pole_f_hz) / e_.pole_f_hz_std, (e_.zero_f_hz - t.zero_f_hz) / e_.zero_f_hz_std,
                  (e_.pole_zeta - t.pole_zeta) / e_.pole_zeta_std, (e_.zero_zeta - t.zero_zeta) / e_.zero_zeta_std]
    z = np.abs(np.asarray(z))
    # 30 estimates: at least 95 % inside 3 sigma, none beyond 4 sigma (before the exact ZOH: z up to 27)
    assert np.mean(z <= 3.0) >= 0.95 and z.max() < 4.0, np.round(z, 2)
