"""The closed loop the replay runs: discrete controller matrices, the run's signals, and the call
into the compiled kernel (:mod:`replay.kernel`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from replay.errors import ReplayInputError
from replay.kernel import closed_loop_kernel, linear_ss_kernel
from replay.plant import LoopPlant
from replay.sensor import SensorModel

__all__ = ["DiscreteController", "LoopSignals", "run_closed_loop", "simulate_linear"]


@dataclass(frozen=True)
class DiscreteController:
    """Discrete two-DOF stabilizer as the kernel runs it.

    ``x[k+1] = A x + B v + B_aw (F_sat - F)``, ``[u_tau, u_phi] = C x + D v`` with
    ``v = [tau_d, phi_d, tau_m, phi_m]``; forces ``F`` per actuator from the allocation,
    saturated at ``f_max_n``, applied after ``delay_samples`` samples.

    Shapes: ``A (n, n)``, ``B (n, 4)``, ``C (2, n)``, ``D (2, 4)``, ``B_aw (n, 2)``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    B_aw: np.ndarray
    fs_hz: float
    delay_samples: int = 1
    f_max_n: float = 35.0
    f_rms_n: float = 20.0
    actuator_arm_m: float = 0.03
    d_m: float = 0.06
    force_constant_n_per_a: tuple[float, float] = (10.0, 10.0)
    thermal_time_constant_s: float = 10.0
    label: str = ""

    def __post_init__(self) -> None:
        n = np.asarray(self.A).shape[0]
        shapes = {"A": (n, n), "B": (n, 4), "C": (2, n), "D": (2, 4), "B_aw": (n, 2)}
        for name, shape in shapes.items():
            arr = np.ascontiguousarray(np.asarray(getattr(self, name), dtype=float))
            if arr.shape != shape:
                raise ReplayInputError(f"controller matrix {name} must have shape {shape}; found {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ReplayInputError(f"controller matrix {name} holds non-finite values")
            object.__setattr__(self, name, arr)
        for name in ("fs_hz", "f_max_n", "f_rms_n", "actuator_arm_m", "d_m", "thermal_time_constant_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ReplayInputError(f"controller {name} must be a positive number; found {v!r}")
        if int(self.delay_samples) != self.delay_samples or self.delay_samples < 0:
            raise ReplayInputError(f"delay_samples must be an integer >= 0; found {self.delay_samples!r}")


@dataclass(frozen=True)
class LoopSignals:
    """Signals of one closed-loop run, time-first.

    Attributes
    ----------
    t : (N,) s
    y_true : (N, 2) true ``[tau, phi]`` [m, rad]
    y_meas : (N, 2) ``[tau, phi]`` as the controller's sensors show them (noise, quantization, delay)
    force : (N, 2) applied actuator forces ``[F_l, F_r]`` [N]
    saturated : (N,) bool, a commanded force was clipped at this sample
    """

    t: np.ndarray
    y_true: np.ndarray
    y_meas: np.ndarray
    force: np.ndarray
    saturated: np.ndarray


def _as_n2(name: str, a: np.ndarray | None, n: int | None) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(a, dtype=float))
    if arr.ndim != 2 or arr.shape[1] != 2 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 2)" if n is not None else "(n_samples, 2)"
        raise ReplayInputError(f"{name} must be a time-first array of shape {want}; found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ReplayInputError(f"{name} holds NaN or inf; fill or cut the gaps before replaying")
    return arr


def run_closed_loop(
    plant: LoopPlant,
    controller: DiscreteController,
    w: np.ndarray,
    sensor: SensorModel,
    *,
    noise: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
    setpoint: np.ndarray | None = None,
) -> LoopSignals:
    """Run the closed loop on the open-loop tool motion ``w`` (shape ``(N, 2)``: ``[tau, phi]``).

    The sensor noise is ``noise`` (shape ``(N, 2)``, [m] per sensor) or drawn from ``sensor``
    with ``rng``; with neither, the loop runs noise-free (quantization and delay still apply).
    """
    if abs(plant.fs_hz - controller.fs_hz) > 1e-9 * controller.fs_hz:
        raise ReplayInputError(
            f"plant discretized at {plant.fs_hz} Hz but controller runs at {controller.fs_hz} Hz; "
            "discretize the plant at the controller rate"
        )
    w = _as_n2("w (open-loop tool motion)", w, None)
    n = w.shape[0]
    if noise is None:
        noise = sensor.noise(n, rng) if rng is not None else np.zeros((n, 2))
    noise = _as_n2("noise", noise, n)
    setpoint = np.zeros((n, 2)) if setpoint is None else _as_n2("setpoint", setpoint, n)
    y_true = np.empty((n, 2))
    y_meas = np.empty((n, 2))
    force = np.empty((n, 2))
    sat = np.empty(n, dtype=np.uint8)
    c = controller
    closed_loop_kernel(
        plant.A, plant.B, plant.C, c.A, c.B, c.C, c.D, c.B_aw, w, noise, setpoint,
        float(c.d_m), float(c.actuator_arm_m), float(c.f_max_n), float(sensor.quantization_m),
        int(sensor.delay_samples), int(c.delay_samples), y_true, y_meas, force, sat,
    )
    t = np.arange(n) / c.fs_hz
    return LoopSignals(t, y_true, y_meas, force, sat.astype(bool))


def simulate_linear(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Discrete LTI response from rest, ``u (N, m) -> y (N, p)`` (compiled ``dlsim``)."""
    A, B, C, D = (np.ascontiguousarray(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    u = np.ascontiguousarray(np.asarray(u, dtype=float))
    if u.ndim != 2 or u.shape[1] != B.shape[1]:
        raise ReplayInputError(f"u must have shape (n_samples, {B.shape[1]}); found {u.shape}")
    y = np.empty((u.shape[0], C.shape[0]))
    linear_ss_kernel(A, B, C, D, u, y)
    return y
