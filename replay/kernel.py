"""The compiled closed-loop replay kernel (numba, ``cache=True``).

One step ``k`` of the loop (both DOF, two sensors, two actuators):

    y[k]     = C_p x_p[k] + w[k]                              true tool [tau, phi] (plant + open-loop motion)
    s[k]     = [tau + phi d/2, tau - phi d/2] + n[k]          sensors x_l, x_r with noise
    s_q[k]   = q * floor(s[k] / q + 1/2)                      quantization (q = 0: none)
    m[k]     = Phi s_q[k - n_s]                               sensor delay n_s; Phi of eq. (2)
    v[k]     = [tau_d, phi_d, tau_m, phi_m]
    u_c[k]   = C_c x_c[k] + D_c v[k]                          controller output [u_tau, u_phi]
    F[k]     = [u_tau/2 + u_phi/(2 r_a), u_tau/2 - u_phi/(2 r_a)]   allocation
    F_s[k]   = clip(F[k], -F_max, F_max)                      force saturation per actuator
    x_c[k+1] = A_c x_c[k] + B_c v[k] + B_aw (F_s[k] - F[k])   controller update (+ anti-windup)
    F_a[k]   = F_s[k - n_c]                                   computation delay n_c samples
    u_a[k]   = [F_a,l + F_a,r, r_a (F_a,l - F_a,r)]
    x_p[k+1] = A_p x_p[k] + B_p u_a[k]

The plain reference implementation lives in the tests; both agree to 1e-9 relative.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["closed_loop_kernel", "linear_ss_kernel"]


@numba.njit(cache=True)
def closed_loop_kernel(
    Ap, Bp, Cp, Ak, Bk, Ck, Dk, Baw, w, noise, setpoint, d_m, r_a, f_max, quant, n_s, n_c,
    y_true, y_meas, force, sat,
):  # pragma: no cover - compiled
    """Run the closed loop; fills ``y_true (N, 2)``, ``y_meas (N, 2)``, ``force (N, 2)``, ``sat (N,)``.

    ``w``, ``noise``, ``setpoint`` have shape ``(N, 2)``; ``force`` receives the applied
    (saturated, delayed) actuator forces [N]; ``sat[k]`` is 1 where a commanded force was clipped.
    """
    N = w.shape[0]
    n_p = Ap.shape[0]
    n_k = Ak.shape[0]
    xp = np.zeros(n_p)
    xp_new = np.zeros(n_p)
    xk = np.zeros(n_k)
    xk_new = np.zeros(n_k)
    sbuf = np.zeros((n_s + 1, 2))
    fbuf = np.zeros((n_c + 1, 2))
    v = np.zeros(4)
    half_d = 0.5 * d_m
    for k in range(N):
        tau = w[k, 0]
        phi = w[k, 1]
        for j in range(n_p):
            tau += Cp[0, j] * xp[j]
            phi += Cp[1, j] * xp[j]
        y_true[k, 0] = tau
        y_true[k, 1] = phi
        xl = tau + phi * half_d + noise[k, 0]
        xr = tau - phi * half_d + noise[k, 1]
        if quant > 0.0:
            xl = quant * np.floor(xl / quant + 0.5)
            xr = quant * np.floor(xr / quant + 0.5)
        sbuf[k % (n_s + 1), 0] = xl
        sbuf[k % (n_s + 1), 1] = xr
        if k >= n_s:
            xl = sbuf[(k - n_s) % (n_s + 1), 0]
            xr = sbuf[(k - n_s) % (n_s + 1), 1]
        else:
            xl = 0.0
            xr = 0.0
        v[0] = setpoint[k, 0]
        v[1] = setpoint[k, 1]
        v[2] = 0.5 * (xl + xr)
        v[3] = (xl - xr) / d_m
        y_meas[k, 0] = v[2]
        y_meas[k, 1] = v[3]
        u_tau = 0.0
        u_phi = 0.0
        for j in range(n_k):
            u_tau += Ck[0, j] * xk[j]
            u_phi += Ck[1, j] * xk[j]
        for j in range(4):
            u_tau += Dk[0, j] * v[j]
            u_phi += Dk[1, j] * v[j]
        fl = 0.5 * u_tau + u_phi / (2.0 * r_a)
        fr = 0.5 * u_tau - u_phi / (2.0 * r_a)
        fls = min(max(fl, -f_max), f_max)
        frs = min(max(fr, -f_max), f_max)
        sat[k] = 1 if (fls != fl or frs != fr) else 0
        dl = fls - fl
        dr = frs - fr
        for i in range(n_k):
            acc = Baw[i, 0] * dl + Baw[i, 1] * dr
            for j in range(n_k):
                acc += Ak[i, j] * xk[j]
            for j in range(4):
                acc += Bk[i, j] * v[j]
            xk_new[i] = acc
        for i in range(n_k):
            xk[i] = xk_new[i]
        fbuf[k % (n_c + 1), 0] = fls
        fbuf[k % (n_c + 1), 1] = frs
        if k >= n_c:
            fal = fbuf[(k - n_c) % (n_c + 1), 0]
            far = fbuf[(k - n_c) % (n_c + 1), 1]
        else:
            fal = 0.0
            far = 0.0
        force[k, 0] = fal
        force[k, 1] = far
        ua_tau = fal + far
        ua_phi = r_a * (fal - far)
        for i in range(n_p):
            acc = Bp[i, 0] * ua_tau + Bp[i, 1] * ua_phi
            for j in range(n_p):
                acc += Ap[i, j] * xp[j]
            xp_new[i] = acc
        for i in range(n_p):
            xp[i] = xp_new[i]


@numba.njit(cache=True)
def linear_ss_kernel(A, B, C, D, u, y):  # pragma: no cover - compiled
    """Discrete LTI simulation from rest: ``x[k+1] = A x + B u[k]``, ``y[k] = C x + D u[k]``.

    ``u (N, m)``, ``y (N, p)`` (filled). The compiled counterpart of ``scipy.signal.dlsim``.
    """
    N = u.shape[0]
    n = A.shape[0]
    m = B.shape[1]
    p = C.shape[0]
    x = np.zeros(n)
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
