"""The replay's plant: the identified actuator plant plus the platform's transmissibility.

Per DOF the tool position (``tau`` [m] or ``phi`` [rad]) is the superposition

    y(s) = P(s) u(s) + T(s) d(s)

* ``P`` is the identified plant :class:`sysid.DofModel` (generalized force -> DOF, including the
  robot's pole-zero pairs and the input-output delay), sampled exactly with ZOH including the
  fractional part of its delay (modified z-transform, :func:`esu.core.lti.zoh_with_delay`,
  the same sampling the controller's loop analysis uses; rounding a 0.09 ms delay to whole 0.2 ms
  samples would drop about 4 degrees of phase at the 120 Hz closed-loop resonance).
* ``d`` is the robot's motion at the tool in the same DOF (what the sensors read with the springs
  blocked) and ``T`` the platform's transmissibility of that motion to the tool. For the platform
  alone (mass ``m`` = :attr:`sysid.DofModel.mass`, spring ``k = m w_p^2``, damper
  ``c = 2 zeta_p w_p m`` of the identified platform mode) ``m y'' = -k (y - d) - c (y' - d')``, so
  ``T = (c s + k) / (m s^2 + c s + k)`` (the mass cancels). With the robot's pole-zero pairs the
  mount is the same spring on a compliant flange; for a two-mass model (robot ``M``, ``K``) the
  exact ratio of the free tool motion to the blocked flange motion is
  ``k ((M + m) s^2 + K) / Delta`` while ``P / P(0) = k (M s^2 + K) / Delta``, equal up to ``m / M``.
  The replay therefore uses

      T(s) = (1 + 2 zeta_p s / w_p) P(s) / P(0)        (delay-free P; T(0) = 1)

  which is the platform-only form above when there are no robot pairs (the same form as
  ``controller.loop``'s robot-to-error transfer). ``w = T d`` is the *open-loop tool motion*: what
  the tool would do with the actuators off; the replay needs only ``w``.

All models stay in state space (never transfer-function polynomials).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from esu.core.lti import block_diag_ss, zoh_with_delay
from esu.core.plant import DofModel, PlantModel, StateSpaceArrays
from replay.errors import ReplayInputError

__all__ = ["transmissibility_ss", "transmissibility_discrete", "LoopPlant", "loop_plant", "block_diag_ss",
           "discrete_plant"]


def transmissibility_ss(dof: DofModel) -> StateSpaceArrays:
    """Continuous state space of ``T(s)`` (robot motion at the tool -> tool motion).

    The states of :meth:`sysid.DofModel.to_state_space` (robot pairs, then the platform's scaled
    section ``z'' + 2 zeta w z' + w^2 z = w^2 v`` with ``x1 = z``, ``x2 = z'/w``); the output
    ``z + (2 zeta / w) z' = x1 + 2 zeta x2`` of the platform section has unit static gain.
    """
    ss = dof.to_state_space()
    n = ss.A.shape[0]
    C = np.zeros((1, n))
    C[0, n - 2] = 1.0
    C[0, n - 1] = 2.0 * dof.platform.zeta
    return StateSpaceArrays(ss.A, ss.B, C, np.zeros((1, 1)), None)


def transmissibility_discrete(dof: DofModel, fs_hz: float) -> StateSpaceArrays:
    """ZOH discretization of :func:`transmissibility_ss` at ``fs_hz``."""
    if not (math.isfinite(fs_hz) and fs_hz > 0):
        raise ReplayInputError(f"fs_hz must be a positive sample rate in Hz; found {fs_hz!r}")
    return zoh_with_delay(transmissibility_ss(dof), fs_hz, 0.0)


def discrete_plant(dof: DofModel, fs_hz: float) -> StateSpaceArrays:
    """ZOH sampling of the DOF's plant at ``fs_hz`` with its delay, fractional part included.

    ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k]`` (states: the plant's, then the past inputs).
    """
    if not (math.isfinite(fs_hz) and fs_hz > 0):
        raise ReplayInputError(f"fs_hz must be a positive sample rate in Hz; found {fs_hz!r}")
    return zoh_with_delay(dof.to_state_space(), fs_hz, dof.delay_s)


@dataclass(frozen=True)
class LoopPlant:
    """Discrete two-DOF actuator plant for the replay kernel.

    ``x[k+1] = A x[k] + B [u_tau, u_phi][k]``, ``[tau, phi]_P[k] = C x[k]`` (``D`` is zero: the
    plant is strictly proper). Shapes ``A (n, n)``, ``B (n, 2)``, ``C (2, n)``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    fs_hz: float
    delay_samples: tuple[int, int]
    dofs: tuple[StateSpaceArrays, StateSpaceArrays] | None = None

    @functools.cached_property
    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`per_dof` as contiguous float64, computed once per plant (the replay kernel's input)."""
        return tuple(np.ascontiguousarray(a, dtype=float) for a in self.per_dof())

    def per_dof(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-DOF arrays zero-padded to a common order: ``A (2, n, n)``, ``b (2, n)``, ``c (2, n)``."""
        if self.dofs is None:
            raise ReplayInputError("this LoopPlant was built without its per-DOF systems; use loop_plant()")
        n = max(s.A.shape[0] for s in self.dofs)
        A = np.zeros((2, n, n))
        b = np.zeros((2, n))
        c = np.zeros((2, n))
        for j, s in enumerate(self.dofs):
            m = s.A.shape[0]
            A[j, :m, :m] = s.A
            b[j, :m] = s.B[:, 0]
            c[j, :m] = s.C[0]
        return A, b, c


def loop_plant(model: PlantModel, fs_hz: float) -> LoopPlant:
    """Block-diagonal discrete plant of both DOF (each with its delay as whole samples)."""
    if not isinstance(model, PlantModel):
        raise ReplayInputError(f"model must be a sysid.PlantModel; found {type(model).__name__}")
    dofs = (discrete_plant(model.tau, fs_hz), discrete_plant(model.phi, fs_hz))
    ss = block_diag_ss(*dofs)
    if np.any(ss.D != 0.0):
        raise ReplayInputError("the discrete plant has a direct feedthrough; expected a strictly proper plant")
    delays = tuple(math.ceil(d.delay_s * fs_hz - 1e-12) for d in (model.tau, model.phi))
    return LoopPlant(ss.A, ss.B, ss.C, float(fs_hz), delays, dofs)
