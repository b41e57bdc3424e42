"""Stabilization diagram: modes of rational fits of increasing order, flagged where they persist."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sysid.errors import SysidError
from sysid.frf import Frf
from sysid.rational import RationalFit, complex_modes, sk_fit

__all__ = ["StabilizationDiagram", "stabilization_diagram", "best_delay_sk"]


@dataclass(frozen=True, eq=False)
class StabilizationDiagram:
    """Poles per model order and whether they are stable against the next lower order.

    Attributes
    ----------
    orders : tuple of int
        Denominator degrees fitted.
    modes : tuple of ndarray, each shape (k, 2)
        ``(f_hz, zeta)`` of the in-band complex poles at each order.
    stable : tuple of ndarray of bool, each shape (k,)
        True where a pole of the previous order lies within ``f_tol`` (relative) in frequency
        and ``zeta_tol`` (relative) in damping.
    zeros : tuple of ndarray, each shape (k, 2)
        In-band complex zeros at each order.
    f_tol, zeta_tol : float
    """

    orders: tuple[int, ...]
    modes: tuple[np.ndarray, ...]
    stable: tuple[np.ndarray, ...]
    zeros: tuple[np.ndarray, ...]
    f_tol: float
    zeta_tol: float

    def stable_frequencies(self, min_count: int = 2) -> np.ndarray:
        """Frequencies [Hz] of poles flagged stable at ``min_count`` or more orders (clustered at ``f_tol``)."""
        f = np.sort(np.concatenate([m[s, 0] for m, s in zip(self.modes, self.stable)] or [np.zeros(0)]))
        out: list[float] = []
        i = 0
        while i < f.size:
            j = i
            while j + 1 < f.size and f[j + 1] <= f[i] * (1 + self.f_tol):
                j += 1
            if j - i + 1 >= min_count:
                out.append(float(np.median(f[i : j + 1])))
            i = j + 1
        return np.asarray(out)


def best_delay_sk(frf: Frf, n_num: int, n_den: int, delays_samples=(0.0, 1.0, 2.0, 4.0)
                  ) -> tuple[RationalFit, float]:
    """SK fit of ``H e^{+j w (T + dt/2)}`` (delay plus the ZOH half sample) for a grid of delays ``T``.

    Returns the lowest-cost fit and its delay [samples].
    """
    w = 1.0 / np.sqrt(frf.var)
    best: tuple[RationalFit, float] | None = None
    for nd in delays_samples:
        Hc = frf.H * np.exp(2j * math.pi * frf.f_hz * (nd + 0.5) / frf.fs_hz)
        fit = sk_fit(frf.f_hz, Hc, n_num, n_den, weight=w)
        if best is None or fit.cost < best[0].cost:
            best = (fit, float(nd))
    assert best is not None
    return best


def stabilization_diagram(
    frf: Frf, orders=(2, 4, 6, 8, 10, 12), *, delay_samples: float = 0.0, f_tol: float = 0.01,
    zeta_tol: float = 0.1,
) -> StabilizationDiagram:
    """SK fits of denominator degree ``n`` (numerator ``n - 2``) for each order, delay-compensated.

    Parameters
    ----------
    frf : Frf
        FRF cut to the band of interest.
    orders : sequence of int
        Denominator degrees.
    delay_samples : float
        Delay removed from the data before fitting [samples].
    f_tol, zeta_tol : float
        Relative tolerances of the stability flags.
    """
    if frf.f_hz.size < 4:
        raise SysidError(f"a stabilization diagram needs at least 4 lines; found {frf.f_hz.size}")
    Hc = frf.H * np.exp(2j * math.pi * frf.f_hz * (delay_samples + 0.5) / frf.fs_hz)
    w = 1.0 / np.sqrt(frf.var)
    lo, hi = float(frf.f_hz.min()), float(frf.f_hz.max())
    modes, zeros, stable = [], [], []
    prev = np.zeros((0, 2))
    used = []
    for n in orders:
        if 2 * frf.f_hz.size < 2 * n:
            break
        fit = sk_fit(frf.f_hz, Hc, max(n - 2, 0), n, weight=w)
        m = complex_modes(fit.poles, lo, hi)
        z = complex_modes(fit.zeros, lo, hi)
        st = np.zeros(m.shape[0], dtype=bool)
        for i, (f, zeta) in enumerate(m):
            if prev.size:
                j = np.argmin(np.abs(prev[:, 0] - f))
                st[i] = (abs(prev[j, 0] - f) <= f_tol * f) and (abs(prev[j, 1] - zeta) <= zeta_tol * max(zeta, 1e-6))
        modes.append(m)
        zeros.append(z)
        stable.append(st)
        used.append(int(n))
        prev = m
    return StabilizationDiagram(tuple(used), tuple(modes), tuple(stable), tuple(zeros), f_tol, zeta_tol)
