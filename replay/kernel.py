"""The compiled closed-loop replay kernel (numba, ``cache=True``).

It runs the same sample as :func:`controller.stabilizer.stabilizer_step` (always enabled,
``alpha = 1``) inside the plant and sensor loop. One step ``k`` (``j`` runs over tau, phi):

    y[k]     = C_p x_p[k] + w[k]                               true tool [tau, phi] (plant + open-loop motion)
    s[k]     = Phi^-1 y[k] + n[k]                              sensors x_l, x_r with noise
    s_q[k]   = q floor(s[k] / q + 1/2)                         quantization (q = 0: none)
    m[k]     = Phi s_q[k - n_s]                                sensor delay n_s, eq. (2)
    e_j      = r_j - m_j
    u_j      = C_j x_j + D_j [r_j, m_j]                        PI + PPF per DOF
    F        = clip(alloc u, -F_lim, F_lim)                    F_lim = f_rms if thermal limit active else f_peak
    x_j     <- A_j x_j + B_j [r_j, m_j]; integrator frozen if any actuator saturated and (u_j - u_sat,j) e_j > 0
    p       <- a p + (1 - a) F^2                               continuous-force (thermal) monitor
    F_a[k]   = F[k - n_c]                                      computation delay
    x_p[k+1] = A_p x_p[k] + B_p alloc^-1 F_a[k]                plant input [u_tau, u_phi]

The plain reference (the real :class:`controller.Stabilizer` stepped in Python) lives in the tests.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["closed_loop_kernel", "linear_ss_kernel"]


@numba.njit(cache=True, inline="always")
def _matvec_add(M, x, out):  # pragma: no cover - compiled
    """``out += M @ x`` for small dense ``M``."""
    for i in range(M.shape[0]):
        acc = 0.0
        for j in range(M.shape[1]):
            acc += M[i, j] * x[j]
        out[i] += acc


@numba.njit(cache=True)
def closed_loop_kernel(
    Ap, Bp, Cp, Ak, Bk, Ck, Dk, sensor, sensor_inv, alloc, alloc_inv, f_peak, f_rms, thermal_a,
    thermal_limit, ii, n_c, w, noise, setpoint, quant, n_s,
    y_true, y_meas, force, p_thermal, sat,
):  # pragma: no cover - compiled
    """Run the closed loop; fills ``y_true, y_meas, force, p_thermal`` (all ``(N, 2)``) and ``sat (N,)``.

    Controller arrays are per DOF as in :class:`controller.StabilizerMatrices`: ``Ak (2, n, n)``,
    ``Bk (2, n, 2)``, ``Ck (2, n)``, ``Dk (2, 2)``. ``force`` receives the applied (saturated,
    delayed) forces [N]; ``p_thermal`` the monitor's mean square force [N^2]; ``sat[k] = 1`` where
    a commanded force was clipped.
    """
    N = w.shape[0]
    n_p = Ap.shape[0]
    n_k = Ak.shape[1]
    xp = np.zeros(n_p)
    xp_new = np.zeros(n_p)
    xk = np.zeros((2, n_k))
    xk_new = np.zeros((2, n_k))
    sbuf = np.zeros((n_s + 1, 2))
    fbuf = np.zeros((n_c + 1, 2))
    y = np.zeros(2)
    s = np.zeros(2)
    m = np.zeros(2)
    u = np.zeros(2)
    f = np.zeros(2)
    fs_ = np.zeros(2)
    us = np.zeros(2)
    ua = np.zeros(2)
    p = np.zeros(2)
    for k in range(N):
        y[0] = w[k, 0]
        y[1] = w[k, 1]
        _matvec_add(Cp, xp, y)
        y_true[k, 0] = y[0]
        y_true[k, 1] = y[1]
        s[0] = noise[k, 0]
        s[1] = noise[k, 1]
        _matvec_add(sensor_inv, y, s)
        if quant > 0.0:
            s[0] = quant * np.floor(s[0] / quant + 0.5)
            s[1] = quant * np.floor(s[1] / quant + 0.5)
        sbuf[k % (n_s + 1), 0] = s[0]
        sbuf[k % (n_s + 1), 1] = s[1]
        if k >= n_s:
            s[0] = sbuf[(k - n_s) % (n_s + 1), 0]
            s[1] = sbuf[(k - n_s) % (n_s + 1), 1]
        else:
            s[0] = 0.0
            s[1] = 0.0
        m[0] = 0.0
        m[1] = 0.0
        _matvec_add(sensor, s, m)
        y_meas[k, 0] = m[0]
        y_meas[k, 1] = m[1]
        for j in range(2):
            acc = Dk[j, 0] * setpoint[k, j] + Dk[j, 1] * m[j]
            for i in range(n_k):
                acc += Ck[j, i] * xk[j, i]
            u[j] = acc
        f[0] = 0.0
        f[1] = 0.0
        _matvec_add(alloc, u, f)
        any_sat = False
        for i in range(2):
            lim = f_rms if (thermal_limit and p[i] > f_rms * f_rms) else f_peak
            fs_[i] = min(max(f[i], -lim), lim)
            if fs_[i] != f[i]:
                any_sat = True
        sat[k] = 1 if any_sat else 0
        for j in range(2):
            for i in range(n_k):
                acc = Bk[j, i, 0] * setpoint[k, j] + Bk[j, i, 1] * m[j]
                for l in range(n_k):
                    acc += Ak[j, i, l] * xk[j, l]
                xk_new[j, i] = acc
        if any_sat:
            us[0] = 0.0
            us[1] = 0.0
            _matvec_add(alloc_inv, fs_, us)
            for j in range(2):
                if (u[j] - us[j]) * (setpoint[k, j] - m[j]) > 0.0:
                    xk_new[j, ii] = xk[j, ii]
        for j in range(2):
            for i in range(n_k):
                xk[j, i] = xk_new[j, i]
        for i in range(2):
            p[i] = thermal_a * p[i] + (1.0 - thermal_a) * fs_[i] * fs_[i]
            p_thermal[k, i] = p[i]
        fbuf[k % (n_c + 1), 0] = fs_[0]
        fbuf[k % (n_c + 1), 1] = fs_[1]
        if k >= n_c:
            force[k, 0] = fbuf[(k - n_c) % (n_c + 1), 0]
            force[k, 1] = fbuf[(k - n_c) % (n_c + 1), 1]
        else:
            force[k, 0] = 0.0
            force[k, 1] = 0.0
        ua[0] = 0.0
        ua[1] = 0.0
        fa = force[k]
        _matvec_add(alloc_inv, fa, ua)
        for i in range(n_p):
            xp_new[i] = 0.0
        _matvec_add(Ap, xp, xp_new)
        _matvec_add(Bp, ua, xp_new)
        for i in range(n_p):
            xp[i] = xp_new[i]


@numba.njit(cache=True)
def linear_ss_kernel(A, B, C, D, u, y):  # pragma: no cover - compiled
    """Discrete LTI simulation from rest: ``x[k+1] = A x + B u[k]``, ``y[k] = C x + D u[k]``.

    ``u (N, m)``, ``y (N, p)`` (filled). The compiled counterpart of ``scipy.signal.dlsim``.
    """
    N = u.shape[0]
    n = A.shape[0]
    x = np.zeros(n)
    xn = np.zeros(n)
    for k in range(N):
        yk = y[k]
        for i in range(yk.shape[0]):
            yk[i] = 0.0
        _matvec_add(C, x, yk)
        _matvec_add(D, u[k], yk)
        for i in range(n):
            xn[i] = 0.0
        _matvec_add(A, x, xn)
        _matvec_add(B, u[k], xn)
        for i in range(n):
            x[i] = xn[i]
