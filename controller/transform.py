"""Sensor transform ``Phi`` (eq. 2), its inverse, and the actuator allocation (defined in :mod:`esu.core.geometry`).

Geometry (docs/interfaces.md): sensors at ``+-d/2``, actuators at ``+-r_a`` from the platform centre.

    [tau, phi]^T = Phi [x_l, x_r]^T,   Phi = [[1/2, 1/2], [1/d, -1/d]]          (eq. 2)
    u_tau = F_l + F_r,   u_phi = r_a (F_l - F_r)                                (generalized forces)
    F_l = u_tau/2 + u_phi/(2 r_a),   F_r = u_tau/2 - u_phi/(2 r_a)              (allocation)
    i = F / k_f                                                                 (currents)
"""

from __future__ import annotations

import numpy as np

from controller.errors import ConfigError
from esu.core import geometry

__all__ = [
    "sensor_matrix",
    "sensor_matrix_inverse",
    "allocation_matrix",
    "allocation_matrix_inverse",
    "sensors_to_dof",
    "dof_to_sensors",
    "forces_from_dof",
    "dof_from_forces",
]


def sensor_matrix(d_m: float) -> np.ndarray:
    """``Phi`` of eq. 2, shape (2, 2): ``[x_l, x_r] -> [tau, phi]``."""
    return geometry.sensor_matrix(d_m, ConfigError)


def sensor_matrix_inverse(d_m: float) -> np.ndarray:
    """``Phi^-1``, shape (2, 2): ``[tau, phi] -> [x_l, x_r]`` (``x_l = tau + phi d/2``)."""
    return geometry.sensor_matrix_inverse(d_m, ConfigError)


def allocation_matrix(actuator_arm_m: float) -> np.ndarray:
    """Shape (2, 2): generalized forces ``[u_tau, u_phi]`` -> actuator forces ``[F_l, F_r]``."""
    return geometry.allocation_matrix(actuator_arm_m, ConfigError)


def allocation_matrix_inverse(actuator_arm_m: float) -> np.ndarray:
    """Shape (2, 2): ``[F_l, F_r] -> [u_tau, u_phi]``."""
    return geometry.allocation_matrix_inverse(actuator_arm_m, ConfigError)


def sensors_to_dof(x_l, x_r, d_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``(tau [m], phi [rad])`` from the sensor readings ``x_l, x_r`` [m] (any equal shapes)."""
    return geometry.sensors_to_dof(x_l, x_r, d_m, ConfigError)


def dof_to_sensors(tau, phi, d_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``(x_l, x_r)`` [m] that a pose ``(tau [m], phi [rad])`` produces (inverse of eq. 2)."""
    return geometry.dof_to_sensors(tau, phi, d_m, ConfigError)


def forces_from_dof(u_tau, u_phi, actuator_arm_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Actuator forces ``(F_l, F_r)`` [N] from ``u_tau`` [N] and ``u_phi`` [N m]."""
    return geometry.forces_from_dof(u_tau, u_phi, actuator_arm_m, ConfigError)


def dof_from_forces(f_l, f_r, actuator_arm_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalized forces ``(u_tau [N], u_phi [N m])`` from the actuator forces."""
    return geometry.dof_from_forces(f_l, f_r, actuator_arm_m, ConfigError)
