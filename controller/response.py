"""Frequency responses of plants, controllers and state-space models (continuous or discrete).

Everything is evaluated from state space or from factored second-order sections, never from
expanded transfer-function polynomials.
"""

from __future__ import annotations

import functools
import math
from typing import Union

import numpy as np

from controller.config import DofControllerParams
from controller.discretize import discretize_dof, dof_controller_ss
from controller.errors import AnalysisError
from esu.core.plant import DofModel, StateSpaceArrays

__all__ = ["PlantLike", "ss_response", "plant_response", "controller_responses", "discrete_plant", "continuous_plant"]

#: a plant is a :class:`sysid.DofModel` or a SISO :class:`sysid.StateSpaceArrays` (continuous or discrete)
PlantLike = Union[DofModel, StateSpaceArrays]


def _f(f_hz) -> np.ndarray:
    f = np.asarray(f_hz, dtype=float).reshape(-1)
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise AnalysisError("frequencies must be finite and >= 0 Hz")
    return f


def ss_response(ss: StateSpaceArrays, f_hz, *, output: int = 0, input: int = 0) -> np.ndarray:
    """``H(j w)`` (continuous) or ``H(exp(j w T))`` (discrete) of one channel; shape (n,).

    ``H = C (x I - A)^-1 B + D`` solved per frequency (batched), ``x = s`` or ``z``.
    """
    f = _f(f_hz)
    w = 2.0 * math.pi * f
    x = 1j * w if ss.dt is None else np.exp(1j * w * ss.dt)
    n = ss.A.shape[0]
    D = ss.D[output, input]
    if n == 0:
        return np.full(f.shape, D, dtype=complex)
    M = x[:, None, None] * np.eye(n)[None] - ss.A[None]
    rhs = np.broadcast_to(ss.B[:, input].astype(complex), (f.size, n))[..., None]
    sol = np.linalg.solve(M, rhs)[..., 0]
    return sol @ ss.C[output] + D


def _check_siso(ss: StateSpaceArrays) -> None:
    if ss.B.shape[1] != 1 or ss.C.shape[0] != 1:
        raise AnalysisError(
            f"a plant state-space model must be SISO (u -> DOF); found {ss.C.shape[0]} outputs, {ss.B.shape[1]} inputs"
        )


def continuous_plant(plant: PlantLike) -> tuple[StateSpaceArrays, float]:
    """Continuous delay-free state space of the plant and its delay [s]."""
    if isinstance(plant, DofModel):
        return plant.to_state_space(), plant.delay_s
    if isinstance(plant, StateSpaceArrays):
        _check_siso(plant)
        if plant.dt is not None:
            raise AnalysisError("a continuous analysis needs a continuous plant; found a discrete model (dt set)")
        return plant, 0.0
    raise AnalysisError(f"plant must be a sysid DofModel or StateSpaceArrays; found {type(plant).__name__}")


@functools.lru_cache(maxsize=64)
def _discrete_dof_model(plant: DofModel, fs_hz: float) -> StateSpaceArrays:
    # exact for any delay (esu.core.lti.zoh_with_delay); DofModel is frozen and hashable, so the
    # matrix exponentials are cached
    return plant.to_discrete(fs_hz)


def discrete_plant(plant: PlantLike, fs_hz: float) -> StateSpaceArrays:
    """The sampled plant seen by the controller: exact ZOH at ``fs_hz`` including its (fractional) delay."""
    if isinstance(plant, DofModel):
        return _discrete_dof_model(plant, float(fs_hz))
    if isinstance(plant, StateSpaceArrays):
        _check_siso(plant)
        if plant.dt is None:
            import scipy.signal

            A, B, C, D, _ = scipy.signal.cont2discrete(tuple(plant), 1.0 / fs_hz, method="zoh")
            return StateSpaceArrays(A, B, C, D, 1.0 / fs_hz)
        if not math.isclose(plant.dt, 1.0 / fs_hz, rel_tol=1e-9):
            raise AnalysisError(f"discrete plant has dt = {plant.dt} s; the controller runs at {1.0 / fs_hz} s")
        return plant
    raise AnalysisError(f"plant must be a sysid DofModel or StateSpaceArrays; found {type(plant).__name__}")


def plant_response(plant: PlantLike, f_hz, *, fs_hz: float | None = None) -> np.ndarray:
    """Plant response; continuous with its delay, or (``fs_hz`` given) the ZOH-sampled plant."""
    if fs_hz is None:
        if isinstance(plant, DofModel):
            return plant.frequency_response(f_hz)
        ss, _ = continuous_plant(plant)
        return ss_response(ss, f_hz)
    return ss_response(discrete_plant(plant, fs_hz), f_hz)


def controller_responses(
    p: DofControllerParams, f_hz, *, fs_hz: float | None = None, method: str = "tustin"
) -> tuple[np.ndarray, np.ndarray]:
    """``(C_pi, C_ppf)`` of one DOF, continuous or as implemented at ``fs_hz``.

    The implemented controller is ``u = C_pi (r - y) + C_ppf y``; with inputs ``[r, y]`` its
    channels are ``H_r = C_pi`` and ``H_y = C_ppf - C_pi``.
    """
    ss = dof_controller_ss(p) if fs_hz is None else discretize_dof(p, fs_hz, method)
    h_r = ss_response(ss, f_hz, input=0)
    h_y = ss_response(ss, f_hz, input=1)
    return h_r, h_y + h_r
