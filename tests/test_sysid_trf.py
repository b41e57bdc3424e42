"""The compiled ML solver (sysid._trf) against scipy.optimize.least_squares on the same likelihood.

Reference: scipy's ``least_squares(method="trf", x_scale="jac")`` (the solver the compiled kernel
ports) minimising the whitened residual built from :func:`sysid.ml.model_response_jac` (Gaussian,
Student-t from the Gaussian optimum, closed loop ``T = P / (1 - P K)``, fixed delay). Truth for
the data: ``PlantModel.nominal().tau`` on 5-50 Hz lines with known noise.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize

from sysid import Frf, PlantModel, ml_fit
from sysid.ml import _t_scale, model_response, model_response_jac, pack

FS = 5000.0
TRUTH = PlantModel.nominal().tau
F = np.arange(5.0, 50.01, 0.2)


def _data(nu: float, K: np.ndarray | None, seed: int = 3) -> Frf:
    rng = np.random.default_rng(seed)
    P = model_response(pack(TRUTH, 1 / FS), F, 1 / FS)
    M = P if K is None else P / (1.0 - P * K)
    var = (3e-3 * np.abs(M)) ** 2
    H = M + np.sqrt(var / 2) * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size))
    s2 = var * (rng.chisquare(nu, F.size) / nu if math.isfinite(nu) else 1.0)
    return Frf(f_hz=F, H=H, var=s2, coherence=np.ones_like(F), n_avg=2, method="periodic", fs_hz=FS,
               u_power=np.ones_like(F), var_dof=nu)


def _scipy_reference(frf: Frf, init, K, fit_delay: bool):
    """theta and chi2 of scipy least_squares on the residual of sysid.ml's module docstring."""
    dt = 1 / FS
    inv_sd = 1.0 / np.sqrt(frf.var / 2.0)
    th0 = pack(init, dt)
    n = len(init.robot_pairs)
    lo, hi = np.full(th0.size, -40.0), np.full(th0.size, 40.0)
    fi = [1] + [3 + 4 * k for k in range(n)] + [5 + 4 * k for k in range(n)]
    lo[fi], hi[fi] = math.log(0.1 * F.min()), math.log(10.0 * F.max())
    lo[[i + 1 for i in fi]], hi[[i + 1 for i in fi]] = math.log(1e-5), math.log(2.0)
    th0 = np.clip(th0, lo + 1e-6, hi - 1e-6)
    lo[-1], hi[-1] = -0.5, 20.0
    free = np.ones(th0.size, bool)
    free[-1] = fit_delay
    nu = frf.var_dof
    mode = {"t": False}

    def gauss(x):
        th = th0.copy()
        th[free] = x
        P, dP = model_response_jac(th, F, dt)
        M = P if K is None else P / (1 - P * K)
        dM = dP if K is None else dP / ((1 - P * K) ** 2)[:, None]
        return (M - frf.H) * inv_sd, dM[:, free] * inv_sd[:, None]

    def resid(x):
        e, _ = gauss(x)
        if mode["t"]:
            e = e * np.sqrt(_t_scale(np.abs(e) ** 2, nu)[0])
        return np.concatenate([e.real, e.imag])

    def jac(x):
        e, J = gauss(x)
        if mode["t"]:
            c, dc = _t_scale(np.abs(e) ** 2, nu)
            dr = 2.0 * np.real(np.conj(e)[:, None] * J)
            J = np.sqrt(c)[:, None] * J + (e * dc / (2 * np.sqrt(c)))[:, None] * dr
        return np.vstack([J.real, J.imag])

    opts = dict(jac=jac, bounds=(lo[free], hi[free]), method="trf", x_scale="jac", xtol=1e-12, ftol=1e-12,
                gtol=1e-12, max_nfev=400)
    x0 = np.clip(th0[free], lo[free] + 1e-9, hi[free] - 1e-9)
    if math.isfinite(nu):
        x0 = scipy.optimize.least_squares(resid, x0, **opts).x
        mode["t"] = True
    sol = scipy.optimize.least_squares(resid, x0, **opts)
    th = th0.copy()
    th[free] = sol.x
    return th, 2 * sol.cost


@pytest.mark.parametrize("nu, closed, fit_delay", [(math.inf, False, True), (14.0, False, True),
                                                   (14.0, True, True), (math.inf, False, False)])
def test_compiled_fit_matches_scipy_least_squares(nu, closed, fit_delay):
    K = -0.5 * np.exp(-1j * 2 * np.pi * F * 2e-3) * 1e3 if closed else None
    frf = _data(nu, K)
    # start 1-2 % off in every frequency and 30 % off in every damping
    init = replace(TRUTH, platform=replace(TRUTH.platform, f_hz=TRUTH.platform.f_hz * 1.015,
                                           zeta=TRUTH.platform.zeta * 1.3),
                   robot_pairs=tuple(replace(p, pole_f_hz=p.pole_f_hz * 0.98, zero_f_hz=p.zero_f_hz * 1.01,
                                             pole_zeta=p.pole_zeta * 0.7) for p in TRUTH.robot_pairs))
    th_ref, chi2_ref = _scipy_reference(frf, init, K, fit_delay)
    fit = ml_fit(frf, init, fit_delay=fit_delay, feedback=K)
    assert fit.success
    assert fit.chi2 == pytest.approx(chi2_ref, rel=1e-9)
    sd = np.sqrt(np.diag(np.nan_to_num(fit.cov)))
    # every parameter within 1e-6 of its own standard deviation of scipy's optimum
    free = slice(None) if fit_delay else slice(0, -1)
    assert np.max(np.abs(fit.theta - th_ref)[free] / sd[free]) < 1e-6
    assert fit.chi2 / fit.dof == pytest.approx(1.0, abs=0.3)  # the noise model is right: chi2/dof ~ 1
