"""The ML fit's likelihood when the line variances are estimates (Student-t), against closed-form truth.

Truth: ``PlantModel.nominal().tau`` evaluated exactly on 5-50 Hz lines; each line gets complex Gaussian
noise of a known variance ``sigma_k^2`` and a variance *estimate* ``s_k^2 = sigma_k^2 chi2_nu / nu``
(what period averaging with pooled between-period spreads delivers, ``nu = 14`` at 2 periods).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sysid import Frf, PlantModel, SysidError, ml_fit
from sysid.ml import _t_scale, model_response, pack

FS = 5000.0
TRUTH = PlantModel.nominal().tau
F = np.arange(5.0, 50.01, 0.2)
NU = 14.0


def noisy_frf(rng: np.random.Generator, nu: float = NU, rel_sigma: float = 2e-3) -> Frf:
    """Exact P on F plus CN(0, sigma^2) noise, with a chi2_nu variance estimate per line."""
    P = model_response(pack(TRUTH, 1 / FS), F, 1 / FS)
    var = (rel_sigma * np.abs(P)) ** 2
    H = P + np.sqrt(var / 2) * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size))
    s2 = var * rng.chisquare(nu, F.size) / nu
    return Frf(f_hz=F, H=H, var=s2, coherence=np.ones_like(F), n_avg=2, method="periodic", fs_hz=FS,
               u_power=np.ones_like(F), var_dof=nu)


def test_t_scale_matches_its_closed_form_and_derivative():
    # c(r) = nu ln(1 + r/nu) / r, c -> 1 at r -> 0; c' by central differences
    r = np.array([0.0, 1e-9, 1e-4, 0.3, 2.0, 40.0, 1e4])
    c, dc = _t_scale(r, NU)
    exact = np.where(r > 0, NU * np.log1p(r / NU) / np.where(r > 0, r, 1.0), 1.0)
    np.testing.assert_allclose(c, exact, rtol=1e-12)
    h = 1e-6 * np.maximum(r, 1.0)
    num = (_t_scale(r + h, NU)[0] - _t_scale(np.maximum(r - h, 0.0), NU)[0]) / (r + h - np.maximum(r - h, 0.0))
    np.testing.assert_allclose(dc, num, rtol=1e-5, atol=1e-10)


def test_student_t_fit_is_exact_without_noise_and_reduces_to_gaussian_for_infinite_dof():
    P = model_response(pack(TRUTH, 1 / FS), F, 1 / FS)
    frf = Frf(f_hz=F, H=P, var=(1e-3 * np.abs(P)) ** 2, coherence=np.ones_like(F), n_avg=2, method="periodic",
              fs_hz=FS, u_power=np.ones_like(F), var_dof=NU)
    start = replace(TRUTH, platform=replace(TRUTH.platform, f_hz=TRUTH.platform.f_hz * 1.005))
    fit = ml_fit(frf, start)
    assert abs(fit.model.platform.f_hz / TRUTH.platform.f_hz - 1) < 1e-9
    assert fit.var_dof == NU and fit.deviance == pytest.approx(fit.chi2 * (NU + 2) / NU)
    # chi2 = sum nu ln(1 + r/nu) -> sum r for nu -> inf: the same fit as the Gaussian one
    rng = np.random.default_rng(5)
    noisy = noisy_frf(rng)
    big = ml_fit(replace(noisy, var_dof=1e9), TRUTH)
    gauss = ml_fit(replace(noisy, var_dof=math.inf), TRUTH)
    assert big.chi2 == pytest.approx(gauss.chi2, rel=1e-6)
    np.testing.assert_allclose(big.theta, gauss.theta, rtol=0, atol=1e-7)
    with pytest.raises(SysidError, match="var_dof"):
        ml_fit(replace(noisy, var_dof=2.0), TRUTH)


def test_student_t_sigmas_are_honest_with_estimated_variances():
    """60 draws: z = (estimate - truth) / reported sigma of platform f, zeta and the pair's pole/zero f.

    With estimated variances the Gaussian fit's weights are nu/(nu-2) too large on average, so its chi2
    is ~17 % high (and its BIC differences inflated); the t fit's chi2/dof is ~1, its z-scores have unit
    spread (the std of 60 unit-normal z has sampling error ~9 %: 0.75-1.3 holds with > 99 % probability)."""
    rng = np.random.default_rng(2026)
    z = {"f": [], "zeta": [], "pole": [], "zero": []}
    red_t, red_g = [], []
    for _ in range(60):
        frf = noisy_frf(rng)
        fit = ml_fit(frf, TRUTH)
        red_t.append(fit.reduced_chi2)
        red_g.append(ml_fit(replace(frf, var_dof=math.inf), TRUTH).reduced_chi2)
        m, p, q = fit.model, fit.model.robot_pairs[0], TRUTH.robot_pairs[0]
        z["f"].append((m.platform.f_hz - TRUTH.platform.f_hz) / m.platform.f_hz_std)
        z["zeta"].append((m.platform.zeta - TRUTH.platform.zeta) / m.platform.zeta_std)
        z["pole"].append((p.pole_f_hz - q.pole_f_hz) / p.pole_f_hz_std)
        z["zero"].append((p.zero_f_hz - q.zero_f_hz) / p.zero_f_hz_std)
    for k, v in z.items():
        assert 0.75 < np.std(v) < 1.3, (k, np.std(v))
        assert np.mean(np.abs(v) <= 3) >= 0.95, (k, np.mean(np.abs(v) <= 3))
    # E[chi2/dof]: 1 for the t fit; nu/(nu - 2) = 1.17 for the Gaussian fit on estimated variances
    assert abs(np.mean(red_t) - 1) < 0.05, np.mean(red_t)
    assert abs(np.mean(red_g) - NU / (NU - 2)) < 0.05, np.mean(red_g)
