"""Exact zero-order-hold sampled frequency response of a rational plant with a (fractional) delay.

A continuous plant ``P(s) = D + sum_i r_i / (s - p_i)`` (distinct poles ``p_i``, residues ``r_i``,
``D`` nonzero only when it is biproper) driven through a zero-order hold and sampled every ``T``
seconds, with an input delay of ``x = d + eps`` samples (``d`` integer, ``0 <= eps < 1``), has the
pulse-transfer function (modified z-transform of the step response, ``z = e^{j w T}``)

    H(z) = z^-(d+1) [ S0 + sum_i c_i (1 - z^-1) / (1 - lambda_i z^-1) ]  +  D_part(z)

    S0 = -sum_i r_i / p_i          (static gain of the strictly proper part)
    c_i = (r_i / p_i) e^{p_i T (1 - eps)},   lambda_i = e^{p_i T}

derived from the sampled step response ``s[k] = sum_i (r_i/p_i)(e^{p_i (kT - dT - eps T)} - 1)``
for ``k >= d + 1`` and ``H = (1 - z^-1) Z{s}``. It is continuous in ``x`` (at ``eps -> 1`` it equals
the ``eps = 0`` form of ``d + 1``) and exact: no half-sample approximation, no aliasing neglected.
At integer delays it equals the frequency response of :meth:`sysid.model.DofModel.to_discrete`.
The feedthrough ``D`` is sampled at the same instant as the hold switches, which is ambiguous for
a fractional delay; it is taken as ``D ((1 - eps) z^-d + eps z^-(d+1))`` (exact at integer delays,
where it is ``y[k] = ... + D u[k - d]`` as in ``to_discrete``; linear in between).

:func:`zoh_response` takes the poles and zeros with their derivatives with respect to the caller's
parameters and returns ``H`` and the Jacobian ``dH/dtheta`` in closed form (chain rule through
the scalars ``S0, c_i, lambda_i``), so a fit parameterized any way (modal sections, real poles,
zeros in either half plane) gets the exact sampled response at the cost of a pole-residue sum.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["zoh_response", "section_roots"]

TWO_PI = 2.0 * math.pi
#: damping ratios within this of 1 are moved off it (a critically damped section has a double pole,
#: where the residue form and the root derivatives are singular)
_CRITICAL_EPS = 1e-5


def section_roots(f_hz: float, zeta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots of ``s^2 + 2 zeta w s + w^2`` (``w = 2 pi f_hz``) and their derivatives.

    Returns
    -------
    roots : ndarray of complex, shape (2,)
    d_lnf : ndarray of complex, shape (2,)
        ``d root / d ln f`` (= root).
    d_zeta : ndarray of complex, shape (2,)
        ``d root / d zeta``. ``zeta`` may be negative (right-half-plane roots) or above 1 (two real
        roots); within ``1e-5`` of ``|zeta| = 1`` it is moved off the double root.
    """
    w = TWO_PI * f_hz
    if abs(abs(zeta) - 1.0) < _CRITICAL_EPS:
        zeta = math.copysign(1.0 - _CRITICAL_EPS, zeta)
    q = np.sqrt(complex(zeta * zeta - 1.0))  # j sqrt(1 - zeta^2) for |zeta| < 1
    roots = w * np.array([-zeta + q, -zeta - q])
    dq = zeta / q
    d_zeta = w * np.array([-1.0 + dq, -1.0 - dq])
    return roots, roots.copy(), d_zeta


def _residues(poles: np.ndarray, zeros: np.ndarray, gain: complex, dpoles: np.ndarray, dzeros: np.ndarray,
              dlngain: np.ndarray, jac: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Residues ``r_i = g prod_m (p_i - z_m) / prod_{j != i} (p_i - p_j)`` and ``dr_i / dtheta``."""
    n = poles.size
    dp_diff = poles[:, None] - poles[None, :]
    dp_diff[np.diag_indices(n)] = 1.0
    den = np.prod(dp_diff, axis=1)
    pz = poles[:, None] - zeros[None, :]
    num = np.prod(pz, axis=1)
    r = gain * num / den
    if not jac:
        return r, None
    if np.all(pz != 0):
        # d num_i = num_i sum_m (dp_i - dz_m) / (p_i - z_m)
        ipz = 1.0 / pz
        dnum = num[:, None] * (ipz.sum(axis=1)[:, None] * dpoles - ipz @ dzeros)
    else:
        # a zero exactly on a pole: the product rule without division
        dnum = np.zeros((n, dlngain.size), complex)
        for m in range(zeros.size):
            others = np.prod(np.delete(pz, m, axis=1), axis=1)
            dnum += others[:, None] * (dpoles - dzeros[m][None, :])
    # d ln den_i = sum_{j != i} (dp_i - dp_j) / (p_i - p_j)
    inv = 1.0 / dp_diff
    inv[np.diag_indices(n)] = 0.0
    dlnden = inv.sum(axis=1)[:, None] * dpoles - inv @ dpoles
    dr = gain * (dnum - num[:, None] * dlnden) / den[:, None] + r[:, None] * dlngain[None, :]
    return r, dr


def zoh_response(poles: np.ndarray, zeros: np.ndarray, gain: float, f_hz: np.ndarray, dt: float,
                 delay_samples: float, *, dpoles: np.ndarray | None = None, dzeros: np.ndarray | None = None,
                 dlngain: np.ndarray | None = None, jac: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Exact ZOH sampled response of ``g prod (s - z_m) / prod (s - p_i)`` delayed by ``delay_samples``.

    Parameters
    ----------
    poles : ndarray of complex, shape (n,)
        Distinct continuous poles [rad/s] (conjugates both listed); at most one exactly at 0 (an
        integrator: ``H0 = r0 T z^-(d+1) (z^-1 / (1 - z^-1) + 1 - eps)``).
    zeros : ndarray of complex, shape (m,), ``m <= n``
        Continuous zeros [rad/s].
    gain : float
        Leading coefficient ``g`` (so ``P(s) ~ g s^(m - n)`` at high frequency).
    f_hz : ndarray, shape (n_f,)
        Frequencies [Hz] (below the Nyquist frequency ``1 / (2 dt)``).
    dt : float
        Sample time [s].
    delay_samples : float
        Input delay [samples]; any real number (negative: the output leads).
    dpoles, dzeros : ndarray of complex, shapes (n, q), (m, q)
        Derivatives of the roots with respect to ``q`` parameters (needed when ``jac``).
    dlngain : ndarray, shape (q,)
        ``d ln g / d theta``.
    jac : bool
        Also return the Jacobians.

    Returns
    -------
    H : ndarray of complex, shape (n_f,)
    J : ndarray of complex, shape (n_f, q + 1) or None
        ``dH / dtheta`` and, in the last column, ``dH / d delay_samples``.
    """
    poles = np.asarray(poles, dtype=complex)
    zeros = np.asarray(zeros, dtype=complex)
    n, m = poles.size, zeros.size
    q = 0 if dlngain is None else int(np.size(dlngain))
    dpoles = np.zeros((n, q), complex) if dpoles is None else np.asarray(dpoles, complex).reshape(n, q)
    dzeros = np.zeros((m, q), complex) if dzeros is None else np.asarray(dzeros, complex).reshape(m, q)
    dlg = np.zeros(q) if dlngain is None else np.asarray(dlngain, float).reshape(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        # a trial step onto a double pole gives non-finite residues; the optimizer rejects that step
        return _zoh(poles, zeros, gain, f_hz, dt, delay_samples, dpoles, dzeros, dlg, q, n, m, jac)


_ZINV_CACHE: dict = {}


def _zinv(f_hz: np.ndarray, dt: float) -> np.ndarray:
    """``exp(-j 2 pi f dt)``, cached for the last few line sets (a fit evaluates the same lines often)."""
    f = np.asarray(f_hz, dtype=float)
    key = (f.size, float(f[0]) if f.size else 0.0, float(f[-1]) if f.size else 0.0, hash(f.tobytes()), dt)
    z = _ZINV_CACHE.get(key)
    if z is None:
        if len(_ZINV_CACHE) > 32:
            _ZINV_CACHE.clear()
        z = np.exp(-1j * TWO_PI * f * dt)
        _ZINV_CACHE[key] = z
    return z


def _zoh(poles, zeros, gain, f_hz, dt, delay_samples, dpoles, dzeros, dlg, q, n, m, jac):
    r, dr = _residues(poles, zeros, complex(gain), dpoles, dzeros, dlg, jac)
    D = complex(gain) if m == n else 0.0
    d = math.floor(delay_samples)
    eps = float(delay_samples - d)
    zinv = _zinv(f_hz, dt)
    z1 = zinv ** (d + 1)
    # a pole at the origin (an integrator r0 / s): step response r0 (t - tau), giving
    # H0 = r0 T z^-(d+1) (z^-1 / (1 - z^-1) + 1 - eps)
    origin = poles == 0
    integ = r0 = None
    if np.any(origin):
        integ = zinv / (1.0 - zinv) + 1.0 - eps
        r0 = r[origin].sum()
        dr0 = dr[origin].sum(axis=0) if jac else None
        if jac:
            dr = dr[~origin]
        keep = ~origin
        poles, r, dpoles = poles[keep], r[keep], dpoles[keep]
    lam = np.exp(poles * dt)
    ex = np.exp(poles * dt * (1.0 - eps))
    rp = r / poles
    c = rp * ex
    S0 = -np.sum(rp)
    G = 1.0 / (1.0 - np.multiply.outer(zinv, lam))
    B = (1.0 - zinv)[:, None] * G
    inner = S0 + B @ c
    if integ is not None:
        inner = inner + r0 * dt * integ
    H = z1 * inner
    if m == n:
        zd = z1 / zinv
        H = H + D * ((1.0 - eps) * zd + eps * z1)
    if not jac:
        return H, None
    drp = dr / poles[:, None] - (rp / poles)[:, None] * dpoles
    dS0 = -drp.sum(axis=0)
    dc = ex[:, None] * drp + (c * dt * (1.0 - eps))[:, None] * dpoles
    # dB_i / d lambda_i = B_i G_i z^-1: one product [B, B G z^-1] @ [dc; c dlam] (+ the delay column)
    W = np.empty((poles.size * 2, q + 1), complex)
    W[: poles.size, :q] = dc
    W[poles.size :, :q] = (c * lam * dt)[:, None] * dpoles
    W[: poles.size, q] = -c * poles * dt
    W[poles.size :, q] = 0.0
    J = np.hstack([B, B * G * zinv[:, None]]) @ W
    J[:, :q] += dS0[None, :]
    if integ is not None:
        J[:, :q] += (dt * integ)[:, None] * dr0[None, :]
        J[:, q] -= r0 * dt
    J *= z1[:, None]
    if m == n:
        J[:, :q] += (((1.0 - eps) * zd + eps * z1) * D)[:, None] * dlg[None, :]
        J[:, q] += D * (z1 - zd)
    return H, J
