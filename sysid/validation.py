"""Model validation on held-out data: simulation fit, residual whiteness and input cross-correlation."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sysid._kernels import ss_simulate
from sysid.errors import SysidError
from sysid.model import DofModel

__all__ = ["Validation", "simulate_dof", "nrmse_percent", "validate", "correlation"]


@dataclass(frozen=True, eq=False)
class Validation:
    """Validation of a DOF model on held-out samples.

    Attributes
    ----------
    nrmse_percent : float
        ``100 ||y - y_hat|| / ||y - mean(y)||`` on the held-out part (0 = perfect; 100 = no better
        than the mean). ``fit_percent = 100 - nrmse_percent`` is the usual "fit %".
    lags : ndarray, shape (n_lags,)
        Lags [samples] of the correlation functions (``0..max_lag`` for the residual
        autocorrelation, ``-max_lag..max_lag`` for the cross-correlation uses ``xlags``).
    autocorr : ndarray, shape (n_lags,)
        Normalised residual autocorrelation (lag 0 = 1).
    xlags : ndarray, shape (2 max_lag + 1,)
    crosscorr : ndarray, shape (2 max_lag + 1,)
        Normalised cross-correlation between input and residual.
    band : float
        99 % confidence band ``2.58 / sqrt(N)`` of the residual autocorrelation (white residual).
    band_cross : float
        99 % band of the cross-correlation for independent but coloured sequences (Bartlett):
        ``2.58 sqrt(sum_k r_uu(k) r_ee(k) / N)``, which reduces to ``2.58 / sqrt(N)`` when either is white.
    frac_auto_outside, frac_cross_outside : float
        Fraction of lags (excluding lag 0 of the autocorrelation) outside the band.
    n_samples : int
        Held-out samples used.
    """

    nrmse_percent: float
    lags: np.ndarray
    autocorr: np.ndarray
    xlags: np.ndarray
    crosscorr: np.ndarray
    band: float
    band_cross: float
    frac_auto_outside: float
    frac_cross_outside: float
    n_samples: int

    @property
    def fit_percent(self) -> float:
        """``100 - nrmse_percent``."""
        return 100.0 - self.nrmse_percent


def simulate_dof(model: DofModel, u: np.ndarray, fs_hz: float) -> np.ndarray:
    """Response of ``model`` (ZOH at ``fs_hz``, delay as whole samples) to ``u`` from rest.

    Parameters
    ----------
    u : ndarray, shape (n,)
        Input force [N or N m].

    Returns
    -------
    ndarray, shape (n,)
    """
    ss = model.to_discrete(fs_hz)
    return ss_simulate(ss.A, ss.B, ss.C, ss.D, np.asarray(u, dtype=float))


def nrmse_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """``100 ||y - y_hat|| / ||y - mean(y)||``."""
    d = np.linalg.norm(y - np.mean(y))
    if d == 0:
        raise SysidError("the validation output is constant; cannot normalise the error")
    return float(100.0 * np.linalg.norm(y - y_hat) / d)


def correlation(a: np.ndarray, b: np.ndarray, max_lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised cross-correlation ``r_ab(l) = sum a[k] b[k+l] / sqrt(sum a^2 sum b^2)``, ``|l| <= max_lag`` (FFT)."""
    a = a - a.mean()
    b = b - b.mean()
    n = a.size
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    r = np.fft.irfft(np.conj(np.fft.rfft(a, nfft)) * np.fft.rfft(b, nfft), nfft)
    r = np.concatenate([r[-max_lag:], r[: max_lag + 1]]) / math.sqrt(np.sum(a**2) * np.sum(b**2))
    return np.arange(-max_lag, max_lag + 1), r


def validate(model: DofModel, u: np.ndarray, y: np.ndarray, fs_hz: float, holdout: slice,
             *, max_lag: int = 200, decimate: int = 1) -> Validation:
    """Simulate ``model`` on the whole input and compare with ``y`` on the ``holdout`` samples.

    The simulation starts from rest at the first sample, so initial transients are reproduced;
    only the held-out samples (not used for fitting) are scored. Correlations are computed on the
    held-out residual decimated by ``decimate`` (plain subsampling after the simulation) so lags
    span the modes' time scales.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    y_hat = simulate_dof(model, u, fs_hz)
    yh, yy, uu = y_hat[holdout], y[holdout], u[holdout]
    if yy.size < 10 * max_lag // max(decimate, 1):
        raise SysidError(f"held-out part of {yy.size} samples is too short for {max_lag} correlation lags")
    nr = nrmse_percent(yy, yh)
    e = (yy - yh)[::decimate]
    ud = uu[::decimate]
    lag_a, ra = correlation(e, e, max_lag)
    lags = lag_a[max_lag:]
    auto = ra[max_lag:]
    xl, rx = correlation(ud, e, max_lag)
    band = 2.58 / math.sqrt(e.size)
    # Bartlett: var r_ue(l) ~ (1/N) sum_k r_uu(k) r_ee(k) for independent u and e
    _, ruu = correlation(ud, ud, max_lag)
    band_x = 2.58 * math.sqrt(max(float(np.sum(ruu * ra)), 1.0) / e.size)
    return Validation(
        nrmse_percent=nr, lags=lags, autocorr=auto, xlags=xl, crosscorr=rx, band=band, band_cross=band_x,
        frac_auto_outside=float(np.mean(np.abs(auto[1:]) > band)),
        frac_cross_outside=float(np.mean(np.abs(rx) > band_x)), n_samples=int(yy.size),
    )
