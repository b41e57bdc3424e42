"""Actuator and decoupled DOF coordinates (eq. 2 of the paper and the allocation of docs/interfaces.md)."""

from __future__ import annotations

import numpy as np

from sysid.errors import SysidError

__all__ = ["sensors_to_dof", "currents_to_dof_forces", "dof_forces_to_currents"]


def _as_1d(name: str, x: np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise SysidError(f"{name} must be a 1-D time series (n_samples,); found shape {a.shape}")
    return a


def _force_constants(k_f: float | tuple[float, float] | list[float]) -> tuple[float, float]:
    k = np.broadcast_to(np.asarray(k_f, dtype=float), (2,))
    if not np.all(np.isfinite(k)) or np.any(k <= 0):
        raise SysidError(f"force constants must be positive [N/A]; found {k_f!r}")
    return float(k[0]), float(k[1])


def sensors_to_dof(x_l: np.ndarray, x_r: np.ndarray, d_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Left/right sensor readings [m] to translation ``tau`` [m] and rotation ``phi`` [rad].

    ``tau = (x_l + x_r) / 2``, ``phi = (x_l - x_r) / d``  (eq. 2, small angles).

    Parameters
    ----------
    x_l, x_r : ndarray, shape (n,)
        Sensor readings [m].
    d_m : float
        Sensor spacing [m].
    """
    if not (np.isfinite(d_m) and d_m > 0):
        raise SysidError(f"sensor spacing d_m must be a positive length [m]; found {d_m!r}")
    xl, xr = _as_1d("x_l", x_l), _as_1d("x_r", x_r)
    return 0.5 * (xl + xr), (xl - xr) / d_m


def currents_to_dof_forces(
    i_l: np.ndarray, i_r: np.ndarray, actuator_arm_m: float, force_constant_n_per_a: float | tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Actuator currents [A] to generalized forces ``u_tau`` [N] and ``u_phi`` [N m].

    ``F = k_f i``; ``u_tau = F_l + F_r``; ``u_phi = r_a (F_l - F_r)``.
    """
    kl, kr = _force_constants(force_constant_n_per_a)
    if not (np.isfinite(actuator_arm_m) and actuator_arm_m > 0):
        raise SysidError(f"actuator_arm_m must be a positive length [m]; found {actuator_arm_m!r}")
    f_l, f_r = kl * _as_1d("i_l", i_l), kr * _as_1d("i_r", i_r)
    return f_l + f_r, actuator_arm_m * (f_l - f_r)


def dof_forces_to_currents(
    u_tau: np.ndarray, u_phi: np.ndarray, actuator_arm_m: float, force_constant_n_per_a: float | tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Generalized forces to actuator currents (the allocation, inverse of :func:`currents_to_dof_forces`).

    ``F_l = u_tau/2 + u_phi/(2 r_a)``, ``F_r = u_tau/2 - u_phi/(2 r_a)``, ``i = F / k_f``.
    """
    kl, kr = _force_constants(force_constant_n_per_a)
    if not (np.isfinite(actuator_arm_m) and actuator_arm_m > 0):
        raise SysidError(f"actuator_arm_m must be a positive length [m]; found {actuator_arm_m!r}")
    ut, up = _as_1d("u_tau", u_tau), _as_1d("u_phi", u_phi)
    f_l = 0.5 * ut + up / (2.0 * actuator_arm_m)
    f_r = 0.5 * ut - up / (2.0 * actuator_arm_m)
    return f_l / kl, f_r / kr
