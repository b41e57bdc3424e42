"""The known controller as seen by closed-loop identification: measured DOF -> force, delay included.

Imports the ``controller`` package lazily (only when closed-loop identification with a known
controller is asked for), so ``sysid`` keeps no import-time dependency on it.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np

from sysid.errors import SysidError
from sysid.model import StateSpaceArrays

__all__ = ["feedback_ss", "ss_frf", "controller_feedback", "controller_frf"]


def feedback_ss(ss: StateSpaceArrays, delay_samples: int) -> StateSpaceArrays:
    """Prefix a SISO discrete system with a ``delay_samples`` input shift register ``y[k - d]``.

    States: ``[q_1 .. q_d, x]`` with ``q_1[k+1] = y[k]``, ``q_i[k+1] = q_{i-1}[k]``, the system
    driven by ``q_d``.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in ss)
    d = int(delay_samples)
    if d <= 0:
        return StateSpaceArrays(A, B, C, D, ss.dt)
    n = A.shape[0]
    A2 = np.zeros((d + n, d + n))
    for i in range(1, d):
        A2[i, i - 1] = 1.0
    A2[d:, d:] = A
    A2[d:, d - 1] = B[:, 0]
    B2 = np.zeros((d + n, 1))
    B2[0, 0] = 1.0
    C2 = np.zeros((1, d + n))
    C2[0, d:] = C[0]
    C2[0, d - 1] = D[0, 0]
    return StateSpaceArrays(A2, B2, C2, np.zeros((1, 1)), ss.dt)


def ss_frf(ss: StateSpaceArrays, f_hz: np.ndarray) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` at ``z = exp(j 2 pi f T)`` of a SISO discrete system (``ss.dt`` = T)."""
    if ss.dt is None:
        raise SysidError("ss_frf needs a discrete system (dt set)")
    z = np.exp(2j * math.pi * np.asarray(f_hz, dtype=float) * ss.dt)
    A, B, C, D = ss
    n = A.shape[0]
    # diagonalise once: (zI - A)^-1 = V (zI - L)^-1 V^-1
    lam, V = np.linalg.eig(A)
    cb = (C @ V)[0] * np.linalg.solve(V, B)[:, 0]
    return (cb[None, :] / (z[:, None] - lam[None, :])).sum(axis=1) + D[0, 0] if n else np.full(z.shape, D[0, 0],
                                                                                            dtype=complex)


def _config(config: Any):
    import controller  # lazy: only closed-loop identification with a known controller needs it

    if isinstance(config, Mapping):
        return controller.ControllerConfig.from_dict(config)
    return config


def controller_feedback(config: Any, dof: str) -> StateSpaceArrays:
    """Discrete feedback ``y -> u`` of one DOF of a ``controller.ControllerConfig`` (or its dict), delay included.

    The stabilizer computes ``u = C_pi (r - y) + C_ppf y``; with ``r = 0`` the feedback is the
    ``y`` channel ``C_ppf - C_pi``, applied ``delay_samples`` later.
    """
    import controller

    cfg = _config(config)
    j = controller.DOFS.index(dof)
    m = controller.stabilizer_matrices(cfg)
    k = m.dof(j)
    y_channel = StateSpaceArrays(k.A, k.B[:, 1:2], k.C, k.D[:, 1:2], k.dt)
    return feedback_ss(y_channel, m.delay_samples)


def controller_frf(config: Any, dof: str) -> Callable[[np.ndarray], np.ndarray]:
    """``f_hz -> K(e^{j w T})`` of :func:`controller_feedback`, for ``estimator="indirect"``."""
    ss = controller_feedback(config, dof)
    return lambda f_hz: ss_frf(ss, f_hz)
