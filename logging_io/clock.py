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

__all__ = ["ClockFit", "fit_clock", "ClockEnvelope"]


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


def fit_clock(source_ns: np.ndarray, host_ns: np.ndarray, window_s: float = 1.0,
              source0_ns: int | None = None) -> ClockFit | None:
    """Fit offset and drift from pairs (source stamp, host receive time) [ns]; ``None`` with < 2 pairs.

    Windows of ``window_s`` count from ``source0_ns`` (default: the smallest stamp). With fewer
    than 3 windows the drift is not estimated (0) and the offset is the smallest ``h - s``.
    """
    s = np.asarray(source_ns, dtype=np.int64)
    h = np.asarray(host_ns, dtype=np.int64)
    if s.size < 2:
        return None
    s0 = int(s.min()) if source0_ns is None else int(source0_ns)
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


class ClockEnvelope:
    """The pairs :func:`fit_clock` uses, kept as they come: per window the pair with the smallest
    ``h - s`` (memory grows with the windows, not with the datagrams)."""

    def __init__(self, window_s: float = 1.0) -> None:
        self.window_s = window_s
        self._window_ns = int(window_s * 1e9)
        self.source0_ns: int | None = None
        self._best: dict[int, tuple[int, int, int]] = {}
        self.pairs = 0

    def add(self, source_ns: int, host_ns: int) -> None:
        """One pair (source stamp, host receive time) [ns]."""
        if self.source0_ns is None:
            self.source0_ns = source_ns
        w = (source_ns - self.source0_ns) // self._window_ns
        d = host_ns - source_ns
        if w not in self._best or d < self._best[w][0]:
            self._best[w] = (d, source_ns, host_ns)
        self.pairs += 1

    def fit(self) -> ClockFit | None:
        """:func:`fit_clock` on the kept pairs (the same fit as on all pairs, windows from the first stamp)."""
        if len(self._best) < 1 or self.pairs < 2:
            return None
        arr = np.array([(sv, hv) for _d, sv, hv in self._best.values()], dtype=np.int64)
        if arr.shape[0] < 2:  # one window: the offset is its smallest h - s, no drift
            d, sv, _hv = next(iter(self._best.values()))
            return ClockFit(int(sv), float(d), 0.0, 0.0, 1, 0.0)
        return fit_clock(arr[:, 0], arr[:, 1], self.window_s, source0_ns=self.source0_ns)
