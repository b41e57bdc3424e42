"""Synthetic identification data from a known :class:`PlantModel` (closed-form truth for tests and benchmarks).

Not a substitute for the truth simulator in ``datasets`` (no robot motion, saturation or current
loop): just the linear plant, a known excitation and output noise that is white plus coloured.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from esu.core.geometry import dof_to_sensors
from esu.core.rigconfig import DEFAULT_ACTUATOR_ARM_M, DEFAULT_D_M, DEFAULT_FORCE_CONSTANT_N_PER_A
from sysid._kernels import closed_loop_simulate, ss_simulate
from sysid.coordinates import dof_forces_to_currents
from sysid.model import DofModel, PlantModel, StateSpaceArrays

__all__ = ["output_noise", "simulate_open_loop", "simulate_closed_loop", "stabilizer_frame"]


def output_noise(n: int, rng: np.random.Generator, *, white_std: float, coloured_std: float = 0.0,
                 coloured_pole: float = 0.995) -> np.ndarray:
    """White noise plus first-order coloured noise ``c[k] = a c[k-1] + e[k]`` scaled to ``coloured_std``.

    Parameters
    ----------
    n : int
        Samples.
    rng : numpy.random.Generator
    white_std, coloured_std : float
        Standard deviations of the two components (output units).
    coloured_pole : float
        Pole ``a`` of the colouring filter (0 < a < 1; closer to 1 = more low-frequency).
    """
    v = white_std * rng.standard_normal(n)
    if coloured_std > 0:
        c = scipy.signal.lfilter([1.0], [1.0, -coloured_pole], rng.standard_normal(n))
        v += coloured_std * np.sqrt(1.0 - coloured_pole**2) * c
    return v


def simulate_open_loop(model: DofModel, u: np.ndarray, fs_hz: float, rng: np.random.Generator, *,
                       white_std: float = 0.0, coloured_std: float = 0.0, coloured_pole: float = 0.995) -> np.ndarray:
    """Measured output of ``model`` (ZOH at ``fs_hz``, from rest) driven by ``u``, plus output noise.

    Returns
    -------
    ndarray, shape (n,)
    """
    ss = model.to_discrete(fs_hz)
    y = ss_simulate(ss.A, ss.B, ss.C, ss.D, np.asarray(u, dtype=float))
    return y + output_noise(y.size, rng, white_std=white_std, coloured_std=coloured_std, coloured_pole=coloured_pole)


def simulate_closed_loop(model: DofModel, controller: StateSpaceArrays, r: np.ndarray, fs_hz: float,
                         rng: np.random.Generator, *, white_std: float = 0.0, coloured_std: float = 0.0,
                         coloured_pole: float = 0.995) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop ``u = r + K y_m``, ``y_m = P u + v`` with the discrete controller ``K``.

    Returns
    -------
    u, y_m : ndarray, shape (n,)
        Total force and measured output.
    """
    v = output_noise(np.asarray(r).size, rng, white_std=white_std, coloured_std=coloured_std,
                     coloured_pole=coloured_pole)
    return closed_loop_simulate(model.to_discrete(fs_hz), controller, r, v)


def stabilizer_frame(plant: PlantModel, u_tau: np.ndarray, u_phi: np.ndarray, fs_hz: float,
                     rng: np.random.Generator, *, d_m: float = DEFAULT_D_M,
                     actuator_arm_m: float = DEFAULT_ACTUATOR_ARM_M,
                     force_constant_n_per_a: float = DEFAULT_FORCE_CONSTANT_N_PER_A, sensor_white_std: float = 1e-6,
                     sensor_coloured_std: float = 0.0, mode: int = 2):
    """An open-loop ``/esu/stabilizer``-like DataFrame from DOF excitation forces.

    Columns ``t, x_l, x_r, i_des_l, i_des_r, i_meas_l, i_meas_r, tau_d, phi_d, exc_l, exc_r, mode``
    (the excitation is the whole current). Sensor noise is independent per sensor.
    """
    import pandas as pd

    rng_noise = rng
    tau = simulate_open_loop(plant.tau, u_tau, fs_hz, rng_noise)
    phi = simulate_open_loop(plant.phi, u_phi, fs_hz, rng_noise)
    n = tau.size
    x_l, x_r = dof_to_sensors(tau, phi, d_m)  # inverse of eq. 2
    x_l = x_l + output_noise(n, rng, white_std=sensor_white_std, coloured_std=sensor_coloured_std)
    x_r = x_r + output_noise(n, rng, white_std=sensor_white_std, coloured_std=sensor_coloured_std)
    i_l, i_r = dof_forces_to_currents(u_tau, u_phi, actuator_arm_m, force_constant_n_per_a)
    return pd.DataFrame({
        "t": np.arange(n) / fs_hz, "x_l": x_l, "x_r": x_r, "i_des_l": i_l, "i_des_r": i_r,
        "i_meas_l": i_l, "i_meas_r": i_r, "tau_d": np.zeros(n), "phi_d": np.zeros(n),
        "exc_l": i_l, "exc_r": i_r, "mode": np.full(n, mode, dtype=np.uint8),
    })
