"""Compiled (numba, cached) ML fit kernel: the whitened model residual, its Jacobian and a trust-region solver.

The solver is a line-by-line port of scipy's ``least_squares(method="trf", tr_solver="exact",
x_scale="jac", loss="linear")`` with bounds (``scipy.optimize._lsq.trf.trf_bounds`` and the
helpers of ``scipy.optimize._lsq.common``, scipy 1.17): the same Coleman-Li scaling, the same
SVD-based trust-region subproblem, the same reflective step selection and termination tests, so
it follows the same iterates up to rounding. Compiled, one ML fit costs a fraction of scipy's
per-iteration Python overhead (the fits are small: ~100 residuals, <= 12 parameters).

The residual is that of :func:`sysid.ml.ml_fit` (see its module docstring):

    P_k = K prod_zeros (D_zk / v_k^2) / prod_poles (D_pk / w_k^2) exp(-s_k (T_d / T + 1/2) T),
    D = s^2 + 2 z w s + w^2,   M_k = P_k or P_k / (1 - P_k K_k) (closed loop),
    e_k = (M_k - H_k) sqrt(2) / s_k,   g_k = e_k sqrt(c(r_k)) (Student-t, r_k = |e_k|^2) or e_k,

returned as ``[Re g, Im g]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["Problem", "response"]

EPS = 2.220446049250313e-16  # np.finfo(float).eps (scipy's EPS in the rank test)
TWO_PI = 2.0 * math.pi
NONE = -1000  # "no termination status yet" (scipy's None)


@njit(cache=True)
def _model(x, th0, free_idx, s, s2, dt, lf, n_pairs):  # pragma: no cover - compiled
    """``P(j w)`` and the sections' ``a = 2 z w s``, ``D``, ``w^2`` at the free parameters ``x``."""
    th = th0.copy()
    for i in range(free_idx.size):
        th[free_idx[i]] = x[i]
    p = th.size
    for i in range(p - 1):  # trial steps may wander far
        th[i] = min(max(th[i], -40.0), 40.0)
    n_sec = lf.size
    nf = s.size
    a = np.empty((nf, n_sec), dtype=np.complex128)
    D = np.empty((nf, n_sec), dtype=np.complex128)
    w2 = np.empty(n_sec)
    for j in range(n_sec):
        w = TWO_PI * math.exp(th[lf[j]])
        z = math.exp(th[lf[j] + 1])
        w2[j] = w * w
        for i in range(nf):
            a[i, j] = (2.0 * z * w) * s[i]
            D[i, j] = s2[i] + a[i, j] + w2[j]
    K = math.exp(th[0])
    lag = th[p - 1] + 0.5
    P = np.empty(nf, dtype=np.complex128)
    for i in range(nf):
        den = D[i, 0] / w2[0]
        num = 1.0 + 0.0j
        for k in range(n_pairs):
            den = den * (D[i, 1 + k] / w2[1 + k])
            num = num * (D[i, 1 + n_pairs + k] / w2[1 + n_pairs + k])
        # zero-order-hold input: half-sample lag e^{-s T/2} on top of the delay
        P[i] = K * num / den * np.exp(-s[i] * lag * dt)
    return P, a, D, w2


@njit(cache=True)
def _t_scale(r, nu):  # pragma: no cover - compiled
    """``c(r) = nu ln(1 + r/nu) / r`` and ``c'(r)`` (series below ``r = 1e-4 nu``), as :func:`sysid.ml._t_scale`."""
    n = r.size
    c = np.empty(n)
    dc = np.empty(n)
    for i in range(n):
        x = r[i] / nu
        if x < 1e-4:
            c[i] = 1.0 - x / 2 + x**2 / 3
            dc[i] = (-0.5 + 2.0 * x / 3.0) / nu
        else:
            c[i] = math.log1p(x) / x
            dc[i] = (1.0 / (1.0 + x) - c[i]) / r[i]
    return c, dc


@njit(cache=True)
def _model_jac(P, a, D, w2, s, dt, lf, sign, p):  # pragma: no cover - compiled
    """``dP/dtheta``, shape ``(n_f, p)``, from :func:`_model`'s output.

    ``d ln P/d ln K = 1``; a pole section ``w^2/D``: ``d ln/d ln w = 2 - (a + 2 w^2)/D``,
    ``d ln/d ln z = -a/D`` (a zero section the same with opposite sign); ``d ln P/d (T_d/T) = -s T``.
    """
    nf = s.size
    dP = np.empty((nf, p), dtype=np.complex128)
    for i in range(nf):
        dP[i, 0] = P[i]
        for j in range(lf.size):
            dP[i, lf[j]] = sign[j] * (2.0 - (a[i, j] + 2.0 * w2[j]) / D[i, j]) * P[i]
            dP[i, lf[j] + 1] = -sign[j] * a[i, j] / D[i, j] * P[i]
        dP[i, p - 1] = -s[i] * dt * P[i]
    return dP


@njit(cache=True)
def _eval(x, want_jac, th0, free_idx, s, s2, dt, lf, sign, n_pairs, H, inv_sd, Kf, closed, student,
          nu):  # pragma: no cover - compiled
    """Residual ``[Re g, Im g]`` (shape ``(2 n_f,)``) and, if ``want_jac``, its Jacobian ``(2 n_f, n_free)``."""
    P, a, D, w2 = _model(x, th0, free_idx, s, s2, dt, lf, n_pairs)
    nf = s.size
    e = np.empty(nf, dtype=np.complex128)
    den = np.ones(nf, dtype=np.complex128)
    for i in range(nf):
        if closed:
            den[i] = 1.0 - P[i] * Kf[i]
            e[i] = (P[i] / den[i] - H[i]) * inv_sd[i]
        else:
            e[i] = (P[i] - H[i]) * inv_sd[i]
    if student:
        r = np.empty(nf)
        for i in range(nf):
            r[i] = e[i].real ** 2 + e[i].imag ** 2
        c, dc = _t_scale(r, nu)
    else:
        c = np.ones(nf)
        dc = np.zeros(nf)
    f = np.empty(2 * nf)
    for i in range(nf):
        g = e[i] * math.sqrt(c[i]) if student else e[i]
        f[i] = g.real
        f[nf + i] = g.imag
    nfree = free_idx.size
    J = np.empty((2 * nf, nfree))
    if not want_jac:
        return f, J
    dP = _model_jac(P, a, D, w2, s, dt, lf, sign, th0.size)
    for i in range(nf):
        sq = math.sqrt(c[i])
        for k in range(nfree):
            # closed loop: dM/dtheta = dP/dtheta / (1 - P K)^2
            de = dP[i, free_idx[k]] / den[i] ** 2 * inv_sd[i] if closed else dP[i, free_idx[k]] * inv_sd[i]
            if student:
                # dg = sqrt(c) de + e c'(r) / (2 sqrt c) dr,  dr = 2 Re(conj(e) de)
                dr = 2.0 * (e[i].real * de.real + e[i].imag * de.imag)
                de = sq * de + (e[i] * dc[i] / (2.0 * sq)) * dr
            J[i, k] = de.real
            J[nf + i, k] = de.imag
    return f, J


@njit(cache=True)
def _norm(v):  # pragma: no cover - compiled
    return math.sqrt(np.dot(v, v))


@njit(cache=True)
def _step_size_to_bound(x, s, lb, ub):  # pragma: no cover - compiled
    n = x.size
    steps = np.full(n, np.inf)
    for i in range(n):
        if s[i] != 0:
            steps[i] = max((lb[i] - x[i]) / s[i], (ub[i] - x[i]) / s[i])
    min_step = np.min(steps)
    hits = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if steps[i] == min_step:
            hits[i] = 1 if s[i] > 0 else (-1 if s[i] < 0 else 0)
    return min_step, hits


@njit(cache=True)
def _evaluate_quadratic(J, g, s, diag):  # pragma: no cover - compiled
    Js = J.dot(s)
    q = np.dot(Js, Js) + np.dot(s * diag, s)
    return 0.5 * q + np.dot(s, g)


@njit(cache=True)
def _build_quadratic_1d(J, g, s, diag, s0, with_s0):  # pragma: no cover - compiled
    v = J.dot(s)
    a = np.dot(v, v)
    a += np.dot(s * diag, s)
    a *= 0.5
    b = np.dot(g, s)
    c = 0.0
    if with_s0:
        u = J.dot(s0)
        b += np.dot(u, v)
        c = 0.5 * np.dot(u, u) + np.dot(g, s0)
        b += np.dot(s0 * diag, s)
        c += 0.5 * np.dot(s0 * diag, s0)
    return a, b, c


@njit(cache=True)
def _minimize_quadratic_1d(a, b, lb, ub, c):  # pragma: no cover - compiled
    t = np.empty(3)
    t[0], t[1] = lb, ub
    nt = 2
    if a != 0:
        extremum = -0.5 * b / a
        if lb < extremum < ub:
            t[2] = extremum
            nt = 3
    best, ybest = t[0], t[0] * (a * t[0] + b) + c
    for i in range(1, nt):
        y = t[i] * (a * t[i] + b) + c
        if y < ybest:  # np.argmin: the first minimum
            best, ybest = t[i], y
    return best, ybest


@njit(cache=True)
def _intersect_trust_region(x, s, Delta):  # pragma: no cover - compiled
    a = np.dot(s, s)
    b = np.dot(x, s)
    c = np.dot(x, x) - Delta**2
    d = math.sqrt(b * b - a * c)
    q = -(b + math.copysign(d, b))
    t1 = q / a
    t2 = c / q
    if t1 < t2:
        return t1, t2
    return t2, t1


@njit(cache=True)
def _select_step(x, J_h, diag_h, g_h, p, p_h, d, Delta, lb, ub, theta):  # pragma: no cover - compiled
    xp = x + p
    if np.all((xp >= lb) & (xp <= ub)):
        p_value = _evaluate_quadratic(J_h, g_h, p_h, diag_h)
        return p, p_h, -p_value
    p_stride, hits = _step_size_to_bound(x, p, lb, ub)
    r_h = p_h.copy()
    for i in range(r_h.size):
        if hits[i] != 0:
            r_h[i] *= -1
    r = d * r_h
    p = p * p_stride
    p_h = p_h * p_stride
    x_on_bound = x + p
    _, to_tr = _intersect_trust_region(p_h, r_h, Delta)
    to_bound, _h = _step_size_to_bound(x_on_bound, r, lb, ub)
    r_stride = min(to_bound, to_tr)
    if r_stride > 0:
        r_stride_l = (1 - theta) * p_stride / r_stride
        if r_stride == to_bound:
            r_stride_u = theta * to_bound
        else:
            r_stride_u = to_tr
    else:
        r_stride_l = 0.0
        r_stride_u = -1.0
    if r_stride_l <= r_stride_u:
        a, b, c = _build_quadratic_1d(J_h, g_h, r_h, diag_h, p_h, True)
        r_stride, r_value = _minimize_quadratic_1d(a, b, r_stride_l, r_stride_u, c)
        r_h = r_h * r_stride
        r_h += p_h
        r = r_h * d
    else:
        r_value = np.inf
    p = p * theta
    p_h = p_h * theta
    p_value = _evaluate_quadratic(J_h, g_h, p_h, diag_h)
    ag_h = -g_h
    ag = d * ag_h
    to_tr = Delta / _norm(ag_h)
    to_bound, _h = _step_size_to_bound(x, ag, lb, ub)
    if to_bound < to_tr:
        ag_stride = theta * to_bound
    else:
        ag_stride = to_tr
    a, b, _c = _build_quadratic_1d(J_h, g_h, ag_h, diag_h, ag_h, False)
    ag_stride, ag_value = _minimize_quadratic_1d(a, b, 0.0, ag_stride, 0.0)
    ag_h = ag_h * ag_stride
    ag = ag * ag_stride
    if p_value < r_value and p_value < ag_value:
        return p, p_h, -p_value
    elif r_value < p_value and r_value < ag_value:
        return r, r_h, -r_value
    return ag, ag_h, -ag_value


@njit(cache=True)
def _phi_and_derivative(alpha, suf, s, Delta):  # pragma: no cover - compiled
    denom = s**2 + alpha
    p_norm = _norm(suf / denom)
    phi = p_norm - Delta
    phi_prime = -np.sum(suf**2 / denom**3) / p_norm
    return phi, phi_prime


@njit(cache=True)
def _solve_lsq_trust_region(n, m, uf, s, V, Delta, initial_alpha):  # pragma: no cover - compiled
    rtol, max_iter = 0.01, 10
    suf = s * uf
    if m >= n:
        threshold = EPS * m * s[0]
        full_rank = s[-1] > threshold
    else:
        full_rank = False
    if full_rank:
        p = -V.dot(uf / s)
        if _norm(p) <= Delta:
            return p, 0.0
    alpha_upper = _norm(suf) / Delta
    if full_rank:
        phi, phi_prime = _phi_and_derivative(0.0, suf, s, Delta)
        alpha_lower = -phi / phi_prime
    else:
        alpha_lower = 0.0
    if not full_rank and initial_alpha == 0:
        alpha = max(0.001 * alpha_upper, (alpha_lower * alpha_upper) ** 0.5)
    else:
        alpha = initial_alpha
    for _it in range(max_iter):
        if alpha < alpha_lower or alpha > alpha_upper:
            alpha = max(0.001 * alpha_upper, (alpha_lower * alpha_upper) ** 0.5)
        phi, phi_prime = _phi_and_derivative(alpha, suf, s, Delta)
        if phi < 0:
            alpha_upper = alpha
        ratio = phi / phi_prime
        alpha_lower = max(alpha_lower, alpha - ratio)
        alpha -= (phi + Delta) * ratio / Delta
        if np.abs(phi) < rtol * Delta:
            break
    p = -V.dot(suf / (s**2 + alpha))
    p *= Delta / _norm(p)
    return p, alpha


@njit(cache=True)
def _cl_scaling_vector(x, g, lb, ub):  # pragma: no cover - compiled
    n = x.size
    v = np.ones(n)
    dv = np.zeros(n)
    for i in range(n):
        if g[i] < 0 and np.isfinite(ub[i]):
            v[i] = ub[i] - x[i]
            dv[i] = -1
        if g[i] > 0 and np.isfinite(lb[i]):
            v[i] = x[i] - lb[i]
            dv[i] = 1
    return v, dv


@njit(cache=True)
def _strictly_feasible(x, lb, ub, rstep):  # pragma: no cover - compiled
    """scipy's ``make_strictly_feasible`` (``rstep = 0``: the next float inside a bound that was reached)."""
    x_new = x.copy()
    for i in range(x.size):
        act = 0
        if rstep == 0:
            if x[i] <= lb[i]:
                act = -1
            if x[i] >= ub[i]:
                act = 1
        else:
            lower_dist, upper_dist = x[i] - lb[i], ub[i] - x[i]
            if np.isfinite(lb[i]) and lower_dist <= min(upper_dist, rstep * max(1.0, abs(lb[i]))):
                act = -1
            if np.isfinite(ub[i]) and upper_dist <= min(lower_dist, rstep * max(1.0, abs(ub[i]))):
                act = 1
        if act == -1:
            x_new[i] = np.nextafter(lb[i], ub[i]) if rstep == 0 else lb[i] + rstep * max(1.0, abs(lb[i]))
        elif act == 1:
            x_new[i] = np.nextafter(ub[i], lb[i]) if rstep == 0 else ub[i] - rstep * max(1.0, abs(ub[i]))
        if x_new[i] < lb[i] or x_new[i] > ub[i]:
            x_new[i] = 0.5 * (lb[i] + ub[i])
    return x_new


@njit(cache=True)
def _trf(x0, lb, ub, ftol, xtol, gtol, max_nfev, th0, free_idx, s, s2, dt, lf, sign, n_pairs, H, inv_sd, Kf,
         closed, student, nu):  # pragma: no cover - compiled
    """scipy ``trf_bounds`` with ``tr_solver='exact'``, ``x_scale='jac'``, linear loss; returns x, cost, J, status."""
    x = _strictly_feasible(x0, lb, ub, 1e-10)
    f, J = _eval(x, True, th0, free_idx, s, s2, dt, lf, sign, n_pairs, H, inv_sd, Kf, closed, student, nu)
    if not np.all(np.isfinite(f)):
        return x, np.nan, J, -99
    nfev = 1
    m, n = J.shape
    cost = 0.5 * np.dot(f, f)
    g = J.T.dot(f)
    scale_inv = np.sqrt(np.sum(J**2, axis=0))
    for i in range(n):
        if scale_inv[i] == 0:
            scale_inv[i] = 1.0
    scale = 1.0 / scale_inv
    v, dv = _cl_scaling_vector(x, g, lb, ub)
    for i in range(n):
        if dv[i] != 0:
            v[i] *= scale_inv[i]
    Delta = _norm(x * scale_inv / v**0.5)
    if Delta == 0:
        Delta = 1.0
    f_aug = np.zeros(m + n)
    J_aug = np.zeros((m + n, n))
    alpha = 0.0
    status = NONE
    x_new = x
    f_new = f
    cost_new = cost
    while True:
        v, dv = _cl_scaling_vector(x, g, lb, ub)
        g_norm = np.max(np.abs(g * v))
        if g_norm < gtol:
            status = 1
        if status != NONE or nfev == max_nfev:
            break
        for i in range(n):
            if dv[i] != 0:
                v[i] *= scale_inv[i]
        d = v**0.5 * scale
        diag_h = g * dv * scale
        g_h = d * g
        f_aug[:m] = f
        for i in range(m):
            for j in range(n):
                J_aug[i, j] = J[i, j] * d[j]
        J_aug[m:] = np.diag(diag_h**0.5)
        J_h = np.ascontiguousarray(J_aug[:m])
        U, sv, Vt = np.linalg.svd(J_aug, full_matrices=False)
        V = np.ascontiguousarray(Vt.T)
        uf = U.T.dot(f_aug)
        theta = max(0.995, 1 - g_norm)
        actual_reduction = -1.0
        while actual_reduction <= 0 and nfev < max_nfev:
            p_h, alpha = _solve_lsq_trust_region(n, m, uf, sv, V, Delta, alpha)
            p = d * p_h
            step, step_h, predicted_reduction = _select_step(x, J_h, diag_h, g_h, p, p_h, d, Delta, lb, ub, theta)
            x_new = _strictly_feasible(x + step, lb, ub, 0.0)
            f_new, _J = _eval(x_new, False, th0, free_idx, s, s2, dt, lf, sign, n_pairs, H, inv_sd, Kf, closed,
                              student, nu)
            nfev += 1
            step_h_norm = _norm(step_h)
            if not np.all(np.isfinite(f_new)):
                Delta = 0.25 * step_h_norm
                continue
            cost_new = 0.5 * np.dot(f_new, f_new)
            actual_reduction = cost - cost_new
            # update_tr_radius
            if predicted_reduction > 0:
                ratio = actual_reduction / predicted_reduction
            elif predicted_reduction == actual_reduction == 0:
                ratio = 1.0
            else:
                ratio = 0.0
            Delta_new = Delta
            if ratio < 0.25:
                Delta_new = 0.25 * step_h_norm
            elif ratio > 0.75 and step_h_norm > 0.95 * Delta:
                Delta_new = Delta * 2.0
            step_norm = _norm(step)
            # check_termination
            ftol_ok = actual_reduction < ftol * cost and ratio > 0.25
            xtol_ok = step_norm < xtol * (xtol + _norm(x))
            if ftol_ok and xtol_ok:
                status = 4
            elif ftol_ok:
                status = 2
            elif xtol_ok:
                status = 3
            if status != NONE:
                break
            alpha *= Delta / Delta_new
            Delta = Delta_new
        if actual_reduction > 0:
            x = x_new
            f = f_new
            cost = cost_new
            f, J = _eval(x, True, th0, free_idx, s, s2, dt, lf, sign, n_pairs, H, inv_sd, Kf, closed, student, nu)
            g = J.T.dot(f)
            scale_inv = np.maximum(np.sqrt(np.sum(J**2, axis=0)), scale_inv)
            scale = 1.0 / scale_inv
    if status == NONE:
        status = 0
    return x, cost, J, status


def _sections(n_pairs: int) -> tuple[np.ndarray, np.ndarray]:
    """Columns of ``ln f`` of the sections (platform, robot poles, robot zeros; ``ln z`` is the next) and their signs."""
    lf = np.array([1] + [3 + 4 * k for k in range(n_pairs)] + [5 + 4 * k for k in range(n_pairs)], dtype=np.int64)
    return lf, np.array([1.0] * (1 + n_pairs) + [-1.0] * n_pairs)


def response(theta: np.ndarray, f_hz: np.ndarray, dt: float, jac: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """``P(j 2 pi f; theta)``, shape ``(n_f,)``, and (``jac``) ``dP/dtheta``, shape ``(n_f, p)``: see :func:`sysid.ml.model_response_jac`."""
    theta = np.asarray(theta, dtype=float)
    n_pairs = (theta.size - 4) // 4
    lf, sign = _sections(n_pairs)
    s = 1j * TWO_PI * np.asarray(f_hz, dtype=float)
    P, a, D, w2 = _model(theta, theta, np.arange(theta.size), s, s**2, float(dt), lf, n_pairs)
    return P, (_model_jac(P, a, D, w2, s, float(dt), lf, sign, theta.size) if jac else None)


class Problem:
    """The ML fit's data, prepared once for the compiled kernels (one DOF, one order).

    Parameters
    ----------
    th0 : ndarray, shape (p,)
        Full parameter vector (:func:`sysid.ml.pack`); ``free`` (bool, shape (p,)) marks the fitted entries.
    f_hz : ndarray, shape (n_f,)
        Lines [Hz]; ``dt`` sample time [s]; ``n_pairs`` robot pairs.
    H, inv_sd : ndarray, shape (n_f,)
        Measured FRF and ``sqrt(2) / s_k`` [1 / unit of H]; ``Kf`` the controller on the lines (closed loop) or None.
    nu : float
        Degrees of freedom of the line variances (used by the Student-t residual).
    """

    def __init__(self, th0, free, f_hz, dt, n_pairs, H, inv_sd, Kf, nu) -> None:
        s = 1j * TWO_PI * np.asarray(f_hz, dtype=float)
        lf, sign = _sections(n_pairs)
        closed = Kf is not None
        Kc = np.asarray(Kf, dtype=np.complex128) if closed else np.zeros(s.size, dtype=np.complex128)
        self.args = (np.asarray(th0, dtype=float), np.flatnonzero(free).astype(np.int64), s, s**2, float(dt), lf,
                     sign, int(n_pairs), np.asarray(H, dtype=np.complex128), np.asarray(inv_sd, dtype=float), Kc,
                     closed)
        self.nu = float(nu) if math.isfinite(nu) else 1.0

    def gaussian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gaussian whitened residual ``[Re e, Im e]`` (shape ``(2 n_f,)``) and its Jacobian ``(2 n_f, n_free)`` at ``x``."""
        return _eval(np.asarray(x, dtype=float), True, *self.args, False, self.nu)

    def fit(self, x0, lb, ub, *, student: bool, ftol: float, xtol: float, gtol: float, max_nfev: int):
        """Minimise ``0.5 |g(x)|^2`` (Gaussian or Student-t residual) from ``x0`` within ``[lb, ub]``.

        Returns
        -------
        x : ndarray, shape (n_free,)
        cost : float
            ``0.5 |g(x)|^2``.
        jac : ndarray, shape (2 n_f, n_free)
            Jacobian of ``g`` at ``x``.
        status : int
            scipy's status (``> 0`` converged, 0 ``max_nfev`` reached).
        """
        x, cost, J, status = _trf(np.asarray(x0, dtype=float), np.asarray(lb, dtype=float),
                                  np.asarray(ub, dtype=float), float(ftol), float(xtol), float(gtol), int(max_nfev),
                                  *self.args, bool(student), self.nu)
        if status == -99:
            raise ValueError("Residuals are not finite in the initial point.")
        return x, float(cost), J, int(status)
