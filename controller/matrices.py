"""The stabilizer's discrete matrices and limits in one flat bundle, for compiled loops and C export."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.config import ControllerConfig
from controller.discretize import INTEGRATOR_STATE, config_dof_discrete
from controller.transform import allocation_matrix, allocation_matrix_inverse, sensor_matrix
from esu.core.dofs import DOFS
from esu.core.plant import StateSpaceArrays

__all__ = ["StabilizerMatrices", "stabilizer_matrices", "DOFS"]

#: order of the DOF everywhere in stacked arrays


@dataclass(frozen=True, eq=False)
class StabilizerMatrices:
    """Everything a compiled loop needs to run the stabilizer, as plain arrays.

    Per DOF ``j`` (0 = tau, 1 = phi), with ``w_j = [r_j, y_j]`` (setpoint, measured DOF):
    ``x_j[k+1] = A[j] x_j[k] + B[j] w_j[k]``, ``u_j = C[j] . x_j + D[j] . w_j``.
    Then ``[y_tau, y_phi] = sensor @ [x_l, x_r]``, ``F = alloc @ u`` (then saturation),
    ``i = F / kf``.

    Attributes
    ----------
    A : ndarray, shape (2, 3, 3)
    B : ndarray, shape (2, 3, 2)
    C : ndarray, shape (2, 3)
    D : ndarray, shape (2, 2)
    sensor, alloc, alloc_inv : ndarray, shape (2, 2)
        ``Phi`` (eq. 2), allocation ``[u_tau, u_phi] -> [F_l, F_r]`` and its inverse.
    kf : ndarray, shape (2,)
        Force constants [N/A] of left and right actuator.
    f_peak_n, f_rms_n : float
        Saturation and continuous-force limits per actuator [N].
    thermal_a : float
        ``exp(-T / tau_th)``: the monitor's ``p[k+1] = a p[k] + (1 - a) F^2``.
    thermal_limit : bool
        Limit to ``f_rms_n`` while the monitor reads above it.
    ramp_step : float
        Output-scale change per sample during an enable/disable ramp (1: immediate).
    transfer_integrator : bool
        Bumpless transfer by integrator initialisation (``transfer == "integrator"``), else by ramp.
    u_limit : ndarray, shape (2,)
        Largest generalized force per DOF the saturated actuators can give (``|alloc_inv| @ f_peak``);
        the integrator initialisation at enable is clamped to it.
    integrator_active : ndarray of bool, shape (2,)
        Whether each DOF has an I part (``ki > 0``).
    delay_samples : int
    dt : float
        Sample time [s].
    integrator_state : int
        Index of the integrator in each DOF's state.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    sensor: np.ndarray
    alloc: np.ndarray
    alloc_inv: np.ndarray
    kf: np.ndarray
    f_peak_n: float
    f_rms_n: float
    thermal_a: float
    thermal_limit: bool
    ramp_step: float
    delay_samples: int
    dt: float
    integrator_state: int = INTEGRATOR_STATE
    transfer_integrator: bool = True
    u_limit: np.ndarray = None  # type: ignore[assignment]
    integrator_active: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        # derived limits when built by hand (stabilizer_matrices always passes them)
        if self.u_limit is None:
            object.__setattr__(self, "u_limit", np.abs(self.alloc_inv) @ np.full(2, self.f_peak_n))
        if self.integrator_active is None:
            object.__setattr__(self, "integrator_active", self.B[:, self.integrator_state, 0] != 0.0)

    def py_lists(self) -> tuple:
        """``(A, B, C, D, sensor, alloc, alloc_inv, kf, u_limit, integrator_active)`` as nested Python lists (cached; the
        pure-Python step function uses these, plain floats being ~10x faster than tiny numpy ops)."""
        cache = self.__dict__.get("_py")
        if cache is None:
            cache = tuple(
                a.tolist()
                for a in (self.A, self.B, self.C, self.D, self.sensor, self.alloc, self.alloc_inv, self.kf,
                          self.u_limit, self.integrator_active)
            )
            object.__setattr__(self, "_py", cache)
        return cache

    def dof(self, j: int) -> StateSpaceArrays:
        """The discrete controller of DOF ``j`` (inputs ``[r, y]``, output ``u``)."""
        return StateSpaceArrays(self.A[j], self.B[j], self.C[j][None, :], self.D[j][None, :], self.dt)

    def combined(self) -> StateSpaceArrays:
        """The linear 2-DOF controller: inputs ``[x_l, x_r, tau_d, phi_d]`` [m, m, m, rad] ->
        outputs ``[F_l, F_r]`` [N] before saturation and delay; 6 states (tau first)."""
        A = np.zeros((6, 6))
        B = np.zeros((6, 4))
        C = np.zeros((2, 6))
        D = np.zeros((2, 4))
        for j in range(2):
            s = slice(3 * j, 3 * j + 3)
            A[s, s] = self.A[j]
            # w_j = [r_j, y_j] with y_j = sensor[j] @ [x_l, x_r] and r_j the j-th setpoint
            B[s, 0:2] = np.outer(self.B[j][:, 1], self.sensor[j])
            B[s, 2 + j] = self.B[j][:, 0]
            Cu = np.zeros((1, 6))
            Cu[0, s] = self.C[j]
            Du = np.zeros((1, 4))
            Du[0, 0:2] = self.D[j][1] * self.sensor[j]
            Du[0, 2 + j] = self.D[j][0]
            C += np.outer(self.alloc[:, j], Cu)
            D += np.outer(self.alloc[:, j], Du)
        return StateSpaceArrays(A, B, C, D, self.dt)


def stabilizer_matrices(config: ControllerConfig) -> StabilizerMatrices:
    """Build :class:`StabilizerMatrices` from a configuration."""
    dis = [config_dof_discrete(config, d) for d in DOFS]
    ramp = 1.0 if config.ramp_time_s <= 0 else min(1.0, config.dt / config.ramp_time_s)
    return StabilizerMatrices(
        A=np.stack([s.A for s in dis]),
        B=np.stack([s.B for s in dis]),
        C=np.stack([s.C[0] for s in dis]),
        D=np.stack([s.D[0] for s in dis]),
        sensor=sensor_matrix(config.d_m),
        alloc=allocation_matrix(config.actuator_arm_m),
        alloc_inv=allocation_matrix_inverse(config.actuator_arm_m),
        kf=np.array(config.force_constant_n_per_a, dtype=float),
        f_peak_n=config.f_peak_n,
        f_rms_n=config.f_rms_n,
        thermal_a=math.exp(-config.dt / config.thermal_time_constant_s),
        thermal_limit=config.thermal_action == "limit",
        ramp_step=ramp,
        delay_samples=config.delay_samples,
        dt=config.dt,
        transfer_integrator=config.transfer == "integrator",
        u_limit=np.abs(allocation_matrix_inverse(config.actuator_arm_m)) @ np.full(2, config.f_peak_n),
        integrator_active=np.array([config.dof(d).ki > 0.0 for d in DOFS]),
    )
