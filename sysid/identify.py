"""One-DOF identification: FRF -> stabilization diagram -> ML fits per order -> order choice -> validation.

:class:`DofIdentifier` follows the scikit-learn estimator contract: keyword parameters are stored
unchanged, :meth:`DofIdentifier.fit` validates the data, returns ``self`` and sets the fitted
attributes (ending in ``_``).
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import replace
from typing import Any, Callable, Mapping

import numpy as np

from sysid.closed_loop import frf_indirect, frf_indirect_periodic, frf_two_stage
from sysid.errors import SysidError, SysidWarning
from sysid.frf import Frf, discard_for_settling, frf_periodic, frf_welch, transient_periods
from sysid.input_checks import check_band_excited, check_not_clipped, check_not_swapped, check_series
from sysid.lpm import frf_lpm
from sysid.measured import PERIODIC_RHO, detect_period, measured_description
from sysid.ml import MlFit, ml_fit
from sysid.model import DofModel, PlatformMode, RobotPair
from sysid.rational import complex_modes
from sysid.stabilization import best_delay_sk, stabilization_diagram
from sysid.subspace import SubspaceResult, subspace_modes
from sysid.validation import Validation, nrmse_percent, simulate_dof, validate

__all__ = ["DofIdentifier"]


def _init_from_sk(frf: Frf, n_pairs: int) -> tuple[DofModel | None, str]:
    """Start values for ``n_pairs`` from the best delay-compensated SK fit of matching order."""
    fit, nd = best_delay_sk(frf, 2 * n_pairs, 2 + 2 * n_pairs)
    lo, hi = float(frf.f_hz.min()), float(frf.f_hz.max())
    poles = complex_modes(fit.poles, 0.5 * lo, 1.5 * hi)
    zeros = complex_modes(fit.zeros, 0.5 * lo, 1.5 * hi)
    if not fit.stable:
        return None, f"SK fit of order {2 + 2 * n_pairs} has unstable poles"
    if poles.shape[0] < 1 + n_pairs or zeros.shape[0] < n_pairs:
        return None, (f"SK fit with {n_pairs} pair(s) gave {poles.shape[0]} complex pole(s) and {zeros.shape[0]} "
                      "complex zero(s) near the band")
    # the platform: the strongest resonance (highest |H| at its pole frequency)
    mag = np.abs(np.interp(poles[:, 0], frf.f_hz, np.abs(frf.H)))
    order = np.argsort(-mag)
    plat = poles[order[0]]
    rest = poles[np.sort(order[1 : 1 + n_pairs])]
    if n_pairs:
        zs = zeros[np.argsort(np.abs(zeros[:, 0, None] - rest[None, :, 0]).min(axis=1))[:n_pairs]]
        zs = zs[np.argsort(zs[:, 0])]
    else:
        zs = np.zeros((0, 2))
    pairs = tuple(
        RobotPair(pole_f_hz=float(p[0]), pole_zeta=float(max(p[1], 1e-4)), zero_f_hz=float(z[0]),
                  zero_zeta=float(max(z[1], 1e-4)))
        for p, z in zip(rest, zs)
    )
    model = DofModel(PlatformMode(float(plat[0]), float(max(plat[1], 1e-4)), 1.0), pairs,
                     delay_s=nd / frf.fs_hz)
    # linear LS for the static gain given the shape: K = Re(sum w^2 conj(G) H) / sum w^2 |G|^2
    G = model.frequency_response(frf.f_hz)
    w2 = 1.0 / frf.var
    K = float(np.real(np.sum(w2 * np.conj(G) * frf.H)) / np.sum(w2 * np.abs(G) ** 2))
    if not K > 0:
        return None, f"SK shape with {n_pairs} pair(s) gives a non-positive static gain ({K:.3g})"
    return DofModel(PlatformMode(model.platform.f_hz, model.platform.zeta, K), pairs, delay_s=model.delay_s), ""


class DofIdentifier:
    """Identify one DOF (platform mode, robot pole-zero pairs, delay) from input/output arrays.

    Parameters
    ----------
    band_hz : (float, float)
        Fit band [Hz]; must contain the platform mode and the robot pairs of interest.
    n_pairs : int or None
        Fix the number of robot pole-zero pairs; ``None`` chooses it (0..``max_pairs``) by BIC
        among the ML fits, cross-checked with the stabilization diagram.
    max_pairs : int
        Largest number of pairs tried.
    estimator : {"auto", "periodic", "lpm", "H1", "H2", "Hv", "two-stage", "indirect"}
        FRF estimator. ``auto``: ``indirect`` when the excitation ``r`` and the controller are
        both given (closed loop, fitted in the closed-loop domain), else ``periodic`` when the
        excitation is periodic (described, ``n_periods``, or detected on the measured ``r`` or ``u``),
        else ``lpm`` (local polynomial method, :func:`sysid.lpm.frf_lpm`: any excitation, full
        resolution, leakage removed, honest per-line variance; with ``r`` given, the closed-loop
        form ``T_yr / T_ur``). ``two-stage`` is the Welch form of ``T_yr / T_ur``. ``H1``/``H2``/``Hv`` are Welch estimates
        (leakage-biased on lightly damped modes; kept for comparison).
    nperseg : int or None
        Welch segment length [samples] (default: ``fs / resolution_hz`` or ``n // 8``).
    resolution_hz : float or None
        Required line spacing [Hz]; the fit refuses a record too short for it.
    settle_s : float or "auto"
        Time dropped at the start as transient [s] (periodic: whole periods covering it).
        ``"auto"`` (periodic excitation only; else 0 s): drop the leading periods whose spectrum
        differs from the later periods' mean by more than their spread explains
        (:func:`sysid.frf.transient_periods`), e.g. none when the log starts in periodic steady state.
    fit_delay : bool
        Estimate the input-output delay.
    min_coherence : float
        Lines below this coherence are counted; more than half of the band below it is refused.
    holdout_fraction : float
        Fraction of the record (at the end) held out for validation.
    max_lag : int
        Correlation lags [decimated samples] of the residual tests.
    subspace_check : bool
        Cross-check the modes with decimated PO-MOESP on the time data (open loop only; in closed
        loop a direct subspace fit is biased like any direct method).
    n_periods : int or None
        The record holds this many whole excitation periods (overrides a description's period;
        for data without one). ``None``: without a description the period is detected on the
        measured excitation ``r`` (or the input ``u``) by :func:`sysid.measured.detect_period`; a
        non-periodic channel goes to the local polynomial method.

    Attributes
    ----------
    model_ : DofModel
        The chosen model with standard deviations.
    frf_ : Frf
        FRF used for the fit (in band).
    fits_ : dict of int to MlFit
        ML fit per number of pairs.
    order_ : int
        Chosen number of robot pairs.
    order_reason_ : str
        Why that order.
    stabilization_ : StabilizationDiagram
    validation_ : Validation or None
    subspace_ : SubspaceResult or None
        The time-domain cross-check; ``subspace_diff_`` holds the relative frequency differences
        of its modes to the chosen model (``platform``, ``pole_k``, ``zero_k``).
    warnings_ : list of str
        Everything suspicious (also issued as :class:`SysidWarning`).
    band_hz_ : (float, float)
        Band actually fitted.
    excitation_ : dict
        The excitation description used: the one given, one from ``n_periods``, or one detected on
        the measured channel (``source`` says which); empty for non-periodic excitation.
    settle_periods_ : int
        Leading excitation periods dropped as transient (periodic estimators).
    """

    def __init__(self, *, band_hz: tuple[float, float] = (4.0, 60.0), n_pairs: int | None = None,
                 max_pairs: int = 2, estimator: str = "auto", nperseg: int | None = None,
                 resolution_hz: float | None = None, settle_s: float | str = 5.0, fit_delay: bool = True,
                 min_coherence: float = 0.5, holdout_fraction: float = 0.2, max_lag: int = 100,
                 subspace_check: bool = True, n_periods: int | None = None) -> None:
        self.band_hz = band_hz
        self.n_pairs = n_pairs
        self.max_pairs = max_pairs
        self.estimator = estimator
        self.nperseg = nperseg
        self.resolution_hz = resolution_hz
        self.settle_s = settle_s
        self.fit_delay = fit_delay
        self.min_coherence = min_coherence
        self.holdout_fraction = holdout_fraction
        self.max_lag = max_lag
        self.subspace_check = subspace_check
        self.n_periods = n_periods

    # ------------------------------------------------------------------------------------
    def _warn(self, msg: str) -> None:
        self.warnings_.append(msg)
        warnings.warn(msg, SysidWarning, stacklevel=3)

    def _periods(self, N: int, n_fit: int, fs_hz: float, signals=(), lines=None) -> tuple[int, int]:
        """Whole periods in the fit part and how many lead periods are dropped for ``settle_s``.

        ``settle_s="auto"``: the periods that :func:`sysid.frf.transient_periods` finds in
        ``signals`` (decided once per fit and kept, so the bootstrap uses the same periods).
        """
        n_per = n_fit // N
        if self.settle_s == "auto":
            if signals:
                self.settle_periods_ = transient_periods([x[: n_per * N] for x in signals], N, lines=lines)
            return n_per, int(getattr(self, "settle_periods_", 0))
        self.settle_periods_ = discard_for_settling(N, n_per, fs_hz, self.settle_s)
        return n_per, self.settle_periods_

    def _excitation(self, excitation, u, r, fs_hz) -> dict[str, Any]:
        """The excitation description: given, from ``n_periods``, or detected on the measured channel."""
        desc = dict(excitation or {})
        x, name = (r, "excitation r") if r is not None else (u, "input u")
        if self.n_periods is not None:
            P = self.n_periods
            if not (isinstance(P, (int, np.integer)) and P >= 2 and x.size // P >= 8):
                raise SysidError(f"n_periods must be a whole number >= 2 of periods of at least 8 samples in the "
                                 f"{x.size}-sample record; found {P!r}")
            N = int(round(x.size / P))
            found = detect_period(x)
            if found is not None and abs(found / N - 1) < 0.02:
                N = found  # the record may be cut a few samples short of whole periods
            return {**{k: v for k, v in desc.items() if k != "lines"}, "kind": desc.get("kind", "given"),
                    "periodic": True, "period_samples": N, "n_periods": int(P), "fs_hz": fs_hz,
                    "source": f"n_periods={P}"}
        if desc or self.estimator not in ("auto", "periodic", "indirect"):
            return desc
        return measured_description(x, fs_hz, source=f"period detected on the measured {name}") or {}

    def _frf(self, u, y, fs_hz, excitation, r, controller_frf, n_fit) -> Frf:
        est = self.estimator
        desc = dict(excitation or {})
        periodic = bool(desc.get("periodic")) and "period_samples" in desc
        if est == "auto":
            if r is not None and controller_frf is not None:
                est = "indirect"
            else:
                est = "periodic" if periodic else "lpm"
        self.estimator_ = est
        # closed-loop data identified through the excitation r (no direct subspace check, grid pass on)
        self._closed = est in ("two-stage", "indirect") or (est == "lpm" and r is not None)
        if est == "periodic":
            if not periodic:
                src = "the excitation channel r" if r is not None else "the input u"
                raise SysidError(f"estimator 'periodic' needs a periodic excitation: no description was given and "
                                 f"{src} is not periodic (no lag with autocorrelation > {PERIODIC_RHO}). Give the number "
                                 "of periods the record holds (n_periods=N), or use estimator='lpm' (local "
                                 "polynomial method) for non-periodic excitation")
            N = int(desc["period_samples"])
            if self.resolution_hz is not None and fs_hz / N > self.resolution_hz * (1 + 1e-9):
                raise SysidError(f"the excitation period gives {fs_hz / N:.4g} Hz line spacing; "
                                 f"{self.resolution_hz} Hz was requested. Use a longer multisine period.")
            n_per, drop = self._periods(N, n_fit, fs_hz, (u, y), desc.get("lines"))
            return frf_periodic(u[: n_per * N], y[: n_per * N], fs_hz, N, lines=desc.get("lines"),
                                discard_periods=drop)
        if est == "indirect" and periodic:
            if r is None or controller_frf is None:
                raise SysidError("estimator 'indirect' needs the excitation r and controller_frf (the known controller)")
            N = int(desc["period_samples"])
            n_per, drop = self._periods(N, n_fit, fs_hz, (r, y), desc.get("lines"))
            T = frf_periodic(r[: n_per * N], y[: n_per * N], fs_hz, N, lines=desc.get("lines"),
                             discard_periods=drop)
            self._closed_T = T
            return frf_indirect_periodic(r[: n_per * N], y[: n_per * N], fs_hz, N, controller_frf,
                                         lines=desc.get("lines"), discard_periods=drop)
        nperseg = self.nperseg or (int(round(fs_hz / self.resolution_hz)) if self.resolution_hz else None)
        settle = 0.0 if self.settle_s == "auto" else float(self.settle_s)
        s0 = int(round(settle * fs_hz)) if n_fit > 4 * int(round(settle * fs_hz)) else 0
        if nperseg is not None and n_fit - s0 < 2 * nperseg:
            raise SysidError(
                f"record too short for the requested resolution: {(n_fit - s0) / fs_hz:.1f} s available for fitting, "
                f"{2 * nperseg / fs_hz:.1f} s needed for {fs_hz / nperseg:.3g} Hz lines. Record longer or coarser lines."
            )
        sl = slice(s0, n_fit)
        if est == "lpm":
            lo, hi = map(float, self.band_hz)
            return frf_lpm(u[sl], y[sl], fs_hz, r=None if r is None else r[sl], band_hz=(lo, hi))
        if est in ("H1", "H2", "Hv"):
            return frf_welch(u[sl], y[sl], fs_hz, nperseg=nperseg, estimator=est)
        if r is None:
            raise SysidError(f"estimator {est!r} needs the injected excitation r; found none")
        if est == "two-stage":
            return frf_two_stage(r[sl], u[sl], y[sl], fs_hz, nperseg=nperseg)
        if est == "indirect":
            if controller_frf is None:
                raise SysidError("estimator 'indirect' needs controller_frf (the known controller's response)")
            P = frf_indirect(r[sl], y[sl], fs_hz, controller_frf, nperseg=nperseg)
            K = np.asarray(controller_frf(P.f_hz) if callable(controller_frf) else controller_frf, dtype=complex)
            if K.shape == P.f_hz.shape:
                # T = P / (1 - P K), var(T) = var(P) |dT/dP|^2 = var(P) / |1 - P K|^4
                den = 1.0 - P.H * K
                self._closed_T = replace(P, H=P.H / den, var=P.var / np.abs(den) ** 4)
            return P
        raise SysidError(f"unknown estimator {est!r}; expected auto, periodic, lpm, H1, H2, Hv, two-stage or indirect")

    def _check_band(self, frf: Frf) -> Frf:
        lo, hi = map(float, self.band_hz)
        if not (0 < lo < hi):
            raise SysidError(f"band_hz must be (low, high) with 0 < low < high; found {self.band_hz!r}")
        b = frf.band(lo, hi)
        if frf.method.endswith("periodic"):
            covered_lo, covered_hi = (float(b.f_hz.min()), float(b.f_hz.max())) if b.f_hz.size else (hi, lo)
        else:
            # lines where the input has power: at least 1e-4 of its in-band median
            pw = b.u_power
            ok = pw > 1e-4 * np.median(pw) if pw.size else np.zeros(0, bool)
            if pw.size and np.mean(~ok) > 0.2:
                self._warn(f"the excitation leaves {100 * np.mean(~ok):.0f} % of the lines in {lo:g}-{hi:g} Hz "
                           "without input power; those lines are not used")
            b = b if ok.all() else _subset(b, ok)
            covered_lo, covered_hi = (float(b.f_hz.min()), float(b.f_hz.max())) if b.f_hz.size else (hi, lo)
        width = max(0.0, math.log(covered_hi / covered_lo)) if covered_hi > covered_lo else 0.0
        if width < 0.5 * math.log(hi / lo):
            raise SysidError(
                f"the excitation does not cover the band: requested {lo:g}-{hi:g} Hz, excited "
                f"{covered_lo:g}-{covered_hi:g} Hz. Excite the whole band or narrow band_hz."
            )
        df = float(np.median(np.diff(b.f_hz))) if b.f_hz.size > 1 else 0.0
        if covered_lo > max(lo * 1.1, lo + 2 * df) or covered_hi < min(hi / 1.1, hi - 2 * df):
            self._warn(f"the excitation covers only {covered_lo:.3g}-{covered_hi:.3g} Hz of the requested "
                       f"{lo:g}-{hi:g} Hz band; fitting the covered part")
        need = 4 * self.max_pairs + 4 if self.n_pairs is None else 4 * self.n_pairs + 4
        if b.f_hz.size < need:
            raise SysidError(
                f"record too short for the requested resolution: {b.f_hz.size} lines in {lo:g}-{hi:g} Hz, "
                f"at least {need} needed. Record longer (longer multisine period / Welch segments)."
            )
        low = b.coherence < self.min_coherence
        if np.mean(low) > 0.5:
            raise SysidError(
                f"coherence below {self.min_coherence} on {100 * np.mean(low):.0f} % of the lines in {lo:g}-{hi:g} Hz: "
                "the data are dominated by noise (or the loop is closed and the direct estimator was used). "
                "Raise the excitation, average longer, or use the closed-loop estimators."
            )
        if np.any(low):
            self._warn(f"coherence below {self.min_coherence} on {int(low.sum())} of {low.size} lines "
                       f"(lowest {float(np.min(b.coherence)):.2f}); they are down-weighted by their variance")
        self.band_hz_ = (float(b.f_hz.min()), float(b.f_hz.max()))
        return b

    def _cross_check(self, u: np.ndarray, y: np.ndarray, fs_hz: float) -> None:
        self.subspace_: SubspaceResult | None = None
        self.subspace_diff_: dict[str, float] = {}
        closed = self._closed
        if not self.subspace_check or closed:
            return
        m = self.model_
        try:
            res = subspace_modes(u, y, fs_hz, 2 * (1 + len(m.robot_pairs)), band_hz=self.band_hz_)
        except SysidError as exc:
            self._warn(f"subspace cross-check skipped: {exc}")
            return
        self.subspace_ = res
        d = {"platform": _nearest_rel(res.poles, m.platform.f_hz)}
        for i, p in enumerate(m.robot_pairs):
            d[f"pole_{i}"] = _nearest_rel(res.poles, p.pole_f_hz)
            d[f"zero_{i}"] = _nearest_rel(res.zeros, p.zero_f_hz)
        self.subspace_diff_ = d
        if not res.stable:
            self._warn("the subspace cross-check model is unstable; its modes are not a confirmation")
        worst = max((v for v in d.values() if math.isfinite(v)), default=math.nan)
        if not math.isfinite(worst) or worst > 0.02:
            self._warn(f"the subspace cross-check disagrees: largest relative frequency difference "
                       f"{worst:.3g} (> 2 %) or a mode not found ({d})")

    # ------------------------------------------------------------------------------------
    def fit(self, u: np.ndarray, y: np.ndarray, fs_hz: float, *, excitation: Mapping[str, Any] | None = None,
            r: np.ndarray | None = None,
            controller_frf: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None) -> "DofIdentifier":
        """Identify the DOF from input ``u`` [N or N m] and output ``y`` [m or rad].

        Parameters
        ----------
        u, y : ndarray, shape (n,)
            Total actuator force of the DOF and the measured DOF, sampled at ``fs_hz``.
        fs_hz : float
            Sample rate [Hz].
        excitation : dict, optional
            Description of the injected excitation (:class:`sysid.Excitation.description`).
        r : ndarray, shape (n,), optional
            The injected excitation force (closed loop).
        controller_frf : ndarray or callable, optional
            Known controller response for the ``indirect`` estimator.

        Returns
        -------
        self
        """
        with single_thread_blas():
            return self._fit(u, y, fs_hz, excitation=excitation, r=r, controller_frf=controller_frf)

    def _fit(self, u, y, fs_hz, *, excitation, r, controller_frf) -> "DofIdentifier":  # noqa: C901 - one pipeline
        self.warnings_: list[str] = []
        self._closed_T: Frf | None = None
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        if u.ndim != 1 or y.ndim != 1 or u.size != y.size:
            raise SysidError(f"u and y must be 1-D arrays of equal length; found shapes {u.shape} and {y.shape}")
        if not (isinstance(fs_hz, (int, float)) and fs_hz > 0):
            raise SysidError(f"fs_hz must be a positive sample rate [Hz]; found {fs_hz!r}")
        if r is not None:
            r = np.asarray(r, dtype=float)
            if r.shape != u.shape:
                raise SysidError(f"r must have the shape of u {u.shape}; found {r.shape}")
        if not (self.settle_s == "auto" or (isinstance(self.settle_s, (int, float)) and self.settle_s >= 0)):
            raise SysidError(f"settle_s must be a time >= 0 [s] or 'auto'; found {self.settle_s!r}")
        if not (0 <= self.holdout_fraction < 0.9):
            raise SysidError(f"holdout_fraction must be in [0, 0.9); found {self.holdout_fraction}")
        u = check_series("u", u, what="the input")
        y = check_series("y", y, what="the output")
        check_not_clipped("u", u, what="the input")
        check_not_clipped("y", y, what="the output")
        try:
            lo, hi = map(float, self.band_hz)
        except (TypeError, ValueError):
            lo = hi = math.nan
        if not (0 < lo < hi):
            raise SysidError(f"band_hz must be (low, high) with 0 < low < high [Hz]; found {self.band_hz!r}")
        check_band_excited(u, float(fs_hz), (lo, hi))
        n = u.size
        desc = self._excitation(excitation, u, r, float(fs_hz))
        if desc.get("periodic") and "period_samples" in desc:
            N = int(desc["period_samples"])
            n_hold = int(round(self.holdout_fraction * (n // N))) * N
            n_fit = (n // N) * N - n_hold
        else:
            n_hold = int(self.holdout_fraction * n)
            n_fit = n - n_hold
        self.excitation_ = desc
        self.n_fit_ = int(n_fit)
        frf_all = self._frf(u, y, float(fs_hz), desc, r, controller_frf, n_fit)
        frf = self._check_band(frf_all)
        start = frf.smooth if frf.smooth is not None else frf  # start values from smooth lines (lpm: local g_0)
        check_not_swapped(start.f_hz, start.H)
        self.frf_all_ = frf_all
        self.frf_ = frf
        # indirect: the ML fit runs in the closed-loop domain T = P / (1 - P K) with T's own variance
        target, feedback = frf, None
        T = getattr(self, "_closed_T", None)
        if T is not None and controller_frf is not None:
            keep = np.isin(T.f_hz, frf.f_hz)
            target = _subset(T, keep)
            feedback = np.asarray(controller_frf(target.f_hz) if callable(controller_frf) else
                                  np.asarray(controller_frf)[np.isin(frf_all.f_hz, frf.f_hz)], dtype=complex)

        def fit_ml(init: DofModel) -> MlFit:
            return ml_fit(target, init, fit_delay=self.fit_delay, feedback=feedback)

        fits: dict[int, MlFit] = {}
        notes: list[str] = []
        closed_loop = self._closed
        candidates = [self.n_pairs] if self.n_pairs is not None else list(range(0, self.max_pairs + 1))
        for k in candidates:
            init, why = _init_from_sk(start, k)
            if init is None:
                notes.append(f"{k} pair(s): SK start rejected ({why})")
                if k != 0:
                    continue
                init = _init_peak(start)
            fits[k] = fit_ml(init)
        if self.n_pairs is not None and self.n_pairs not in fits:
            base = fit_ml(_init_peak(start))
            for _ in range(self.n_pairs):
                grown = [fit_ml(i) for i in _grown(base.model, frf)]
                base = min(grown, key=lambda g: g.chi2)
            fits[self.n_pairs] = base
        # nested starts: grow a pair at each of the largest peaks of the whitened residual of the
        # best few fits of one pair less (a wrong lower-order fit, e.g. a "pair" correcting a misplaced
        # platform mode, must not trap the higher orders), or drop a cancelling pair; keep whichever
        # fit of each order explains the data best (guards against local minima)
        pool: dict[int, list[MlFit]] = {k: [f] for k, f in fits.items()}

        def suspicious(k: int, strict: bool) -> bool:
            # the direct start is missing or did not explain clearly more than one pair less
            # (strict: the extra pair explains almost nothing, the signature of a trapped fit); "explains"
            # in squared whitened residual sum_r (the t likelihood's chi2 compresses the large residuals
            # of a missing pair logarithmically, which made this test fire 1.5x as often)
            return k not in fits or (k - 1 in fits and (fits[k].sum_r > 0.9 * fits[k - 1].sum_r
                                                         or (not strict and fits[k].reduced_chi2 > UNEXPLAINED_REDUCED_CHI2)))

        for k in candidates:
            # first the best lower-order fit at its largest residual peak; more peaks and fits only
            # while the extra pair still explains almost nothing (keeps the common case at two fits);
            # last, a pair started on a log grid over the band (n_peaks 0): in closed loop the
            # residual peaks of a 0-pair fit can all lie away from the robot pair (5 of 25 truth rigs
            # missed it, ending on a "pair" at 250-500 Hz with chi2 285-557 where the true basin has 94-222)
            for n_bases, n_peaks in ((1, 1), (N_GROW_BASES, N_GROW_PEAKS), (1, 0)):
                if k - 1 not in fits or not suspicious(k, strict=n_peaks != 1):
                    break
                if n_peaks == 0 and not closed_loop and fits[k - 1].reduced_chi2 <= UNEXPLAINED_REDUCED_CHI2:
                    break  # open loop, one pair less already explains the data: no pair missing to search for
                for b, base in enumerate(sorted(pool.get(k - 1, []), key=lambda g: g.chi2)[:n_bases]):
                    starts = _grown(base.model, frf, n_peaks) if n_peaks else _grid_starts(base.model, frf)
                    for j, init in enumerate(starts):
                        if n_peaks > 1 and b == 0 and j < 2:
                            continue  # tried in the first pass
                        fit = fit_ml(init)
                        pool.setdefault(k, []).append(fit)
                        if k not in fits or fit.chi2 < fits[k].chi2 * (1 - 1e-9):
                            fits[k] = fit
        for k in sorted(candidates, reverse=True):
            if (k in fits and k - 1 in candidates and fits[k].model.robot_pairs
                    and (k - 1 not in fits or fits[k - 1].reduced_chi2 > UNEXPLAINED_REDUCED_CHI2
                         or fits[k].cancelling_zeros())):
                for init in _shrunk(fits[k].model):
                    fit = fit_ml(init)
                    if k - 1 not in fits or fit.chi2 < fits[k - 1].chi2 * (1 - 1e-9):
                        fits[k - 1] = fit
        for k, fit in fits.items():
            if not fit.success:
                notes.append(f"{k} pair(s): ML did not converge")
        if not fits:
            raise SysidError("no model order could be fitted: " + "; ".join(notes) +
                             ". Check the band, the excitation level and the coherence.")
        self.fits_ = fits
        nd = fits[min(fits)].model.delay_s * fs_hz
        self.stabilization_ = stabilization_diagram(start, delay_samples=nd)
        stable_f = self.stabilization_.stable_frequencies()
        bic = {k: f.bic(frf.f_hz.size) for k, f in fits.items()}

        def supported(k: int) -> int:
            m = fits[k].model
            return sum(1 for p in [m.platform.f_hz] + [q.pole_f_hz for q in m.robot_pairs]
                       if stable_f.size and np.min(np.abs(stable_f - p) / p) < 0.02)

        # Welch FRFs carry leakage bias that their coherence-based variance ignores, so BIC over-fits
        # there: only orders whose poles all appear stable in the stabilization diagram are eligible.
        # Periodic and LPM FRFs are leakage-free (variance trustworthy): BIC decides alone.
        leaky = not (frf.method.endswith("periodic") or frf.method == "lpm")
        eligible = [k for k in fits if supported(k) == 1 + k] if leaky else []
        chosen = min(eligible or list(bic), key=bic.get)
        if eligible and min(bic, key=bic.get) not in eligible:
            notes.append(f"{min(bic, key=bic.get)} pair(s) has a lower BIC but poles not stable in the "
                         "stabilization diagram; not chosen")
        # a pair whose pole and zero coincide within 3 sigma is not supported by the data
        while chosen > 0 and fits[chosen].cancelling_zeros() and (chosen - 1) in fits:
            notes.append(f"{chosen} pair(s): a pole-zero pair cancels within 3 sigma; dropped")
            chosen -= 1
        model = fits[chosen].model
        n_support = supported(chosen)
        n_modes = 1 + chosen
        self.order_ = chosen
        self.order_reason_ = (
            f"{chosen} robot pair(s) (model order {2 * n_modes} poles / {2 * chosen} zeros): lowest BIC among "
            + ("the orders whose poles are all stable in the stabilization diagram, " if eligible else "")
            + ", ".join(f"{k} pair(s) BIC {bic[k]:.1f} (chi2/dof {fits[k].reduced_chi2:.2f})" for k in sorted(bic))
            + f"; {n_support} of its {n_modes} poles are stable in the stabilization diagram"
            + ("; " + "; ".join(notes) if notes else "")
        )
        if n_support < n_modes:
            self._warn(f"only {n_support} of the {n_modes} fitted poles are stable in the stabilization diagram")
        if fits[chosen].reduced_chi2 > 4.0:
            self._warn(f"the chosen model leaves chi2/dof = {fits[chosen].reduced_chi2:.1f} (> 4): unmodelled "
                       "dynamics or underestimated noise; standard deviations are inflated accordingly")
        self.model_ = model
        self._cross_check(u[:n_fit], y[:n_fit], float(fs_hz))
        self.validation_: Validation | None = None
        self.validation_by_order_: dict[int, float] = {}
        if n_hold > 0:
            hold = slice(n - n_hold, n)
            dec = max(1, int(fs_hz // (20 * max(self.band_hz_[1], 1.0))))
            try:
                self.validation_ = validate(model, u, y, float(fs_hz), hold, max_lag=self.max_lag, decimate=dec)
            except SysidError as exc:
                self._warn(f"validation skipped: {exc}")
            else:
                # held-out simulation error of every candidate order (part of the order's justification)
                for k, fit in sorted(fits.items()):
                    yh = simulate_dof(fit.model, u, float(fs_hz))
                    self.validation_by_order_[k] = nrmse_percent(y[hold], yh[hold])
                self.order_reason_ += "; held-out NRMSE " + ", ".join(
                    f"{k} pair(s) {v:.2f} %" for k, v in self.validation_by_order_.items())
                best = min(self.validation_by_order_, key=self.validation_by_order_.get)
                if self.validation_by_order_[best] < 0.9 * self.validation_by_order_[chosen]:
                    self._warn(f"held-out validation prefers {best} pair(s) (NRMSE "
                               f"{self.validation_by_order_[best]:.2f} % vs {self.validation_by_order_[chosen]:.2f} %) "
                               f"over the chosen {chosen}: check the order (n_pairs=)")
        return self


def single_thread_blas():
    """Limit BLAS/OpenMP to one thread while fitting (threadpoolctl; a no-op without it).

    The fits solve many small dense problems (a few thousand rows, tens of columns) where
    threads give nothing; on a shared or oversubscribed machine multithreaded BLAS made them
    up to 20x slower (measured 51 s vs 2.6 s for one fit at load 6 on 2 cores).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - listed as a dependency
        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


def _nearest_rel(found: np.ndarray, f: float) -> float:
    return float(np.min(np.abs(found[:, 0] - f)) / f) if found.size else math.nan


def _with_gain_refit(model: DofModel, frf: Frf) -> DofModel:
    G = model.frequency_response(frf.f_hz) / model.platform.gain
    w2 = 1.0 / frf.var
    K = float(np.real(np.sum(w2 * np.conj(G) * frf.H)) / np.sum(w2 * np.abs(G) ** 2))
    p = model.platform
    return DofModel(PlatformMode(p.f_hz, p.zeta, abs(K) if K != 0 else p.gain), model.robot_pairs, model.delay_s)


def _init_peak(frf: Frf) -> DofModel:
    """Start values without a rational fit: the platform at the largest |H|, damping 0.01, gain by LS."""
    f0 = float(frf.f_hz[int(np.argmax(np.abs(frf.H)))])
    return _with_gain_refit(DofModel(PlatformMode(f0, 0.01, 1.0)), frf)


#: growth starts: residual peaks tried per lower-order fit, and how many lower-order fits are grown
N_GROW_PEAKS, N_GROW_BASES = 3, 2
#: chi2/dof above which a fit counts as not explaining the data (the order search's tests: widen the
#: growth starts, try dropping a pair, run the grid pass). In open loop the log-grid pass
#: (``_grid_starts``) for order k runs only when the best fit of k - 1 pairs leaves more than this:
#: there the residual peaks point at a missing pair, and at the noise level there is none to find, so
#: the 32 grid fits were only discarded (32 of 42 fits per DOF on plants with one pair). Closed loop
#: always runs it: there a missing pair can leave chi2/dof near 1 (conservative closed-loop variances:
#: 1.2 for the 0-pair fit of drawn rig 22 against 0.4 at the true basin) with no residual peak at it.
UNEXPLAINED_REDUCED_CHI2 = 1.5


def _residual_peaks(r: np.ndarray, f_hz: np.ndarray, n: int, min_sep: float = 0.05) -> list[float]:
    """Frequencies [Hz] of the ``n`` largest local maxima of ``r``, at least ``min_sep`` (relative) apart."""
    inner = np.flatnonzero((r[1:-1] >= r[:-2]) & (r[1:-1] >= r[2:])) + 1
    cand = np.concatenate([inner, [int(np.argmax(r))]])
    out: list[float] = []
    for i in cand[np.argsort(-r[cand], kind="stable")]:
        f0 = float(f_hz[i])
        if all(abs(f0 / g - 1) > min_sep for g in out):
            out.append(f0)
        if len(out) == n:
            break
    return out


def _grown(model: DofModel, frf: Frf, n_peaks: int = N_GROW_PEAKS) -> list[DofModel]:
    """Start values with one more pair, placed at the ``n_peaks`` largest peaks of the whitened residual of ``model``.

    Each peak gives two starts: the pole 3 % below the zero and 3 % above it.
    """
    r = np.abs(frf.H - model.frequency_response(frf.f_hz)) / np.sqrt(frf.var)
    r = np.convolve(r, np.ones(3) / 3, mode="same")
    out = []
    for f0 in _residual_peaks(r, frf.f_hz, n_peaks):
        out += _pair_starts(model, frf, f0)
    return out


#: pair starts of the grid pass: log-spaced over the fitted band (ratio (hi/lo)^(1/(n-1)), 1.17 for 5-50 Hz)
N_GRID_STARTS = 16


def _grid_starts(model: DofModel, frf: Frf, n: int = N_GRID_STARTS) -> list[DofModel]:
    """Start values with one more pair at ``n`` log-spaced frequencies across the band (each with both signs)."""
    lo, hi = float(frf.f_hz.min()), float(frf.f_hz.max())
    out = []
    for f0 in np.geomspace(lo * 1.05, hi / 1.05, n):
        out += _pair_starts(model, frf, float(f0))
    return out


def _pair_starts(model: DofModel, frf: Frf, f0: float) -> list[DofModel]:
    """``model`` with one more pair at ``f0`` [Hz] (pole below and above the zero), gain refitted."""
    out = []
    for a, b in ((0.97, 1.03), (1.03, 0.97)):
        pair = RobotPair(pole_f_hz=f0 * a, pole_zeta=0.02, zero_f_hz=f0 * b, zero_zeta=0.02)
        p = model.platform
        plat = PlatformMode(p.f_hz, max(p.zeta, 1e-4), p.gain)
        out.append(_with_gain_refit(DofModel(plat, model.robot_pairs + (pair,), model.delay_s), frf))
    return out


def _shrunk(model: DofModel) -> list[DofModel]:
    """Start values with one pair fewer (each pair removed in turn)."""
    pairs = model.robot_pairs
    p = model.platform
    plat = PlatformMode(p.f_hz, max(p.zeta, 1e-4), p.gain)
    return [DofModel(plat, pairs[:i] + pairs[i + 1 :], model.delay_s) for i in range(len(pairs))]


def _subset(frf: Frf, mask: np.ndarray) -> Frf:
    from dataclasses import replace

    return replace(frf, f_hz=frf.f_hz[mask], H=frf.H[mask], var=frf.var[mask], coherence=frf.coherence[mask],
                   u_power=frf.u_power[mask])


