"""Per-DOF controller in state space, continuous and discrete (never via TF polynomials).

Per DOF the controller has inputs ``w = [r, y]`` (setpoint, measured DOF) and output ``u``
(generalized force). States ``x = [x_i, x_1, x_2]``:

    x_i' = ki (r - y)                                   integrator, kept in force units [N or N m]
    x_1' = omega_c x_2                                  PPF section, x_1 = eta (filter output),
    x_2' = (g/omega_c) y - omega_c x_1 - 2 zeta_c omega_c x_2        x_2 = eta'/omega_c
    u    = x_i + kp (r - y) + x_1                       PI on the error + PPF fed back positively

so that ``eta (s^2 + 2 zeta_c omega_c s + omega_c^2) = g y`` (eq. 3). Discrete at ``fs_hz``:
the integrator is the exact zero-order-hold integrator ``x_i[k+1] = x_i[k] + T ki e[k]``;
the PPF section is Tustin prewarped at ``omega_c`` (``s = omega_c/tan(omega_c T/2) (z-1)/(z+1)``)
or ZOH. Index 0 of the state is always the integrator (anti-windup freezes that row).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from controller.config import ControllerConfig, DofControllerParams
from controller.errors import ConfigError
from esu.core.plant import StateSpaceArrays

__all__ = ["INTEGRATOR_STATE", "ppf_state_space", "dof_controller_ss", "discretize_dof", "tustin_prewarp_dt", "bilinear"]

#: index of the integrator in the per-DOF controller state
INTEGRATOR_STATE = 0


def ppf_state_space(p: DofControllerParams) -> StateSpaceArrays:
    """Continuous PPF filter ``y -> eta`` as a scaled second-order section (2 states)."""
    w, z = p.omega_c, p.zeta_c
    A = np.array([[0.0, w], [-w, -2.0 * z * w]])
    B = np.array([[0.0], [p.g / w]])
    C = np.array([[1.0, 0.0]])
    D = np.zeros((1, 1))
    return StateSpaceArrays(A, B, C, D, None)


def dof_controller_ss(p: DofControllerParams) -> StateSpaceArrays:
    """Continuous per-DOF controller, inputs ``[r, y]``, output ``u``, states ``[x_i, x_1, x_2]``."""
    ppf = ppf_state_space(p)
    A = np.zeros((3, 3))
    A[1:, 1:] = ppf.A
    B = np.zeros((3, 2))
    B[0] = [p.ki, -p.ki]  # x_i' = ki (r - y)
    B[1:, 1:] = ppf.B
    C = np.array([[1.0, 1.0, 0.0]])
    D = np.array([[p.kp, -p.kp]])  # u = x_i + kp (r - y) + eta
    return StateSpaceArrays(A, B, C, D, None)


def tustin_prewarp_dt(omega: float, dt: float) -> float:
    """Sample time ``T_w = 2 tan(omega T / 2) / omega`` that makes the bilinear map exact at ``omega``."""
    if not 0 < omega * dt < math.pi:
        raise ConfigError(f"prewarp frequency {omega} rad/s must lie in (0, pi/T) = (0, {math.pi / dt:.1f})")
    return 2.0 * math.tan(omega * dt / 2.0) / omega


def bilinear(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, dt: float):
    """Bilinear (Tustin) map of a continuous state-space model with sample time ``dt``: ``(Ad, Bd, Cd, Dd)``.

    The same operations as ``scipy.signal.cont2discrete(..., method="bilinear")`` (its generalized
    bilinear transform with ``alpha = 1/2``), so the result is identical to the last bit (tested),
    without importing ``scipy.signal`` (about 1.3 s of CPU at start-up).
    """
    alpha = 0.5
    n = A.shape[0]
    ima = np.eye(n) - alpha * dt * A
    ad = scipy.linalg.solve(ima, np.eye(n) + (1.0 - alpha) * dt * A)
    bd = scipy.linalg.solve(ima, dt * B)
    cd = scipy.linalg.solve(ima.transpose(), C.transpose()).transpose()
    dd = D + alpha * np.dot(C, bd)
    return ad, bd, cd, dd


def discretize_dof(p: DofControllerParams, fs_hz: float, method: str = "tustin") -> StateSpaceArrays:
    """Discrete per-DOF controller at ``fs_hz``.

    Parameters
    ----------
    p : DofControllerParams
    fs_hz : float
        Sample rate [Hz].
    method : {"tustin", "zoh"}
        PPF discretization (Tustin prewarped at ``omega_c``, or zero-order hold).

    Returns
    -------
    StateSpaceArrays
        ``x[k+1] = A x[k] + B [r, y]``, ``u = C x + D [r, y]``; shapes (3,3), (3,2), (1,3), (1,2).
    """
    dt = 1.0 / float(fs_hz)
    ppf = ppf_state_space(p)
    if method == "tustin":
        # bilinear with the prewarped sample time: H_d(z) = H(2/T_w (z-1)/(z+1)), exact at omega_c
        Ap, Bp, Cp, Dp = bilinear(ppf.A, ppf.B, ppf.C, ppf.D, tustin_prewarp_dt(p.omega_c, dt))
    elif method == "zoh":
        import scipy.signal

        Ap, Bp, Cp, Dp, _ = scipy.signal.cont2discrete(tuple(ppf), dt, method="zoh")
    else:
        raise ConfigError(f"discretization must be 'tustin' or 'zoh'; found {method!r}")
    A = np.zeros((3, 3))
    A[0, 0] = 1.0
    A[1:, 1:] = Ap
    B = np.zeros((3, 2))
    B[0] = [dt * p.ki, -dt * p.ki]  # x_i[k+1] = x_i[k] + T ki (r - y)   (exact ZOH integrator)
    B[1:, 1:] = Bp
    C = np.zeros((1, 3))
    C[0, 0] = 1.0
    C[0, 1:] = Cp[0]
    D = np.array([[p.kp, -p.kp + Dp[0, 0]]])
    return StateSpaceArrays(A, B, C, D, dt)


def config_dof_discrete(config: ControllerConfig, dof: str) -> StateSpaceArrays:
    """:func:`discretize_dof` with the rate and method of ``config``."""
    return discretize_dof(config.dof(dof), config.fs_hz, config.discretization)
