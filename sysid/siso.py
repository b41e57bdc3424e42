"""Any-shape SISO identification from arrays: FRF -> model family choice -> time-domain checks -> model or refusal.

:func:`identify_siso` estimates the FRF of ``y`` over ``u`` (period averaging for a periodic
excitation, the two-stage estimate ``G_ry / G_ru`` when an external excitation ``r`` is given, which
removes the feedback bias in closed loop, else Welch H1), chooses the member of the model family
(:mod:`sysid.family`, :func:`sysid.family_fit.choose_member`) by BIC, and checks it on the time data:

* the held-out end of the record (not used for the FRF) is predicted from its measured input by
  simulating the model from rest over the whole record: NRMSE and fit % (``100 - NRMSE``), and
  VAF (variance accounted for, ``100 (1 - var(e) / var(y))``);
* a decimated PO-MOESP subspace model of the same order (:func:`sysid.subspace.moesp`) must find
  the model's modes within 2 % (open loop only: a direct subspace fit is biased in closed loop);
* ``chi2/dof`` above 4: unmodelled dynamics or underestimated noise.

A held-out fit below 0 % (worse than predicting the mean) is refused with :class:`SysidError`: no
member of the family describes these data. Below 50 %, or any failed check, gives a
:class:`SysidWarning` (also listed in ``warnings``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from sysid.errors import SysidError, SysidWarning
from sysid.family import FamilyModel
from sysid.family_fit import FamilyChoice, choose_member
from sysid.closed_loop import frf_two_stage
from sysid.frf import Frf, frf_periodic, frf_welch
from sysid.lpm import frf_lpm

__all__ = ["SisoResult", "identify_siso", "prediction_fit"]

#: held-out fit [%] below which the model is refused / warned about
REFUSE_FIT_PERCENT = 0.0
WARN_FIT_PERCENT = 50.0
#: relative mode-frequency difference to the subspace model that is warned about
SUBSPACE_TOL = 0.02


@dataclass(frozen=True, eq=False)
class SisoResult:
    """Result of :func:`identify_siso`.

    Attributes
    ----------
    model : FamilyModel
        The chosen member with its covariance.
    choice : FamilyChoice
        Every fitted structure and why this one.
    frf : Frf
        The FRF fitted (in band).
    nrmse_percent, fit_percent, vaf_percent : float
        Held-out prediction quality (NaN without a hold-out).
    subspace_modes : ndarray, shape (k, 2)
        ``(f_hz, zeta)`` of the subspace cross-check (empty when not run).
    warnings : tuple of str
    """

    model: FamilyModel
    choice: FamilyChoice
    frf: Frf
    nrmse_percent: float
    fit_percent: float
    vaf_percent: float
    subspace_modes: np.ndarray
    warnings: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        """JSON-ready summary (model quantities with sigma, structure reason, validation, warnings)."""
        nan = lambda v: None if not math.isfinite(v) else float(v)  # noqa: E731
        return {**self.model.to_dict(), "structure_reason": self.choice.reason,
                "validation": {"nrmse_percent": nan(self.nrmse_percent), "fit_percent": nan(self.fit_percent),
                               "vaf_percent": nan(self.vaf_percent)},
                "subspace_modes": [{"f_hz": float(a), "zeta": float(b)} for a, b in self.subspace_modes],
                "warnings": list(self.warnings)}


def prediction_fit(model: FamilyModel, u: np.ndarray, y: np.ndarray, score: slice | None = None, *,
                   band_hz: tuple[float, float] | None = None) -> tuple[float, float]:
    """NRMSE [%] and VAF [%] of ``model`` simulated from rest on ``u``, scored on ``y[score]``.

    Means are removed from both the measured and the simulated output of the scored part (a
    constant offset, e.g. an accelerometer bias or an integrator's start value, is not dynamics).
    With ``band_hz`` both are first filtered to that band (zero-phase 4th-order Butterworth band
    pass): the model claims nothing outside its fit band.
    """
    y = np.asarray(y, float)
    yh = model.simulate(np.asarray(u, float))
    if band_hz is not None:
        import scipy.signal

        sos = scipy.signal.butter(4, band_hz, btype="bandpass", fs=model.fs_hz, output="sos")
        y, yh = scipy.signal.sosfiltfilt(sos, y), scipy.signal.sosfiltfilt(sos, yh)
    sl = score or slice(None)
    e = (np.asarray(y, float)[sl] - np.mean(y[sl])) - (yh[sl] - np.mean(yh[sl]))
    yy = np.asarray(y, float)[sl] - np.mean(y[sl])
    den = float(np.sum(yy**2))
    if den == 0:
        raise SysidError("the scored output is constant; cannot normalise the prediction error")
    nrmse = 100.0 * math.sqrt(float(np.sum(e**2)) / den)
    vaf = 100.0 * (1.0 - float(np.var(e)) / float(np.var(yy)))
    return nrmse, vaf


def _frf(u, y, fs_hz, excitation, r, band_hz, estimator, nperseg) -> Frf:
    desc = dict(excitation or {})
    if estimator == "welch":
        seg = nperseg or max(64, u.size // 8)
        return frf_two_stage(r, u, y, fs_hz, nperseg=seg) if r is not None else frf_welch(u, y, fs_hz, nperseg=seg)
    if estimator != "auto":
        raise SysidError(f"estimator must be 'auto' or 'welch'; found {estimator!r}")
    if desc.get("periodic") and "period_samples" in desc:
        N = int(desc["period_samples"])
        P = u.size // N
        if P < 3:
            raise SysidError(f"a periodic FRF needs at least 3 periods (one dropped as transient); found {P}")
        return frf_periodic(u[: P * N], y[: P * N], fs_hz, N, lines=desc.get("lines"), discard_periods=1)
    if r is not None:
        # two-stage local polynomial FRF: G = G_ry / G_ru (the feedback of the noise into u is not in
        # G_ru's or G_ry's input r); first-order variance of the ratio, the two errors taken independent
        Gu, Gy = frf_lpm(r, u, fs_hz, band_hz=band_hz), frf_lpm(r, y, fs_hz, band_hz=band_hz)
        H = Gy.H / Gu.H
        var = np.abs(H) ** 2 * (Gy.var / np.abs(Gy.H) ** 2 + Gu.var / np.abs(Gu.H) ** 2)
        return replace(Gy, H=H, var=var, coherence=np.minimum(Gu.coherence, Gy.coherence), method="lpm two-stage")
    return frf_lpm(u, y, fs_hz, band_hz=band_hz)


def identify_siso(u: np.ndarray, y: np.ndarray, fs_hz: float, *, band_hz: tuple[float, float],
                  excitation: dict | None = None, r: np.ndarray | None = None,
                  estimator: str = "auto", nperseg: int | None = None,
                  holdout_fraction: float = 0.2, delay_samples: float | None = None, max_modes: int = 4,
                  n_diffs=(-1, 0, 1, 2), subspace_check: bool = True) -> SisoResult:
    """Identify a plant of any shape in the family from input ``u`` to output ``y``.

    Parameters
    ----------
    u, y : ndarray, shape (n,)
        Measured input and output, sampled at ``fs_hz`` (the input held between samples).
    fs_hz : float
        Sample rate [Hz].
    band_hz : (float, float)
        Fit band [Hz].
    excitation : dict, optional
        Excitation description (``periodic``, ``period_samples``, ``lines``) of a periodic input.
    r : ndarray, shape (n,), optional
        External excitation (closed loop): the FRF is the two-stage ``G_ry / G_ru``.
    estimator : {"auto", "welch"}
        ``auto``: period averaging for a periodic excitation, else the local polynomial method
        (two-stage with ``r``). ``welch``: Welch H1 (two-stage with ``r``) with ``nperseg``-sample
        segments, for records where a resonance is narrower than the local polynomial window
        (13 lines: ``13 fs / n`` Hz) and the LPM smooths it.
    nperseg : int, optional
        Welch segment [samples] (default: the fit part // 8).
    holdout_fraction : float
        End fraction of the record kept out of the FRF and predicted for validation.
    delay_samples : float, optional
        A known delay [samples]; estimated when ``None``.
    max_modes : int
        Most lightly damped modes tried.
    n_diffs : sequence of int
        Output derivative orders tried (-1 integrator, 0, 1, 2).
    subspace_check : bool
        Cross-check the modes with decimated PO-MOESP (open loop, ``r is None``).

    Returns
    -------
    SisoResult

    Raises
    ------
    SysidError
        Bad arrays, no start, or a held-out fit below 0 %: no member of the family fits.
    """
    u = np.asarray(u, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if u.shape != y.shape:
        raise SysidError(f"u and y must have the same length; found {u.size} and {y.size} samples")
    lo, hi = map(float, band_hz)
    if not (0 < lo < hi < fs_hz / 2):
        raise SysidError(f"band_hz must satisfy 0 < low < high < fs/2 = {fs_hz / 2:g} Hz; found {band_hz!r}")
    if not (0 <= holdout_fraction < 0.9):
        raise SysidError(f"holdout_fraction must be in [0, 0.9); found {holdout_fraction}")
    n = u.size
    desc = dict(excitation or {})
    if desc.get("periodic") and "period_samples" in desc:
        N = int(desc["period_samples"])
        n_hold = int(round(holdout_fraction * (n // N))) * N
    else:
        n_hold = int(holdout_fraction * n)
    n_fit = n - n_hold
    rr = None if r is None else np.asarray(r, float).reshape(-1)[:n_fit]
    frf = _frf(u[:n_fit], y[:n_fit], float(fs_hz), desc, rr, (lo, hi), estimator, nperseg).band(lo, hi)
    keep = np.isfinite(frf.var) & (frf.var > 0)
    if np.count_nonzero(keep) < 8:
        raise SysidError(f"only {int(np.count_nonzero(keep))} usable FRF lines in {lo:g}-{hi:g} Hz; at least 8 "
                         "needed. Record longer or widen the band")
    choice = choose_member(frf, max_modes=max_modes, n_diffs=tuple(n_diffs), delay_samples=delay_samples)
    model = choice.model
    warn: list[str] = list(choice.notes)
    if choice.fit.reduced_chi2 > 4.0:
        warn.append(f"the chosen model leaves chi2/dof = {choice.fit.reduced_chi2:.1f} (> 4): unmodelled dynamics "
                    "or underestimated FRF noise; the standard deviations are inflated by it")
    nrmse = fitp = vaf = math.nan
    if n_hold > 0:
        nrmse, vaf = prediction_fit(model, u, y, slice(n_fit, n), band_hz=(lo, hi))
        fitp = 100.0 - nrmse
        if fitp < REFUSE_FIT_PERCENT:
            raise SysidError(
                f"no member of the model family fits these data: the chosen {model.structure.label} predicts the "
                f"held-out {100 * holdout_fraction:.0f} % of the record with a fit of {fitp:.1f} % (worse than its "
                "mean). Check the input/output channels, the band and the excitation; a nonlinear or "
                "time-varying plant is outside the family")
        if fitp < WARN_FIT_PERCENT:
            warn.append(f"the held-out prediction fit is only {fitp:.1f} % (NRMSE {nrmse:.1f} %)")
    sub = np.zeros((0, 2))
    if subspace_check and r is None and model.modes.shape[0]:
        from sysid.subspace import subspace_modes

        order = model.structure.n_poles
        try:
            res = subspace_modes(u[:n_fit], y[:n_fit], float(fs_hz), order, band_hz=(lo, hi),
                                 block_rows=max(20, order + 5))
            sub = res.poles
        except (SysidError, np.linalg.LinAlgError, ValueError) as exc:
            warn.append(f"subspace cross-check failed: {exc}")
        else:
            for f0, _z, _a, _b in model.modes:
                d = float(np.min(np.abs(sub[:, 0] - f0)) / f0) if sub.size else math.inf
                if d > SUBSPACE_TOL:
                    warn.append(f"the subspace model finds no mode within {100 * SUBSPACE_TOL:.0f} % of the "
                                f"{f0:.4g} Hz mode (nearest {100 * d:.1f} % away)")
    for w in warn:
        warnings.warn(w, SysidWarning, stacklevel=2)
    return SisoResult(model=model, choice=choice, frf=frf, nrmse_percent=nrmse, fit_percent=fitp, vaf_percent=vaf,
                      subspace_modes=sub, warnings=tuple(warn))
