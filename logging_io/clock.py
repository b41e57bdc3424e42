"""Offset and drift of a source clock (the target's, the robot controller's) against the host's.

Every datagram or RTDE state carries the source's time stamp ``s`` and is received at host time
``h``. With a clock offset ``o``, a drift ``r`` and a transport latency ``l >= 0``,
``h = s + o + r (s - s_0) + l``. The latency is never negative and is near its minimum for
some datagrams in every second, so the lower envelope of ``h - s`` over time is the clock line:
per window the smallest ``h - s`` is taken, and a least-squares line through those minima gives
``o`` (at ``s_0``) and ``r``. The spread of the minima about the line is reported with them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["ClockFit", "fit_clock"]


@dataclass(frozen=True)
class ClockFit:
    """``host_ns = source_ns + offset_ns + drift * (source_ns - source0_ns)`` (+ latency >= 0)."""

    source0_ns: int
    offset_ns: float
    drift: float  # dimensionless; 1e-6 = 1 ppm
    residual_ns: float  # rms of the window minima about the line
    windows: int
    min_latency_ns: float  # smallest h - s - line: 0 by construction of the envelope's fit, up to noise

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready dict (``drift_ppm`` added)."""
        return {**asdict(self), "drift_ppm": self.drift * 1e6}

    def to_host_ns(self, source_ns: np.ndarray) -> np.ndarray:
        """Source stamps on the host clock (the latency not included)."""
        s = np.asarray(source_ns, dtype=np.int64)
        return s + np.rint(self.offset_ns + self.drift * (s - self.source0_ns)).astype(np.int64)


def fit_clock(source_ns: np.ndarray, host_ns: np.ndarray, window_s: float = 1.0) -> ClockFit | None:
    """Fit offset and drift from pairs (source stamp, host receive time) [ns]; ``None`` with < 2 pairs.

    With fewer than 3 windows the drift is not estimated (0) and the offset is the smallest ``h - s``.
    """
    s = np.asarray(source_ns, dtype=np.int64)
    h = np.asarray(host_ns, dtype=np.int64)
    if s.size < 2:
        return None
    s0 = int(s.min())
    rel = (s - s0).astype(np.float64)
    d = (h - s).astype(np.float64)  # h - s = o + r (s - s0) + l
    win = np.floor(rel / (window_s * 1e9)).astype(np.int64)
    order = np.lexsort((d, win))
    first = np.r_[True, win[order][1:] != win[order][:-1]]
    pick = order[first]  # per window the pair with the smallest h - s
    x, y = rel[pick], d[pick]
    if pick.size < 3:
        offset, drift = float(d.min()), 0.0
    else:
        drift, offset = np.polyfit(x, y, 1)  # y = r x + o
    resid = y - (offset + drift * x)
    lat = d - (offset + drift * rel)
    return ClockFit(s0, float(offset), float(drift), float(np.sqrt(np.mean(resid**2))), int(pick.size),
                    float(lat.min()))
