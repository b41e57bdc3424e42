"""Disturbances and noise: broadband gear torque, the push on the elbow, sensor noise.

All randomness comes in as a :class:`numpy.random.Generator`.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from datasets.errors import DatasetError

__all__ = ["gear_noise", "push_force", "sensor_noise", "GEAR_BAND_HZ"]

#: band of the gear-grinding torque noise [Hz]
GEAR_BAND_HZ = (5.0, 300.0)


def gear_noise(rng: np.random.Generator, n: int, fs_hz: float, rms_nm: float, n_joints: int = 3) -> np.ndarray:
    """Broadband gear torque noise, shape (n, n_joints) [N m].

    White Gaussian noise through a 2nd-order Butterworth band-pass (:data:`GEAR_BAND_HZ`),
    scaled so that each joint's noise has the RMS ``rms_nm`` (as its expectation).
    """
    if n < 0 or rms_nm < 0:
        raise DatasetError(f"gear noise needs n >= 0 and rms >= 0; found n={n}, rms={rms_nm}")
    sos = scipy.signal.butter(2, GEAR_BAND_HZ, btype="bandpass", fs=fs_hz, output="sos")
    w = rng.standard_normal((n, n_joints))
    y = scipy.signal.sosfilt(sos, w, axis=0)
    # RMS of the filter's output for unit white input: sqrt(sum h^2) (impulse response energy)
    imp = np.zeros(int(5 * fs_hz / GEAR_BAND_HZ[0]))
    imp[0] = 1.0
    gain = float(np.sqrt(np.sum(scipy.signal.sosfilt(sos, imp) ** 2)))
    return y * (rms_nm / gain)


def push_force(t: np.ndarray, force_n: float, t_on_s: float = 4.0, t_off_s: float = 6.0,
               ramp_s: float = 0.02) -> np.ndarray:
    """Vertical push (positive down) on the elbow between ``t_on_s`` and ``t_off_s`` [N], shape (n,).

    Raised-cosine ramps of ``ramp_s`` at both ends (a hand pressing, not a hammer blow).
    """
    t = np.asarray(t, dtype=float)

    def ramp(x: np.ndarray) -> np.ndarray:
        s = np.clip(x / ramp_s, 0.0, 1.0) if ramp_s > 0 else (x >= 0).astype(float)
        return 0.5 - 0.5 * np.cos(np.pi * s) if ramp_s > 0 else s

    return force_n * (ramp(t - t_on_s) - ramp(t - t_off_s))


def sensor_noise(rng: np.random.Generator, n: int, fs_hz: float, white_m: float, coloured_m: float,
                 corner_hz: float, n_sensors: int = 2) -> np.ndarray:
    """Sensor noise, shape (n, n_sensors) [m]: white (std ``white_m``) plus a first-order
    low-pass part (std ``coloured_m``, corner ``corner_hz``), independent per sensor.

    The coloured part is the AR(1) process ``c[k+1] = a c[k] + sqrt(1 - a^2) coloured_m w[k]``,
    ``a = exp(-2 pi corner dt)``, started in its stationary distribution.
    """
    a = float(np.exp(-2 * np.pi * corner_hz / fs_hz))
    w = rng.standard_normal((n, n_sensors))
    c0 = rng.standard_normal(n_sensors) * coloured_m
    drive = np.sqrt(1 - a * a) * coloured_m * rng.standard_normal((n, n_sensors))
    zi = (a * c0)[None, :]
    c, _ = scipy.signal.lfilter([1.0], [1.0, -a], drive, axis=0, zi=zi)
    return white_m * w + c
