"""Actuator and decoupled DOF coordinates of 1-D time series (eq. 2 and the allocation; defined in :mod:`esu.core.geometry`)."""

from __future__ import annotations

import numpy as np

from esu.core import geometry
from sysid.errors import SysidError

__all__ = ["sensors_to_dof", "currents_to_dof_forces", "dof_forces_to_currents"]


def _as_1d(name: str, x: np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise SysidError(f"{name} must be a 1-D time series (n_samples,); found shape {a.shape}")
    return a


def sensors_to_dof(x_l: np.ndarray, x_r: np.ndarray, d_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Left/right sensor readings [m] to translation ``tau`` [m] and rotation ``phi`` [rad].

    ``tau = (x_l + x_r) / 2``, ``phi = (x_l - x_r) / d``  (eq. 2, small angles; :mod:`esu.core.geometry`).

    Parameters
    ----------
    x_l, x_r : ndarray, shape (n,)
        Sensor readings [m].
    d_m : float
        Sensor spacing [m].
    """
    return geometry.sensors_to_dof(_as_1d("x_l", x_l), _as_1d("x_r", x_r), d_m, SysidError)


def currents_to_dof_forces(
    i_l: np.ndarray, i_r: np.ndarray, actuator_arm_m: float, force_constant_n_per_a: float | tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Actuator currents [A] to generalized forces ``u_tau`` [N] and ``u_phi`` [N m].

    ``F = k_f i``; ``u_tau = F_l + F_r``; ``u_phi = r_a (F_l - F_r)``.
    """
    return geometry.currents_to_dof_forces(_as_1d("i_l", i_l), _as_1d("i_r", i_r), actuator_arm_m,
                                           force_constant_n_per_a, SysidError)


def dof_forces_to_currents(
    u_tau: np.ndarray, u_phi: np.ndarray, actuator_arm_m: float, force_constant_n_per_a: float | tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Generalized forces to actuator currents (the allocation, inverse of :func:`currents_to_dof_forces`).

    ``F_l = u_tau/2 + u_phi/(2 r_a)``, ``F_r = u_tau/2 - u_phi/(2 r_a)``, ``i = F / k_f``.
    """
    return geometry.dof_forces_to_currents(_as_1d("u_tau", u_tau), _as_1d("u_phi", u_phi), actuator_arm_m,
                                           force_constant_n_per_a, SysidError)
