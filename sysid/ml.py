"""Maximum-likelihood refinement of the physical plant model on an FRF with known line variances.

The model of one DOF (see :mod:`sysid.model`)

    P(s) = K w_p^2/(s^2 + 2 z_p w_p s + w_p^2) prod_k (w_k^2/v_k^2)(s^2 + 2 z_zk v_k s + v_k^2)
                                                       /(s^2 + 2 z_pk w_k s + w_k^2)  exp(-s T_d)

sampled with a zero-order-hold input (the exact pulse-transfer function with the fractional
delay, :mod:`sysid.zoh`; no half-sample approximation), is fitted by minimising the (frequency-domain) negative log-likelihood for circular complex
Gaussian FRF errors with the measured variances ``sigma_k^2``:

    V(theta) = sum_k |P(j w_k; theta) - H_k|^2 / sigma_k^2

over ``theta = [ln K, ln f_p, ln z_p, (ln f_pk, ln z_pk, ln f_zk, ln z_zk)_k, T_d / T]``; the log
parameterization keeps every frequency and damping positive (the fit cannot be unstable). The
parameter covariance is ``(J^T J)^-1`` of the whitened residuals, inflated by ``V / (2n - p)``
when the fit is worse than the noise explains.

Estimated variances. When ``s_k^2`` is itself an estimate with ``nu`` real degrees of freedom
(``frf.var_dof``; period averaging with few periods), the whitened residual of a line is not
Gaussian: with ``r_k = 2 |P_k - H_k|^2 / s_k^2`` (2 real dof), ``r_k / 2 ~ F(2, nu)``, i.e. the
residual is bivariate Student-t, and the weights ``1 / s_k^2`` are on average ``nu / (nu - 2)``
too large with a heavy tail. The fit then minimises that likelihood instead:

    -2 ln L = sum_k (nu + 2) ln(1 + r_k / nu)

reported as ``chi2 = sum_k nu ln(1 + r_k / nu)`` (``-> V`` for ``nu -> inf``; expectation 2 per
line at the truth, like ``V``), so that ``-2 ln L = chi2 (nu + 2) / nu`` (used by the BIC). A
line the model misses by many of its estimated sigmas (an over-weighted line) counts only
logarithmically. Fisher information of the bivariate-t location: ``(nu + 2)/(nu + 4) J^T J``,
so the covariance is ``(nu + 4)/(nu + 2) (J^T J)^-1`` (J whitened by ``s_k``), inflated as above.
The t fit starts from the Gaussian fit's optimum (from far away the t objective took 1.2-1.4x the
iterations).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from sysid.errors import SysidError
from sysid.frf import Frf
from sysid.model import DofModel, PlatformMode, RobotPair
from sysid.zoh import zoh_response

__all__ = ["MlFit", "MlSolution", "ml_fit", "ml_solve", "model_response", "model_response_jac", "pack", "label_pairs"]

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class MlFit:
    """Result of :func:`ml_fit`.

    Attributes
    ----------
    model : DofModel
        The fitted DOF with a standard deviation for every quantity.
    theta : ndarray, shape (p,)
        Fitted parameter vector.
    cov : ndarray, shape (p, p)
        Parameter covariance (already inflated by ``max(1, chi2 / dof)``).
    chi2 : float
        ``V(theta)`` at the optimum.
    dof : int
        ``2 n_lines - p``.
    n_pairs : int
        Number of robot pole-zero pairs.
    success : bool
        Optimizer convergence flag.
    var_dof : float
        Degrees of freedom ``nu`` of the line variances (``inf``: Gaussian likelihood, ``chi2 = V``;
        finite: Student-t, ``chi2 = sum nu ln(1 + r_k / nu)``, see the module docstring).
    sum_r : float
        ``V = sum_k r_k`` at the optimum (the Gaussian chi2; equals ``chi2`` for ``nu = inf``): how much
        of the squared whitened residual a model leaves, without the t likelihood's compression of
        large residuals (the order search's "explains almost nothing" test uses it).
    """

    model: DofModel
    theta: np.ndarray
    cov: np.ndarray
    chi2: float
    dof: int
    n_pairs: int
    success: bool
    var_dof: float = math.inf
    sum_r: float = math.nan

    @property
    def reduced_chi2(self) -> float:
        """``chi2 / dof`` (about 1 when the model explains the data down to its noise)."""
        return self.chi2 / max(self.dof, 1)

    def cancelling_zeros(self, n_sigma: float = 3.0) -> list[int]:
        """Indices of robot pairs whose zero coincides with some pole within ``n_sigma``.

        The test is on the difference ``d = (ln f_zero - ln f_pole, ln z_zero - ln z_pole)`` with
        its joint 2x2 covariance ``S = A C A^T`` (pole and zero estimates of a close pair are
        strongly correlated, so the difference is much better determined than either alone, and
        its two components are correlated too): a pair cancels when the Mahalanobis distance
        ``d^T S^-1 d`` is below the chi-square(2) quantile of the two-sided ``n_sigma`` level
        (11.8 for 3 sigma). Testing each component on its own against ``n_sigma`` called a pair
        "cancelling" whose difference is far outside its joint error ellipse (a pair that lowered
        the BIC by 40 at pose a of the truth rig was dropped that way).
        """
        th, C = self.theta, np.nan_to_num(self.cov)
        # P(|N(0,1)| > n_sigma) = P(chi2_2 > q)  ->  q = -2 ln(erfc(n_sigma / sqrt 2))
        q = -2.0 * math.log(math.erfc(n_sigma / math.sqrt(2.0)))
        poles = [1] + [3 + 4 * k for k in range(self.n_pairs)]
        out = []
        for k in range(self.n_pairs):
            z = 5 + 4 * k
            for p in poles:
                d = th[[z, z + 1]] - th[[p, p + 1]]
                S = C[np.ix_([z, z + 1], [z, z + 1])] + C[np.ix_([p, p + 1], [p, p + 1])] \
                    - C[np.ix_([z, z + 1], [p, p + 1])] - C[np.ix_([p, p + 1], [z, z + 1])]
                m2 = float(d @ np.linalg.pinv(S) @ d) if np.all(np.isfinite(S)) else math.inf
                if m2 < q:
                    out.append(k)
                    break
        return out

    @property
    def deviance(self) -> float:
        """``-2 ln L`` up to a constant: ``chi2`` (Gaussian) or ``chi2 (nu + 2) / nu`` (Student-t)."""
        return self.chi2 * _t_factor(self.var_dof)

    def bic(self, n_lines: int) -> float:
        """Bayesian information criterion ``-2 ln L + p ln(2 n_lines)`` (``-2 ln L`` = :attr:`deviance`)."""
        return self.deviance + self.theta.size * math.log(2 * n_lines)


def _t_factor(nu: float) -> float:
    """``(nu + 2) / nu`` (1 for ``nu = inf``): ``-2 ln L`` of the bivariate t per unit of the reported chi2."""
    return 1.0 if math.isinf(nu) else (nu + 2.0) / nu


def _t_scale(r: np.ndarray, nu: float) -> tuple[np.ndarray, np.ndarray]:
    """``c(r) = nu ln(1 + r / nu) / r`` and ``c'(r)`` (``c -> 1`` as ``r -> 0``), elementwise.

    ``c' = (nu / (nu + r) - c) / r``; below ``r = 1e-4 nu`` the series ``c = 1 - x/2 + x^2/3``,
    ``c' = (-1/2 + 2 x / 3) / nu`` with ``x = r / nu`` (truncation errors below ``x^3`` and ``x^2 / nu``).
    """
    x = r / nu
    small = x < 1e-4
    xs = np.where(small, 1.0, x)
    c = np.where(small, 1.0 - x / 2 + x**2 / 3, np.log1p(xs) / xs)
    dc = np.where(small, (-0.5 + 2.0 * x / 3.0) / nu, (1.0 / (1.0 + xs) - c) / np.where(small, 1.0, r))
    return c, dc


def pack(model: DofModel, dt: float) -> np.ndarray:
    """Parameter vector of ``model`` (delay in samples of ``dt``)."""
    p = model.platform
    th = [math.log(p.gain), math.log(p.f_hz), math.log(max(p.zeta, 1e-6))]
    for r in model.robot_pairs:
        th += [math.log(r.pole_f_hz), math.log(max(r.pole_zeta, 1e-6)), math.log(r.zero_f_hz),
               math.log(max(r.zero_zeta, 1e-6))]
    th.append(model.delay_s / dt)
    return np.asarray(th)


def model_response(theta: np.ndarray, f_hz: np.ndarray, dt: float) -> np.ndarray:
    """``P(j 2 pi f; theta)`` for the parameter vector of :func:`pack`."""
    return model_response_jac(theta, f_hz, dt, jac=False)[0]


def model_response_jac(theta: np.ndarray, f_hz: np.ndarray, dt: float, *, jac: bool = True
                       ) -> tuple[np.ndarray, np.ndarray | None]:
    """Exact ZOH sampled response ``P(e^{j w T}; theta)`` and its Jacobian ``dP/dtheta`` (shape ``(n_f, p)``).

    The continuous model's poles and zeros (two per section) and leading gain
    ``g = K prod w_i^2 / prod v_k^2`` go through :func:`sysid.zoh.zoh_response` (pole-residue form
    of the zero-order-hold pulse response with the fractional delay ``theta[-1]`` samples); the
    Jacobian is analytic: ``d root / d ln f = root``, ``d root / d ln z = z d root / d z``,
    ``d ln g / d ln K = 1``, ``d ln g / d ln f = +2`` (pole) or ``-2`` (zero).
    """
    theta = np.concatenate([np.clip(theta[:-1], -40.0, 40.0), theta[-1:]])  # trial steps may wander far
    n_pairs = (theta.size - 4) // 4
    q = theta.size - 1
    pole_cols = np.array([1] + [3 + 4 * k for k in range(n_pairs)])
    zero_cols = np.array([5 + 4 * k for k in range(n_pairs)], dtype=int)
    dlg = np.zeros(q)
    dlg[0] = 1.0
    dlg[pole_cols] = 2.0
    dlg[zero_cols] = -2.0

    def roots(cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # scalar math per section (a handful of sections: numpy's per-call overhead would dominate)
        r = np.empty(2 * cols.size, complex)
        dd = np.zeros((2 * cols.size, q), complex)
        for i, c in enumerate(cols):
            w, z = TWO_PI * math.exp(theta[c]), math.exp(theta[c + 1])
            if abs(z - 1.0) < 1e-5:
                z = 1.0 - 1e-5
            sq = cmath.sqrt(z * z - 1.0)
            a, b = w * (-z + sq), w * (-z - sq)
            r[2 * i], r[2 * i + 1] = a, b
            dd[2 * i, c], dd[2 * i + 1, c] = a, b
            dq = z / sq
            dd[2 * i, c + 1], dd[2 * i + 1, c + 1] = z * w * (-1.0 + dq), z * w * (-1.0 - dq)
        return r, dd

    p, dp = roots(pole_cols)
    z, dz = roots(zero_cols)
    g = math.exp(theta[0] + 2.0 * float(np.sum(theta[pole_cols])) - 2.0 * float(np.sum(theta[zero_cols]))) \
        * TWO_PI ** (2 * (pole_cols.size - zero_cols.size))
    H, J = zoh_response(p, z, g, f_hz, dt, float(theta[-1]), dpoles=dp, dzeros=dz, dlngain=dlg, jac=jac)
    if not jac:
        return H, None
    return H, J


def label_pairs(poles: list[tuple[float, float]], zeros: list[tuple[float, float]]) -> int:
    """Index of the pole that is the platform mode: the one left over when every zero takes its nearest pole.

    ``poles``/``zeros`` are ``(f_hz, zeta)`` lists with ``len(poles) == len(zeros) + 1``; the
    assignment minimising the summed ``|ln(f_pole / f_zero)|`` over sorted pairings is chosen.
    """
    best, best_cost = 0, math.inf
    zs = sorted(z[0] for z in zeros)
    for i in range(len(poles)):
        rest = sorted(p[0] for j, p in enumerate(poles) if j != i)
        cost = sum(abs(math.log(a / b)) for a, b in zip(rest, zs))
        if cost < best_cost:
            best, best_cost = i, cost
    return best


def _unpack(theta: np.ndarray, cov: np.ndarray, dt: float) -> DofModel:
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    e = np.exp(theta[:-1])
    n_pairs = (theta.size - 4) // 4
    poles = [(e[1], e[2], sd[1], sd[2])] + [(e[3 + 4 * k], e[4 + 4 * k], sd[3 + 4 * k], sd[4 + 4 * k])
                                             for k in range(n_pairs)]
    zeros = [(e[5 + 4 * k], e[6 + 4 * k], sd[5 + 4 * k], sd[6 + 4 * k]) for k in range(n_pairs)]
    ip = label_pairs([p[:2] for p in poles], [z[:2] for z in zeros])
    plat = poles[ip]
    rest = sorted((p for j, p in enumerate(poles) if j != ip), key=lambda p: p[0])
    zs = sorted(zeros, key=lambda z: z[0])
    # the static gain is label-invariant (each pair has unit static gain), so K stays as fitted
    platform = PlatformMode(
        f_hz=float(plat[0]), zeta=float(plat[1]), gain=float(e[0]),
        f_hz_std=float(plat[0] * plat[2]), zeta_std=float(plat[1] * plat[3]), gain_std=float(e[0] * sd[0]),
    )
    pairs = tuple(
        RobotPair(pole_f_hz=float(p[0]), pole_zeta=float(p[1]), zero_f_hz=float(z[0]), zero_zeta=float(z[1]),
                  pole_f_hz_std=float(p[0] * p[2]), pole_zeta_std=float(p[1] * p[3]),
                  zero_f_hz_std=float(z[0] * z[2]), zero_zeta_std=float(z[1] * z[3]))
        for p, z in zip(rest, zs)
    )
    return DofModel(platform, pairs, delay_s=float(max(theta[-1], 0.0) * dt), delay_s_std=float(sd[-1] * dt))


def ml_fit(frf: Frf, init: DofModel, *, fit_delay: bool = True, max_delay_samples: float = 20.0,
           feedback: np.ndarray | None = None) -> MlFit:
    """Maximum-likelihood fit of the physical DOF model to ``frf`` starting from ``init``.

    Parameters
    ----------
    frf : Frf
        Measured FRF with line variances (already cut to the fit band).
    init : DofModel
        Start values; its number of robot pairs fixes the order.
    fit_delay : bool
        Estimate the delay (else keep ``init.delay_s``).
    max_delay_samples : float
        Upper bound of the delay [samples].
    feedback : ndarray of complex, shape (n_f,), optional
        Known controller ``K`` on the FRF's lines. Then ``frf`` is the closed-loop response
        ``T = y / r`` and the model fitted to it is ``T(theta) = P(theta) / (1 - P(theta) K)``
        (indirect identification in the closed-loop domain, where the measured variance is
        well defined), with ``dT/dtheta = dP/dtheta / (1 - P K)^2``.

    Returns
    -------
    MlFit
    """
    dt = 1.0 / frf.fs_hz
    n_pairs = len(init.robot_pairs)
    th0 = pack(init, dt)
    # bounds: frequencies within a decade of the band, damping in [1e-5, 2], gain within e^+-40
    f = frf.f_hz
    lo = np.full(th0.size, -40.0)
    hi = np.full(th0.size, 40.0)
    f_idx = [1] + [3 + 4 * k for k in range(n_pairs)] + [5 + 4 * k for k in range(n_pairs)]
    z_idx = [2] + [4 + 4 * k for k in range(n_pairs)] + [6 + 4 * k for k in range(n_pairs)]
    lo[f_idx], hi[f_idx] = math.log(0.1 * f.min()), math.log(10.0 * f.max())
    lo[z_idx], hi[z_idx] = math.log(1e-5), math.log(2.0)
    # the delay may go slightly below 0 so an undelayed plant is not estimated on the bound
    lo[-1], hi[-1] = -0.5, max_delay_samples
    sol = ml_solve(frf, lambda th, ff, jac: model_response_jac(th, ff, dt, jac=jac), th0, lo, hi,
                   fit_delay=fit_delay, feedback=feedback, what=f"ML fit with {n_pairs} robot pair(s)")
    cov = sol.cov
    return MlFit(model=_unpack(sol.theta, np.nan_to_num(cov, nan=0.0) if fit_delay else cov, dt), theta=sol.theta,
                 cov=cov, chi2=sol.chi2, dof=sol.dof, n_pairs=n_pairs, success=sol.success, var_dof=sol.var_dof,
                 sum_r=sol.sum_r)


@dataclass(frozen=True, eq=False)
class MlSolution:
    """Optimum of :func:`ml_solve`: parameters, covariance (inflated by ``max(1, chi2/dof)``), fit statistics."""

    theta: np.ndarray
    cov: np.ndarray
    chi2: float
    dof: int
    success: bool
    var_dof: float
    sum_r: float
    n_lines: int


def ml_solve(frf: Frf, response_jac, th0: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, fit_delay: bool = True,
             feedback: np.ndarray | None = None, what: str = "ML fit", tol: float = 1e-12,
             max_nfev: int = 400) -> MlSolution:
    """Frequency-domain ML fit of any parameterized response (Gaussian or Student-t, see the module docstring).

    Parameters
    ----------
    frf : Frf
        Measured FRF with line variances (cut to the fit band).
    response_jac : callable
        ``response_jac(theta, f_hz, jac) -> (P, dP/dtheta or None)``, the model on the lines; the
        last entry of ``theta`` is the delay (held at ``th0[-1]`` when ``fit_delay`` is false).
    th0, lo, hi : ndarray, shape (p,)
        Start values and bounds.
    feedback : ndarray of complex, optional
        Known controller ``K`` on the lines: fit ``T = P / (1 - P K)`` to ``frf`` (see :func:`ml_fit`).
    what : str
        Name of the fit in error messages.
    tol, max_nfev : float, int
        ``xtol = ftol = gtol`` and the evaluation limit of ``scipy.optimize.least_squares``.
    """
    f = frf.f_hz
    H = frf.H
    finite = np.isfinite(frf.var) & (frf.var > 0)
    if np.count_nonzero(finite) < th0.size:
        raise SysidError(
            f"{what} needs at least {th0.size} lines with a finite variance; found {int(np.count_nonzero(finite))}"
        )
    f, H, inv_sd = f[finite], H[finite], 1.0 / np.sqrt(frf.var[finite] / 2.0)
    Kf = None if feedback is None else np.asarray(feedback, dtype=complex)[finite]
    free = np.ones(th0.size, dtype=bool)
    if not fit_delay:
        free[-1] = False
    th0 = np.asarray(th0, dtype=float)
    th0 = np.concatenate([np.clip(th0[:-1], lo[:-1] + 1e-6, hi[:-1] - 1e-6), th0[-1:]])

    def full(x: np.ndarray) -> np.ndarray:
        th = th0.copy()
        th[free] = x
        return th

    nu = float(frf.var_dof)
    if not nu > 2:
        raise SysidError(f"frf.var_dof (degrees of freedom of the line variances) must be > 2 or inf; found {nu!r}")
    student = not math.isinf(nu)
    t_mode = [student]  # the t objective (switched off for the Gaussian pre-fit)

    last: dict = {}

    def whitened(x: np.ndarray, jac: bool) -> tuple[np.ndarray, np.ndarray | None]:
        # e_k = (M_k - H_k) sqrt(2) / s_k: real and imaginary parts of unit variance, r_k = |e_k|^2.
        # The Jacobian is computed with every residual and kept for the jac call at the same x
        # (least_squares asks for both at each accepted point; the response shares most of the work)
        key = x.tobytes()
        if last.get("key") == key:
            P, dP = last["P"]
        else:
            P, dP = response_jac(full(x), f, True)
            last.update(key=key, P=(P, dP))
        if not jac:
            dP = None
        M = P if Kf is None else P / (1.0 - P * Kf)
        if dP is not None and Kf is not None:
            dP = dP / ((1.0 - P * Kf) ** 2)[:, None]
        return (M - H) * inv_sd, None if dP is None else dP[:, free] * inv_sd[:, None]

    def resid(x: np.ndarray) -> np.ndarray:
        e, _ = whitened(x, False)
        if t_mode[0]:
            # g_k = e_k sqrt(c(r_k)):  |g_k|^2 = nu ln(1 + r_k / nu)
            e = e * np.sqrt(_t_scale(np.abs(e) ** 2, nu)[0])
        return np.concatenate([e.real, e.imag])

    def jac(x: np.ndarray) -> np.ndarray:
        e, J = whitened(x, True)
        if t_mode[0]:
            # dg = sqrt(c) de + e c'(r) / (2 sqrt c) dr,  dr = 2 Re(conj(e) de)
            c, dc = _t_scale(np.abs(e) ** 2, nu)
            dr = 2.0 * np.real(np.conj(e)[:, None] * J)
            J = np.sqrt(c)[:, None] * J + (e * dc / (2.0 * np.sqrt(c)))[:, None] * dr
        return np.vstack([J.real, J.imag])

    x0 = np.clip(th0[free], lo[free] + 1e-9, hi[free] - 1e-9)
    opts = dict(jac=jac, bounds=(lo[free], hi[free]), method="trf", x_scale="jac", xtol=tol, ftol=tol,
                gtol=tol, max_nfev=max_nfev)
    if student:
        # the Gaussian fit first (fewer iterations from far away), then the t likelihood from its optimum
        t_mode[0] = False
        x0 = scipy.optimize.least_squares(resid, x0, **opts).x
        t_mode[0] = True
    sol = scipy.optimize.least_squares(resid, x0, **opts)
    theta = full(sol.x)
    chi2 = float(2.0 * sol.cost)
    dof = 2 * f.size - int(free.sum())
    if student:
        # Fisher information of the bivariate-t location: (nu + 2)/(nu + 4) J^T J (J of the Gaussian residual)
        e, Jc = whitened(sol.x, True)
        J = np.vstack([Jc.real, Jc.imag]) * math.sqrt((nu + 2.0) / (nu + 4.0))
        sum_r = float(np.sum(np.abs(e) ** 2))
    else:
        J, sum_r = sol.jac, chi2
    try:
        cov_free = np.linalg.pinv(J.T @ J)
    except np.linalg.LinAlgError:  # pragma: no cover - pinv is robust
        cov_free = np.full((free.sum(), free.sum()), np.nan)
    cov_free *= max(1.0, chi2 / max(dof, 1))
    cov = np.zeros((th0.size, th0.size))
    cov[np.ix_(free, free)] = cov_free
    if not fit_delay:
        cov[-1, -1] = np.nan
    return MlSolution(theta=theta, cov=cov, chi2=chi2, dof=dof, success=bool(sol.success), var_dof=nu, sum_r=sum_r,
                      n_lines=int(f.size))
