"""Exact zero-order-hold sampling of a plant with a delay that need not be a whole number of samples.

For ``x' = A x + B u(t - tau)`` with ``u`` held over each sample and
``tau = (d - 1) T + tau'``, ``0 < tau' <= T`` (Astrom & Wittenmark, Computer-Controlled Systems, 2.3):

    x[k+1] = Phi x[k] + Gamma_0 u[k-d+1] + Gamma_1 u[k-d]
    Phi = e^{A T},  Gamma_0 = int_0^{T - tau'} e^{A s} ds B,  Gamma_1 = e^{A (T - tau')} int_0^{tau'} e^{A s} ds B

and the past inputs are kept in a shift register. ``tau = 0`` is the ordinary ZOH; a whole number
of samples gives ``Gamma_0 = 0`` and a pure shift.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from controller.errors import AnalysisError
from sysid.model import StateSpaceArrays

__all__ = ["zoh_with_delay"]


def _phi_gamma(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{A h}, int_0^h e^{A s} ds B)`` from one matrix exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def zoh_with_delay(ss: StateSpaceArrays, fs_hz: float, delay_s: float) -> StateSpaceArrays:
    """Sample the SISO, strictly proper continuous ``ss`` with ZOH at ``fs_hz`` and input delay ``delay_s``.

    Returns a discrete :class:`sysid.StateSpaceArrays` whose states are the plant's followed by
    ``d = ceil(delay_s fs_hz)`` past inputs (``u[k-1] .. u[k-d]``).
    """
    if ss.dt is not None:
        raise AnalysisError("zoh_with_delay needs a continuous model (dt = None)")
    if not (math.isfinite(delay_s) and delay_s >= 0):
        raise AnalysisError(f"delay must be finite and >= 0 s; found {delay_s!r}")
    if np.any(ss.D != 0):
        raise AnalysisError("zoh_with_delay needs a strictly proper plant (D = 0)")
    T = 1.0 / fs_hz
    A, B, C = ss.A, ss.B, ss.C
    n = A.shape[0]
    Phi, Gam = _phi_gamma(A, B, T)
    if delay_s == 0.0:
        return StateSpaceArrays(Phi, Gam, C.copy(), np.zeros((1, 1)), T)
    d = max(1, math.ceil(delay_s / T - 1e-12))
    tau1 = delay_s - (d - 1) * T  # in (0, T]
    Phi_a, Gam0 = _phi_gamma(A, B, T - tau1)
    _, G1 = _phi_gamma(A, B, tau1)
    Gam1 = Phi_a @ G1
    N = n + d
    Ad = np.zeros((N, N))
    Bd = np.zeros((N, 1))
    Ad[:n, :n] = Phi
    Ad[:n, n + d - 1] = Gam1[:, 0]  # u[k-d] = q_d
    if d == 1:
        Bd[:n, 0] = Gam0[:, 0]  # u[k-d+1] = u[k]
    else:
        Ad[:n, n + d - 2] += Gam0[:, 0]  # u[k-d+1] = q_{d-1}
    Bd[n, 0] = 1.0  # q_1[k+1] = u[k]
    for i in range(1, d):
        Ad[n + i, n + i - 1] = 1.0  # q_{i+1}[k+1] = q_i[k]
    Cd = np.hstack([C, np.zeros((1, d))])
    return StateSpaceArrays(Ad, Bd, Cd, np.zeros((1, 1)), T)
