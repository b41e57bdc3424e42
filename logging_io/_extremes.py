"""Compiled single-pass reductions for the checks (imported on first use, like the scatter kernel).

``np.min`` and ``np.max`` are two passes over a column, and the step checks first build
``np.diff`` (a full-size temporary); these kernels read each column once and allocate nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ABS_MASK", "INF_BITS", "abs_max_bits", "step_extremes"]

#: IEEE 754 binary64: clearing the sign bit gives |x|; as unsigned integers these bit patterns
#: sort like |x|, with inf (INF_BITS) above every finite value and NaNs above inf.
ABS_MASK = np.uint64(0x7FFF_FFFF_FFFF_FFFF)
INF_BITS = 0x7FF0_0000_0000_0000


@njit(cache=True, nogil=True, boundscheck=False)
def abs_max_bits(u):  # pragma: no cover - compiled
    """``max(bits & ABS_MASK)`` over the float64 bit patterns ``u`` (uint64 view): the bits of
    ``max |x|`` when every value is finite, ``>= INF_BITS`` when any is inf or NaN."""
    m = np.uint64(0)
    for i in range(u.shape[0]):
        m = max(m, u[i] & np.uint64(0x7FFF_FFFF_FFFF_FFFF))
    return m


@njit(cache=True, nogil=True, boundscheck=False)
def step_extremes(u):  # pragma: no cover - compiled
    """``(min, max)`` of the steps ``d[i] = u[i + 1] - u[i]`` of a uint64 array of length >= 2, taken
    modulo 2**64 and read as int64 (``np.diff(u).view(np.int64)``, also ``np.diff`` of the int64 view)."""
    lo = np.int64(2**63 - 1)
    hi = -np.int64(2**63 - 1) - 1
    for i in range(1, u.shape[0]):
        d = np.int64(u[i] - u[i - 1])
        lo = min(lo, d)
        hi = max(hi, d)
    return lo, hi
