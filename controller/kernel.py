"""The stabilizer over whole arrays in a compiled loop (numba, ``cache=True``).

:func:`run_stabilizer_kernel` performs exactly the sample of
:func:`controller.stabilizer.stabilizer_step` (same operations, same order) on plain arrays of
:class:`controller.StabilizerMatrices`, for open-loop stepping of long records; the tests prove
both give the same output, and the C header's step function (``controller.export``) mirrors it.
"""

from __future__ import annotations

import numba
import numpy as np

from controller.matrices import StabilizerMatrices
from controller.stabilizer import StabilizerState

__all__ = ["run_stabilizer_kernel", "run_stabilizer"]


@numba.njit(cache=True)
def run_stabilizer_kernel(
    A, B, C, D, sensor, alloc, alloc_inv, kf, f_peak, f_rms, thermal_a, thermal_limit, ramp_step, ii,
    transfer_integrator, u_limit, integrator_active,
    x, delay, p, hold, f_last, alpha, enabled,
    x_l, x_r, tau_d, phi_d, enable,
    i_out, sat_out, over_out,
):  # pragma: no cover - compiled
    """Run ``N`` samples; the state ``x (2, 3)``, ``delay (n, 2)``, ``p, hold, f_last (2,)`` is updated in place.

    ``enable (N,)`` (uint8) switches the controller per sample; ``alpha`` is the output scale at
    entry. Fills ``i_out (N, 2)`` [A], ``sat_out (N,)`` and ``over_out (N,)`` (uint8: any actuator
    saturated / above ``f_rms``). Returns the final ``alpha``.
    """
    N = x_l.shape[0]
    n_d = delay.shape[0]
    nk = A.shape[1]
    y = np.zeros(2)
    r = np.zeros(2)
    e = np.zeros(2)
    u = np.zeros(2)
    f_cmd = np.zeros(2)
    f_sat = np.zeros(2)
    u_sat = np.zeros(2)
    x_new = np.zeros((2, nk))
    out = np.zeros(2)
    for k in range(N):
        enabled = enable[k] != 0
        # y = Phi [x_l, x_r]  (eq. 2)
        for j in range(2):
            y[j] = sensor[j, 0] * x_l[k] + sensor[j, 1] * x_r[k]
        r[0] = tau_d[k]
        r[1] = phi_d[k]
        for j in range(2):
            e[j] = r[j] - y[j]
            acc = 0.0
            for i in range(nk):
                acc += C[j, i] * x[j, i]
            u[j] = acc + D[j, 0] * r[j] + D[j, 1] * y[j]
        if transfer_integrator:
            if enabled:
                if alpha < 1.0:  # bumpless start: the integrator takes up the difference
                    t0 = alpha * hold[0]
                    t1 = alpha * hold[1]
                    for j in range(2):
                        if integrator_active[j]:
                            t_j = alloc_inv[j, 0] * t0 + alloc_inv[j, 1] * t1
                            xi = min(max(x[j, ii] + (t_j - u[j]), -u_limit[j]), u_limit[j])
                            u[j] = u[j] + (xi - x[j, ii])
                            x[j, ii] = xi
                alpha = 1.0
            else:
                if alpha >= 1.0:
                    hold[0] = f_last[0]
                    hold[1] = f_last[1]
                alpha = max(0.0, alpha - ramp_step)
        else:
            if enabled:
                alpha = min(1.0, alpha + ramp_step)
            else:
                alpha = max(0.0, alpha - ramp_step)
        for i in range(2):
            f_cmd[i] = alloc[i, 0] * u[0] + alloc[i, 1] * u[1]
        any_sat = False
        for i in range(2):
            lim = f_rms if (thermal_limit and p[i] > f_rms * f_rms) else f_peak
            f_sat[i] = min(max(f_cmd[i], -lim), lim)
            if f_sat[i] != f_cmd[i]:
                any_sat = True
        for j in range(2):
            u_sat[j] = alloc_inv[j, 0] * f_sat[0] + alloc_inv[j, 1] * f_sat[1]
        for j in range(2):
            for i in range(nk):
                acc = 0.0
                for m in range(nk):
                    acc += A[j, i, m] * x[j, m]
                x_new[j, i] = acc + (B[j, i, 0] * r[j] + B[j, i, 1] * y[j])
        if any_sat:
            for j in range(2):
                if (u[j] - u_sat[j]) * e[j] > 0.0:
                    x_new[j, ii] = x[j, ii]
        applied = enabled if transfer_integrator else alpha > 0.0
        if not applied:
            x_new[0, ii] = 0.0
            x_new[1, ii] = 0.0
        for j in range(2):
            for i in range(nk):
                x[j, i] = x_new[j, i]
        any_over = False
        for i in range(2):
            if transfer_integrator and not enabled:
                fo = alpha * hold[i]
            else:
                fo = alpha * f_sat[i]
            f_last[i] = fo
            p[i] = thermal_a * p[i] + (1.0 - thermal_a) * fo * fo
            if p[i] > f_rms * f_rms:
                any_over = True
            if n_d > 0:
                out[i] = delay[0, i]
            else:
                out[i] = fo
            f_sat[i] = fo
        if n_d > 0:
            for m in range(n_d - 1):
                delay[m, 0] = delay[m + 1, 0]
                delay[m, 1] = delay[m + 1, 1]
            delay[n_d - 1, 0] = f_sat[0]
            delay[n_d - 1, 1] = f_sat[1]
        i_out[k, 0] = out[0] / kf[0]
        i_out[k, 1] = out[1] / kf[1]
        sat_out[k] = 1 if (any_sat and applied) else 0
        over_out[k] = 1 if any_over else 0
    return alpha


def run_stabilizer(
    m: StabilizerMatrices,
    state: StabilizerState,
    x_l: np.ndarray,
    x_r: np.ndarray,
    tau_d: np.ndarray | None = None,
    phi_d: np.ndarray | None = None,
    enable: np.ndarray | None = None,
) -> tuple[StabilizerState, np.ndarray, np.ndarray, np.ndarray]:
    """Step the stabilizer over arrays of shape (N,) in compiled code.

    Returns
    -------
    state : StabilizerState
        The state after the last sample (``state`` itself is not modified).
    i_des : ndarray, shape (N, 2)
        Desired currents [A] (left, right).
    saturated, overload : ndarray of bool, shape (N,)
    """
    x_l = np.ascontiguousarray(x_l, dtype=float).reshape(-1)
    x_r = np.ascontiguousarray(x_r, dtype=float).reshape(-1)
    N = x_l.size
    if x_r.size != N:
        from controller.errors import ControllerError

        raise ControllerError(f"x_l and x_r need the same length; found {N} and {x_r.size}")
    tau_d = np.zeros(N) if tau_d is None else np.ascontiguousarray(np.broadcast_to(tau_d, (N,)), dtype=float)
    phi_d = np.zeros(N) if phi_d is None else np.ascontiguousarray(np.broadcast_to(phi_d, (N,)), dtype=float)
    if enable is None:
        enable = np.full(N, 1 if state.enabled else 0, dtype=np.uint8)
    enable = np.ascontiguousarray(np.broadcast_to(enable, (N,)), dtype=np.uint8)
    x, delay, p, hold, f_last = state.arrays()
    i_out = np.zeros((N, 2))
    sat = np.zeros(N, dtype=np.uint8)
    over = np.zeros(N, dtype=np.uint8)
    alpha = run_stabilizer_kernel(
        m.A, m.B, m.C, m.D, m.sensor, m.alloc, m.alloc_inv, m.kf, m.f_peak_n, m.f_rms_n, m.thermal_a,
        m.thermal_limit, m.ramp_step, m.integrator_state,
        bool(m.transfer_integrator), m.u_limit, m.integrator_active,
        x, delay, p, hold, f_last, float(state.alpha), bool(state.enabled),
        x_l, x_r, tau_d, phi_d, enable, i_out, sat, over,
    )
    new = StabilizerState(
        x=(tuple(x[0].tolist()), tuple(x[1].tolist())),
        delay=tuple((float(a), float(b)) for a, b in delay),
        p=(float(p[0]), float(p[1])), alpha=float(alpha), enabled=bool(enable[-1]) if N else state.enabled,
        n_saturated=state.n_saturated + int(sat.sum()), n_overload=state.n_overload + int(over.sum()),
        hold=(float(hold[0]), float(hold[1])), f_last=(float(f_last[0]), float(f_last[1])),
    )
    return new, i_out, sat.astype(bool), over.astype(bool)
