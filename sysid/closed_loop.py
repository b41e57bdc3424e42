"""Closed-loop FRF estimates that use the injected excitation (and the known controller).

With the loop ``u = r + K y_m``, ``y_m = P u + v`` (``K`` the controller from the measured DOF
to the force, its sign included), sensor noise ``v`` reaches ``u`` through ``K``, so the direct
estimate ``G_uy / G_uu`` is biased towards ``1/K`` wherever noise dominates. The excitation ``r``
is independent of ``v``; using it removes the bias:

* two-stage / joint input-output: ``P = G_ry / G_ru``;
* indirect with the known controller: ``T = G_ry / G_rr`` (``r -> y``), then
  ``P = T / (1 + K T)`` since ``T = P / (1 - P K)``.

For periodic excitation :func:`sysid.frf.frf_periodic` on the measured ``u`` and ``y`` is already
consistent (the noise averages out of both).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.signal

from sysid.errors import SysidError
from sysid.frf import Frf, _n_segments, _series, frf_periodic

__all__ = ["frf_two_stage", "frf_indirect", "frf_indirect_periodic"]


def _spectra(r, u, y, fs_hz, nperseg, window, overlap):
    kw = dict(fs=fs_hz, window=window, nperseg=nperseg, noverlap=int(overlap * nperseg), detrend="constant")
    f, Grr = scipy.signal.welch(r, **kw)
    _, Gru = scipy.signal.csd(r, u, **kw)
    _, Gry = scipy.signal.csd(r, y, **kw)
    _, Guu = scipy.signal.welch(u, **kw)
    _, Gyy = scipy.signal.welch(y, **kw)
    return f, Grr, Gru, Gry, Guu, Gyy


def _prepare(r, u, y, nperseg, overlap):
    r, u, y = _series("r", r), _series("u", u), _series("y", y)
    if not (r.size == u.size == y.size):
        raise SysidError(f"r, u and y must have equal length; found {r.size}, {u.size}, {y.size}")
    nperseg = int(nperseg or max(16, r.size // 8))
    n_seg = _n_segments(r.size, nperseg, overlap) if r.size >= nperseg else 0
    if n_seg < 2:
        raise SysidError(f"closed-loop FRF needs at least 2 segments of {nperseg} samples; the record has {r.size}")
    if not np.any(r):
        raise SysidError("the excitation r is all zeros: closed-loop identification needs the injected excitation")
    return r, u, y, nperseg, n_seg


def frf_two_stage(r: np.ndarray, u: np.ndarray, y: np.ndarray, fs_hz: float, *, nperseg: int | None = None,
                  window: str = "hann", overlap: float = 0.5) -> Frf:
    """Two-stage (joint input-output) estimate ``P = G_ry / G_ru``.

    ``var(P) ~ |P|^2 [(1 - g_ry)/(n g_ry) + (1 - g_ru)/(n g_ru)]`` with ``g_ab`` the coherences
    of ``r`` with ``y`` and ``u`` (first order, correlation between the two terms neglected).

    Parameters
    ----------
    r : ndarray, shape (n,)
        Injected excitation (force units of the DOF).
    u : ndarray, shape (n,)
        Total measured force (controller output plus excitation).
    y : ndarray, shape (n,)
        Measured DOF.
    """
    r, u, y, nperseg, n_seg = _prepare(r, u, y, nperseg, overlap)
    f, Grr, Gru, Gry, Guu, Gyy = _spectra(r, u, y, fs_hz, nperseg, window, overlap)
    n_eff = max(1.0, 0.9 * n_seg)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Gry / Gru
        g_ry = np.abs(Gry) ** 2 / (Grr * Gyy)
        g_ru = np.abs(Gru) ** 2 / (Grr * Guu)
        var = np.abs(H) ** 2 * ((1 - g_ry) / (n_eff * g_ry) + (1 - g_ru) / (n_eff * g_ru))
    ok = np.isfinite(H) & np.isfinite(var) & (f > 0)
    return Frf(f_hz=f[ok], H=H[ok], var=np.maximum(var[ok], np.finfo(float).tiny), coherence=g_ry[ok],
               n_avg=n_seg, method="two-stage", fs_hz=float(fs_hz), u_power=Grr[ok].real)


def frf_indirect(r: np.ndarray, y: np.ndarray, fs_hz: float,
                 controller_frf: np.ndarray | Callable[[np.ndarray], np.ndarray], *, u: np.ndarray | None = None,
                 nperseg: int | None = None, window: str = "hann", overlap: float = 0.5) -> Frf:
    """Indirect estimate with the known controller: ``T = G_ry / G_rr``, ``P = T / (1 + K T)``.

    Parameters
    ----------
    r, y : ndarray, shape (n,)
        Excitation and measured DOF.
    fs_hz : float
    controller_frf : ndarray or callable
        ``K(j w)`` from the measured DOF to the force (sign included: ``u = r + K y``), either a
        callable of ``f_hz`` or an array on the Welch grid ``rfftfreq(nperseg, 1/fs)[1:]``.
    u : ndarray, optional
        Not needed; accepted so callers can pass the same arrays as to :func:`frf_two_stage`.

    ``var(P) = |dP/dT|^2 var(T) = var(T) / |1 + K T|^4``, ``var(T) = |T|^2 (1 - g_ry)/(n g_ry)``.
    """
    r, _, y, nperseg, n_seg = _prepare(r, r if u is None else u, y, nperseg, overlap)
    kw = dict(fs=fs_hz, window=window, nperseg=nperseg, noverlap=int(overlap * nperseg), detrend="constant")
    f, Grr = scipy.signal.welch(r, **kw)
    _, Gry = scipy.signal.csd(r, y, **kw)
    _, Gyy = scipy.signal.welch(y, **kw)
    K = np.asarray(controller_frf(f[1:]) if callable(controller_frf) else controller_frf, dtype=complex)
    if K.shape != f[1:].shape:
        raise SysidError(f"controller_frf must have one value per Welch line ({f.size - 1}); found shape {K.shape}")
    n_eff = max(1.0, 0.9 * n_seg)
    with np.errstate(divide="ignore", invalid="ignore"):
        T = Gry[1:] / Grr[1:]
        g = np.abs(Gry[1:]) ** 2 / (Grr[1:] * Gyy[1:])
        H = T / (1.0 + K * T)
        var = np.abs(T) ** 2 * (1 - g) / (n_eff * g) / np.abs(1.0 + K * T) ** 4
    ok = np.isfinite(H) & np.isfinite(var)
    return Frf(f_hz=f[1:][ok], H=H[ok], var=np.maximum(var[ok], np.finfo(float).tiny), coherence=g[ok],
               n_avg=n_seg, method="indirect", fs_hz=float(fs_hz), u_power=Grr[1:][ok].real)


def frf_indirect_periodic(r: np.ndarray, y: np.ndarray, fs_hz: float, period_samples: int,
                          controller_frf: np.ndarray | Callable[[np.ndarray], np.ndarray], *,
                          lines=None, discard_periods: int = 1) -> Frf:
    """Indirect estimate from periodic excitation: ``T = Y / R`` by period averaging, ``P = T / (1 + K T)``.

    ``var(P) = var(T) / |1 + K T|^4`` (first order), ``var(T)`` from the spread between periods.
    ``controller_frf`` is a callable of ``f_hz`` or an array on the excited lines.
    """
    T = frf_periodic(r, y, fs_hz, period_samples, lines=lines, discard_periods=discard_periods)
    K = np.asarray(controller_frf(T.f_hz) if callable(controller_frf) else controller_frf, dtype=complex)
    if K.shape != T.f_hz.shape:
        raise SysidError(f"controller_frf must have one value per excited line ({T.f_hz.size}); found {K.shape}")
    den = 1.0 + K * T.H
    return Frf(f_hz=T.f_hz, H=T.H / den, var=T.var / np.abs(den) ** 4, coherence=T.coherence, n_avg=T.n_avg,
               method="indirect-periodic", fs_hz=T.fs_hz, u_power=T.u_power, var_dof=T.var_dof)
