"""Linear time-invariant systems in state space: the one sampling module of the toolkit.

Every package samples its plants here, so ``sysid``, ``controller`` and ``replay`` see the same
discrete model: exact zero-order hold with an input delay that need not be a whole number of
samples. For ``x' = A x + B u(t - tau)`` with ``u`` held over each sample and
``tau = (d - 1) T + tau'``, ``0 < tau' <= T`` (Astrom & Wittenmark, Computer-Controlled Systems, 2.3):

    x[k+1] = Phi x[k] + Gamma_0 u[k-d+1] + Gamma_1 u[k-d]
    Phi = e^{A T},  Gamma_0 = int_0^{T - tau'} e^{A s} ds B,  Gamma_1 = e^{A (T - tau')} int_0^{tau'} e^{A s} ds B

and the past inputs are kept in a shift register. ``tau = 0`` is the ordinary ZOH; a whole number
of samples gives ``Gamma_0 = 0`` and a pure shift. Models stay in state space (transfer-function
polynomials of 5 kHz models with poles at ``|z| ~ 0.9996`` are numerically ruinous).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from esu.core.errors import LtiError
from esu.core.limits import MAX_DELAY_SAMPLES

__all__ = ["StateSpaceArrays", "phi_gamma", "zoh_with_delay", "block_diag_ss", "delay_samples_ceil"]


@dataclass(frozen=True)
class StateSpaceArrays:
    """A plain state-space model ``x' = A x + B u, y = C x + D u`` (or its discrete form).

    Shapes: ``A (n, n)``, ``B (n, m)``, ``C (p, n)``, ``D (p, m)``. ``dt`` is the sample time
    in seconds, or ``None`` for a continuous model.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None = None

    def __iter__(self):
        return iter((self.A, self.B, self.C, self.D))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StateSpaceArrays):
            return NotImplemented
        return self.dt == other.dt and all(
            np.array_equal(a, b) for a, b in zip(self, other)
        )

    __hash__ = None  # type: ignore[assignment]


def phi_gamma(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{A h}, int_0^h e^{A s} ds B)`` from one matrix exponential of ``[[A, B], [0, 0]] h``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def delay_samples_ceil(delay_s: float, fs_hz: float) -> int:
    """Shift-register length ``d = ceil(delay_s fs_hz)`` of :func:`zoh_with_delay` (0 without delay)."""
    return 0 if delay_s == 0.0 else max(1, math.ceil(delay_s / (1.0 / fs_hz) - 1e-12))


def zoh_with_delay(ss: StateSpaceArrays, fs_hz: float, delay_s: float = 0.0) -> StateSpaceArrays:
    """Sample the SISO, strictly proper continuous ``ss`` with ZOH at ``fs_hz`` and input delay ``delay_s``.

    Parameters
    ----------
    ss : StateSpaceArrays
        Continuous (``dt is None``), one input, one output, ``D = 0``.
    fs_hz : float
        Sample rate [Hz].
    delay_s : float
        Input delay [s], >= 0, any fraction of a sample.

    Returns
    -------
    StateSpaceArrays
        Discrete (``dt = 1/fs_hz``); states are the plant's followed by
        ``d = ceil(delay_s fs_hz)`` past inputs (``u[k-1] .. u[k-d]``); ``D = 0``.
    """
    if ss.dt is not None:
        raise LtiError("zoh_with_delay needs a continuous model (dt = None)")
    if not (isinstance(fs_hz, (int, float)) and math.isfinite(fs_hz) and fs_hz > 0):
        raise LtiError(f"fs_hz must be a finite sample rate > 0 [Hz]; found {fs_hz!r}")
    if not (math.isfinite(delay_s) and delay_s >= 0):
        raise LtiError(f"delay must be finite and >= 0 s; found {delay_s!r}")
    if ss.B.shape[1] != 1 or ss.C.shape[0] != 1:
        raise LtiError(f"zoh_with_delay needs a SISO model; found {ss.B.shape[1]} inputs, {ss.C.shape[0]} outputs")
    if np.any(ss.D != 0):
        raise LtiError("zoh_with_delay needs a strictly proper plant (D = 0)")
    d = delay_samples_ceil(delay_s, fs_hz)
    if d > MAX_DELAY_SAMPLES:
        raise LtiError(f"a delay of {delay_s!r} s is {d} samples at {fs_hz:g} Hz; expected at most "
                       f"{MAX_DELAY_SAMPLES} (esu.core.limits). Check the delay's unit (s)")
    T = 1.0 / fs_hz
    A, B, C = ss.A, ss.B, ss.C
    n = A.shape[0]
    Phi, Gam = phi_gamma(A, B, T)
    if d == 0:
        return StateSpaceArrays(Phi, Gam, C.copy(), np.zeros((1, 1)), T)
    tau1 = delay_s - (d - 1) * T  # in (0, T]
    Phi_a, Gam0 = phi_gamma(A, B, T - tau1)
    _, G1 = phi_gamma(A, B, tau1)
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


def block_diag_ss(a: StateSpaceArrays, b: StateSpaceArrays) -> StateSpaceArrays:
    """Two independent systems side by side (inputs, states and outputs stacked)."""
    return StateSpaceArrays(
        scipy.linalg.block_diag(a.A, b.A),
        scipy.linalg.block_diag(a.B, b.B),
        scipy.linalg.block_diag(a.C, b.C),
        scipy.linalg.block_diag(a.D, b.D),
        a.dt,
    )
