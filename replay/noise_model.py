"""The sensor-noise model from every quiet stretch of every log given, with a standard deviation on
each parameter.

Noise model per sensor (independent, identical): white (std ``s_w``) plus a first-order slow part
(std ``s_c``, corner ``f_c``), one-sided PSD

    S(f) = 2 s_w^2 / fs + 2 s_c^2 (1 - b^2) / fs / |1 - b e^{-j 2 pi f / fs}|^2,   b = exp(-2 pi f_c / fs)

Records (each sensor column of each):

* the interval at the start of a reference run (springs blocked) in which the robot stands still
  (``/robot/state``; :func:`quiet_intervals`): the sensors read noise plus the robot's ringing.
  Later still intervals are not used: ``/robot/state`` is the motor side, and after a move or during
  a push the flange still moves elastically (the push run's stretch 5.2-6.0 s put the slow part at
  2.0 µm against the simulator's 1.5 µm);
* an open-loop identification run with a periodic excitation (robot standing): the DFT bins of its
  whole periods that are not harmonics of the excitation period hold only noise and the robot's
  non-periodic motion (the periodic response lives on the harmonics exactly).

Bins where the robot rings are left out: 7-35 Hz (:data:`ROBOT_BAND_HZ`) and ``±25 %`` around the
model's robot and platform modes; and the zero bin. The three parameters are fitted jointly to all records by the Whittle
likelihood (periodogram bins independent exponentials with mean ``S(f)``)

    -log L = sum_k [ log S(f_k) + I(f_k) / S(f_k) ]

(bins above 50 Hz, where ``S`` is flat, averaged in groups of 16) and their covariance is the
inverse Fisher information ``F_ij = sum_k d log S_k / d theta_i
d log S_k / d theta_j`` in ``theta = (log s_w, log s_c, log f_c)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.optimize

from esu.core.modes import Mode
from replay.errors import ReplayDataError

__all__ = ["NoiseRecord", "NoiseFit", "quiet_intervals", "noise_records", "fit_noise", "exclusion_bands"]


@dataclass(frozen=True, eq=False)
class NoiseRecord:
    """Periodogram bins of one record: ``f_hz (K,)``, ``I (K, m)`` one-sided [m^2/Hz] per sensor column."""

    f_hz: np.ndarray
    I: np.ndarray
    seconds: float
    label: str


@dataclass(frozen=True)
class NoiseFit:
    """Fitted noise parameters with their standard deviations (NaN when not estimable)."""

    white_std_m: float
    coloured_std_m: float
    corner_hz: float
    white_std_m_std: float = float("nan")
    coloured_std_m_std: float = float("nan")
    corner_hz_std: float = float("nan")
    cov_log: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan), compare=False, repr=False)
    n_bins: int = 0
    seconds: float = 0.0
    sources: tuple[str, ...] = ()


def quiet_intervals(robot: Any, *, max_speed_m_s: float = 1e-3, min_s: float = 0.2, margin_s: float = 0.05,
                    ring_s: float = 1.0) -> list[tuple[float, float]]:
    """Every still interval ``(t0, t1)`` [s] of the robot's TCP of at least ``min_s``: speed below
    ``max_speed_m_s``, ``margin_s`` inside its ends, and ``ring_s`` after a stop (the modes ring down)."""
    try:
        t = np.asarray(robot["t"], dtype=float)
        p = np.c_[[np.asarray(robot[f"tcp_pose_{i}"], dtype=float) for i in range(3)]].T
    except (KeyError, TypeError):
        return []
    if t.size < 3:
        return []
    v = np.linalg.norm(np.gradient(p, t, axis=0), axis=1)
    quiet = np.r_[False, v < max_speed_m_s, False]
    edges = np.flatnonzero(np.diff(quiet.astype(int)))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):
        t0 = t[a] + (margin_s if a == 0 else ring_s)
        t1 = t[b - 1] - margin_s
        if t1 - t0 >= min_s:
            out.append((float(t0), float(t1)))
    return out


def _periodogram(x: np.ndarray, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided periodogram of each column of ``x (n, m)`` (mean removed): ``I = 2 |X_k|^2 / (fs n)``."""
    x = x - x.mean(axis=0)
    n = x.shape[0]
    X = np.fft.rfft(x, axis=0)
    return np.fft.rfftfreq(n, 1.0 / fs_hz), 2.0 * np.abs(X) ** 2 / (fs_hz * n)


#: the robot's first mode spans about 9-21 Hz over pose and payload, the platform sits near 22 Hz:
#: left out for every record, whatever the model (an identification run at another pose rings elsewhere)
ROBOT_BAND_HZ = (7.0, 35.0)


def exclusion_bands(model: Any, rel: float = 0.25) -> tuple[tuple[float, float], ...]:
    """:data:`ROBOT_BAND_HZ` and ``±rel`` bands [Hz] around every robot pole/zero and platform mode of both DOF."""
    bands = [ROBOT_BAND_HZ]
    for dof in (model.tau, model.phi):
        fs = [dof.platform.f_hz] + [f for r in dof.robot_pairs for f in (r.pole_f_hz, r.zero_f_hz)]
        bands += [((1 - rel) * f, (1 + rel) * f) for f in fs]
    return tuple(bands)


def _keep(f: np.ndarray, bands: Sequence[tuple[float, float]], f_max_hz: float) -> np.ndarray:
    sel = (f > 0) & (f <= f_max_hz)
    for lo, hi in bands:
        sel &= ~((f >= lo) & (f <= hi))
    return sel


def noise_records(log: Any, model: Any, *, source: str = "", f_max_hz: float | None = None,
                  min_s: float = 0.2) -> list[NoiseRecord]:
    """The noise records of one log (see the module docstring); ``[]`` when it has none."""
    df = log.stabilizer
    if len(df) < 400 or "x_l" not in df:
        return []
    cfg = log.config or {}
    fs = float(cfg.get("fs_hz", 5000.0))
    f_max = f_max_hz or 0.5 * fs
    bands = exclusion_bands(model)
    modes = np.asarray(df["mode"]).astype(int) if "mode" in df else np.zeros(len(df), dtype=int)
    x = np.c_[np.asarray(df["x_l"], dtype=float), np.asarray(df["x_r"], dtype=float)]
    t = np.asarray(df["t"], dtype=float)
    out: list[NoiseRecord] = []
    if np.all(modes == int(Mode.blocked)) and "/robot/state" in getattr(log, "topics", {}):
        for t0, t1 in quiet_intervals(log.robot, min_s=min_s)[:1]:
            if t0 > t[0] + 0.5:  # only the stillness before any motion (see below)
                continue
            sel = (t >= t0) & (t <= t1)
            if sel.sum() < 400:
                continue
            f, I = _periodogram(x[sel], fs)
            k = _keep(f, bands, f_max)
            out.append(NoiseRecord(f[k], I[k], float(sel.sum() / fs), f"{source} still {t0:.2f}-{t1:.2f} s"))
    elif np.all(modes == int(Mode.ident_open)):
        period = _period_samples(cfg.get("excitation"))
        if period and len(df) >= 2 * period:
            n_per = len(df) // period
            xs = x[: n_per * period]
            f, I = _periodogram(xs, fs)
            k = _keep(f, bands, f_max) & (np.arange(f.size) % n_per != 0)  # not a harmonic of the period
            out.append(NoiseRecord(f[k], I[k], float(xs.shape[0] / fs),
                                   f"{source} off-harmonic bins of {n_per} excitation periods"))
    return out


def _period_samples(exc: Any) -> int | None:
    if not isinstance(exc, dict):
        return None
    periods = set()
    for v in exc.values():
        if isinstance(v, dict) and v.get("period_samples"):
            periods.add(int(v["period_samples"]))
    return periods.pop() if len(periods) == 1 else None


def _grouped(f: np.ndarray, I: np.ndarray, f_group_hz: float = 50.0, size: int = 16):
    """Bins below ``f_group_hz`` as they are; above, means of ``size`` consecutive bins (the Whittle
    likelihood of a mean of ``m`` bins is ``m (log S + I_mean / S)`` where ``S`` is smooth over them)."""
    lo = f < f_group_hz
    fh, Ih = f[~lo], I[~lo]
    n = (fh.size // size) * size
    fg = fh[:n].reshape(-1, size).mean(axis=1)
    Ig = Ih[:n].reshape(-1, size).mean(axis=1)
    return (np.r_[f[lo], fg, fh[n:]], np.r_[I[lo], Ig, Ih[n:]],
            np.r_[np.ones(lo.sum()), np.full(fg.size, float(size)), np.ones(fh.size - n)])


def _log_psd(theta: np.ndarray, f: np.ndarray, fs: float) -> np.ndarray:
    s_w, s_c, f_c = np.exp(theta)
    b = math.exp(-2 * math.pi * f_c / fs)
    z = np.exp(-2j * math.pi * f / fs)
    S = 2.0 * s_w**2 / fs + 2.0 * s_c**2 * (1 - b * b) / fs / np.abs(1 - b * z) ** 2
    return np.log(S)


def fit_noise(records: Sequence[NoiseRecord], fs_hz: float, *, white_guess_m: float | None = None) -> NoiseFit:
    """Whittle fit of white + first-order noise to all records (see the module docstring).

    Records are used in the order of their labels (sorted), so the fit does not depend on the order
    in which logs were given.
    """
    recs = sorted((r for r in records if r.f_hz.size), key=lambda r: r.label)
    if not recs:
        raise ReplayDataError("no noise records: expected a reference run with the robot standing still or an "
                              "open-loop identification run with a periodic excitation")
    fs_, Is_, ms_ = [], [], []
    for r in recs:
        for j in range(r.I.shape[1]):
            fj, Ij, mj = _grouped(r.f_hz, r.I[:, j])
            fs_.append(fj), Is_.append(Ij), ms_.append(mj)
    f, I, m = np.concatenate(fs_), np.concatenate(Is_), np.concatenate(ms_)
    hi = f > 0.3 * fs_hz
    s_w0 = white_guess_m or math.sqrt(max(float(np.median(I[hi])) if hi.any() else float(np.median(I)), 1e-30) * fs_hz / 2)
    lo = f < 20.0
    excess = max(float(np.mean(I[lo])) - 2 * s_w0**2 / fs_hz, 0.0) if lo.any() else 0.0
    s_c0 = max(math.sqrt(excess * 2 * math.pi * 5.0 / 2), 0.1 * s_w0)

    def nll(theta: np.ndarray) -> float:
        ls = _log_psd(theta, f, fs_hz)
        return float(np.sum(m * (ls + I * np.exp(-ls))))

    best = None
    scale = float(m.sum())  # per-bin NLL: well scaled for the quasi-Newton steps
    for fc0 in (1.0, 3.0, 10.0, 30.0):  # a few starts: the corner's likelihood is not convex
        res = scipy.optimize.minimize(lambda th: nll(th) / scale, np.log([s_w0, s_c0, fc0]), method="L-BFGS-B",
                                      options={"ftol": 1e-14, "gtol": 1e-10, "maxiter": 500})
        if best is None or res.fun < best.fun:
            best = res
    theta = best.x
    # Fisher information of the Whittle likelihood, derivatives of log S by central differences
    h = 1e-5
    J = np.empty((f.size, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        J[:, i] = (_log_psd(theta + e, f, fs_hz) - _log_psd(theta - e, f, fs_hz)) / (2 * h)
    F = (J * m[:, None]).T @ J
    try:
        cov = np.linalg.inv(F)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.nan)
    vals = np.exp(theta)
    sd = vals * np.sqrt(np.clip(np.diag(cov), 0, None))  # delta method: sd(v) = v sd(log v)
    return NoiseFit(float(vals[0]), float(vals[1]), float(vals[2]), float(sd[0]), float(sd[1]), float(sd[2]), cov,
                    int(m.sum()), float(sum(r.seconds for r in recs)), tuple(r.label for r in recs))
