"""Time-domain subspace identification (PO-MOESP) after decimation, as a cross-check of the FRF fit.

Modes at 14–22 Hz sampled at 5 kHz sit within about 0.03 of z = 1, where a short-horizon
subspace method cannot separate them; decimating first (zero-phase anti-alias filter applied to
input and output alike, which leaves the input-output relation unchanged in the pass band)
spreads them around the unit circle.

Algorithm (Verhaegen's past-output MOESP): with block Hankel matrices of ``s`` rows,
``Z = [U_p; Y_p]`` as instrument, the LQ factorisation of ``[U_f; Z; Y_f]`` gives ``L32``, whose
left singular vectors span the extended observability matrix ``Gamma_s``; then
``A = Gamma_up^+ Gamma_down``, ``C = Gamma[:p]``, and ``B, D, x0`` by linear least squares on
the output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from sysid._kernels import ss_simulate
from sysid.errors import SysidError
from sysid.model import StateSpaceArrays
from sysid.rational import complex_modes

__all__ = ["SubspaceResult", "moesp", "subspace_modes"]


@dataclass(frozen=True, eq=False)
class SubspaceResult:
    """A subspace model and its modes.

    Attributes
    ----------
    ss : StateSpaceArrays
        Discrete model at ``fs_hz``.
    fs_hz : float
        Sample rate after decimation [Hz].
    poles, zeros : ndarray, shape (k, 2)
        ``(f_hz, zeta)`` of the complex poles / transmission zeros (continuous equivalents).
    singular_values : ndarray
        Of ``L32`` (a gap after the model order supports the order).
    stable : bool
        All poles inside the unit circle.
    """

    ss: StateSpaceArrays
    fs_hz: float
    poles: np.ndarray
    zeros: np.ndarray
    singular_values: np.ndarray
    stable: bool


def _hankel(x: np.ndarray, s: int, n_cols: int, start: int) -> np.ndarray:
    return np.lib.stride_tricks.sliding_window_view(x[start : start + s + n_cols - 1], s).T[:, :n_cols]


def moesp(u: np.ndarray, y: np.ndarray, order: int, *, block_rows: int = 30) -> tuple[StateSpaceArrays, np.ndarray]:
    """PO-MOESP for a SISO system (unit sample time; set ``dt`` afterwards).

    Parameters
    ----------
    u, y : ndarray, shape (N,)
    order : int
        State dimension.
    block_rows : int
        Past/future horizon ``s`` (> order).

    Returns
    -------
    ss : StateSpaceArrays
        With ``dt = 1``.
    singular_values : ndarray, shape (s,)
    """
    s = int(block_rows)
    if s <= order:
        raise SysidError(f"block_rows ({s}) must exceed the model order ({order})")
    N = u.size - 2 * s + 1
    if N < 10 * s:
        raise SysidError(f"subspace identification needs >= {12 * s} samples after decimation; found {u.size}")
    Up, Yp = _hankel(u, s, N, 0), _hankel(y, s, N, 0)
    Uf, Yf = _hankel(u, s, N, s), _hankel(y, s, N, s)
    H = np.vstack([Uf, Up, Yp, Yf]) / math.sqrt(N)
    # LQ factor from the Gram matrix: H H^T = L L^T (Cholesky; ~30x cheaper than QR of the tall
    # H^T here, and accurate enough with the tiny ridge); QR only if Cholesky fails
    Gm = H @ H.T
    try:
        L = np.linalg.cholesky(Gm + 1e-12 * np.trace(Gm) / Gm.shape[0] * np.eye(Gm.shape[0]))
    except np.linalg.LinAlgError:
        L = scipy.linalg.qr(H.T, mode="r", check_finite=False)[0].T
    L32 = L[3 * s :, s : 3 * s]
    Us, sv, _ = np.linalg.svd(L32, full_matrices=False)
    G = Us[:, :order] * np.sqrt(sv[:order])
    C = G[:1]
    A = np.linalg.lstsq(G[:-1], G[1:], rcond=None)[0]
    # B, D, x0 by least squares: y[k] = C A^k x0 + sum_j C A^{k-1-j} B u[j] + D u[k]
    n = order
    cols = []
    for i in range(n):
        e = np.zeros((n, 1))
        e[i, 0] = 1.0
        cols.append(ss_simulate(A, e, C, np.zeros((1, 1)), u))
    Ak = np.empty((u.size, n))
    x = np.eye(n)
    # free response C A^k e_i, computed by simulating with zero input from each unit state
    for i in range(n):
        Ak[:, i] = ss_simulate(A, np.zeros((n, 1)), C, np.zeros((1, 1)), np.zeros(u.size), x0=x[i])
    Phi = np.column_stack(cols + [u, Ak])
    theta = np.linalg.lstsq(Phi, y, rcond=None)[0]
    B = theta[:n].reshape(n, 1)
    D = np.array([[theta[n]]])
    return StateSpaceArrays(A, B, C, D, 1.0), sv


def subspace_modes(u: np.ndarray, y: np.ndarray, fs_hz: float, order: int, *, band_hz: tuple[float, float],
                   target_fs_hz: float | None = None, block_rows: int = 20) -> SubspaceResult:
    """Decimate to about ``target_fs_hz`` (default ``4 * band_hz[1]``), run :func:`moesp`, return modes.

    Poles and transmission zeros are mapped to continuous time (``s = fs ln z``); only complex
    ones within a factor 1.5 of the band are kept.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    target = target_fs_hz or 4.0 * band_hz[1]
    q = max(1, int(fs_hz // target))
    ud, yd = u - u.mean(), y - y.mean()
    fs_d = fs_hz
    # decimate in stages of <= 10 (scipy's advice for IIR anti-alias filters)
    while q > 1:
        step = next(f for f in (10, 8, 5, 4, 3, 2, q) if q % f == 0 and f <= max(q, 2))
        ud = scipy.signal.decimate(ud, step, ftype="fir", zero_phase=True)
        yd = scipy.signal.decimate(yd, step, ftype="fir", zero_phase=True)
        fs_d /= step
        q //= step
    ss1, sv = moesp(ud, yd, order, block_rows=block_rows)
    ss = StateSpaceArrays(ss1.A, ss1.B, ss1.C, ss1.D, 1.0 / fs_d)
    zp = np.linalg.eigvals(ss.A)
    stable = bool(np.all(np.abs(zp) < 1))
    n = ss.A.shape[0]
    M = np.block([[ss.A, ss.B], [ss.C, ss.D]])
    Nm = np.zeros_like(M)
    Nm[:n, :n] = np.eye(n)
    zz = scipy.linalg.eigvals(M, Nm)
    zz = zz[np.isfinite(zz) & (np.abs(zz) > 1e-12)]
    to_s = lambda z: np.log(z.astype(complex)) * fs_d  # noqa: E731
    lo, hi = band_hz[0] / 1.5, band_hz[1] * 1.5
    return SubspaceResult(ss=ss, fs_hz=fs_d, poles=complex_modes(to_s(zp), lo, hi),
                          zeros=complex_modes(to_s(zz), lo, hi), singular_values=sv, stable=stable)
