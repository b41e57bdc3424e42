"""Kalman filter and smoother over the replay plant, with the robot motion as an unknown input.

Per DOF, in scaled units (``scale`` = 1e6: µm or µrad, so the Riccati equation is well conditioned),
the state is ``z = [x_T (n_T), d, d' T, d'' T^2]``: the transmissibility's states driven by the
robot motion ``d`` at the tool, and ``d`` modelled as a white-jerk process (time derivatives scaled
by the sample time ``T`` so all entries are in µm):

    x_T[k+1] = A_T x_T[k] + B_T d[k]                     (ZOH of T(s), see replay.plant)
    [d, d'T, d''T^2][k+1] = F_d [..][k] + v[k],   F_d = [[1, 1, 1/2], [0, 1, 1], [0, 0, 1]]
    Q_d = q [[1/20, 1/8, 1/6], [1/8, 1/3, 1/2], [1/6, 1/2, 1]]          (white jerk, q in µm^2)
    y[k] = H z[k] + n[k],   n ~ N(0, R)

``H`` picks ``d`` for a reference run (springs blocked: the sensors read the robot motion; the
unobserved T states are then left out of the filter and the smoothed ``d`` is run through ``T``)
and the open-loop tool motion ``w = C_T x_T`` for a stabilized run, whose measurement first has
the known actuator response ``P u`` removed. The filter runs with the converged (steady-state) gain

    P = F P F' - F P H' (H P H' + R)^-1 H P F' + Q        (DARE, predicted covariance)
    K = P H' (H P H' + R)^-1,   P_f = (I - K H) P        (gain, filtered covariance)
    G = P_f F' P^-1                                        (RTS smoother gain)

which equals the time-varying filter after its transient (tests check this against filterpy).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
import scipy.linalg
import scipy.optimize

from esu.core.plant import DofModel, StateSpaceArrays
from replay.errors import ReplayDataError, ReplayInputError
from replay.plant import transmissibility_discrete

__all__ = ["SCALE", "KalmanModel", "kalman_model", "steady_state", "SteadyState", "fixed_gain_filter",
           "fixed_gain_smoother", "log_likelihood", "fit_process_noise", "tool_motion"]

#: internal scale of the filter: m -> µm (rad -> µrad)
SCALE = 1e6


@dataclass(frozen=True, eq=False)
class KalmanModel:
    """Linear Gaussian model ``z[k+1] = F z[k] + v``, ``y = H z + n`` in scaled units.

    Shapes: ``F (n, n)``, ``H (1, n)``, ``Q (n, n)``, ``R (1, 1)``; ``d_row (1, n)`` extracts the
    robot motion ``d``. For a stabilized run ``n = n_T + 3`` and ``w_row (1, n)`` extracts the
    open-loop tool motion ``w = C_T x_T``; for a reference run the T states are not observed, so the
    filter carries only the three robot-motion states (``n = 3``, ``w_row = None``) and
    :func:`tool_motion` runs the smoothed ``d`` through ``T`` (the discrete ``T`` below).
    """

    F: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    w_row: np.ndarray | None
    d_row: np.ndarray
    T: StateSpaceArrays


def kalman_model(dof: DofModel, fs_hz: float, q: float, r: float, *, blocked: bool) -> KalmanModel:
    """The model of one DOF.

    Parameters
    ----------
    dof : DofModel
        Identified plant of the DOF (its platform mode gives ``T``).
    fs_hz : float
        Sample rate [Hz].
    q : float
        White-jerk intensity in scaled units [µm^2 per sample] (> 0).
    r : float
        Measurement noise variance of the DOF in scaled units [µm^2] (> 0).
    blocked : bool
        ``True`` for a reference run (measure ``d``), ``False`` for a stabilized run (measure ``w``).
    """
    if not (q > 0 and math.isfinite(q)) or not (r > 0 and math.isfinite(r)):
        raise ReplayInputError(f"process noise q and measurement noise r must be > 0; found q={q!r}, r={r!r}")
    T = transmissibility_discrete(dof, fs_hz)
    nt = 0 if blocked else T.A.shape[0]
    n = nt + 3
    F = np.zeros((n, n))
    if nt:
        F[:nt, :nt] = T.A
        F[:nt, nt] = T.B[:, 0]
    F[nt:, nt:] = [[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]
    Q = np.zeros((n, n))
    Q[nt:, nt:] = q * np.array([[1 / 20, 1 / 8, 1 / 6], [1 / 8, 1 / 3, 1 / 2], [1 / 6, 1 / 2, 1.0]])
    d_row = np.zeros((1, n))
    d_row[0, nt] = 1.0
    if blocked:
        return KalmanModel(F, d_row.copy(), Q, np.array([[r]]), None, d_row, T)
    w_row = np.zeros((1, n))
    w_row[0, :nt] = T.C[0]
    return KalmanModel(F, w_row.copy(), Q, np.array([[r]]), w_row, d_row, T)


def _static_state(T: StateSpaceArrays, d0: float) -> np.ndarray:
    """State of ``T`` at rest under the constant input ``d0``: ``(I - A) x = B d0``."""
    nt = T.A.shape[0]
    return np.linalg.solve(np.eye(nt) - T.A, T.B[:, 0] * d0)


def tool_motion(km: KalmanModel, z: np.ndarray) -> np.ndarray:
    """Open-loop tool motion ``w (N,)`` from (smoothed) states ``z (N, n)`` (scaled units).

    Stabilized-run model: ``w = C_T x_T``. Reference-run model: ``d`` through ``T`` from its static
    state at ``d[0]``.
    """
    if km.w_row is not None:
        return z @ km.w_row[0]
    col = int(np.argmax(km.d_row[0]))
    T = km.T
    c = np.ascontiguousarray
    out = np.empty(z.shape[0])
    _siso_column_sim(T.A.shape[0])(c(T.A), c(T.B[:, 0]), c(T.C[0]), _static_state(T, float(z[0, col])), z, col, out)
    return out


@functools.lru_cache(maxsize=None)
def _siso_column_sim(n: int):
    """Compiled SISO simulation for state order ``n`` (a compile-time constant: unrolled products)."""

    @numba.njit(cache=True)
    def sim(A, b, c, x0, z, col, out):  # pragma: no cover - compiled
        """``x[k+1] = A x + b z[k, col]``, ``out[k] = c . x[k]`` (strictly proper SISO, from ``x0``)."""
        x = x0.copy()
        xn = np.zeros(n)
        for k in range(z.shape[0]):
            acc = 0.0
            for j in range(n):
                acc += c[j] * x[j]
            out[k] = acc
            u = z[k, col]
            for i in range(n):
                acc = b[i] * u
                for j in range(n):
                    acc += A[i, j] * x[j]
                xn[i] = acc
            for i in range(n):
                x[i] = xn[i]

    return sim


@dataclass(frozen=True, eq=False)
class SteadyState:
    """Converged covariances and gains: ``P`` (predicted), ``P_f`` (filtered), ``K``, ``G``, ``S``."""

    P: np.ndarray
    P_f: np.ndarray
    K: np.ndarray
    G: np.ndarray
    S: float


def steady_state(km: KalmanModel) -> SteadyState:
    """Solve the DARE for the predicted covariance and form the filter and smoother gains."""
    try:
        P = scipy.linalg.solve_discrete_are(km.F.T, km.H.T, km.Q, km.R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ReplayInputError(f"the Kalman Riccati equation has no stabilizing solution: {exc}") from exc
    P = 0.5 * (P + P.T)
    S = float((km.H @ P @ km.H.T + km.R)[0, 0])
    K = P @ km.H.T / S
    P_f = (np.eye(P.shape[0]) - K @ km.H) @ P
    G = np.linalg.solve(P.T, (P_f @ km.F.T).T).T  # G = P_f F' P^-1
    return SteadyState(P, P_f, K, G, S)


@numba.njit(cache=True, inline="always")
def _predict(F, zf, nt, zp):  # pragma: no cover - compiled
    """``zp = F zf`` using the structure ``F = [[A_T, B_T e_d'], [0, F_d]]``."""
    d = zf[nt]
    for i in range(nt):  # x_T <- A_T x_T + B_T d
        acc = F[i, nt] * d
        for j in range(nt):
            acc += F[i, j] * zf[j]
        zp[i] = acc
    v = zf[nt + 1]
    a = zf[nt + 2]
    zp[nt] = d + v + 0.5 * a  # white-jerk model (derivatives scaled by T)
    zp[nt + 1] = v + a
    zp[nt + 2] = a


@functools.lru_cache(maxsize=None)
def _kernels(n: int):
    """Compiled fixed-gain filter and RTS smoother for state order ``n`` (compile-time constant,
    so the small products unroll; compiled once per order and cached on disk)."""
    nt = n - 3

    @numba.njit(cache=True)
    def filt(F, H, K, y, z0, z_f, z_p, store_filtered, store_pred):  # pragma: no cover - compiled
        """Fixed-gain filter; fills ``z_f`` / ``z_p`` when asked (else they may be 1-row dummies);
        returns the innovation energy ``sum(nu^2)``."""
        zp = z0.copy()
        zf = np.zeros(n)
        ss = 0.0
        for k in range(y.shape[0]):
            innov = y[k]
            for j in range(n):
                innov -= H[0, j] * zp[j]
            ss += innov * innov
            for j in range(n):
                if store_pred:
                    z_p[k, j] = zp[j]
                zf[j] = zp[j] + K[j, 0] * innov
                if store_filtered:
                    z_f[k, j] = zf[j]
            _predict(F, zf, nt, zp)
        return ss

    @numba.njit(cache=True)
    def smooth(F, G, z):  # pragma: no cover - compiled
        """RTS backward pass over filtered states ``z`` (overwritten by the smoothed ones):
        ``z_s[k] = z_f[k] + G (z_s[k+1] - F z_f[k])`` (``F z_f[k]`` recomputed, not stored)."""
        N = z.shape[0]
        zp = np.zeros(n)
        diff = np.zeros(n)
        for k in range(N - 2, -1, -1):
            _predict(F, z[k], nt, zp)
            for i in range(n):
                diff[i] = z[k + 1, i] - zp[i]
            for i in range(n):
                acc = z[k, i]
                for j in range(n):
                    acc += G[i, j] * diff[j]
                z[k, i] = acc

    return filt, smooth


def _initial_state(km: KalmanModel, y0: float) -> np.ndarray:
    # at rest on the first reading: d = y0 and (stabilized-run model) T in its static state
    n = km.F.shape[0]
    nt = n - 3
    z0 = np.zeros(n)
    if nt:
        z0[:nt] = _static_state(km.T, y0)
    z0[nt] = y0
    return z0


def _checked(y: np.ndarray) -> np.ndarray:
    y = np.ascontiguousarray(np.asarray(y, dtype=float))
    if y.ndim != 1 or y.size < 2 or not np.all(np.isfinite(y)):
        raise ReplayDataError(f"a finite measurement of shape (n,) with n >= 2 expected; found shape {y.shape}")
    return y


def fixed_gain_filter(km: KalmanModel, ss: SteadyState, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state Kalman filter over ``y (N,)`` (scaled units).

    Returns the filtered and the predicted states, both ``(N, n)``.
    """
    y = _checked(y)
    n = km.F.shape[0]
    z_f = np.empty((y.size, n))
    z_p = np.empty((y.size, n))
    filt, _ = _kernels(n)
    filt(km.F, km.H, ss.K, y, _initial_state(km, float(y[0])), z_f, z_p, True, True)
    return z_f, z_p


def fixed_gain_smoother(km: KalmanModel, ss: SteadyState, y: np.ndarray) -> np.ndarray:
    """Steady-state Rauch-Tung-Striebel smoother over ``y (N,)``; returns ``(N, n)`` states.

    One state history is kept: the forward pass writes the filtered states, the backward pass
    overwrites them with the smoothed ones.
    """
    y = _checked(y)
    z = np.empty((y.size, km.F.shape[0]))
    filt, smooth = _kernels(km.F.shape[0])
    filt(km.F, km.H, ss.K, y, _initial_state(km, float(y[0])), z, z[:1], True, False)
    smooth(km.F, ss.G, z)
    return z


def log_likelihood(km: KalmanModel, ss: SteadyState, y: np.ndarray) -> float:
    """Gaussian log-likelihood of ``y`` from the innovations ``nu = y - H z_pred`` (steady ``S``)."""
    y = _checked(y)
    dummy = np.zeros((1, km.F.shape[0]))
    filt, _ = _kernels(km.F.shape[0])
    e = filt(km.F, km.H, ss.K, y, _initial_state(km, float(y[0])), dummy, dummy, False, False)
    return float(-0.5 * (e / ss.S + y.size * math.log(2 * math.pi * ss.S)))


def fit_process_noise(
    dof: DofModel, fs_hz: float, y: np.ndarray | list[np.ndarray], r: float, *, blocked: bool, bounds: tuple[float, float] = (1e-14, 1e6)
) -> float:
    """Maximum-likelihood white-jerk intensity ``q`` [µm^2 per sample] for measurement ``y`` (scaled).

    ``y`` is one record ``(n,)`` or a list of segments whose log-likelihoods add up.

    A coarse grid (every three decades) finds the bracket, a bounded scalar search on ``log10 q``
    refines it to about 0.1 decades.
    """

    segments = [np.asarray(s, dtype=float) for s in (y if isinstance(y, (list, tuple)) else [y])]

    def nll(log_q: float) -> float:
        km = kalman_model(dof, fs_hz, 10.0**log_q, r, blocked=blocked)
        ss = steady_state(km)
        return -sum(log_likelihood(km, ss, s) for s in segments)

    lo, hi = math.log10(bounds[0]), math.log10(bounds[1])
    grid = np.arange(lo, hi + 1e-9, 3.0)
    vals = [nll(g) for g in grid]
    i = int(np.argmin(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = scipy.optimize.minimize_scalar(nll, bounds=(a, b), method="bounded", options={"xatol": 0.1})
    return float(10.0 ** res.x)
