"""Excitation signals for identification: periodic multisine, logarithmic chirp, PRBS.

Each generator returns an :class:`Excitation`: the signal (unit given by ``amplitude``, normally N
or N m of the DOF force) and a JSON-ready description that goes into the log metadata
(``esu.config["excitation"]``) so identification knows exactly what was injected.
:func:`scale_to_limits` sets the amplitude from a force limit and the stroke given a rough plant guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal

from sysid.errors import SysidError
from sysid.model import DofModel

__all__ = [
    "EXCITATION_SCHEMA_VERSION",
    "Excitation",
    "multisine",
    "log_chirp",
    "prbs",
    "scale_to_limits",
    "STROKE_M",
]

EXCITATION_SCHEMA_VERSION = "1.0"
#: Mechanical stroke of the platform [m] (hard stops beyond).
STROKE_M = 2.5e-3


@dataclass(frozen=True, eq=False)
class Excitation:
    """An excitation signal and its description.

    Attributes
    ----------
    signal : ndarray, shape (n_samples,)
        The samples, in the unit of ``description["unit"]``.
    description : dict
        JSON-ready: ``kind``, ``fs_hz``, ``n_samples``, ``amplitude`` (peak), and for periodic
        signals ``period_samples``, ``n_periods`` and ``lines`` (excited FFT bins of one period).
    """

    signal: np.ndarray
    description: dict[str, Any] = field(default_factory=dict)

    def __iter__(self):
        return iter((self.signal, self.description))

    @property
    def fs_hz(self) -> float:
        """Sample rate [Hz]."""
        return float(self.description["fs_hz"])


def _check_fs(fs_hz: float) -> None:
    if not (isinstance(fs_hz, (int, float)) and math.isfinite(fs_hz) and fs_hz > 0):
        raise SysidError(f"fs_hz must be a positive sample rate [Hz]; found {fs_hz!r}")


def _describe(kind: str, fs_hz: float, x: np.ndarray, unit: str, **extra: Any) -> dict[str, Any]:
    return {
        "schema_version": EXCITATION_SCHEMA_VERSION,
        "kind": kind,
        "fs_hz": float(fs_hz),
        "n_samples": int(x.size),
        "amplitude": float(np.max(np.abs(x))) if x.size else 0.0,
        "rms": float(np.sqrt(np.mean(x**2))) if x.size else 0.0,
        "unit": unit,
        **extra,
    }


def multisine(
    fs_hz: float,
    period_s: float,
    n_periods: int,
    f_min_hz: float,
    f_max_hz: float,
    *,
    amplitude: float = 1.0,
    phase: str = "schroeder",
    line_step: int = 1,
    lines: "list[int] | np.ndarray | None" = None,
    rng: np.random.Generator | None = None,
    unit: str = "N",
) -> Excitation:
    """Periodic multisine with an integer number of periods (leakage-free FRF by period averaging).

    One period of ``N = round(period_s * fs_hz)`` samples excites the FFT bins
    ``k = k_min, k_min + line_step, ... <= k_max`` (``f_k = k fs / N``) with equal amplitude:

        x[n] = sum_k cos(2 pi k n / N + phi_k),   Schroeder: phi_k = -pi j (j - 1) / K  (j = 1..K)

    scaled to the peak ``amplitude``.

    Parameters
    ----------
    fs_hz : float
        Sample rate [Hz].
    period_s : float
        Period [s]; the line spacing is ``1 / period`` [Hz].
    n_periods : int
        Number of periods (>= 2; the first ones are usually discarded as transient).
    f_min_hz, f_max_hz : float
        Band of excited lines [Hz].
    amplitude : float
        Peak value of the signal.
    phase : {"schroeder", "random"}
        Phase law (random phases need ``rng``).
    line_step : int
        Excite every ``line_step``-th bin (>1 leaves detection lines for nonlinearity/noise).
    lines : sequence of int, optional
        Explicit FFT bins of one period to excite (overrides the band and ``line_step``; each
        must lie in ``1 .. N/2 - 1``).
    rng : numpy.random.Generator, optional
        Source of random phases.
    """
    _check_fs(fs_hz)
    N = int(round(period_s * fs_hz))
    if N < 4 or int(n_periods) < 1:
        raise SysidError(
            f"multisine needs a period of >= 4 samples and >= 1 period; found {N} samples, {n_periods} periods"
        )
    if not (0 < f_min_hz < f_max_hz <= fs_hz / 2):
        raise SysidError(
            f"multisine band must satisfy 0 < f_min_hz < f_max_hz <= fs/2 = {fs_hz / 2} Hz; "
            f"found ({f_min_hz}, {f_max_hz}) Hz"
        )
    k_min = max(1, int(math.ceil(f_min_hz * N / fs_hz - 1e-9)))
    k_max = min(N // 2 - (1 if N % 2 == 0 else 0), int(math.floor(f_max_hz * N / fs_hz + 1e-9)))
    if lines is not None:
        chosen = np.unique(np.asarray(lines, dtype=int))
        if chosen.size == 0 or chosen.min() < 1 or chosen.max() > (N - 1) // 2:
            raise SysidError(f"multisine lines must be FFT bins in 1..{(N - 1) // 2} of the {N}-sample period; "
                             f"found {lines!r}")
        lines = chosen
    else:
        lines = np.arange(k_min, k_max + 1, max(1, int(line_step)))
    if lines.size == 0:
        raise SysidError(
            f"no FFT line of a {period_s} s period falls in ({f_min_hz}, {f_max_hz}) Hz; use a longer period"
        )
    K = lines.size
    if phase == "schroeder":
        j = np.arange(1, K + 1)
        ph = -math.pi * j * (j - 1) / K
    elif phase == "random":
        if rng is None:
            raise SysidError("random-phase multisine needs rng=numpy.random.default_rng(seed)")
        ph = rng.uniform(-math.pi, math.pi, K)
    else:
        raise SysidError(f"phase must be 'schroeder' or 'random'; found {phase!r}")
    X = np.zeros(N // 2 + 1, dtype=complex)
    X[lines] = np.exp(1j * ph)
    one = np.fft.irfft(X, N)
    one *= amplitude / np.max(np.abs(one))
    x = np.tile(one, int(n_periods))
    desc = _describe(
        "multisine", fs_hz, x, unit,
        period_samples=N, n_periods=int(n_periods), lines=[int(k) for k in lines],
        f_min_hz=float(lines[0] * fs_hz / N), f_max_hz=float(lines[-1] * fs_hz / N),
        phase=phase, periodic=True,
    )
    return Excitation(x, desc)


def log_chirp(
    fs_hz: float, duration_s: float, f0_hz: float, f1_hz: float, *, amplitude: float = 1.0, n_periods: int = 1,
    unit: str = "N",
) -> Excitation:
    """Logarithmic (exponential) sine sweep from ``f0_hz`` to ``f1_hz`` over ``duration_s``.

    ``x(t) = A cos(2 pi f0 L (exp(t/L) - 1))`` with ``L = T / ln(f1/f0)`` (scipy.signal.chirp,
    logarithmic). With ``n_periods > 1`` the sweep is repeated back to back and described as
    periodic (period ``duration_s``), so the leakage-free period-averaging FRF applies; a single
    sweep is non-periodic (Welch).
    """
    _check_fs(fs_hz)
    if not (0 < f0_hz < f1_hz <= fs_hz / 2) or duration_s <= 0 or int(n_periods) < 1:
        raise SysidError(
            f"log chirp needs 0 < f0 < f1 <= fs/2, a positive duration and n_periods >= 1; found f0={f0_hz}, "
            f"f1={f1_hz}, duration={duration_s} s, n_periods={n_periods}"
        )
    N = int(round(duration_s * fs_hz))
    t = np.arange(N) / fs_hz
    one = amplitude * scipy.signal.chirp(t, f0_hz, duration_s, f1_hz, method="logarithmic", phi=-90)
    x = np.tile(one, int(n_periods))
    extra: dict[str, Any] = {"f0_hz": f0_hz, "f1_hz": f1_hz, "duration_s": duration_s, "periodic": n_periods > 1}
    if n_periods > 1:
        X = np.abs(np.fft.rfft(one))
        lines = np.flatnonzero((X > 0.01 * X.max()) & (np.arange(X.size) > 0))
        extra.update(period_samples=N, n_periods=int(n_periods), lines=[int(k) for k in lines])
    return Excitation(x, _describe("log_chirp", fs_hz, x, unit, **extra))


def prbs(
    fs_hz: float, order: int, n_periods: int, *, clock_divider: int = 1, amplitude: float = 1.0, unit: str = "N"
) -> Excitation:
    """Maximum-length pseudo-random binary sequence (periodic, ``2^order - 1`` bits per period).

    Each bit is held for ``clock_divider`` samples, so the power is flat up to about
    ``fs / (2.5 clock_divider)``; the period is ``(2^order - 1) clock_divider`` samples.
    """
    _check_fs(fs_hz)
    if not (2 <= int(order) <= 24) or int(n_periods) < 1 or int(clock_divider) < 1:
        raise SysidError(
            f"PRBS needs 2 <= order <= 24, n_periods >= 1, clock_divider >= 1; found {order}, {n_periods}, "
            f"{clock_divider}"
        )
    seq = scipy.signal.max_len_seq(int(order))[0].astype(float) * 2.0 - 1.0
    one = np.repeat(seq, int(clock_divider)) * amplitude
    x = np.tile(one, int(n_periods))
    N = one.size
    lines = [k for k in range(1, N // 2) if k * clock_divider % N != 0 and k * fs_hz / N < fs_hz / (2.5 * clock_divider)]
    return Excitation(x, _describe("prbs", fs_hz, x, unit, order=int(order), clock_divider=int(clock_divider),
                                   period_samples=N, n_periods=int(n_periods), lines=lines, periodic=True))


def scale_to_limits(
    excitation: Excitation,
    plant_guess: DofModel,
    *,
    force_limit: float,
    stroke_m: float = STROKE_M,
    stroke_fraction: float = 0.4,
) -> Excitation:
    """Rescale an excitation so its peak force and predicted peak displacement stay within limits.

    The steady-state response of the rough ``plant_guess`` is computed in the frequency domain
    (``Y = P(j w) X``, circular for periodic signals, zero-padded otherwise); the scale is
    ``min(force_limit / max|u|, stroke_fraction * stroke_m / max|y|)``.

    Parameters
    ----------
    excitation : Excitation
    plant_guess : DofModel
        A rough plant of the excited DOF (e.g. ``PlantModel.nominal().tau``).
    force_limit : float
        Largest allowed excitation force [N or N m] (leave headroom for the controller).
    stroke_m : float
        Mechanical stroke [m] (±2.5 mm); for the ``phi`` DOF pass the allowed angle [rad].
    stroke_fraction : float
        Fraction of the stroke the excitation may use (the rest is margin for disturbances).
    """
    x = np.asarray(excitation.signal, dtype=float)
    fs = excitation.fs_hz
    if force_limit <= 0 or stroke_m <= 0 or not (0 < stroke_fraction <= 1):
        raise SysidError(
            f"force_limit and stroke_m must be positive and 0 < stroke_fraction <= 1; found {force_limit}, "
            f"{stroke_m}, {stroke_fraction}"
        )
    periodic = bool(excitation.description.get("periodic"))
    n = excitation.description.get("period_samples", x.size) if periodic else 2 * x.size
    seg = x[: int(n)] if periodic else np.concatenate([x, np.zeros(x.size)])
    X = np.fft.rfft(seg)
    f = np.fft.rfftfreq(seg.size, 1.0 / fs)
    y = np.fft.irfft(X * plant_guess.frequency_response(f), seg.size)
    u_peak, y_peak = float(np.max(np.abs(x))), float(np.max(np.abs(y)))
    if u_peak == 0:
        raise SysidError("the excitation is all zeros; nothing to scale")
    scale = min(force_limit / u_peak, stroke_fraction * stroke_m / max(y_peak, 1e-300))
    x2 = x * scale
    desc = dict(excitation.description)
    desc.update(
        amplitude=float(np.max(np.abs(x2))), rms=float(np.sqrt(np.mean(x2**2))),
        force_limit=float(force_limit), stroke_m=float(stroke_m), stroke_fraction=float(stroke_fraction),
        predicted_peak_displacement=float(y_peak * scale),
        limited_by="force" if force_limit / u_peak <= stroke_fraction * stroke_m / y_peak else "stroke",
    )
    return Excitation(x2, desc)
