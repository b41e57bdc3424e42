"""Parameter packing, inverse dynamics, static equilibrium and linearization of the truth model.

Pure functions around the compiled kernel :mod:`datasets._kernel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from datasets import _kernel as K
from datasets import robot as R
from datasets.errors import SimulationError
from datasets.params import RigConfig, TruthParams

__all__ = [
    "pack_params",
    "motor_gains",
    "rigid_feedforward",
    "Equilibrium",
    "equilibrium",
    "linearize",
    "LinearModel",
    "modes",
    "Modes",
    "linear_model_at",
    "modes_at_pose",
]


def motor_gains(rig: RigConfig) -> tuple[np.ndarray, np.ndarray]:
    """Motor-side PD gains ``Kp = B w^2`` [N m/rad], ``Kd = 2 zeta B w`` [N m s/rad] per joint."""
    B = np.asarray(R.MOTOR_INERTIA_KG_M2)
    w = 2 * math.pi * rig.motor_bandwidth_hz
    return B * w**2, 2 * rig.motor_damping * B * w


def pack_params(truth: TruthParams, rig: RigConfig, *, blocked: bool = False) -> np.ndarray:
    """The kernel's parameter vector (:data:`datasets._kernel.NP`,) for one run."""
    p = np.zeros(K.NP)
    P = K.P_
    p[P.SY] = R.D1_M
    p[P.L1], p[P.L2], p[P.LW] = R.L_UPPER_M, R.L_FORE_M, R.L_WRIST_M
    p[P.C1], p[P.C2] = R.C_UPPER_M, R.C_FORE_M
    p[P.M1], p[P.M2] = R.M_UPPER_KG, R.M_FORE_KG
    p[P.I1], p[P.I2] = R.I_UPPER_KG_M2, R.I_FORE_KG_M2
    # wrist body + payload at the flange (parallel axis: I = I_w + m_w (c - c_w)^2 + m_l (L_w - c)^2)
    mw, ml = R.M_WRIST_KG + R.M_HOUSING_KG, rig.payload_kg
    c3 = (mw * R.C_WRIST_M + ml * R.L_WRIST_M) / (mw + ml)
    p[P.M3], p[P.C3] = mw + ml, c3
    p[P.I3] = R.I_WRIST_KG_M2 + mw * (c3 - R.C_WRIST_M) ** 2 + ml * (R.L_WRIST_M - c3) ** 2
    p[P.MP], p[P.JP] = truth.platform_mass_kg, truth.platform_inertia_kg_m2
    p[P.P0], p[P.HS] = rig.platform_offset_m, rig.sensor_offset_m
    p[P.HALF_D], p[P.RA] = rig.d_m / 2, rig.actuator_arm_m
    p[P.G] = R.GRAVITY_M_PER_S2
    # springs: k = m w^2, c = 2 zeta m w (uncoupled unit on a rigid flange)
    wt, wp = 2 * math.pi * truth.platform_f_hz_tau, 2 * math.pi * truth.platform_f_hz_phi
    p[P.KS] = truth.platform_mass_kg * wt**2
    p[P.CS] = 2 * truth.platform_zeta_tau * truth.platform_mass_kg * wt
    p[P.KPSI] = truth.platform_inertia_kg_m2 * wp**2
    p[P.CPSI] = 2 * truth.platform_zeta_phi * truth.platform_inertia_kg_m2 * wp
    # the springs are preloaded so that the platform is centred with the tool pointing down
    p[P.F0] = truth.platform_mass_kg * R.GRAVITY_M_PER_S2
    p[P.STROKE], p[P.KSTOP], p[P.CSTOP] = rig.stroke_m, rig.stop_stiffness_n_per_m, rig.stop_damping_n_s_per_m
    Kj = np.asarray(truth.joint_stiffness_nm_per_rad)
    p[P.K:P.K + 3] = Kj
    p[P.D:P.D + 3] = np.asarray(truth.joint_damping_s) * Kj  # D_j = beta_j K_j
    p[P.ALPHA] = truth.joint_damping_alpha_per_s              # alpha M_rr(q) on the deflection rates
    p[P.B:P.B + 3] = R.MOTOR_INERTIA_KG_M2
    kp, kd = motor_gains(rig)
    p[P.KP:P.KP + 3], p[P.KD:P.KD + 3] = kp, kd
    p[P.KF:P.KF + 2] = truth.force_constant_n_per_a
    p[P.TC] = truth.current_time_constant_s
    p[P.FPEAK] = rig.f_peak_n
    p[P.IMAX] = rig.f_peak_n / rig.force_constant_n_per_a
    p[P.BLOCKED] = 1.0 if blocked else 0.0
    return p


def rigid_feedforward(qd: np.ndarray, vd: np.ndarray, ad: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The robot controller's inverse-dynamics feedforward (rigid model, unit locked).

    ``tau_ff = M_rr(q_d) qddot_d + h_r(q_d, qdot_d) + B qddot_d`` with the nominal rigid model
    (joints stiff, ``s = psi = 0``); shapes (n, 3) in and out [rad, rad/s, rad/s^2 -> N m].
    """
    out = np.empty((qd.shape[0], 3))
    K.inverse_dynamics_rigid(np.ascontiguousarray(qd, dtype=float), np.ascontiguousarray(vd, dtype=float),
                             np.ascontiguousarray(ad, dtype=float), p, out)
    return out


@dataclass(frozen=True)
class Equilibrium:
    """Static equilibrium of the robot + unit at a commanded pose.

    Attributes
    ----------
    x : ndarray, shape (NX,)
        State at rest (velocities and currents zero).
    u : ndarray, shape (NU,)
        The held input (commanded motor angles and gravity feedforward, no excitation).
    """

    x: np.ndarray
    u: np.ndarray


def _static_input(q_cmd: np.ndarray, p: np.ndarray) -> np.ndarray:
    u = np.zeros(K.NU)
    u[0:3] = q_cmd
    u[6:9] = rigid_feedforward(q_cmd[None, :], np.zeros((1, 3)), np.zeros((1, 3)), p)[0]
    return u


def equilibrium(q_cmd: np.ndarray, p: np.ndarray) -> Equilibrium:
    """Solve the static equilibrium under gravity for the commanded joint angles ``q_cmd`` (3,).

    Unknowns are the link angles, the unit's ``s, psi`` (unless blocked) and the motor angles;
    the residual is the acceleration vector of the full nonlinear model.
    """
    u = _static_input(np.asarray(q_cmd, dtype=float), p)
    blocked = p[K.P_.BLOCKED] > 0.5
    idx = np.array([0, 1, 2, 5, 6, 7] if blocked else [0, 1, 2, 3, 4, 5, 6, 7])
    acc_idx = idx + 8
    dx = np.zeros(K.NX)

    def f(z: np.ndarray) -> np.ndarray:
        x = np.zeros(K.NX)
        x[0:3] = q_cmd
        x[5:8] = q_cmd
        x[idx] = z
        K.accel(x, u, p, dx)
        return dx[acc_idx].copy()

    z0 = np.concatenate([q_cmd, [] if blocked else [0.0, 0.0], q_cmd])
    sol = scipy.optimize.root(f, z0, method="hybr", options={"xtol": 1e-13})
    if not sol.success or np.max(np.abs(f(sol.x))) > 1e-6:
        raise SimulationError(f"static equilibrium not found at q = {np.round(q_cmd, 4).tolist()}: {sol.message}")
    x = np.zeros(K.NX)
    x[0:3] = q_cmd
    x[5:8] = q_cmd
    x[idx] = sol.x
    return Equilibrium(x, u)


@dataclass(frozen=True)
class LinearModel:
    """Linearization ``x' = A x + B u``, ``y = C x`` of the full model at an equilibrium.

    Inputs ``u = [u_tau, u_phi]`` are the generalized actuator forces the *controller* commands
    (currents from them with the nominal force constant), outputs ``y = [tau, phi]`` are the true
    (noise-free) tool translation [m] and rotation [rad] seen by the sensors. The states are those
    of the kernel (NX = 18, including the two current-drive states).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    states: tuple[str, ...]

    def frequency_response(self, f_hz: np.ndarray) -> np.ndarray:
        """Complex response, shape (n, 2, 2): ``H[k, i, j]`` from input ``j`` to output ``i``."""
        f_hz = np.asarray(f_hz, dtype=float).reshape(-1)
        n = self.A.shape[0]
        out = np.empty((f_hz.size, 2, 2), dtype=complex)
        for k, f in enumerate(f_hz):
            out[k] = self.C @ np.linalg.solve(2j * math.pi * f * np.eye(n) - self.A, self.B)
        return out


_STATE_NAMES = tuple(["q1", "q2", "q3", "s", "psi", "th1", "th2", "th3", "dq1", "dq2", "dq3", "ds", "dpsi",
                      "dth1", "dth2", "dth3", "i_l", "i_r"])


def _outputs(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    yl, yr = K.sensor_points(x[0:5], p, False)
    return np.array([(yl + yr) / 2, (yl - yr) / (2 * p[K.P_.HALF_D])])


def linearize(eq: Equilibrium, p: np.ndarray, force_constant_n_per_a: float, *, step: float = 1e-6) -> LinearModel:
    """Central-difference linearization of the nonlinear kernel at ``eq`` (exact to ~1e-10 relative).

    Parameters
    ----------
    eq : Equilibrium
    p : ndarray
        Packed parameters.
    force_constant_n_per_a : float
        The nominal force constant the controller uses to turn forces into currents [N/A].
    step : float
        Finite-difference step (rad, m, rad/s, m/s, A).
    """
    n = K.NX
    A = np.zeros((n, n))
    dxp = np.zeros(n)
    dxm = np.zeros(n)
    for j in range(n):
        xp = eq.x.copy(); xp[j] += step
        xm = eq.x.copy(); xm[j] -= step
        K.accel(xp, eq.u, p, dxp)
        K.accel(xm, eq.u, p, dxm)
        A[:, j] = (dxp - dxm) / (2 * step)
    # current inputs: dx/di_des (the drive states are linear in i_des)
    Bi = np.zeros((n, 2))
    for j in range(2):
        up = eq.u.copy(); up[13 + j] += step
        um = eq.u.copy(); um[13 + j] -= step
        K.accel(eq.x, up, p, dxp)
        K.accel(eq.x, um, p, dxm)
        Bi[:, j] = (dxp - dxm) / (2 * step)
    ra = p[K.P_.RA]
    # allocation: F_l = u_tau/2 + u_phi/(2 r_a), F_r = u_tau/2 - u_phi/(2 r_a); i = F / k_f
    alloc = np.array([[0.5, 0.5 / ra], [0.5, -0.5 / ra]]) / force_constant_n_per_a
    B = Bi @ alloc
    C = np.zeros((2, n))
    for j in range(5):
        xp = eq.x.copy(); xp[j] += step
        xm = eq.x.copy(); xm[j] -= step
        C[:, j] = (_outputs(xp, p) - _outputs(xm, p)) / (2 * step)
    return LinearModel(A, B, C, _STATE_NAMES)


@dataclass(frozen=True)
class Modes:
    """Eigenfrequencies [Hz] and damping ratios [-] of a linear model, sorted by frequency."""

    f_hz: np.ndarray
    zeta: np.ndarray


def modes(A: np.ndarray) -> Modes:
    """The oscillatory modes (complex pole pairs) of ``A``: ``f = |lambda| / 2 pi``, ``zeta = -Re / |lambda|``."""
    return _pairs_to_modes(np.linalg.eigvals(A))


def _pairs_to_modes(lam: np.ndarray) -> Modes:
    """Sorted :class:`Modes` of the upper complex eigenvalues ``lam`` (the others are ignored)."""
    lam = lam[lam.imag > 1e-6]
    w = np.abs(lam)
    order = np.argsort(w)
    return Modes(w[order] / (2 * math.pi), -lam.real[order] / w[order])


def _pose_angles(pose) -> np.ndarray:
    from datasets.kinematics import pose_q

    if isinstance(pose, (str, int, float)):
        return pose_q(pose if isinstance(pose, str) else float(pose))
    q = np.asarray(pose, dtype=float).reshape(-1)
    if q.size != 3:
        raise SimulationError(f"pose must be a name, a wrist X [m] or 3 joint angles [rad]; found {pose!r}")
    return q


def linear_model_at(pose, truth: TruthParams | None = None, rig: RigConfig | None = None, *,
                    blocked: bool = False) -> LinearModel:
    """Linearization of the full model at the static equilibrium of ``pose``.

    Parameters
    ----------
    pose : str, float or array_like of 3
        A named pose (``"a"``, ``"b"``, ``"c"``), a wrist ``X`` on the path [m], or joint angles [rad].
    truth, rig : optional
        Defaults: nominal truth, default rig.
    blocked : bool
        Springs of the unit blocked (the robot with the unit as a rigid payload).
    """
    truth = truth or TruthParams.nominal()
    rig = rig or RigConfig()
    p = pack_params(truth, rig, blocked=blocked)
    return linearize(equilibrium(_pose_angles(pose), p), p, rig.force_constant_n_per_a)


def _unit_strain_fraction(v: np.ndarray, p: np.ndarray) -> float:
    """Share of a mode's strain energy (eigenvector ``v``, NX) stored in the unit's two springs.

    ``E_unit = (k_s |s|^2 + k_psi |psi|^2) / 2``, ``E_robot = (sum K_j |theta_j - q_j|^2 + Kp_j |theta_j|^2) / 2``.
    """
    P = K.P_
    e_unit = p[P.KS] * abs(v[3]) ** 2 + p[P.KPSI] * abs(v[4]) ** 2
    e_robot = np.sum(p[P.K:P.K + 3] * np.abs(v[5:8] - v[0:3]) ** 2 + p[P.KP:P.KP + 3] * np.abs(v[5:8]) ** 2)
    return float(e_unit / (e_unit + e_robot))


def modes_at_pose(pose, truth: TruthParams | None = None, rig: RigConfig | None = None, *,
                  blocked: bool = True, robot_only: bool = False) -> Modes:
    """Linearized eigenfrequencies [Hz] and damping ratios of the robot (unit blocked by default) at ``pose``.

    With ``blocked=False`` the unit's two 22 Hz modes are included, unless ``robot_only``: then
    the modes that store most (> 50 %) of their strain energy in the unit's springs are left out,
    so the result lists the robot's modes with the unit attached and its springs free.
    """
    truth = truth or TruthParams.nominal()
    rig = rig or RigConfig()
    p = pack_params(truth, rig, blocked=blocked)
    A = linearize(equilibrium(_pose_angles(pose), p), p, rig.force_constant_n_per_a).A
    if blocked or not robot_only:
        return modes(A)
    lam, V = np.linalg.eig(A)
    keep = [k for k in np.where(lam.imag > 1e-6)[0] if _unit_strain_fraction(V[:, k], p) <= 0.5]
    return _pairs_to_modes(lam[keep])
