"""Compiled fixed-step loops (numba, cached): discrete state-space simulation open and closed loop."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ss_simulate", "closed_loop_simulate"]


@njit(cache=True)
def _step(A, B, x, u, out):  # pragma: no cover - compiled
    # out = A x + B u, then x <- out
    n = A.shape[0]
    for i in range(n):
        s = B[i, 0] * u
        for j in range(n):
            s += A[i, j] * x[j]
        out[i] = s
    for i in range(n):
        x[i] = out[i]


@njit(cache=True)
def _out(C, D, x, u):  # pragma: no cover - compiled
    acc = D[0, 0] * u
    for i in range(x.shape[0]):
        acc += C[0, i] * x[i]
    return acc


@njit(cache=True)
def _ss_sim(A, B, C, D, u, x0):  # pragma: no cover - compiled
    N = u.shape[0]
    y = np.empty(N)
    x = x0.copy()
    xn = np.empty(A.shape[0])
    for k in range(N):
        y[k] = _out(C, D, x, u[k])
        _step(A, B, x, u[k], xn)
    return y


def ss_simulate(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, u: np.ndarray,
                x0: np.ndarray | None = None) -> np.ndarray:
    """Simulate a SISO discrete system ``x[k+1] = A x + B u, y = C x + D u``.

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (n, n), (n, 1), (1, n), (1, 1)
    u : ndarray, shape (N,)
    x0 : ndarray, shape (n,), optional (zeros)

    Returns
    -------
    ndarray, shape (N,)
    """
    A = np.ascontiguousarray(A, dtype=float)
    x0 = np.zeros(A.shape[0]) if x0 is None else np.asarray(x0, dtype=float)
    return _ss_sim(A, np.ascontiguousarray(B, dtype=float), np.ascontiguousarray(C, dtype=float),
                   np.ascontiguousarray(D, dtype=float), np.ascontiguousarray(u, dtype=float), x0)


@njit(cache=True)
def _cl_sim(Ap, Bp, Cp, Ak, Bk, Ck, Dk, r, v, d):  # pragma: no cover - compiled
    n = Ap.shape[0]
    m = Ak.shape[0]
    N = r.shape[0]
    y = np.empty(N)
    u = np.empty(N)
    xp = np.zeros(n)
    xk = np.zeros(m)
    tmp_p = np.empty(n)
    tmp_k = np.empty(m)
    Dp = np.zeros((1, 1))
    for k in range(N):
        # measured output (strictly proper plant) plus sensor noise
        yk = v[k] + _out(Cp, Dp, xp, 0.0)
        y[k] = yk
        # controller output from the measurement (its delay is part of the controller state)
        uk = r[k] + _out(Ck, Dk, xk, yk)
        u[k] = uk
        _step(Ak, Bk, xk, yk, tmp_k)
        _step(Ap, Bp, xp, uk + d[k], tmp_p)
    return u, y


def closed_loop_simulate(plant, controller, r: np.ndarray, v: np.ndarray, d: np.ndarray | None = None):
    """Closed loop ``u = r + K(y_meas)``, ``y_meas = P u + v`` (both discrete, same sample time).

    Parameters
    ----------
    plant : StateSpaceArrays
        Strictly proper discrete plant (``D = 0``), input force, output DOF.
    controller : StateSpaceArrays
        Discrete controller from the measured DOF to the force (sign included: ``u = r + K y``).
    r : ndarray, shape (N,)
        Injected excitation force.
    v : ndarray, shape (N,)
        Sensor noise added to the measured output.
    d : ndarray, shape (N,), optional
        Input disturbance force (not seen in ``u``).

    Returns
    -------
    u, y_meas : ndarray, shape (N,)
    """
    f = lambda M: np.ascontiguousarray(M, dtype=float)  # noqa: E731
    r = f(r)
    d = np.zeros_like(r) if d is None else f(d)
    return _cl_sim(f(plant.A), f(plant.B), f(plant.C), f(controller.A), f(controller.B), f(controller.C),
                   f(controller.D), r, f(v), d)
