"""SI units and the few conversions the toolkit makes at its boundaries.

Inside the toolkit everything is SI (m, s, N, A, rad, kg); angular frequencies ``omega`` are in
rad/s and a value in Hz carries ``_hz`` in its name. Time is integer ns at the MCAP boundary and
float seconds inside; micrometres appear only where a person reads them (reports, CLI).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["NS_PER_S", "UM_PER_M", "INT64_MAX", "hz_to_rad_s", "rad_s_to_hz", "s_to_ns", "ns_to_s", "m_to_um"]

#: nanoseconds per second
NS_PER_S = 1_000_000_000
#: micrometres per metre
UM_PER_M = 1e6
#: the largest MCAP / numpy int64 time stamp [ns]
INT64_MAX = 2**63 - 1


def hz_to_rad_s(f_hz):
    """Angular frequency ``omega = 2 pi f`` [rad/s] of ``f_hz`` [Hz] (scalar or array)."""
    return 2.0 * math.pi * (np.asarray(f_hz, dtype=float) if not np.isscalar(f_hz) else float(f_hz))


def rad_s_to_hz(omega):
    """Frequency ``f = omega / (2 pi)`` [Hz] of ``omega`` [rad/s] (scalar or array)."""
    return (np.asarray(omega, dtype=float) if not np.isscalar(omega) else float(omega)) / (2.0 * math.pi)


def s_to_ns(t_s: float) -> int:
    """Seconds to integer nanoseconds (rounded)."""
    return int(round(float(t_s) * NS_PER_S))


def ns_to_s(t_ns: int) -> float:
    """Integer nanoseconds to float seconds."""
    return int(t_ns) / NS_PER_S


def m_to_um(x_m):
    """Metres to micrometres (for reports and the CLI only)."""
    return (np.asarray(x_m, dtype=float) if not np.isscalar(x_m) else float(x_m)) * UM_PER_M
