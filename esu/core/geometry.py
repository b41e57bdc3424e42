"""The unit's geometry: sensor transform (eq. 2), its inverse, actuator allocation and force constants.

Sensors at ``+-d/2``, actuators at ``+-r_a`` from the platform centre (``docs/interfaces.md``):

    tau = (x_l + x_r) / 2,   phi = (x_l - x_r) / d                (eq. 2, small angles)
    x_l = tau + phi d / 2,   x_r = tau - phi d / 2                (its inverse)
    u_tau = F_l + F_r,       u_phi = r_a (F_l - F_r)              (generalized forces)
    F_l = u_tau/2 + u_phi/(2 r_a),  F_r = u_tau/2 - u_phi/(2 r_a) (allocation)
    F = k_f i                                                     (currents)

Defined once here; ``sysid.coordinates`` and ``controller.transform`` call these with their own
error class. The array functions take any equal shapes and compute element-wise (the matrices
are for the compiled loops and the C export).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from esu.core.errors import EsuValueError

__all__ = [
    "sensor_matrix",
    "sensor_matrix_inverse",
    "allocation_matrix",
    "allocation_matrix_inverse",
    "force_constants",
    "sensors_to_dof",
    "dof_to_sensors",
    "forces_from_dof",
    "dof_from_forces",
    "currents_to_dof_forces",
    "dof_forces_to_currents",
]

Err = type[Exception]


def _length(name: str, v: Any, error: Err) -> float:
    if not (isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
        raise error(f"{name} must be a finite positive length [m]; found {v!r}")
    return float(v)


def _pair(a: Any, b: Any, names: tuple[str, str], error: Err) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise error(f"{names[0]} and {names[1]} need the same shape; found {x.shape} and {y.shape}")
    return x, y


def force_constants(k_f: Any, error: Err = EsuValueError) -> tuple[float, float]:
    """``(k_l, k_r)`` [N/A] from one number (both actuators) or two; each finite and > 0."""
    try:
        k = np.broadcast_to(np.asarray(k_f, dtype=float), (2,))
    except (TypeError, ValueError):
        raise error(f"force constants must be one or two positive numbers [N/A]; found {k_f!r}") from None
    if not np.all(np.isfinite(k)) or np.any(k <= 0):
        raise error(f"force constants must be positive [N/A]; found {k_f!r}")
    return float(k[0]), float(k[1])


def sensor_matrix(d_m: float, error: Err = EsuValueError) -> np.ndarray:
    """``Phi`` of eq. 2, shape (2, 2): ``[x_l, x_r] -> [tau, phi]``."""
    d = _length("sensor spacing d_m", d_m, error)
    return np.array([[0.5, 0.5], [1.0 / d, -1.0 / d]])


def sensor_matrix_inverse(d_m: float, error: Err = EsuValueError) -> np.ndarray:
    """``Phi^-1``, shape (2, 2): ``[tau, phi] -> [x_l, x_r]``."""
    d = _length("sensor spacing d_m", d_m, error)
    return np.array([[1.0, d / 2.0], [1.0, -d / 2.0]])


def allocation_matrix(actuator_arm_m: float, error: Err = EsuValueError) -> np.ndarray:
    """Shape (2, 2): generalized forces ``[u_tau, u_phi]`` -> actuator forces ``[F_l, F_r]``."""
    r = _length("actuator_arm_m", actuator_arm_m, error)
    return np.array([[0.5, 0.5 / r], [0.5, -0.5 / r]])


def allocation_matrix_inverse(actuator_arm_m: float, error: Err = EsuValueError) -> np.ndarray:
    """Shape (2, 2): ``[F_l, F_r] -> [u_tau, u_phi]``."""
    r = _length("actuator_arm_m", actuator_arm_m, error)
    return np.array([[1.0, 1.0], [r, -r]])


def sensors_to_dof(x_l: Any, x_r: Any, d_m: float, error: Err = EsuValueError) -> tuple[np.ndarray, np.ndarray]:
    """``(tau [m], phi [rad])`` from the sensor readings ``x_l, x_r`` [m] (eq. 2; equal shapes)."""
    d = _length("sensor spacing d_m", d_m, error)
    xl, xr = _pair(x_l, x_r, ("x_l", "x_r"), error)
    return 0.5 * (xl + xr), (xl - xr) / d


def dof_to_sensors(tau: Any, phi: Any, d_m: float, error: Err = EsuValueError) -> tuple[np.ndarray, np.ndarray]:
    """``(x_l, x_r)`` [m] of a pose ``(tau [m], phi [rad])`` (inverse of eq. 2)."""
    d = _length("sensor spacing d_m", d_m, error)
    t, p = _pair(tau, phi, ("tau", "phi"), error)
    return t + 0.5 * d * p, t - 0.5 * d * p


def forces_from_dof(u_tau: Any, u_phi: Any, actuator_arm_m: float, error: Err = EsuValueError
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Actuator forces ``(F_l, F_r)`` [N] from ``u_tau`` [N] and ``u_phi`` [N m] (the allocation)."""
    r = _length("actuator_arm_m", actuator_arm_m, error)
    ut, up = _pair(u_tau, u_phi, ("u_tau", "u_phi"), error)
    return 0.5 * ut + up / (2.0 * r), 0.5 * ut - up / (2.0 * r)


def dof_from_forces(f_l: Any, f_r: Any, actuator_arm_m: float, error: Err = EsuValueError
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Generalized forces ``(u_tau [N], u_phi [N m])`` from the actuator forces ``F_l, F_r`` [N]."""
    r = _length("actuator_arm_m", actuator_arm_m, error)
    fl, fr = _pair(f_l, f_r, ("F_l", "F_r"), error)
    return fl + fr, r * (fl - fr)


def currents_to_dof_forces(i_l: Any, i_r: Any, actuator_arm_m: float, force_constant_n_per_a: Any,
                           error: Err = EsuValueError) -> tuple[np.ndarray, np.ndarray]:
    """``(u_tau [N], u_phi [N m])`` from the actuator currents [A]: ``F = k_f i``, then :func:`dof_from_forces`."""
    kl, kr = force_constants(force_constant_n_per_a, error)
    il, ir = _pair(i_l, i_r, ("i_l", "i_r"), error)
    return dof_from_forces(kl * il, kr * ir, actuator_arm_m, error)


def dof_forces_to_currents(u_tau: Any, u_phi: Any, actuator_arm_m: float, force_constant_n_per_a: Any,
                           error: Err = EsuValueError) -> tuple[np.ndarray, np.ndarray]:
    """Actuator currents ``(i_l, i_r)`` [A] from the generalized forces (inverse of :func:`currents_to_dof_forces`)."""
    kl, kr = force_constants(force_constant_n_per_a, error)
    f_l, f_r = forces_from_dof(u_tau, u_phi, actuator_arm_m, error)
    return f_l / kl, f_r / kr
