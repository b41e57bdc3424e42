"""Bootstrap over excitation periods: an uncertainty estimate independent of the ML covariance.

Periods of a periodic record are exchangeable once the transient has died out, so resampling
whole periods with replacement and refitting (start: the fitted model) gives the sampling
spread of every parameter without relying on the Gaussian/linearised covariance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sysid.errors import SysidError
from sysid.frf import frf_periodic
from sysid.identify import DofIdentifier, single_thread_blas
from sysid.ml import ml_fit

__all__ = ["BootstrapResult", "bootstrap_periods"]


@dataclass(frozen=True, eq=False)
class BootstrapResult:
    """Bootstrap standard deviations.

    Attributes
    ----------
    std : dict of str to float
        ``platform_f_hz``, ``platform_zeta``, ``platform_gain``, ``delay_s`` and per pair ``k``
        ``pair{k}_pole_f_hz``, ``pair{k}_zero_f_hz``, ``pair{k}_pole_zeta``, ``pair{k}_zero_zeta``.
    samples : ndarray, shape (n_boot, n_quantities)
        The refitted values (columns in the order of ``std``).
    n_periods : int
        Periods resampled.
    """

    std: dict
    samples: np.ndarray
    n_periods: int


def _values(model) -> dict:
    p = model.platform
    v = {"platform_f_hz": p.f_hz, "platform_zeta": p.zeta, "platform_gain": p.gain, "delay_s": model.delay_s}
    for k, r in enumerate(model.robot_pairs):
        v.update({f"pair{k}_pole_f_hz": r.pole_f_hz, f"pair{k}_zero_f_hz": r.zero_f_hz,
                  f"pair{k}_pole_zeta": r.pole_zeta, f"pair{k}_zero_zeta": r.zero_zeta})
    return v


def bootstrap_periods(idf: DofIdentifier, u: np.ndarray, y: np.ndarray, *, n_boot: int = 100,
                      rng: np.random.Generator) -> BootstrapResult:
    """Resample the fitted periods of a periodic identification with replacement and refit.

    Parameters
    ----------
    idf : DofIdentifier
        Fitted with a periodic excitation (``estimator_ == "periodic"``).
    u, y : ndarray, shape (n,)
        The arrays ``idf`` was fitted on.
    n_boot : int
        Bootstrap replicates.
    rng : numpy.random.Generator
    """
    if getattr(idf, "estimator_", None) != "periodic" or not hasattr(idf, "model_"):
        raise SysidError("bootstrap over periods needs a DofIdentifier fitted with a periodic excitation")
    fs = idf.frf_.fs_hz
    desc = idf.excitation_
    N = int(desc["period_samples"])
    n_per, drop = idf._periods(N, idf.n_fit_, fs)  # the same periods the fit used
    P = n_per - drop
    if P < 4:
        raise SysidError(f"bootstrap over periods needs at least 4 fitted periods; found {P}")
    s0 = drop * N
    U = np.asarray(u, float)[s0 : s0 + P * N].reshape(P, N)
    Y = np.asarray(y, float)[s0 : s0 + P * N].reshape(P, N)
    lo, hi = idf.band_hz_
    rows = []
    with single_thread_blas():
        for _ in range(int(n_boot)):
            pick = rng.integers(0, P, P)
            frf = frf_periodic(U[pick].ravel(), Y[pick].ravel(), fs, N, lines=desc.get("lines"),
                               discard_periods=0).band(lo, hi)
            fit = ml_fit(frf, idf.model_, fit_delay=idf.fit_delay)
            v = _values(fit.model)
            if len(fit.model.robot_pairs) == len(idf.model_.robot_pairs):
                rows.append(list(v.values()))
    keys = list(_values(idf.model_).keys())
    samples = np.asarray(rows)
    return BootstrapResult({k: float(np.std(samples[:, i], ddof=1)) for i, k in enumerate(keys)}, samples, P)
