"""The compiled closed-loop replay kernel (numba, ``cache=True``).

It runs the same sample as :func:`controller.stabilizer.stabilizer_step` (always enabled,
``alpha = 1``) inside the plant and sensor loop. One step ``k`` (``j`` runs over tau, phi):

    y_j[k]   = C_p,j x_p,j[k] + w_j[k]                         true tool [tau, phi] (plant + open-loop motion)
    n[k]     = g_w e_w[k] + c[k],  c[k] = g_c e_c[k] + b c[k-1]  sensor noise (white + slow part)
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

import functools
import math

import numba
import numpy as np

__all__ = ["closed_loop_kernel", "draw_metrics_kernel", "linear_ss_kernel", "standard_normal_fill"]


@numba.njit(cache=True, inline="always")
def _delayed(buf, pos, n_d, k, a0, a1):  # pragma: no cover - compiled
    """Pair ``(a0, a1)`` delayed by ``n_d`` samples (zero before): writes it at ring position
    ``pos`` of ``buf (n_d + 1, 2)``, returns the pair from ``n_d`` samples ago and the next position."""
    ring = n_d + 1
    buf[pos, 0] = a0
    buf[pos, 1] = a1
    j = pos - n_d if pos >= n_d else pos - n_d + ring
    nxt = pos + 1 if pos + 1 < ring else 0
    if k < n_d:
        return 0.0, 0.0, nxt
    return buf[j, 0], buf[j, 1], nxt


@functools.lru_cache(maxsize=None)
def closed_loop_kernel(n_p: int, n_k: int = 3):
    """The compiled loop for plant order ``n_p`` and controller order ``n_k`` per DOF.

    The orders are compile-time constants of the returned function, so its small matrix-vector
    products are unrolled (about 1.6x faster than loops over run-time sizes); each pair of orders
    is compiled once and cached on disk (``cache=True``).
    """
    if not (isinstance(n_p, int) and isinstance(n_k, int) and n_p >= 1 and n_k >= 1):
        raise ValueError(f"plant and controller orders must be integers >= 1; found {n_p!r}, {n_k!r}")

    @numba.njit(cache=True, nogil=True)
    def kernel(
        Ap, Bp, Cp, Ak, Bk, Ck, Dk, sensor, sensor_inv, alloc, alloc_inv, f_peak, f_rms, thermal_a,
        thermal_limit, ii, n_c, w, white, white_gain, slow, slow_b, slow_g, slow_c0, setpoint, quant, n_s,
        y_true, y_meas, force, p_thermal, sat,
    ):  # pragma: no cover - compiled
        """Run the closed loop; fills ``y_true, y_meas, force, p_thermal`` (all ``(N, 2)``) and ``sat (N,)``.

        Plant arrays per DOF (zero-padded to the common order ``n_p``): ``Ap (2, n_p, n_p)``,
        ``Bp (2, n_p)``, ``Cp (2, n_p)``.
        Controller arrays are per DOF as in :class:`controller.StabilizerMatrices`: ``Ak (2, n, n)``,
        ``Bk (2, n, 2)``, ``Ck (2, n)``, ``Dk (2, 2)``. ``force`` receives the applied (saturated,
        delayed) forces [N]; ``p_thermal`` the monitor's mean square force [N^2]; ``sat[k]`` is true where
        a commanded force was clipped.

        Sensor noise ``[x_l, x_r]`` [m] is formed in the loop (see :meth:`replay.sensor.SensorModel.noise`):

            n[k] = g_w e_w[k] + c[k],   c[k] = g_c e_c[k] + b c[k-1],   c[-1] = c0

        ``white (N, 2)``: the fast part's standard normals ``e_w`` (or a ready noise with ``g_w = 1``);
        ``slow (N, 2)``: the slow part's standard normals ``e_c`` (``(0, 2)``: no slow part);
        ``setpoint (N, 2)`` or ``(0, 2)`` for zero.
        """
        N = w.shape[0]
        has_slow = slow.shape[0] == N and N > 0
        has_sp = setpoint.shape[0] == N and N > 0
        c0 = slow_c0[0]
        c1 = slow_c0[1]
        xp = np.zeros((2, n_p))
        xp_new = np.zeros((2, n_p))
        xk = np.zeros((2, n_k))
        xk_new = np.zeros((2, n_k))
        sbuf = np.zeros((n_s + 1, 2))  # delay rings
        fbuf = np.zeros((n_c + 1, 2))
        # 2 x 2 matrices as scalars
        s00, s01, s10, s11 = sensor[0, 0], sensor[0, 1], sensor[1, 0], sensor[1, 1]
        i00, i01, i10, i11 = sensor_inv[0, 0], sensor_inv[0, 1], sensor_inv[1, 0], sensor_inv[1, 1]
        a00, a01, a10, a11 = alloc[0, 0], alloc[0, 1], alloc[1, 0], alloc[1, 1]
        b00, b01, b10, b11 = alloc_inv[0, 0], alloc_inv[0, 1], alloc_inv[1, 0], alloc_inv[1, 1]
        rms2 = f_rms * f_rms
        one_a = 1.0 - thermal_a
        p0 = 0.0
        p1 = 0.0
        mm = np.zeros(2)
        u = np.zeros(2)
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
            # sensor noise n = g_w e_w + c (slow first-order part c)
            n0 = white_gain * white[k, 0]
            n1 = white_gain * white[k, 1]
            if has_slow:
                c0 = slow_g * slow[k, 0] + slow_b * c0
                c1 = slow_g * slow[k, 1] + slow_b * c1
                n0 = n0 + c0
                n1 = n1 + c1
            # sensors with noise, quantization and delay
            xl = i00 * y0 + i01 * y1 + n0
            xr = i10 * y0 + i11 * y1 + n1
            if quant > 0.0:
                xl = quant * np.floor(xl / quant + 0.5)
                xr = quant * np.floor(xr / quant + 0.5)
            if n_s > 0:
                xl, xr, i_s = _delayed(sbuf, i_s, n_s, k, xl, xr)
            m0 = s00 * xl + s01 * xr
            m1 = s10 * xl + s11 * xr
            mm[0] = m0
            mm[1] = m1
            y_meas[k, 0] = m0
            y_meas[k, 1] = m1
            # PI + PPF per DOF: output, and the state update before the anti-windup decision
            for j in range(2):
                r_j = setpoint[k, j] if has_sp else 0.0
                m_j = mm[j]
                acc = Dk[j, 0] * r_j + Dk[j, 1] * m_j
                for i in range(n_k):
                    acc += Ck[j, i] * xk[j, i]
                u[j] = acc
                for i in range(n_k):
                    acc = Bk[j, i, 0] * r_j + Bk[j, i, 1] * m_j
                    for l in range(n_k):
                        acc += Ak[j, i, l] * xk[j, l]
                    xk_new[j, i] = acc
            f0 = a00 * u[0] + a01 * u[1]
            f1 = a10 * u[0] + a11 * u[1]
            lim0 = f_rms if (thermal_limit and p0 > rms2) else f_peak
            lim1 = f_rms if (thermal_limit and p1 > rms2) else f_peak
            g0 = min(max(f0, -lim0), lim0)
            g1 = min(max(f1, -lim1), lim1)
            any_sat = (g0 != f0) or (g1 != f1)
            sat[k] = any_sat
            if any_sat:
                us[0] = b00 * g0 + b01 * g1
                us[1] = b10 * g0 + b11 * g1
                for j in range(2):
                    r_j = setpoint[k, j] if has_sp else 0.0
                    if (u[j] - us[j]) * (r_j - mm[j]) > 0.0:
                        xk_new[j, ii] = xk[j, ii]  # conditional integration
            for j in range(2):
                for i in range(n_k):
                    xk[j, i] = xk_new[j, i]
            p0 = thermal_a * p0 + one_a * g0 * g0
            p1 = thermal_a * p1 + one_a * g1 * g1
            p_thermal[k, 0] = p0
            p_thermal[k, 1] = p1
            # computation delay
            if n_c > 0:
                fa0, fa1, i_c = _delayed(fbuf, i_c, n_c, k, g0, g1)
            else:
                fa0 = g0
                fa1 = g1
            force[k, 0] = fa0
            force[k, 1] = fa1
            ua[0] = b00 * fa0 + b01 * fa1
            ua[1] = b10 * fa0 + b11 * fa1
            # plant of each DOF
            for j in range(2):
                u_j = ua[j]
                for i in range(n_p):
                    acc = Bp[j, i] * u_j
                    for l in range(n_p):
                        acc += Ap[j, i, l] * xp[j, l]
                    xp_new[j, i] = acc
            for j in range(2):
                for i in range(n_p):
                    xp[j, i] = xp_new[j, i]

    return kernel


@numba.njit(cache=True, nogil=True)
def standard_normal_fill(rng, out):  # pragma: no cover - compiled
    """Fill the C-contiguous ``out`` with ``rng.standard_normal(out.shape)``, in the same order.

    numba's ``Generator.standard_normal`` is a port of numpy's ziggurat on the same bit generator:
    the same numbers, and the generator is left in the same state (tests), but about 3x faster
    here than numpy's own array fill (which calls the sampler through a pointer per number).
    """
    flat = out.reshape(-1)
    for i in range(flat.shape[0]):
        flat[i] = rng.standard_normal()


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


@numba.njit(cache=True, nogil=True)
def draw_metrics_kernel(y_true, y_meas, force, p_thermal, sat, setpoint, i0, lim_tau, lim_phi, lim_f, env,
                        scratch, out):  # pragma: no cover - compiled
    """The metrics of one Monte Carlo draw in one pass over ``k >= i0`` (no arrays formed).

    ``e = setpoint - y`` (``setpoint (N, 2)`` or ``(0, 2)`` for zero). Limits ``<= 0`` switch a
    first-violation search off. ``env (K,)`` receives the max ``|e_tau|`` [m] of each of ``K`` equal
    buckets of the evaluated span; ``scratch (N - i0,)`` is work space (``|e_tau|`` for the 99th
    percentile). ``out (16,)`` receives, in this order: max ``|e_tau|``, its index, sum of
    ``e_tau^2``, max sensed ``|e_tau|``, sum of sensed ``e_tau^2``, max ``|e_phi|``, peak ``|F_l|``,
    peak ``|F_r|``, sum ``F_l^2``, sum ``F_r^2``, max continuous RMS force (sqrt of the monitor),
    saturated samples, first index with ``|e_tau| > lim_tau`` (-1: none), the same for ``|e_phi|`` and
    for the continuous force, and the 99th percentile of ``|e_tau|`` (numpy's linear interpolation).
    """
    N = y_true.shape[0]
    has_sp = setpoint.shape[0] == N
    n = N - i0
    K = env.shape[0]
    for b in range(K):
        env[b] = 0.0
    mx = 0.0
    imx = i0
    ss = 0.0
    mxs = 0.0
    sss = 0.0
    mxp = 0.0
    fl = 0.0
    fr = 0.0
    sfl = 0.0
    sfr = 0.0
    pm = 0.0
    nsat = 0
    ft = -1
    fp = -1
    ff = -1
    for k in range(i0, N):
        r0 = setpoint[k, 0] if has_sp else 0.0
        r1 = setpoint[k, 1] if has_sp else 0.0
        e = r0 - y_true[k, 0]
        a = abs(e)
        scratch[k - i0] = a
        ss += e * e
        if a > mx or a != a:  # a NaN (diverged draw) sticks
            if mx == mx:
                mx = a
                imx = k
        b = ((k - i0) * K) // n
        if a > env[b]:
            env[b] = a
        if ft < 0 and lim_tau > 0.0 and (a > lim_tau or a != a):
            ft = k
        es = r0 - y_meas[k, 0]
        sss += es * es
        if abs(es) > mxs:
            mxs = abs(es)
        ep = abs(r1 - y_true[k, 1])
        if ep > mxp:
            mxp = ep
        if fp < 0 and lim_phi > 0.0 and ep > lim_phi:
            fp = k
        f0 = force[k, 0]
        f1 = force[k, 1]
        sfl += f0 * f0
        sfr += f1 * f1
        if abs(f0) > fl:
            fl = abs(f0)
        if abs(f1) > fr:
            fr = abs(f1)
        pk = max(p_thermal[k, 0], p_thermal[k, 1])
        if pk > pm:
            pm = pk
        if ff < 0 and lim_f > 0.0 and math.sqrt(pk) > lim_f:
            ff = k
        if sat[k]:
            nsat += 1
    out[0] = mx
    out[1] = imx
    out[2] = ss
    out[3] = mxs
    out[4] = sss
    out[5] = mxp
    out[6] = fl
    out[7] = fr
    out[8] = sfl
    out[9] = sfr
    out[10] = math.sqrt(pm)
    out[11] = nsat
    out[12] = ft
    out[13] = fp
    out[14] = ff
    # 99th percentile, numpy's default (linear) interpolation between order statistics
    pos = 0.99 * (n - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, n - 1)
    part = np.partition(scratch[:n], hi)
    v_hi = part[hi]
    v_lo = np.max(part[:hi]) if hi > lo else v_hi
    g = pos - lo
    # numpy's _lerp: a + (b - a) g, from the upper end for g >= 0.5 (bit-equal to np.percentile)
    out[15] = v_hi - (v_hi - v_lo) * (1.0 - g) if g >= 0.5 else v_lo + (v_hi - v_lo) * g
