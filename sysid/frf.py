"""Non-parametric frequency response estimates with coherence and per-line variance.

* :func:`frf_periodic` — leakage-free period averaging for periodic excitation; the noise
  variance of every line comes from the spread between periods (errors-in-variables form, so it
  stays consistent when the input is measured in closed loop).
* :func:`frf_welch` — H1, H2 or Hv from Welch-averaged (cross-)spectra for non-periodic data
  (leakage-biased on lightly damped modes; :func:`sysid.lpm.frf_lpm` is the default for such data).
* :func:`frf_welch_matrix` — the multi-input H1 matrix ``H = G_yu G_uu^-1`` (2x2 when both
  actuators are excited with independent signals).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import scipy.signal

from sysid.errors import SysidError

__all__ = ["Frf", "frf_periodic", "frf_welch", "frf_welch_matrix", "discard_for_settling", "transient_periods"]


@dataclass(frozen=True, eq=False)
class Frf:
    """A SISO frequency response estimate.

    Attributes
    ----------
    f_hz : ndarray, shape (n_f,)
        Frequencies [Hz].
    H : ndarray of complex, shape (n_f,)
        FRF [output unit / input unit].
    var : ndarray, shape (n_f,)
        Variance of ``H`` (total complex variance ``E|H_hat - H|^2``) per line.
    coherence : ndarray, shape (n_f,)
        Magnitude-squared coherence (for periodic data ``1 - var |U|^2 / (|Y|^2 n_avg)`` style
        SNR equivalent; NaN where undefined).
    n_avg : int
        Number of averages (periods or Welch segments).
    method : str
        ``"periodic"``, ``"lpm"`` (:func:`sysid.lpm.frf_lpm`), ``"H1"``, ``"H2"``, ``"Hv"``, ``"two-stage"``,
        ``"indirect"``.
    fs_hz : float
        Sample rate of the data [Hz].
    u_power : ndarray, shape (n_f,)
        Input power per line (for coverage checks).
    var_dof : float
        Real degrees of freedom ``nu`` of each line's variance estimate (``var ~ sigma^2 chi2_nu / nu``);
        ``inf`` when the variance is taken as known. :func:`sysid.ml.ml_fit` then uses the Student-t
        likelihood that an estimated variance implies instead of the Gaussian one.
    smooth : Frf or None
        A smoothed estimate of the same response on fewer lines, for start values (rational fits,
        stabilization diagram) where the lines themselves scatter line to line (``lpm``: the local
        polynomial ``g_0`` on disjoint windows); ``None`` when the lines are smooth already.
    """

    f_hz: np.ndarray
    H: np.ndarray
    var: np.ndarray
    coherence: np.ndarray
    n_avg: int
    method: str
    fs_hz: float
    u_power: np.ndarray
    var_dof: float = math.inf
    smooth: "Frf | None" = None

    def band(self, f_lo_hz: float, f_hi_hz: float) -> "Frf":
        """The lines with ``f_lo_hz <= f <= f_hi_hz``."""
        m = (self.f_hz >= f_lo_hz) & (self.f_hz <= f_hi_hz)
        smooth = None if self.smooth is None else self.smooth.band(f_lo_hz, f_hi_hz)
        return replace(self, f_hz=self.f_hz[m], H=self.H[m], var=self.var[m], coherence=self.coherence[m],
                       u_power=self.u_power[m], smooth=smooth)

    @property
    def std(self) -> np.ndarray:
        """Standard deviation of ``H`` per line (``sqrt(var)``)."""
        return np.sqrt(self.var)


def _series(name: str, x: np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise SysidError(f"{name} must be a 1-D time series (n_samples,); found shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise SysidError(f"{name} contains {int(np.sum(~np.isfinite(a)))} non-finite samples; "
                         "cut the record or repair the gaps before identification")
    return a


def discard_for_settling(period_samples: int, n_periods: int, fs_hz: float, settle_s: float) -> int:
    """Number of leading periods to drop so that at least ``settle_s`` seconds are skipped.

    Always keeps at least two periods (needed for a variance).
    """
    n_drop = int(math.ceil(settle_s * fs_hz / period_samples - 1e-9))
    return max(0, min(n_drop, n_periods - 2))


def transient_periods(signals: Sequence[np.ndarray], period_samples: int, *, lines: Sequence[int] | None = None,
                      threshold: float = 2.0) -> int:
    """Number of leading periods that still carry a transient, from the data themselves.

    For each candidate start ``d`` the spectra ``X_p`` (excited bins ``k``) of the later periods
    ``p > d`` give the periodic mean and the noise spread; period ``d`` is steady state when its
    deviation from that mean is what the noise explains (pooled over the lines):

        F_d = sum_k |X_dk - mean_p X_pk|^2 / ((1 + 1/R) sum_k s2_k),  s2_k = sum_p |X_pk - mean|^2 / (R - 1)

    (``R`` later periods; ``F_d ~ 1`` in steady state, an F(2n, 2n(R-1)) variate for n lines).
    The first ``d`` with ``F_d < threshold`` in every signal is returned; at most ``P - 2`` (two
    periods are kept for a variance).

    Parameters
    ----------
    signals : sequence of ndarray, each shape (n,)
        E.g. ``(u, y)``; a transient in any of them counts.
    period_samples : int
        Excitation period [samples].
    lines : sequence of int, optional
        Excited bins of one period (default: all bins but DC).
    threshold : float
        ``F_d`` above which a period is taken as transient.
    """
    N = int(period_samples)
    drop = 0
    for x in signals:
        x = _series("signal", x)
        P = x.size // N
        if P < 3:
            continue
        X = np.fft.rfft(x[: P * N].reshape(P, N), axis=1)
        k = np.arange(1, X.shape[1]) if lines is None else np.asarray(lines, dtype=int)
        X = X[:, k[(k > 0) & (k < X.shape[1])]]
        d = drop
        while d < P - 2:
            rest = X[d + 1 :]
            R = rest.shape[0]
            m = rest.mean(axis=0)
            s2 = np.sum(np.abs(rest - m) ** 2) / (R - 1)
            F = np.sum(np.abs(X[d] - m) ** 2) / ((1 + 1 / R) * s2) if s2 > 0 else math.inf
            if F < threshold:
                break
            d += 1
        drop = max(drop, d)
    return drop


def frf_periodic(
    u: np.ndarray,
    y: np.ndarray,
    fs_hz: float,
    period_samples: int,
    *,
    lines: Sequence[int] | None = None,
    discard_periods: int = 1,
    pool_bins: int | None = None,
) -> Frf:
    """FRF of periodic data by averaging the spectra of whole periods.

    With ``U_p(k), Y_p(k)`` the DFT of period ``p`` (``P`` periods kept) at excited bin ``k``:

        U = mean_p U_p,  Y = mean_p Y_p,  H = Y / U
        var(H) = |H|^2 (s2_Y/|Y|^2 + s2_U/|U|^2 - 2 Re(s2_YU / (Y conj U)))      (first order)

    where ``s2_*`` are the sample (co)variances between periods divided by ``P``. Because
    non-periodic noise averages out of both ``U`` and ``Y``, the estimate is consistent for a
    measured (e.g. closed-loop) input as long as the excitation is periodic.

    With few periods ``s2_*`` of one bin has only ``2 (P - 1)`` real degrees of freedom, so
    weights ``1 / var`` would be erratic; the absolute (co)variances are then averaged over the
    ``2 h + 1`` neighbouring DFT bins of the period, *all* bins (excited or not: the spread
    between periods is noise wherever the excitation is periodic), before ``var(H)`` is formed:

        var(H_k) = (<s2_Y>_k + |H_k|^2 <s2_U>_k - 2 Re(conj(H_k) <s2_YU>_k)) / |U_k|^2

    The noise spectrum is sharp where a disturbance passes a lightly damped mode (a robot mode
    at 0.5 Hz half-power width, where the plant itself shows only a small pole-zero wiggle), so
    the window is as narrow as the degrees of freedom allow; pooling *relative* variances over
    excited lines (the former scheme) understated the variance there up to 4x and overstated it
    up to 8x at the platform resonance (measured over 30 noise seeds of the shipped rig).

    Parameters
    ----------
    u, y : ndarray, shape (n,)
        Input and output (e.g. ``u_tau`` [N], ``tau`` [m]).
    fs_hz : float
        Sample rate [Hz].
    period_samples : int
        Period of the excitation [samples].
    lines : sequence of int, optional
        Excited FFT bins of one period (from the excitation description); by default the bins
        whose input amplitude exceeds 1 % of the largest.
    discard_periods : int
        Leading periods dropped as transient.
    pool_bins : int, optional
        Half-width ``h`` [DFT bins of one period] of the noise-pooling window. Default: the
        smallest ``h`` giving at least 14 real degrees of freedom per line,
        ``2 (2 h + 1)(P - 1) >= 14`` (``h`` = 3, 2, 1 for 2, 3, 4-7 periods; 0 from 8 periods on).
        Fewer degrees of freedom make the weights noisy (``E[sigma^2 / s^2] = nu / (nu - 2)``
        with a heavy tail), which lets BIC accept "pairs" fitted to single over-weighted lines.

    Returns
    -------
    Frf
    """
    u, y = _series("u", u), _series("y", y)
    if u.size != y.size:
        raise SysidError(f"u and y must have the same length; found {u.size} and {y.size}")
    N = int(period_samples)
    P_total = u.size // N
    P = P_total - int(discard_periods)
    if P < 2:
        raise SysidError(
            f"period averaging needs at least 2 whole periods after dropping {discard_periods} for the transient; "
            f"the record holds {u.size / N:.2f} periods of {N} samples. Record longer or use frf_welch."
        )
    s0 = int(discard_periods) * N
    Ub = np.fft.rfft(u[s0 : s0 + P * N].reshape(P, N), axis=1)
    Yb = np.fft.rfft(y[s0 : s0 + P * N].reshape(P, N), axis=1)
    Um, Ym = Ub.mean(axis=0), Yb.mean(axis=0)
    if lines is None:
        mag = np.abs(Um)
        mag[0] = 0.0
        k = np.flatnonzero(mag > 0.01 * mag.max()) if mag.max() > 0 else np.array([], dtype=int)
    else:
        k = np.asarray(lines, dtype=int)
        k = k[(k > 0) & (k <= N // 2)]
    if k.size == 0:
        raise SysidError("no excited frequency line found in the input; check the excitation channel")
    # between-period (co)variances of the means on every bin, pooled over +-h bins (absolute)
    dU, dY = Ub - Um, Yb - Ym
    s2U = np.sum(np.abs(dU) ** 2, axis=0) / (P - 1) / P
    s2Y = np.sum(np.abs(dY) ** 2, axis=0) / (P - 1) / P
    s2YU = np.sum(dY * np.conj(dU), axis=0) / (P - 1) / P
    h = int(pool_bins) if pool_bins is not None else max(0, math.ceil((7 / (P - 1) - 1) / 2))
    if h < 0:
        raise SysidError(f"pool_bins must be >= 0 DFT bins; found {pool_bins!r}")
    if h > 0:
        s2U, s2Y, s2YU = (_pooled(a, k, h) for a in (s2U, s2Y, s2YU))
    else:
        s2U, s2Y, s2YU = s2U[k], s2Y[k], s2YU[k]
    Um, Ym = Um[k], Ym[k]
    H = Ym / Um
    # H = Y/U: dH = (dY - H dU)/U  ->  var(H) = (s2Y + |H|^2 s2U - 2 Re(conj(H) s2YU)) / |U|^2
    var = (s2Y + np.abs(H) ** 2 * s2U - 2.0 * np.real(np.conj(H) * s2YU)) / np.abs(Um) ** 2
    var = np.maximum(var, np.finfo(float).tiny)
    # coherence-equivalent of the periodic estimate: |Y|^2 / (|Y|^2 + per-period noise power)
    coh = np.abs(Ym) ** 2 / (np.abs(Ym) ** 2 + s2Y * P)
    # each bin's between-period spread has 2 (P - 1) real dof; pooling 2 h + 1 bins multiplies them
    return Frf(f_hz=k * fs_hz / N, H=H, var=var, coherence=coh, n_avg=P, method="periodic", fs_hz=float(fs_hz),
               u_power=np.abs(Um) ** 2, var_dof=float(2 * (2 * h + 1) * (P - 1)))


def _pooled(a: np.ndarray, k: np.ndarray, h: int) -> np.ndarray:
    """Mean of ``a`` over bins ``k - h .. k + h`` (bin 0 = DC excluded; window cut at the ends)."""
    c = np.concatenate([[0], np.cumsum(a)])
    lo, hi = np.maximum(k - h, 1), np.minimum(k + h + 1, a.size)
    return (c[hi] - c[lo]) / (hi - lo)


def _welch_spectra(u, y, fs_hz, nperseg, window, overlap):
    kw = dict(fs=fs_hz, window=window, nperseg=nperseg, noverlap=int(overlap * nperseg), detrend="constant")
    f, Guu = scipy.signal.welch(u, **kw)
    _, Gyy = scipy.signal.welch(y, **kw)
    _, Guy = scipy.signal.csd(u, y, **kw)  # E[conj(U) Y]
    return f, Guu, Gyy, Guy


def _n_segments(n: int, nperseg: int, overlap: float) -> int:
    step = nperseg - int(overlap * nperseg)
    return 1 + (n - nperseg) // step


def frf_welch(
    u: np.ndarray,
    y: np.ndarray,
    fs_hz: float,
    *,
    nperseg: int | None = None,
    estimator: str = "H1",
    window: str = "hann",
    overlap: float = 0.5,
) -> Frf:
    """FRF from Welch-averaged spectra (for non-periodic excitation).

    With ``G_uu``, ``G_yy`` the auto spectra and ``G_uy = E[conj(U) Y]``:

        H1 = G_uy / G_uu                   (noise on y only)
        H2 = G_yy / G_yu                   (noise on u only)
        Hv = (G_yy - G_uu + sqrt((G_uu - G_yy)^2 + 4 |G_uy|^2)) / (2 G_yu)    (total least squares)
        gamma^2 = |G_uy|^2 / (G_uu G_yy),  var(H) = |H|^2 (1 - gamma^2) / (n_d gamma^2)

    (Bendat & Piersol; ``n_d`` is the effective number of independent averages, about 0.9 times
    the segment count at 50 % Hann overlap.)

    Parameters
    ----------
    u, y : ndarray, shape (n,)
    fs_hz : float
    nperseg : int, optional
        Segment length [samples]; default ``n // 8``. The line spacing is ``fs / nperseg``.
    estimator : {"H1", "H2", "Hv"}
    window : str
        scipy window name.
    overlap : float
        Segment overlap fraction.
    """
    u, y = _series("u", u), _series("y", y)
    if u.size != y.size:
        raise SysidError(f"u and y must have the same length; found {u.size} and {y.size}")
    nperseg = int(nperseg or max(16, u.size // 8))
    n_seg = _n_segments(u.size, nperseg, overlap) if u.size >= nperseg else 0
    if n_seg < 2:
        raise SysidError(
            f"Welch averaging needs at least 2 segments of {nperseg} samples; the record has {u.size}. "
            "Record longer or lower the resolution (smaller nperseg)."
        )
    f, Guu, Gyy, Guy = _welch_spectra(u, y, fs_hz, nperseg, window, overlap)
    Gyu = np.conj(Guy)
    with np.errstate(divide="ignore", invalid="ignore"):
        if estimator == "H1":
            H = Guy / Guu
        elif estimator == "H2":
            H = Gyy / Gyu
        elif estimator == "Hv":
            H = (Gyy - Guu + np.sqrt((Guu - Gyy) ** 2 + 4.0 * np.abs(Guy) ** 2)) / (2.0 * Gyu)
        else:
            raise SysidError(f"estimator must be 'H1', 'H2' or 'Hv'; found {estimator!r}")
        coh = np.abs(Guy) ** 2 / (Guu * Gyy)
        n_eff = max(1.0, 0.9 * n_seg if overlap > 0 else float(n_seg))
        var = np.abs(H) ** 2 * (1.0 - coh) / (n_eff * coh)
    ok = np.isfinite(H) & np.isfinite(var) & (f > 0)
    var = np.maximum(np.where(ok, var, np.inf), np.finfo(float).tiny)
    return Frf(f_hz=f[ok], H=H[ok], var=var[ok], coherence=coh[ok], n_avg=n_seg, method=estimator,
               fs_hz=float(fs_hz), u_power=Guu[ok].real)


def frf_welch_matrix(
    u: np.ndarray, y: np.ndarray, fs_hz: float, *, nperseg: int | None = None, window: str = "hann",
    overlap: float = 0.5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Multi-input multi-output H1 estimate ``H(f) = G_yu(f) G_uu(f)^-1``.

    Parameters
    ----------
    u : ndarray, shape (n, m)
        Inputs (e.g. actuator currents ``i_l, i_r`` or DOF forces ``u_tau, u_phi``), time first.
    y : ndarray, shape (n, p)
        Outputs (e.g. ``x_l, x_r`` or ``tau, phi``).

    Returns
    -------
    f_hz : ndarray, shape (n_f,)
    H : ndarray, shape (n_f, p, m)
        ``H[f, i, j]`` is the response of output ``i`` to input ``j``.
    coherence : ndarray, shape (n_f, p)
        Multiple coherence of each output with all inputs.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim != 2 or y.ndim != 2 or u.shape[0] != y.shape[0]:
        raise SysidError(f"u and y must be time-first 2-D arrays of equal length; found {u.shape} and {y.shape}")
    n, m = u.shape
    nperseg = int(nperseg or max(16, n // 8))
    if n < 2 * nperseg:
        raise SysidError(f"need at least 2 segments of {nperseg} samples; the record has {n}")
    kw = dict(fs=fs_hz, window=window, nperseg=nperseg, noverlap=int(overlap * nperseg), detrend="constant")
    # G[f, a, b] = E[conj(A_a) B_b]
    f, Guu = scipy.signal.csd(u[:, :, None], u[:, None, :], axis=0, **kw)
    _, Guy = scipy.signal.csd(u[:, :, None], y[:, None, :], axis=0, **kw)
    _, Gyy = scipy.signal.welch(y, axis=0, **kw)
    Guu = np.moveaxis(Guu, 0, 0)  # (n_f, m, m)
    # H^T = Guu^-1 Guy  ->  H (n_f, p, m)
    try:
        Ht = np.linalg.solve(Guu[1:], Guy[1:])
    except np.linalg.LinAlgError as exc:
        raise SysidError("the input spectral matrix is singular: the inputs are not independently excited "
                         "(use independent signals per actuator, or identify per DOF)") from exc
    H = np.swapaxes(Ht, 1, 2)
    # multiple coherence gamma_i^2 = G_yu_i Guu^-1 G_uy_i / G_yy_i
    num = np.einsum("fmi,fmi->fi", np.conj(Guy[1:]), Ht).real
    coh = num / Gyy[1:]
    return f[1:], H, coh
