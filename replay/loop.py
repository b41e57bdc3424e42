"""The closed loop the replay runs: the run's signals and the call into the compiled kernel
(:mod:`replay.kernel`) with the stabilizer's own discrete matrices
(:class:`controller.matrices.StabilizerMatrices`, the coefficients the target runs)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from replay.errors import ReplayInputError
from replay.kernel import closed_loop_kernel, linear_ss_kernel
from replay.plant import LoopPlant
from replay.sensor import NoiseDraw, SensorModel

if TYPE_CHECKING:  # pragma: no cover
    from controller.matrices import StabilizerMatrices

__all__ = ["LoopSignals", "run_closed_loop", "simulate_linear"]


@dataclass(frozen=True)
class LoopSignals:
    """Signals of one closed-loop run, time-first.

    Attributes
    ----------
    t : (N,) s
    y_true : (N, 2) true ``[tau, phi]`` [m, rad]
    y_meas : (N, 2) ``[tau, phi]`` as the controller's sensors show them (noise, quantization, delay)
    force : (N, 2) applied actuator forces ``[F_l, F_r]`` [N]
    p_thermal : (N, 2) the stabilizer's continuous-force monitor (running mean of ``F^2``) [N^2]
    saturated : (N,) bool, a commanded force was clipped at this sample
    """

    t: np.ndarray
    y_true: np.ndarray
    y_meas: np.ndarray
    force: np.ndarray
    p_thermal: np.ndarray
    saturated: np.ndarray


def _as_n2(name: str, a: np.ndarray | None, n: int | None) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(a, dtype=float))
    if arr.ndim != 2 or arr.shape[1] != 2 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 2)" if n is not None else "(n_samples, 2)"
        raise ReplayInputError(f"{name} must be a time-first array of shape {want}; found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ReplayInputError(f"{name} holds NaN or inf; fill or cut the gaps before replaying")
    return arr


def _f64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=float))


def _kernel_arrays(plant: LoopPlant, m: "StabilizerMatrices") -> tuple:
    """The plant and controller arguments of :func:`replay.kernel.closed_loop_kernel`
    (contiguous float64; the plant's part is cached on the plant)."""
    Ap, bp, cp = plant.kernel_arrays
    return (
        Ap, bp, cp, _f64(m.A), _f64(m.B), _f64(m.C), _f64(m.D), _f64(m.sensor), _f64(np.linalg.inv(m.sensor)),
        _f64(m.alloc), _f64(m.alloc_inv), float(m.f_peak_n), float(m.f_rms_n), float(m.thermal_a),
        bool(m.thermal_limit), int(m.integrator_state), int(m.delay_samples),
    )


def run_closed_loop(
    plant: LoopPlant,
    matrices: "StabilizerMatrices",
    w: np.ndarray,
    sensor: SensorModel,
    *,
    noise: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
    setpoint: np.ndarray | None = None,
) -> LoopSignals:
    """Run the closed loop on the open-loop tool motion ``w`` (shape ``(N, 2)``: ``[tau, phi]``).

    Parameters
    ----------
    plant : LoopPlant
        Discrete actuator plant of both DOF at the controller rate.
    matrices : controller.matrices.StabilizerMatrices
        The stabilizer's discrete coefficients and limits (``Stabilizer(config).matrices``).
    w : ndarray, shape (N, 2)
        Open-loop tool motion ``[tau, phi]`` [m, rad] (see :mod:`replay.plant`).
    sensor : SensorModel
        Quantization and delay (and the noise, when ``rng`` is given).
    noise : ndarray, shape (N, 2), optional
        Sensor noise ``[x_l, x_r]`` [m]; else drawn from ``sensor`` with ``rng``; with neither the
        loop runs noise-free.
    setpoint : ndarray, shape (N, 2), optional
        ``[tau_d, phi_d]``; zero by default.
    """
    dt = 1.0 / plant.fs_hz
    if abs(matrices.dt - dt) > 1e-9 * dt:
        raise ReplayInputError(
            f"plant discretized at {plant.fs_hz} Hz but the controller runs at {1.0 / matrices.dt} Hz; "
            "discretize the plant at the controller rate"
        )
    w = _as_n2("w (open-loop tool motion)", w, None)
    n = w.shape[0]
    if noise is not None:
        draw = NoiseDraw(_as_n2("noise", noise, n), 1.0)
    elif rng is not None:
        draw = sensor.draw(n, rng, plant.fs_hz)  # the kernel forms the noise from these normals
    else:
        draw = NoiseDraw(np.zeros((n, 2)), 0.0)
    setpoint = np.zeros((0, 2)) if setpoint is None else _as_n2("setpoint", setpoint, n)  # (0, 2): zero
    y_true = np.empty((n, 2))
    y_meas = np.empty((n, 2))
    force = np.empty((n, 2))
    p_th = np.empty((n, 2))
    sat = np.empty(n, dtype=np.bool_)
    args = _kernel_arrays(plant, matrices)
    closed_loop_kernel(args[0].shape[1], args[3].shape[1])(
        *args, w, draw.white, float(draw.white_gain),
        draw.slow, float(draw.slow_b), float(draw.slow_gain), draw.slow_c0, setpoint,
        float(sensor.quantization_m), int(sensor.delay_samples), y_true, y_meas, force, p_th, sat,
    )
    t = np.arange(n) * dt
    return LoopSignals(t, y_true, y_meas, force, p_th, sat)


def simulate_linear(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, u: np.ndarray,
                    x0: np.ndarray | None = None) -> np.ndarray:
    """Discrete LTI response from ``x0`` (default rest), ``u (N, m) -> y (N, p)`` (compiled ``dlsim``)."""
    A, B, C, D = (np.ascontiguousarray(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    u = np.ascontiguousarray(np.asarray(u, dtype=float))
    if u.ndim != 2 or u.shape[1] != B.shape[1]:
        raise ReplayInputError(f"u must have shape (n_samples, {B.shape[1]}); found {u.shape}")
    y = np.empty((u.shape[0], C.shape[0]))
    x0 = np.zeros(A.shape[0]) if x0 is None else np.ascontiguousarray(np.asarray(x0, dtype=float))
    linear_ss_kernel(A, B, C, D, u, y, x0)
    return y
