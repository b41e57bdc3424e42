"""The compiled closed-loop replay kernel (numba, ``cache=True``).

It runs the same sample as :func:`controller.stabilizer.stabilizer_step` (always enabled,
``alpha = 1``) inside the plant and sensor loop. One step ``k`` (``j`` runs over tau, phi):

    y_j[k]   = C_p,j x_p,j[k] + w_j[k]                         true tool [tau, phi] (plant + open-loop motion)
    s[k]     = Phi^-1 y[k] + n[k]                              sensors x_l, x_r with noise
    s_q[k]   = q floor(s[k] / q + 1/2)                         quantization (q = 0: none)
    m[k]     = Phi s_q[k - n_s]                                sensor delay n_s, eq. (2)
    e_j      = r_j - m_j
    u_j      = C_j x_j + D_j [r_j, m_j]                        PI + PPF per DOF
    F        = clip(alloc u, -F_lim, F_lim)                    F_lim = f_rms if thermal limit active else f_peak
    x_j     <- A_j x_j + B_j [r_j, m_j]; integrator frozen if any actuator saturated and (u_j - u_sat,j) e_j > 0
    p       <- a p + (1 - a) F^2                               continuous-force (thermal) monitor
    F_a[k]   = F[k - n_c]                                      computation delay
    x_p,j[k+1] = A_p,j x_p,j[k] + b_p,j (alloc^-1 F_a[k])_j    plant of each DOF, input [u_tau, u_phi]_j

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

    Plant arrays per DOF (zero-padded to a common order ``n_p``): ``Ap (2, n_p, n_p)``,
    ``Bp (2, n_p)``, ``Cp (2, n_p)``.
    Controller arrays are per DOF as in :class:`controller.StabilizerMatrices`: ``Ak (2, n, n)``,
    ``Bk (2, n, 2)``, ``Ck (2, n)``, ``Dk (2, 2)``. ``force`` receives the applied (saturated,
    delayed) forces [N]; ``p_thermal`` the monitor's mean square force [N^2]; ``sat[k] = 1`` where
    a commanded force was clipped.
    """
    N = w.shape[0]
    n_p = Ap.shape[1]
    n_k = Ak.shape[1]
    xp = np.zeros((2, n_p))
    xp_new = np.zeros(n_p)
    xk = np.zeros((2, n_k))
    xk_new = np.zeros(n_k)
    ring_s = n_s + 1
    ring_c = n_c + 1
    sbuf = np.zeros((ring_s, 2))
    fbuf = np.zeros((ring_c, 2))
    # 2 x 2 matrices as scalars
    s00, s01, s10, s11 = sensor[0, 0], sensor[0, 1], sensor[1, 0], sensor[1, 1]
    i00, i01, i10, i11 = sensor_inv[0, 0], sensor_inv[0, 1], sensor_inv[1, 0], sensor_inv[1, 1]
    a00, a01, a10, a11 = alloc[0, 0], alloc[0, 1], alloc[1, 0], alloc[1, 1]
    b00, b01, b10, b11 = alloc_inv[0, 0], alloc_inv[0, 1], alloc_inv[1, 0], alloc_inv[1, 1]
    rms2 = f_rms * f_rms
    p0 = 0.0
    p1 = 0.0
    u = np.zeros(2)
    mm = np.zeros(2)
    us = np.zeros(2)
    ua = np.zeros(2)
    i_s = 0  # ring positions (k mod ring)
    i_c = 0
    for k in range(N):
        # true tool [tau, phi]
        y0 = w[k, 0]
        y1 = w[k, 1]
        for i in range(n_p):
            y0 += Cp[0, i] * xp[0, i]
            y1 += Cp[1, i] * xp[1, i]
        y_true[k, 0] = y0
        y_true[k, 1] = y1
        # sensors with noise, quantization and delay
        xl = i00 * y0 + i01 * y1 + noise[k, 0]
        xr = i10 * y0 + i11 * y1 + noise[k, 1]
        if quant > 0.0:
            xl = quant * np.floor(xl / quant + 0.5)
            xr = quant * np.floor(xr / quant + 0.5)
        sbuf[i_s, 0] = xl
        sbuf[i_s, 1] = xr
        j_s = i_s - n_s if i_s >= n_s else i_s - n_s + ring_s
        if k >= n_s:
            xl = sbuf[j_s, 0]
            xr = sbuf[j_s, 1]
        else:
            xl = 0.0
            xr = 0.0
        i_s = i_s + 1 if i_s + 1 < ring_s else 0
        mm[0] = s00 * xl + s01 * xr
        mm[1] = s10 * xl + s11 * xr
        y_meas[k, 0] = mm[0]
        y_meas[k, 1] = mm[1]
        # PI + PPF per DOF
        for j in range(2):
            acc = Dk[j, 0] * setpoint[k, j] + Dk[j, 1] * mm[j]
            for i in range(n_k):
                acc += Ck[j, i] * xk[j, i]
            u[j] = acc
        f0 = a00 * u[0] + a01 * u[1]
        f1 = a10 * u[0] + a11 * u[1]
        lim0 = f_rms if (thermal_limit and p0 > rms2) else f_peak
        lim1 = f_rms if (thermal_limit and p1 > rms2) else f_peak
        g0 = min(max(f0, -lim0), lim0)
        g1 = min(max(f1, -lim1), lim1)
        any_sat = (g0 != f0) or (g1 != f1)
        sat[k] = 1 if any_sat else 0
        if any_sat:
            us[0] = b00 * g0 + b01 * g1
            us[1] = b10 * g0 + b11 * g1
        for j in range(2):
            r_j = setpoint[k, j]
            for i in range(n_k):
                acc = Bk[j, i, 0] * r_j + Bk[j, i, 1] * mm[j]
                for l in range(n_k):
                    acc += Ak[j, i, l] * xk[j, l]
                xk_new[i] = acc
            if any_sat and (u[j] - us[j]) * (r_j - mm[j]) > 0.0:
                xk_new[ii] = xk[j, ii]  # conditional integration
            for i in range(n_k):
                xk[j, i] = xk_new[i]
        p0 = thermal_a * p0 + (1.0 - thermal_a) * g0 * g0
        p1 = thermal_a * p1 + (1.0 - thermal_a) * g1 * g1
        p_thermal[k, 0] = p0
        p_thermal[k, 1] = p1
        # computation delay
        fbuf[i_c, 0] = g0
        fbuf[i_c, 1] = g1
        j_c = i_c - n_c if i_c >= n_c else i_c - n_c + ring_c
        if k >= n_c:
            fa0 = fbuf[j_c, 0]
            fa1 = fbuf[j_c, 1]
        else:
            fa0 = 0.0
            fa1 = 0.0
        i_c = i_c + 1 if i_c + 1 < ring_c else 0
        force[k, 0] = fa0
        force[k, 1] = fa1
        ua[0] = b00 * fa0 + b01 * fa1
        ua[1] = b10 * fa0 + b11 * fa1
        # plant of each DOF
        for j in range(2):
            for i in range(n_p):
                acc = Bp[j, i] * ua[j]
                for l in range(n_p):
                    acc += Ap[j, i, l] * xp[j, l]
                xp_new[i] = acc
            for i in range(n_p):
                xp[j, i] = xp_new[i]


@numba.njit(cache=True)
def linear_ss_kernel(A, B, C, D, u, y, x0):  # pragma: no cover - compiled
    """Discrete LTI simulation from ``x0``: ``x[k+1] = A x + B u[k]``, ``y[k] = C x + D u[k]``.

    ``u (N, m)``, ``y (N, p)`` (filled), ``x0 (n,)``. The compiled counterpart of ``scipy.signal.dlsim``.
    """
    N = u.shape[0]
    n = A.shape[0]
    m = B.shape[1]
    p = C.shape[0]
    x = x0.copy()
    xn = np.zeros(n)
    for k in range(N):
        for i in range(p):
            acc = 0.0
            for j in range(n):
                acc += C[i, j] * x[j]
            for j in range(m):
                acc += D[i, j] * u[k, j]
            y[k, i] = acc
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += A[i, j] * x[j]
            for j in range(m):
                acc += B[i, j] * u[k, j]
            xn[i] = acc
        for i in range(n):
            x[i] = xn[i]
