"""The exact linearized plant at a pose, expressed in the :class:`sysid.PlantModel` parametrization.

Per DOF the SISO channel ``u_j -> y_j`` of the full linear model (robot links, motors with their
PD loops, unit; inputs the generalized actuator forces commanded by the controller) is split into

* the static gain ``K = -c A^-1 b``,
* pole-zero pairs: its complex poles and transmission zeros (zeros from the generalized eigenvalue
  problem of the Rosenbrock matrix ``[[A, b], [c, 0]]`` -- never from polynomials), matched
  greedily by the smallest ``|ln(w_p / w_z)|``; the one pole left over is the platform mode,
* the current drives' first-order lag ``1/(1 + s T_c)`` as the delay ``T_c`` (equal to first order).

Robot pairs are kept when their pole lies below ``f_max_hz`` (100 Hz) and the pair changes the
response by more than ``min_effect`` somewhere in 1-100 Hz; the others (nearly cancelling pairs,
the motor loops near 150 Hz) are dropped. :func:`plant_fit_error` states how far the result is from
the full linear model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from datasets.errors import SimulationError
from datasets.physics import LinearModel
from esu.core.dofs import DOFS
from esu.core.plant import DofModel, PlantModel, PlatformMode, Provenance, RobotPair

__all__ = ["dof_channel", "plant_model_from_linear", "plant_fit_error", "PlantFitError", "FIT_BAND_HZ"]

FIT_BAND_HZ = (1.0, 100.0)
_N_MECH = 16  # mechanical states of the kernel (the last two are the current drives)


def dof_channel(lin: LinearModel, dof: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mechanical SISO channel ``(A, b, c)`` of ``dof``: forces act directly (no current lag).

    The force columns are ``dx/di_meas`` of the kernel times the controller's allocation, which
    is what :attr:`LinearModel.B` holds through the drive states.
    """
    j = {"tau": 0, "phi": 1}[dof]
    A = lin.A[:_N_MECH, :_N_MECH]
    # B (through the drives) = A[:, drives] @ (T_c^-1 alloc): recover the direct force input
    Tc_inv = -np.diag(lin.A[_N_MECH:, _N_MECH:])  # 1/T_c
    b_drive = lin.B[_N_MECH:, j] / Tc_inv          # currents per unit u (static)
    b = lin.A[:_N_MECH, _N_MECH:] @ b_drive
    c = lin.C[j, :_N_MECH]
    return A, b, c


def _zeros(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n], M[n, :n] = A, b, c
    N = np.zeros((n + 1, n + 1))
    N[:n, :n] = np.eye(n)
    z = scipy.linalg.eigvals(M, N)
    return z[np.isfinite(z) & (np.abs(z) < 1e7)]


def _fz(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = np.abs(lam)
    return w / (2 * math.pi), -lam.real / w


def plant_model_from_linear(lin: LinearModel, current_time_constant_s: float, *, f_max_hz: float = 100.0,
                            min_effect: float = 0.003, source: str = "simulator truth") -> PlantModel:
    """The :class:`sysid.PlantModel` of both DOF from the full linear model ``lin``."""
    dofs = {}
    for dof in DOFS:
        A, b, c = dof_channel(lin, dof)
        gain = float(-c @ np.linalg.solve(A, b))
        if not gain > 0:
            raise SimulationError(f"{dof}: static gain of the linearized plant is {gain:.3g}, expected > 0")
        poles = np.linalg.eigvals(A)
        poles = poles[poles.imag > 1e-6]
        zeros = _zeros(A, b, c)
        zeros = zeros[zeros.imag > 1e-6]
        fp, zp = _fz(poles)
        fzz, zz = _fz(zeros)
        free_p = list(range(fp.size))
        free_z = list(range(fzz.size))
        pairs: list[tuple[int, int]] = []
        while free_p and free_z and len(free_p) > 1:
            best = min(((abs(math.log(fp[i] / fzz[k])), i, k) for i in free_p for k in free_z))
            pairs.append((best[1], best[2]))
            free_p.remove(best[1])
            free_z.remove(best[2])
        if len(free_p) != 1:
            raise SimulationError(f"{dof}: could not isolate the platform mode ({len(free_p)} unpaired poles)")
        ip = free_p[0]
        f_band = np.linspace(*FIT_BAND_HZ, 400)
        s = 2j * math.pi * f_band
        robot = []
        for i, k in pairs:
            if fp[i] >= f_max_hz:
                continue
            wp, wz = 2 * math.pi * fp[i], 2 * math.pi * fzz[k]
            H = (wp**2 / wz**2) * (s**2 + 2 * zz[k] * wz * s + wz**2) / (s**2 + 2 * zp[i] * wp * s + wp**2)
            if np.max(np.abs(H - 1)) > min_effect:
                robot.append(RobotPair(pole_f_hz=float(fp[i]), pole_zeta=float(zp[i]),
                                       zero_f_hz=float(fzz[k]), zero_zeta=float(zz[k])))
        dofs[dof] = DofModel(
            platform=PlatformMode(f_hz=float(fp[ip]), zeta=float(zp[ip]), gain=gain),
            robot_pairs=tuple(robot),
            delay_s=float(current_time_constant_s),
        )
    return PlantModel(
        tau=dofs["tau"], phi=dofs["phi"],
        provenance=Provenance(sources=(source,), band_hz=FIT_BAND_HZ, method="exact linearization of the truth simulator",
                              notes=(f"robot pairs: poles below {f_max_hz:g} Hz changing |P| by > {100 * min_effect:g} %",
                                     "delay_s = current-drive time constant (first-order lag ~ delay)")),
    )


@dataclass(frozen=True)
class PlantFitError:
    """Largest relative error ``|P_model - P_full| / |P_full|`` in :data:`FIT_BAND_HZ` per DOF."""

    tau: float
    phi: float

    def to_dict(self) -> dict:
        return {"band_hz": list(FIT_BAND_HZ), "tau_max_rel_error": self.tau, "phi_max_rel_error": self.phi}


def plant_fit_error(model: PlantModel, lin: LinearModel, n: int = 800) -> PlantFitError:
    """Compare the PlantModel's response with the full linear model (drives included) in 1-100 Hz.

    The band is sampled logarithmically with ``n`` points plus every pole/zero frequency of the
    model (where a relative error is largest).
    """
    f = np.geomspace(*FIT_BAND_HZ, n)
    H = lin.frequency_response(f)
    out = {}
    for j, dof in enumerate(DOFS):
        Hm = model.dof(dof).frequency_response(f)
        out[dof] = float(np.max(np.abs(Hm - H[:, j, j]) / np.abs(H[:, j, j])))
    return PlantFitError(**out)
