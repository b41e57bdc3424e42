"""Validation of a prediction against a measured stabilized run of the same trajectory.

Compares the predicted and the measured error: as the sensors show it (the only thing a rig
measures), and the true tool error where the log carries the simulator's truth (``/esu/truth``).
Statistics (max, RMS) over ``t >= settle_s`` of each run and their Welch spectra.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal

from esu.core.geometry import sensors_to_dof
from esu.core.modes import Mode
from esu.core.rigconfig import rig_config
from replay.errors import ReplayDataError
from replay.metrics import ErrorStats, error_stats
from replay.predict import Prediction

__all__ = ["Validation", "validate_prediction", "tolerance_um", "error_psd", "band_rms", "BANDS_HZ"]

#: frequency bands [Hz] in which predicted and measured spectra are compared
BANDS_HZ: tuple[tuple[float, float], ...] = ((0.0, 10.0), (10.0, 50.0), (50.0, 200.0), (200.0, 2500.0))


def tolerance_um(truth_max_um: float, rel: float = 0.20, abs_um: float = 3.0) -> float:
    """Allowed deviation of a predicted max error: ``max(rel * truth, abs_um)`` [µm]."""
    return max(rel * truth_max_um, abs_um)


def error_psd(e: np.ndarray, fs_hz: float, nperseg: int = 8192) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD of an error signal ``e (N,)`` [m] -> ``(f_hz, psd [m^2/Hz])``."""
    e = np.asarray(e, dtype=float)
    return scipy.signal.welch(e, fs=fs_hz, nperseg=min(nperseg, e.size))


def band_rms(f_hz: np.ndarray, psd: np.ndarray, band: tuple[float, float]) -> float:
    """RMS [same unit as sqrt(psd * Hz)] of a one-sided PSD in ``band``: ``sqrt(integral psd df)``."""
    sel = (f_hz >= band[0]) & (f_hz < band[1])
    if sel.sum() < 2:
        return float("nan")
    return float(np.sqrt(np.trapezoid(psd[sel], f_hz[sel])))


@dataclass(frozen=True, eq=False)
class Validation:
    """Predicted vs measured error of one stabilized run.

    Attributes
    ----------
    measured_run : str
    predicted_true, predicted_sensed : ErrorStats
        ``e_tau`` of the prediction [µm]; with a Monte Carlo the medians over the draws.
    measured_sensed : ErrorStats
        ``e_tau`` as the measured run's sensors show it [µm].
    truth : ErrorStats or None
        The measured run's true ``e_tau`` (simulated runs only) [µm].
    estimated : ErrorStats or None
        The measured run's true ``e_tau`` as the Kalman smoother estimates it from its sensors and
        currents (the comparison a rig without truth can make) [µm].
    predicted_band : (median, 5 %, 95 %) of the predicted max ``|e_tau|`` [µm], or None (one draw).
    f_hz : (M,) and the PSDs [m^2/Hz] of each error: ``psd_predicted_true``, ``psd_predicted_sensed``,
        ``psd_measured_sensed``, ``psd_truth`` (or None).
    """

    measured_run: str
    predicted_true: ErrorStats
    predicted_sensed: ErrorStats
    measured_sensed: ErrorStats
    truth: ErrorStats | None
    estimated: ErrorStats | None
    f_hz: np.ndarray
    psd_predicted_true: np.ndarray
    psd_predicted_sensed: np.ndarray
    psd_measured_sensed: np.ndarray
    psd_truth: np.ndarray | None
    t_measured: np.ndarray
    e_measured_sensed: np.ndarray
    e_truth: np.ndarray | None
    t_estimated: np.ndarray | None = None
    e_estimated: np.ndarray | None = None
    predicted_band: tuple[float, float, float] | None = None

    @property
    def truth_in_band(self) -> bool | None:
        """The truth's max ``|e_tau|`` inside the predicted 5-95 % band (None without truth or band)."""
        if self.truth is None or self.predicted_band is None:
            return None
        return self.predicted_band[1] <= self.truth.max_abs <= self.predicted_band[2]

    @property
    def deviation_um(self) -> float | None:
        """Predicted minus true max ``|e_tau|`` [µm] (None without truth)."""
        return None if self.truth is None else self.predicted_true.max_abs - self.truth.max_abs

    @property
    def within_tolerance(self) -> bool | None:
        """``|deviation| <= max(20 % of truth, 3 µm)`` (None without truth)."""
        if self.truth is None:
            return None
        return abs(self.deviation_um) <= tolerance_um(self.truth.max_abs)

    def summary(self) -> dict[str, Any]:
        """JSON-ready keys (added to the replay summary)."""
        out: dict[str, Any] = {
            "measured_run": self.measured_run,
            "measured_max_abs_e_tau_um": self.measured_sensed.max_abs,
            "measured_rms_e_tau_um": self.measured_sensed.rms,
            "predicted_sensed_max_abs_e_tau_um": self.predicted_sensed.max_abs,
            "predicted_sensed_rms_e_tau_um": self.predicted_sensed.rms,
        }
        bands = {}
        for lo, hi in BANDS_HZ:
            key = f"{lo:g}-{hi:g}_hz"
            bands[key] = {
                "predicted_sensed_um": band_rms(self.f_hz, self.psd_predicted_sensed, (lo, hi)) * 1e6,
                "measured_sensed_um": band_rms(self.f_hz, self.psd_measured_sensed, (lo, hi)) * 1e6,
            }
            if self.psd_truth is not None:
                bands[key]["predicted_true_um"] = band_rms(self.f_hz, self.psd_predicted_true, (lo, hi)) * 1e6
                bands[key]["truth_um"] = band_rms(self.f_hz, self.psd_truth, (lo, hi)) * 1e6
        out["band_rms_e_tau"] = bands
        if self.estimated is not None:
            out["measured_estimated_max_abs_e_tau_um"] = self.estimated.max_abs
            out["measured_estimated_rms_e_tau_um"] = self.estimated.rms
        if self.truth is not None:
            out.update({
                "truth_max_abs_e_tau_um": self.truth.max_abs,
                "truth_rms_e_tau_um": self.truth.rms,
                "prediction_deviation_um": self.deviation_um,
                "prediction_deviation_percent": 100.0 * self.deviation_um / self.truth.max_abs if self.truth.max_abs else None,
                "tolerance_um": tolerance_um(self.truth.max_abs),
                "within_tolerance": self.within_tolerance,
                "truth_in_band": self.truth_in_band,
            })
        return out


def validate_prediction(prediction: Prediction, measured_log: Any, *, name: str = "",
                        measured_estimate: Any = None) -> Validation:
    """Compare ``prediction`` with a measured stabilized run (:class:`logging_io.Log`).

    The measured sensed error is ``-Phi [x_l, x_r]`` (setpoints from the log); the truth is the
    ``/esu/truth`` channel's ``e_tau`` when present. ``measured_estimate`` (the
    :class:`replay.Disturbance` extracted from the measured run) adds the smoother's estimate of
    that run's true error.
    """
    df = measured_log.stabilizer
    rig = rig_config(measured_log, error=ReplayDataError)
    fs = rig.fs_hz
    if abs(fs - prediction.disturbance.fs_hz) > 1e-6 * fs:
        raise ReplayDataError(f"measured run at {fs} Hz, prediction at {prediction.disturbance.fs_hz} Hz; expected the same rate")
    if "mode" in df and np.any(np.asarray(df["mode"]) == Mode.blocked):
        raise ReplayDataError(f"{name or 'the measured run'} has blocked-spring samples; expected a stabilized run")
    t = np.asarray(df["t"], dtype=float)
    tau_d = np.asarray(df["tau_d"], dtype=float) if "tau_d" in df else 0.0
    e_meas = tau_d - sensors_to_dof(df["x_l"], df["x_r"], rig.d_m, ReplayDataError)[0]
    settle = prediction.spec.settle_s
    keep = t >= t[0] + settle
    if keep.sum() < 256:
        raise ReplayDataError(f"{name or 'the measured run'} has fewer than 256 samples after settle_s = {settle} s")
    e_truth = None
    truth_stats = None
    if "/esu/truth" in measured_log.topics:
        tr = measured_log.truth_samples
        tt = np.asarray(tr["t"], float)
        kt = tt >= t[0] + settle
        e_truth = np.asarray(tr["e_tau"], float)[kt]
        truth_stats = error_stats(tt[kt], e_truth)
    est_stats = te = e_est = None
    if measured_estimate is not None and measured_estimate.tool is not None:
        ke = measured_estimate.t >= settle
        te, e_est = measured_estimate.t[ke], -measured_estimate.tool[ke, 0]
        est_stats = error_stats(te, e_est)
    sig = prediction.signals
    kp = sig.t >= settle
    e_pt = -sig.y_true[kp, 0]
    e_ps = -sig.y_meas[kp, 0]
    f, p_pt = error_psd(e_pt, fs)
    _, p_ps = error_psd(e_ps, fs)
    _, p_ms = error_psd(e_meas[keep], fs)
    p_tr = error_psd(e_truth, fs)[1] if e_truth is not None else None
    pt, ps, band = prediction.stats["tau_true"], prediction.stats["tau_sensed"], None
    if prediction.mc is not None:  # the medians over the draws (p99 sensed and t_max from the nominal draw)
        band = prediction.band("max_abs_e_tau_um")
        pt = ErrorStats(band[0], prediction.band("rms_e_tau_um")[0], prediction.band("p99_e_tau_um")[0], pt.t_max_s)
        ps = ErrorStats(prediction.band("sensed_max_abs_e_tau_um")[0], prediction.band("sensed_rms_e_tau_um")[0],
                        ps.p99, ps.t_max_s)
    return Validation(
        measured_run=name,
        predicted_true=pt,
        predicted_sensed=ps,
        measured_sensed=error_stats(t[keep], e_meas[keep]),
        truth=truth_stats,
        estimated=est_stats,
        f_hz=f,
        psd_predicted_true=p_pt,
        psd_predicted_sensed=p_ps,
        psd_measured_sensed=p_ms,
        psd_truth=p_tr,
        t_measured=t[keep],
        e_measured_sensed=e_meas[keep],
        e_truth=e_truth,
        t_estimated=te,
        e_estimated=e_est,
        predicted_band=band,
    )
