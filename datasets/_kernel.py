"""Compiled dynamics of the planar flexible-joint UR10 with the stabilization unit (numba).

Generalized coordinates (link side) ``q = [q1, q2, q3, s, psi]``: shoulder, elbow and wrist-1
angles [rad] (absolute link angles ``a1 = q1``, ``a2 = q1 + q2``, ``a3 = a2 + q3`` from the
horizontal, counter-clockwise), the platform's translation ``s`` [m] along the tool axis (positive
away from the surface) and its rotation ``psi`` [rad] relative to the flange. Motor angles
``theta`` [rad] (link side, through the gear). State vector (length :data:`NX` = 18)::

    x = [q(5), theta(3), qdot(5), thetadot(3), i_meas(2)]

Equations (Spong's flexible-joint model plus the unit as a prismatic + revolute pair)::

    M(q) qddot + h(q, qdot) = Q                 h = sum_b m_b Jv_b^T (Jvdot_b qdot + g e_y)
    Q_j   = tau_s_j + tau_gear_j + (J_elbow^T F_push)_j
    tau_s = K (theta - q) + (alpha M_rr(q) + diag(D_j)) (thetadot - qdot)     (gear spring + Rayleigh damper)
    Q_s   = F0 - k_s s - c_s sdot + F_l + F_r + stops          (F0 = m g: spring preload)
    Q_psi = -k_psi psi - c_psi psidot + r_a (F_l - F_r) + r_a (stop_l - stop_r)
    B_j thetaddot_j = Kp_j (thd_j - theta_j) + Kd_j (thdotd_j - thetadot_j) + tau_ff_j
                      - tau_s_j - tau_gear_j
    T_c i_meas' = clip(i_des, +-i_max) - i_meas,    F = clip(k_f i_meas, +-F_peak)

The actuator forces act between housing and platform, so their reactions on the robot come out
of the Lagrangian through the relative coordinates. The joint damper acts only on the deflection rates ``thetadot - qdot`` (motor vs link side): it
dissipates ``(thetadot - qdot)^T (alpha M_rr + D) (thetadot - qdot) >= 0`` (``M_rr``, the robot
block of ``M``, is positive definite), is zero for rigid motion and its reaction acts on the motors.
``alpha M_rr`` is the mass-proportional half of classical Rayleigh damping of the joint
flexibility (modal ``zeta ~ alpha / (2 omega)``), ``D_j = beta_j K_j`` the stiffness-proportional
half (``zeta ~ beta omega / 2``). With ``blocked`` the springs are blocked:
``s`` and ``psi`` stay fixed and only the robot block of ``M`` is solved.

Integration: classical Runge-Kutta 4 at ``fs * substeps`` (20 kHz by default). At that step the
fastest dynamics (hard-stop contact, ~500 Hz) have ``omega dt < 0.2``, far inside RK4's stability
limit (2.8), and RK4's numerical damping (~(omega dt)^6 per step) is orders of magnitude below the
platform's physical damping ratio of 0.005 -- verified by the energy test.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["NX", "NP", "NU", "P_", "accel", "bias_and_mass", "advance", "run", "sensor_points", "tool_readings", "inverse_dynamics_rigid"]

NX = 18  # state length
NU = 15  # per-sample input length: thd(3) thdotd(3) tau_ff(3) tau_gear(3) F_push i_des(2)


# indices into the packed parameter vector (module globals: numba freezes them as constants)
_SY = 0      # shoulder height [m]
_L1 = 1
_L2 = 2
_LW = 3
_C1 = 4
_C2 = 5
_C3 = 6
_M1 = 7
_M2 = 8
_M3 = 9
_I1 = 10
_I2 = 11
_I3 = 12
_MP = 13     # platform mass
_JP = 14     # platform inertia
_P0 = 15     # flange -> platform centre
_HS = 16     # platform centre -> sensor plane
_HALF_D = 17
_RA = 18
_G = 19
_KS = 20
_CS = 21
_KPSI = 22
_CPSI = 23
_F0 = 24
_STROKE = 25
_KSTOP = 26
_CSTOP = 27
_K = 28      # 3
_D = 31      # 3
_B = 34      # 3
_KP = 37     # 3
_KD = 40     # 3
_KF = 43     # 2
_TC = 45
_FPEAK = 46
_IMAX = 47
_BLOCKED = 48
_SURF = 49   # surface height [m] (only offsets matter)
_ALPHA = 50  # mass-proportional joint damping alpha [1/s]


class P_:
    """Indices into the packed parameter vector (for Python callers)."""

    SY = _SY
    L1 = _L1
    L2 = _L2
    LW = _LW
    C1 = _C1
    C2 = _C2
    C3 = _C3
    M1 = _M1
    M2 = _M2
    M3 = _M3
    I1 = _I1
    I2 = _I2
    I3 = _I3
    MP = _MP
    JP = _JP
    P0 = _P0
    HS = _HS
    HALF_D = _HALF_D
    RA = _RA
    G = _G
    KS = _KS
    CS = _CS
    KPSI = _KPSI
    CPSI = _CPSI
    F0 = _F0
    STROKE = _STROKE
    KSTOP = _KSTOP
    CSTOP = _CSTOP
    K = _K
    D = _D
    B = _B
    KP = _KP
    KD = _KD
    KF = _KF
    TC = _TC
    FPEAK = _FPEAK
    IMAX = _IMAX
    BLOCKED = _BLOCKED
    SURF = _SURF
    ALPHA = _ALPHA


NP = 51


@njit(cache=True)
def bias_and_mass(q, v, p, M, h):
    """Fill ``M`` (5, 5) and ``h`` (5,) = Coriolis/centripetal + gravity terms at ``(q, v)``."""
    a1 = q[0]
    a2 = a1 + q[1]
    a3 = a2 + q[2]
    c1, s1 = math.cos(a1), math.sin(a1)
    c2, s2 = math.cos(a2), math.sin(a2)
    c3, s3 = math.cos(a3), math.sin(a3)
    L1, L2 = p[_L1], p[_L2]
    w1 = v[0]
    w2 = w1 + v[1]
    w3 = w2 + v[2]
    sd = v[3]
    g = p[_G]
    # joint positions relative to the shoulder S
    Ex, Ey = L1 * c1, L1 * s1
    Wx, Wy = Ex + L2 * c2, Ey + L2 * s2
    ell = p[_LW] + p[_P0] - q[3]
    # body points (relative to S), masses, inertias, number of revolute joints, angular columns
    for i in range(5):
        h[i] = 0.0
        for j in range(5):
            M[i, j] = 0.0
    # Jv columns: revolute j -> perp(X - O_j), perp(x, y) = (-y, x); O = S, E, W
    Jx = np.zeros(5)
    Jy = np.zeros(5)
    for b in range(4):
        if b == 0:
            m = p[_M1]; I = p[_I1]; nj = 1
            X, Y = p[_C1] * c1, p[_C1] * s1
            ax = -p[_C1] * w1 * w1 * c1
            ay = -p[_C1] * w1 * w1 * s1
        elif b == 1:
            m = p[_M2]; I = p[_I2]; nj = 2
            X, Y = Ex + p[_C2] * c2, Ey + p[_C2] * s2
            ax = -L1 * w1 * w1 * c1 - p[_C2] * w2 * w2 * c2
            ay = -L1 * w1 * w1 * s1 - p[_C2] * w2 * w2 * s2
        elif b == 2:
            m = p[_M3]; I = p[_I3]; nj = 3
            X, Y = Wx + p[_C3] * c3, Wy + p[_C3] * s3
            ax = -L1 * w1 * w1 * c1 - L2 * w2 * w2 * c2 - p[_C3] * w3 * w3 * c3
            ay = -L1 * w1 * w1 * s1 - L2 * w2 * w2 * s2 - p[_C3] * w3 * w3 * s3
        else:
            m = p[_MP]; I = p[_JP]; nj = 3
            X, Y = Wx + ell * c3, Wy + ell * s3
            # P'' (qddot = 0) = W''0 - ell w3^2 u3 - 2 sdot w3 n3,  n3 = (-s3, c3)
            ax = -L1 * w1 * w1 * c1 - L2 * w2 * w2 * c2 - ell * w3 * w3 * c3 + 2.0 * sd * w3 * s3
            ay = -L1 * w1 * w1 * s1 - L2 * w2 * w2 * s2 - ell * w3 * w3 * s3 - 2.0 * sd * w3 * c3
        for j in range(5):
            Jx[j] = 0.0
            Jy[j] = 0.0
        Jx[0], Jy[0] = -Y, X
        if nj >= 2:
            Jx[1], Jy[1] = -(Y - Ey), X - Ex
        if nj >= 3:
            Jx[2], Jy[2] = -(Y - Wy), X - Wx
        if b == 3:
            Jx[3], Jy[3] = -c3, -s3      # dP/ds = -u3
        # angular column: 1 for the revolute joints in the chain (+ psi for the platform)
        for i in range(5):
            wi = 1.0 if (i < nj or (b == 3 and i == 4)) else 0.0
            h[i] += m * (Jx[i] * ax + Jy[i] * (ay + g))
            for j in range(5):
                wj = 1.0 if (j < nj or (b == 3 and j == 4)) else 0.0
                M[i, j] += m * (Jx[i] * Jx[j] + Jy[i] * Jy[j]) + I * wi * wj


@njit(cache=True)
def _solve_spd(M, r, n, out):
    """Solve ``M[:n, :n] out = r[:n]`` by Cholesky (M symmetric positive definite)."""
    L = np.zeros((5, 5))
    for i in range(n):
        for j in range(i + 1):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    y = np.zeros(5)
    for i in range(n):
        s = r[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@njit(cache=True)
def _stop(delta, ddelta, p):
    """Hard-stop force on one actuator point at displacement ``delta`` [m] (0 inside the stroke)."""
    lim = p[_STROKE]
    if delta > lim:
        return -p[_KSTOP] * (delta - lim) - p[_CSTOP] * ddelta
    if delta < -lim:
        return -p[_KSTOP] * (delta + lim) - p[_CSTOP] * ddelta
    return 0.0


@njit(cache=True)
def accel(x, u, p, dx):
    """Time derivative ``dx`` (NX,) of the state ``x`` (NX,) under the inputs ``u`` (NU,)."""
    q = x[0:5]
    th = x[5:8]
    v = x[8:13]
    thd = x[13:16]
    M = np.zeros((5, 5))
    h = np.zeros(5)
    bias_and_mass(q, v, p, M, h)
    Q = np.zeros(5)
    alpha = p[_ALPHA]
    for j in range(3):
        # tau_s_j = K_j delta_j + D_j deltadot_j + alpha sum_k M_jk deltadot_k   (delta = theta - q)
        ray = 0.0
        for k in range(3):
            ray += M[j, k] * (thd[k] - v[k])
        ts = p[_K + j] * (th[j] - q[j]) + p[_D + j] * (thd[j] - v[j]) + alpha * ray + u[9 + j]
        Q[j] = ts
        tm = p[_KP + j] * (u[j] - th[j]) + p[_KD + j] * (u[3 + j] - thd[j]) + u[6 + j]
        dx[13 + j] = (tm - ts) / p[_B + j]
    # push on the elbow (UR joint 3), vertical force F_push (positive down): Q1 = J_E^T (0, -F)
    Ex = p[_L1] * math.cos(q[0])
    Q[0] += -Ex * u[12]
    # actuators: measured currents -> forces (saturated)
    fpk = p[_FPEAK]
    Fl = min(max(p[_KF] * x[16], -fpk), fpk)
    Fr = min(max(p[_KF + 1] * x[17], -fpk), fpk)
    ra = p[_RA]
    dl = q[3] + ra * q[4]
    dr = q[3] - ra * q[4]
    Sl = _stop(dl, v[3] + ra * v[4], p)
    Sr = _stop(dr, v[3] - ra * v[4], p)
    Q[3] = p[_F0] - p[_KS] * q[3] - p[_CS] * v[3] + Fl + Fr + Sl + Sr
    Q[4] = -p[_KPSI] * q[4] - p[_CPSI] * v[4] + ra * (Fl - Fr) + ra * (Sl - Sr)
    r = Q - h
    a = np.zeros(5)
    n = 3 if p[_BLOCKED] > 0.5 else 5
    _solve_spd(M, r, n, a)
    for i in range(5):
        dx[i] = v[i]
        dx[8 + i] = a[i]
    if n == 3:
        dx[3] = 0.0
        dx[4] = 0.0
    for j in range(3):
        dx[5 + j] = thd[j]
    imax = p[_IMAX]
    for k in range(2):
        ides = min(max(u[13 + k], -imax), imax)
        dx[16 + k] = (ides - x[16 + k]) / p[_TC]


@njit(cache=True)
def advance(x, U, p, dt, substeps):
    """Integrate ``x`` in place over ``U.shape[0]`` samples, input row ``U[k]`` held per sample.

    Each sample is ``substeps`` classical RK4 steps of ``dt / substeps``.
    """
    h = dt / substeps
    k1 = np.zeros(NX)
    k2 = np.zeros(NX)
    k3 = np.zeros(NX)
    k4 = np.zeros(NX)
    xt = np.zeros(NX)
    for k in range(U.shape[0]):
        u = U[k]
        for _ in range(substeps):
            accel(x, u, p, k1)
            for i in range(NX):
                xt[i] = x[i] + 0.5 * h * k1[i]
            accel(xt, u, p, k2)
            for i in range(NX):
                xt[i] = x[i] + 0.5 * h * k2[i]
            accel(xt, u, p, k3)
            for i in range(NX):
                xt[i] = x[i] + h * k3[i]
            accel(xt, u, p, k4)
            for i in range(NX):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def sensor_points(q, p, rigid):
    """Vertical heights (relative to the shoulder) of the left and right sensor spots [m].

    ``rigid`` evaluates them with ``s = psi = 0`` (the tool rigidly on the flange).
    Left is the ``+n`` side of the tool, ``n = (-sin a, cos a)`` (``+x`` when the tool points down).
    """
    a3 = q[0] + q[1] + q[2]
    s = 0.0 if rigid else q[3]
    psi = 0.0 if rigid else q[4]
    L1, L2 = p[_L1], p[_L2]
    Py = L1 * math.sin(q[0]) + L2 * math.sin(q[0] + q[1]) + (p[_LW] + p[_P0] - s) * math.sin(a3)
    ap = a3 + psi
    # corner = P + (+-d/2) n_p + hs u_p ; y components: n_p.y = cos ap, u_p.y = sin ap
    yl = Py + p[_HALF_D] * math.cos(ap) + p[_HS] * math.sin(ap)
    yr = Py - p[_HALF_D] * math.cos(ap) + p[_HS] * math.sin(ap)
    return yl, yr


@njit(cache=True)
def tool_readings(X, p, gap, out):
    """Noise-free sensor readings for a sequence of states ``X`` (n, NX).

    ``out`` (n, 4): ``x_l, x_r`` of the tool and ``x_l, x_r`` of the rigidly attached tool,
    each minus its calibrated gap ``gap`` (4,).
    """
    for k in range(X.shape[0]):
        yl, yr = sensor_points(X[k, 0:5], p, False)
        fl, fr = sensor_points(X[k, 0:5], p, True)
        out[k, 0] = yl - gap[0]
        out[k, 1] = yr - gap[1]
        out[k, 2] = fl - gap[2]
        out[k, 3] = fr - gap[3]


@njit(cache=True)
def run(x, U, p, dt, substeps, X):
    """Like :func:`advance`, also storing the state at the start of every sample in ``X`` (n, NX)."""
    for k in range(U.shape[0]):
        for i in range(NX):
            X[k, i] = x[i]
        advance(x, U[k:k + 1], p, dt, substeps)


@njit(cache=True)
def inverse_dynamics_rigid(Qd, Vd, Ad, p, out):
    """Rigid-model joint torques ``M_rr(q) qddot + h_r(q, qdot) + B qddot`` (unit locked), (n, 3)."""
    Mm = np.zeros((5, 5))
    h = np.zeros(5)
    q5 = np.zeros(5)
    v5 = np.zeros(5)
    for k in range(Qd.shape[0]):
        for j in range(3):
            q5[j] = Qd[k, j]
            v5[j] = Vd[k, j]
        bias_and_mass(q5, v5, p, Mm, h)
        for i in range(3):
            s = h[i] + p[_B + i] * Ad[k, i]
            for j in range(3):
                s += Mm[i, j] * Ad[k, j]
            out[k, i] = s
