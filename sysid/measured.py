"""The excitation as the data show it: period detection on a measured excitation or input channel.

A converted rig export or a foreign recording carries the injected signal as a channel but no
description of it. A periodic excitation (multisine, periodic chirp, PRBS repeated) is what makes
the leakage-free, variance-honest period-averaging FRF possible, so the period is found from the
channel itself: the normalised autocorrelation over the overlap

    rho(L) = sum_t x(t) x(t + L) / sqrt(sum_{t < n - L} x(t)^2  sum_{t >= L} x(t)^2)

is 1 at every multiple of the period of a noise-free periodic signal (a commanded current) and
``S / (S + N)`` for a measured one. The smallest lag beyond the main lobe with
``rho > PERIODIC_RHO`` (taken at its local peak) and at least two whole periods in the record is the
period, if ``rho`` also exceeds the threshold at the largest multiple of it in the record (a signal
whose period is not a whole number of samples drifts out of phase and is left to the local
polynomial method).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["PERIODIC_RHO", "detect_period", "measured_description"]

#: Normalised autocorrelation above which the channel counts as periodic at that lag (a measured
#: channel with 5 % noise in amplitude still reaches 0.997; broadband noise stays near 0).
PERIODIC_RHO = 0.95


def detect_period(x: np.ndarray, *, min_periods: int = 2, min_samples: int = 8) -> int | None:
    """Period [samples] of a periodic channel, or ``None`` if it is not periodic.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The measured excitation (or input) channel.
    min_periods : int
        Whole periods the record must hold (2 are needed for a between-period variance).
    min_samples : int
        Shortest period considered [samples].
    """
    a = np.asarray(x, dtype=float)
    if a.ndim != 1 or a.size < 2 * min_samples or not np.all(np.isfinite(a)):
        return None
    a = a - a.mean()
    n = a.size
    e = float(np.dot(a, a))
    if not e > 0:
        return None
    m = 1 << int(math.ceil(math.log2(2 * n)))
    A = np.fft.rfft(a, m)
    ac = np.fft.irfft(np.abs(A) ** 2, m)[:n]
    c = np.concatenate([[0.0], np.cumsum(a * a)])
    lags = np.arange(n)
    e_head = c[n - lags]  # sum_{t < n - L} x^2
    e_tail = c[n] - c[lags]  # sum_{t >= L} x^2
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = ac / np.sqrt(e_head * e_tail)
    L_max = n // int(min_periods)
    below = np.flatnonzero(rho[1 : L_max + 1] < 0.5)
    if below.size == 0:
        return None  # never decorrelates: a constant-like or very low-frequency channel
    L0 = max(int(below[0]) + 1, int(min_samples))
    cand = np.flatnonzero(rho[L0 : L_max + 1] > PERIODIC_RHO)
    if cand.size == 0:
        return None
    L = int(cand[0]) + L0
    while L < L_max and rho[L + 1] >= rho[L]:  # the crossing may come a few samples early: climb to the peak
        L += 1
    far = (n // L - 1) * L  # a whole number of periods must also match across the record (a sine of
    if far > L and not rho[far] > PERIODIC_RHO:  # non-integer period drifts out of phase over it)
        return None
    return L


def measured_description(x: np.ndarray, fs_hz: float, *, source: str) -> dict[str, Any] | None:
    """An excitation description (as :class:`sysid.Excitation` has) found from a measured channel.

    Returns ``None`` when ``x`` is not periodic; else ``kind="measured"``, ``periodic``,
    ``period_samples``, ``n_periods`` (whole periods in ``x``), ``fs_hz`` and ``source`` (which
    channel it was found on). The excited lines are left to the estimator (bins with input power).
    """
    N = detect_period(x)
    if N is None:
        return None
    return {"kind": "measured", "periodic": True, "period_samples": int(N), "n_periods": int(np.size(x) // N),
            "fs_hz": float(fs_hz), "source": source}
