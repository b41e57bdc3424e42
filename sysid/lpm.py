"""FRF of arbitrary (non-periodic) excitation by the local polynomial method.

White or coloured noise, a single swept sine or chirp, PRBS cut at any length, pushes during
operation: none of them is periodic in the record, so the DFT of the whole record carries a
leakage (transient) term besides the plant response (Pintelon & Schoukens, *System
Identification: A Frequency Domain Approach*, 2nd ed. 2012, ch. 7; Pintelon, Schoukens, Vandersteen
& Barbé, "Estimation of nonparametric noise and FRF models for multivariable systems", MSSP 24, 2010):

    Y(k) = G(k) U(k) + T(k) + V(k)

``U, Y`` the DFT of the whole record at bin ``k``, ``T`` the transient (smooth in ``k``: the
difference of the initial and final states passed through the plant's poles) and ``V`` the noise.
Around each bin ``k`` both ``G`` and ``T`` are taken as polynomials of degree ``R`` in the bin
offset ``r = -n..n``:

    Y(k + r) = sum_s g_s (r/n)^s U(k + r) + sum_s t_s (r/n)^s + V(k + r)

and the ``2 (R + 1)`` coefficients are fitted by least squares over the ``2 n + 1`` bins. The
residual gives the noise variance with ``q = 2 n + 1 - 2 (R + 1)`` complex degrees of freedom:

    s2_V(k) = sum_r |E(k + r)|^2 / q

The line reported at bin ``k`` is the transient-corrected ratio

    H(k) = (Y(k) - t_0(k)) / U(k),    var H(k) = c_k s2_V(k) / |U(k)|^2,
    c_k = |1 - w_k(0)|^2 + sum_{r != 0} |w_k(r)|^2

(``w_k(r)`` the least-squares weights of ``t_0`` on ``Y(k + r)``; ``c_k < 1`` because ``t_0``
absorbs a part of ``V(k)`` too). Unlike the local polynomial FRF ``g_0(k)`` itself, which
smooths over ``2 n + 1`` bins so that neighbouring lines share their noise, these lines keep the
full resolution of the record (``fs / n_samples``) with nearly independent errors, so a
likelihood over all lines weights them correctly (measured: parameter z-scores with spread
0.8-1.0 over 12 seeds against 1.6-1.9 for ``g_0`` at every bin), and the lines of a lightly
damped mode are as many as the record allows.

Where ``G`` or ``T`` bends more within the window than the polynomials follow (a resonance
narrower than ``2 n + 1`` bins), the model error enters the residual: the variance is then
conservative there (measured on a 22 Hz, zeta 0.005 mode in a 40 s record: rms z-score 0.5 for
noise, 0.2 for a sweep, against 1.0 elsewhere), never optimistic.

The variance is an estimate with ``2 q`` real degrees of freedom (``Frf.var_dof``;
:func:`sysid.ml.ml_fit` then uses the Student-t likelihood): ``|H - G|^2 / var ~ F(2, 2 q)``.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.errors import SysidError
from sysid.frf import Frf, _series

__all__ = ["frf_lpm", "LPM_ORDER", "lpm_half_width"]

#: Degree ``R`` of the local polynomials of ``G`` and ``T`` (2: quadratic, the usual choice).
LPM_ORDER = 2
#: Real degrees of freedom wanted for each line's variance (as for period averaging: fewer make the
#: weights erratic and let BIC accept pairs fitted to single over-weighted lines).
MIN_VAR_DOF = 14
#: Bins solved at a time (bounds the memory of the batched least squares).
_CHUNK = 16384


def lpm_half_width(order: int = LPM_ORDER, min_var_dof: int = MIN_VAR_DOF) -> int:
    """Smallest half-width ``n`` [bins] with ``2 q = 2 (2 n + 1 - 2 (R + 1)) >= min_var_dof``."""
    return int(math.ceil((min_var_dof / 2 + 2 * (order + 1) - 1) / 2))


def frf_lpm(
    u: np.ndarray,
    y: np.ndarray,
    fs_hz: float,
    *,
    r: np.ndarray | None = None,
    band_hz: tuple[float, float] | None = None,
    order: int = LPM_ORDER,
    half_width: int | None = None,
) -> Frf:
    """FRF with per-line variance from one record of arbitrary excitation (local polynomial method).

    Parameters
    ----------
    u, y : ndarray, shape (n,)
        Measured input and output (e.g. ``u_tau`` [N], ``tau`` [m]), same sample times.
    fs_hz : float
        Sample rate [Hz].
    r : ndarray, shape (n,), optional
        The injected excitation in closed loop. Then both ``U`` and ``Y`` are regressed on ``R``
        (each with its own transient) and the line is the ratio of the transient-corrected
        spectra, ``H = (Y - t_y0) / (U - t_u0)`` (``T_yr / T_ur``: no bias from the noise fed back
        through the controller), with the errors-in-variables variance
        ``c_k (s2_Y + |H|^2 s2_U - 2 Re(conj(H) s2_YU)) / |U - t_u0|^2`` from the local residuals.
    band_hz : (float, float), optional
        Only the bins in this band [Hz] are returned (and solved); default all bins but DC.
    order : int
        Degree ``R`` of the local polynomials (0..4).
    half_width : int, optional
        ``n`` [bins]; the local window has ``2 n + 1`` bins. Default :func:`lpm_half_width`
        (6 for ``R = 2``: ``q = 7``, 14 real degrees of freedom per variance).

    Returns
    -------
    Frf
        ``method="lpm"``, line spacing ``fs_hz / n``, ``var_dof = 2 q``, ``n_avg = 1``;
        ``u_power = |X(k)|^2`` of the regressor ``X`` (``U``, or ``R`` in closed loop);
        ``coherence`` the SNR equivalent ``|g_0|^2 <|X|^2> / (|g_0|^2 <|X|^2> + s2_Y)``
        (``<>``: mean over the window).
    """
    u, y = _series("u", u), _series("y", y)
    if u.size != y.size:
        raise SysidError(f"u and y must have the same length; found {u.size} and {y.size}")
    if r is not None:
        r = _series("r", r)
        if r.size != u.size:
            raise SysidError(f"r must have the length of u ({u.size}); found {r.size}")
    R = int(order)
    if not 0 <= R <= 4:
        raise SysidError(f"the local polynomial order must be 0..4; found {order!r}")
    n = lpm_half_width(R) if half_width is None else int(half_width)
    W = 2 * n + 1
    q = W - 2 * (R + 1)
    if q < 1:
        raise SysidError(f"half_width {n} leaves no degrees of freedom for the noise with order {R}: "
                         f"expected 2 half_width + 1 > {2 * (R + 1)} bins")
    N = u.size
    n_bins = N // 2 + 1
    if n_bins - 1 < W:
        raise SysidError(f"the record of {N} samples has {n_bins - 1} frequency bins; the local polynomial "
                         f"method needs at least {W}. Record longer.")
    scales = {}
    for name, x in (("u", u), ("y", y)) + ((("r", r),) if r is not None else ()):
        scales[name] = float(np.std(x))
        if not scales[name] > 0:
            raise SysidError(f"{name} is constant over the record: expected a varying signal. Check the channel "
                             "(wrong column, sensor off, excitation not applied)")
    U = np.fft.rfft(u / scales["u"]) / math.sqrt(N)
    Y = np.fft.rfft(y / scales["y"]) / math.sqrt(N)
    X = U if r is None else np.fft.rfft(r / scales["r"]) / math.sqrt(N)
    k_all = np.arange(1, n_bins)
    if band_hz is not None:
        lo, hi = map(float, band_hz)
        f_all = k_all * fs_hz / N
        k_all = k_all[(f_all >= lo) & (f_all <= hi)]
    if k_all.size == 0:
        raise SysidError(f"no frequency line of the record ({fs_hz / N:.3g} Hz spacing) lies in band_hz {band_hz}")
    out = np.empty((5, k_all.size), complex)  # H, var, coherence, g_0, var(g_0)
    for c0 in range(0, k_all.size, _CHUNK):
        k = k_all[c0 : c0 + _CHUNK]
        out[:, c0 : c0 + k.size] = _solve(X, Y, None if r is None else U, k, n, R, q, n_bins)
    H, var, coh, g0, var0 = out[0], out[1].real, out[2].real, out[3], out[4].real
    scale = scales["y"] / scales["u"]
    tiny = np.finfo(float).tiny
    u_power = np.abs(X[k_all]) ** 2 * scales["r" if r is not None else "u"] ** 2
    f_hz = k_all * fs_hz / N
    d = slice(n, None, W)  # disjoint windows: independent g_0
    smooth = Frf(f_hz=f_hz[d], H=g0[d] * scale, var=np.maximum(var0[d], tiny) * scale**2, coherence=coh[d], n_avg=1,
                 method="lpm-local", fs_hz=float(fs_hz), u_power=u_power[d], var_dof=float(2 * q))
    return Frf(f_hz=f_hz, H=H * scale, var=np.maximum(var, tiny) * scale**2, coherence=coh, n_avg=1, method="lpm",
               fs_hz=float(fs_hz), u_power=u_power, var_dof=float(2 * q), smooth=smooth)


def _solve(X: np.ndarray, Y: np.ndarray, U: np.ndarray | None, k: np.ndarray, n: int, R: int, q: int, n_bins: int):
    """Local least squares at bins ``k`` on the regressor ``X``: ``H``, its variance, coherence equivalent.

    ``U=None``: open loop, ``X`` is the input and ``H = (Y - t_y0) / X``; else ``X`` is the
    excitation and ``H = (Y - t_y0) / (U - t_u0)``.
    """
    W = 2 * n + 1
    start = np.clip(k - n, 1, n_bins - W)  # windows shifted inside 1..n_bins-1 at the ends
    idx = start[:, None] + np.arange(W)[None, :]  # (m, W)
    rr = (idx - k[:, None]) / n  # bin offset of each window bin from k, scaled
    pw = rr[:, None, :] ** np.arange(R + 1)[None, :, None]  # (m, R+1, W)
    Xw = X[idx]
    K = np.concatenate([Xw[:, None, :] * pw, pw.astype(complex)], axis=1)  # (m, 2(R+1), W)
    KKh = K @ np.conj(np.swapaxes(K, 1, 2))
    try:
        M = np.linalg.inv(KKh)  # (K K^H)^-1, Hermitian
    except np.linalg.LinAlgError as exc:
        raise SysidError("the input has no power around some lines (local least squares singular): expected "
                         "an excitation with power across the band. Narrow the band to the excited part") from exc
    # theta = Z K^H M;   weights of theta_p on Z(k + r): w_p(r) = (K^H M)[r, p]
    KhM = np.conj(np.swapaxes(K, 1, 2)) @ M  # (m, W, 2(R+1))
    j0 = k - start  # position of bin k in its window
    rows = np.arange(k.size)
    wT = KhM[:, :, R + 1]  # weights of t_0
    w0 = wT[rows, j0]
    c = np.abs(1.0 - w0) ** 2 + np.sum(np.abs(wT) ** 2, axis=1) - np.abs(w0) ** 2

    def local(Z: np.ndarray):
        Zw = Z[idx]
        theta = np.einsum("mr,mrp->mp", Zw, KhM)
        E = Zw - np.einsum("mp,mpr->mr", theta, K)
        return Z[k] - theta[:, R + 1], E, theta[:, 0]

    Yc, Ey, gy = local(Y)
    s2y = np.sum(np.abs(Ey) ** 2, axis=1) / q
    if U is None:
        Uc, gu, s2u, s2yu = X[k], 1.0, 0.0, 0.0
    else:
        Uc, Eu, gu = local(U)
        s2u = np.sum(np.abs(Eu) ** 2, axis=1) / q
        s2yu = np.sum(Ey * np.conj(Eu), axis=1) / q
    m00 = M[:, 0, 0].real  # variance factor of the local g_0 coefficients
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Yc / Uc
        # H = Yc/Uc: dH = (dYc - H dUc)/Uc
        var = c * (s2y + np.abs(H) ** 2 * s2u - 2.0 * np.real(np.conj(H) * s2yu)) / np.abs(Uc) ** 2
        g0 = gy / gu  # the local polynomial FRF (closed loop: T_yr / T_ur of the local coefficients)
        var0 = m00 * (s2y + np.abs(g0) ** 2 * s2u - 2.0 * np.real(np.conj(g0) * s2yu)) / np.abs(gu) ** 2
    var = np.where(np.isfinite(var) & (var > 0), var, np.inf)
    var0 = np.where(np.isfinite(var0) & (var0 > 0), var0, np.inf)
    H = np.where(np.isfinite(H), H, 0.0)
    g0 = np.where(np.isfinite(g0), g0, 0.0)
    sig = np.abs(gy) ** 2 * np.mean(np.abs(Xw) ** 2, axis=1)
    coh = sig / (sig + s2y)
    return H, var, coh, g0, var0
