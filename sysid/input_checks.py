"""Checks of identification data before any estimate: what a record must look like, said in the error.

Each check raises :class:`sysid.SysidError` (an ``EsuError`` and a ``ValueError``) naming what was
expected, what was found and what to do. They run on the arrays handed over, so the library, the
array API (:func:`sysid.identify`) and ``esu identify`` refuse the same data with the same words.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.errors import SysidError

__all__ = ["check_series", "check_not_clipped", "check_band_excited", "check_not_swapped", "MIN_BAND_CYCLES",
           "CLIP_MIN_FRACTION", "CLIP_PILE_UP", "BAND_POWER_MIN", "SWAPPED_SLOPE"]

#: Cycles of the band's lowest frequency the record must span at least.
MIN_BAND_CYCLES = 10
#: A channel counts as clipped when at least this fraction of its samples sits at its minimum or maximum ...
CLIP_MIN_FRACTION = 0.005
#: ... and that extreme level holds this many times more samples than the next level inside (a smooth,
#: even coarsely quantized, peak has about 2.4x at most: the dwell time near a sine's crest).
CLIP_PILE_UP = 5.0
#: Mean input power per line in the band relative to the mean over all lines (1 for white noise, > 1
#: for an excitation designed for the band) below which the band counts as not excited.
BAND_POWER_MIN = 1e-3
#: Log-log slope of |H| over the upper half of the band above which input and output look swapped
#: (force -> displacement falls as f^-2 above its modes; swapped, it rises as f^+2).
SWAPPED_SLOPE = 1.5


def check_series(name: str, x, *, what: str) -> np.ndarray:
    """A finite, varying, 1-D float series, or an error saying what is wrong with ``x``.

    Parameters
    ----------
    name : str
        How the error names the channel (``"u"``, ``"y"``, a column name).
    x : array-like, shape (n,)
    what : str
        What the channel should be (``"the input"``), for the message.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.ndim != 1:
        raise SysidError(f"{name} ({what}) must be one time series, shape (n_samples,); found shape {a.shape}. "
                         "Pass one column (time first)")
    bad = ~np.isfinite(a)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise SysidError(f"{name} ({what}) contains {int(bad.sum())} NaN/inf samples of {a.size} (first at sample "
                         f"{first}): expected finite samples. Cut the record to a gap-free part or fill the gaps "
                         "before identification")
    if a.size and np.ptp(a) == 0:
        raise SysidError(f"{name} ({what}) is constant ({a[0]:.6g} in all {a.size} samples): expected a varying "
                         "signal. Check the channel (wrong column, sensor or actuator off, excitation not applied)")
    return a


def check_not_clipped(name: str, x: np.ndarray, *, what: str) -> None:
    """Refuse a channel that piles up at its extremes (saturated actuator, sensor at its range, hard stop).

    Samples at the level in a leading or trailing run (a record starting or ending at rest) do not
    count, and signals with fewer than 16 distinct values (a step, PRBS, a square wave) are not tested.
    """
    n = x.size
    if np.unique(x[: min(n, 100_000)]).size < 16:
        return
    for side, level in (("maximum", float(np.max(x))), ("minimum", float(np.min(x)))):
        m = x == level
        inside = np.flatnonzero(~m)
        at = int(np.count_nonzero(m[inside[0] : inside[-1] + 1])) if inside.size else 0
        if at < max(10, CLIP_MIN_FRACTION * n):
            continue
        inner = x[~m]
        nxt = float(np.max(inner)) if side == "maximum" else float(np.min(inner))
        at_next = int(np.count_nonzero(x == nxt))
        if at > CLIP_PILE_UP * max(at_next, 1):
            raise SysidError(
                f"{name} ({what}) looks clipped: {100 * at / n:.1f} % of its samples sit exactly at its {side} "
                f"{level:.6g} ({at_next} at the next level {nxt:.6g}): expected an unsaturated signal. Lower the "
                "excitation amplitude, or cut the record to the part without saturation"
            )


def check_band_excited(u: np.ndarray, fs_hz: float, band_hz: tuple[float, float]) -> None:
    """Refuse a record too short for the band, or an input without power in it."""
    lo, hi = map(float, band_hz)
    n = u.size
    need = int(math.ceil(MIN_BAND_CYCLES * fs_hz / lo))
    if n < need:
        raise SysidError(
            f"the record is too short: {n} samples ({n / fs_hz:.3g} s at {fs_hz:g} Hz); expected at least "
            f"{MIN_BAND_CYCLES} cycles of the band's lowest frequency {lo:g} Hz ({need / fs_hz:.3g} s). Record longer, "
            "or raise the low edge of the band"
        )
    P = np.abs(np.fft.rfft(u - u.mean())[1:]) ** 2
    f = np.arange(1, P.size + 1) * fs_hz / n
    inb = (f >= lo) & (f <= hi)
    ref = float(np.mean(P)) if P.size else 0.0
    if not inb.any():
        return
    ratio = float(np.mean(P[inb])) / ref if ref > 0 else math.inf
    if ratio < BAND_POWER_MIN:
        peak = float(f[int(np.argmax(P))])
        raise SysidError(
            f"no excitation in the band {lo:g}-{hi:g} Hz: the input's power per line there is {ratio:.2g} of its "
            f"mean over all frequencies (its power peaks at {peak:.3g} Hz); expected an excitation covering the "
            "band. Excite the band, or set the band to where the input has power"
        )


def check_not_swapped(f_hz: np.ndarray, H: np.ndarray) -> None:
    """Refuse an FRF that rises like ``f^2`` over the upper half of the band (input and output swapped)."""
    if f_hz.size < 8:
        return
    top = f_hz >= np.sqrt(f_hz.min() * f_hz.max())
    mag = np.abs(H[top])
    ok = mag > 0
    if ok.sum() < 4:
        return
    slope = float(np.polyfit(np.log(f_hz[top][ok]), np.log(mag[ok]), 1)[0])
    if slope > SWAPPED_SLOPE:
        raise SysidError(
            f"|H| rises as f^{slope:.1f} over {f_hz[top].min():.3g}-{f_hz.max():.3g} Hz: expected a response that "
            "falls or stays flat above the modes, as actuator -> displacement, velocity or acceleration does (what "
            "the model family describes). The input and output look swapped: pass the actuator signal as the input "
            "and the sensor as the output (to relate two sensors, e.g. angle and acceleration, identify each from "
            "the actuator)"
        )
