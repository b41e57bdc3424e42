"""Weighted linear rational fit in the frequency domain (Sanathanan–Koerner iterations).

Fits ``H(s) ~ N(s) / D(s)`` with ``deg N = n_num``, ``deg D = n_den`` (``D`` monic) on a scaled
Laplace variable ``s' = s / w0`` (conditioning), iterating

    min sum_k | w_k (N(s_k) - H_k D(s_k)) / D_prev(s_k) |^2

which converges to the weighted output-error fit. Gives poles AND zeros (unlike pole/residue
methods), used for start values of the maximum-likelihood fit and for the stabilization diagram.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sysid.errors import SysidError

__all__ = ["RationalFit", "sk_fit", "complex_modes"]


@dataclass(frozen=True, eq=False)
class RationalFit:
    """Result of :func:`sk_fit` (continuous time, physical ``s`` in rad/s).

    Attributes
    ----------
    poles, zeros : ndarray of complex
        Roots of ``D`` and ``N`` [rad/s].
    gain : float
        Leading numerator coefficient in physical ``s`` units.
    num, den : ndarray
        Coefficients in the scaled variable ``s / w0`` (highest power first).
    w0 : float
        Frequency scale [rad/s].
    cost : float
        Weighted residual sum of squares of the final iteration (output-error form).
    """

    poles: np.ndarray
    zeros: np.ndarray
    gain: float
    num: np.ndarray
    den: np.ndarray
    w0: float
    cost: float

    def __call__(self, f_hz: np.ndarray) -> np.ndarray:
        """Evaluate the fitted rational at ``f_hz`` [Hz]."""
        s = 2j * math.pi * np.asarray(f_hz, dtype=float) / self.w0
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    @property
    def stable(self) -> bool:
        """All poles in the open left half plane."""
        return bool(np.all(self.poles.real < 0))


def sk_fit(
    f_hz: np.ndarray, H: np.ndarray, n_num: int, n_den: int, *, weight: np.ndarray | None = None,
    n_iter: int = 12, tol: float = 1e-10,
) -> RationalFit:
    """Sanathanan–Koerner rational fit of ``H`` at ``f_hz``.

    Parameters
    ----------
    f_hz : ndarray, shape (n,)
        Frequencies [Hz] (> 0).
    H : ndarray of complex, shape (n,)
        Measured FRF.
    n_num, n_den : int
        Numerator and denominator degrees (``D`` is monic).
    weight : ndarray, shape (n,), optional
        Weights ``w_k`` (typically ``1 / std(H_k)``).
    n_iter : int
        Maximum SK iterations.
    tol : float
        Relative change of the denominator coefficients that stops the iterations.
    """
    f = np.asarray(f_hz, dtype=float)
    Hm = np.asarray(H, dtype=complex)
    if f.shape != Hm.shape or f.ndim != 1:
        raise SysidError(f"f_hz and H must be 1-D of equal length; found {f.shape} and {Hm.shape}")
    n_par = n_num + 1 + n_den
    if 2 * f.size < n_par:
        raise SysidError(f"a ({n_num}, {n_den}) rational fit needs >= {n_par // 2 + 1} lines; found {f.size}")
    w = np.ones_like(f) if weight is None else np.asarray(weight, dtype=float)
    w0 = 2 * math.pi * math.sqrt(f.min() * f.max())
    s = 2j * math.pi * f / w0
    Vn = s[:, None] ** np.arange(n_num, -1, -1)[None, :]  # highest power first
    Vd = s[:, None] ** np.arange(n_den - 1, -1, -1)[None, :]
    sn = s**n_den
    den = np.zeros(n_den + 1)
    den[0] = 1.0
    d_prev = np.ones_like(s)
    cost = math.inf
    for _ in range(n_iter):
        # N(s) - H (s^n + sum a_i s^i) = 0  ->  [Vn, -H Vd] [b; a] = H s^n
        wk = (w / np.abs(d_prev))[:, None]
        M = np.hstack([Vn, -Hm[:, None] * Vd]) * wk
        rhs = (Hm * sn) * wk[:, 0]
        A = np.vstack([M.real, M.imag])
        b = np.concatenate([rhs.real, rhs.imag])
        # column scaling for conditioning
        cs = np.linalg.norm(A, axis=0)
        cs[cs == 0] = 1.0
        x, *_ = np.linalg.lstsq(A / cs, b, rcond=None)
        x /= cs
        num = x[: n_num + 1]
        den_new = np.concatenate([[1.0], x[n_num + 1 :]])
        change = np.linalg.norm(den_new - den) / max(np.linalg.norm(den_new), 1e-300)
        den = den_new
        d_prev = np.polyval(den, s)
        cost = float(np.sum((w * np.abs(np.polyval(num, s) / d_prev - Hm)) ** 2))
        if change < tol:
            break
    poles = np.roots(den) * w0
    zeros = np.roots(num) * w0 if n_num > 0 else np.array([], dtype=complex)
    # N(s')/D(s') with s' = s/w0: leading term num[0] s'^n_num / s'^n_den = num[0] w0^(n_den-n_num) s^n_num/s^n_den
    gain = float(num[0]) * w0 ** (n_den - n_num)
    return RationalFit(poles=poles, zeros=zeros, gain=gain, num=num, den=den, w0=w0, cost=cost)


def complex_modes(roots: np.ndarray, f_lo_hz: float = 0.0, f_hi_hz: float = math.inf) -> np.ndarray:
    """Natural frequency [Hz] and damping ratio of the complex roots with positive imaginary part.

    Returns
    -------
    ndarray, shape (k, 2)
        Rows ``(f_hz, zeta)`` sorted by frequency, only ``f_lo_hz <= f_hz <= f_hi_hz``.
    """
    r = np.asarray(roots, dtype=complex)
    r = r[r.imag > 1e-9 * np.maximum(np.abs(r), 1.0)]
    wn = np.abs(r)
    out = np.column_stack([wn / (2 * math.pi), -r.real / np.maximum(wn, 1e-300)]) if r.size else np.zeros((0, 2))
    out = out[(out[:, 0] >= f_lo_hz) & (out[:, 0] <= f_hi_hz)]
    return out[np.argsort(out[:, 0])]
