"""Export of the discrete stabilizer for a real-time target: a self-contained C header.

The header holds the coefficients as ``static const`` arrays (per DOF ``A[2][3][3]``,
``B[2][3][2]``, ``C[2][3]``, ``D[2][2]``, sensor transform, allocation), the sample time, the
limits, and a ``static inline`` step function that performs exactly the sample of
:func:`controller.stabilizer.stabilizer_step` (same operations in the same order), so the
target and the Python model agree to rounding; and the structs of the UDP packet layout that
``esu record`` reads (:mod:`logging_io.packet`), for the target's sending code.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from controller.config import ControllerConfig
from controller.matrices import StabilizerMatrices, stabilizer_matrices

__all__ = ["c_header", "matrices_to_dict"]


def _lit(v: float) -> str:
    """A C double literal that round-trips exactly (Python's shortest repr)."""
    s = repr(float(v))
    return s if any(c in s for c in ".eE") else s + ".0"


def _arr(a: np.ndarray) -> str:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return "{" + ", ".join(_lit(v) for v in a) + "}"
    return "{" + ", ".join(_arr(x) for x in a) + "}"


def matrices_to_dict(m: StabilizerMatrices) -> dict[str, Any]:
    """The discrete matrices and limits as plain JSON-ready values."""
    return {
        "schema": "esu.StabilizerMatrices",
        "schema_version": "1.0",
        "dt": m.dt,
        "A": m.A.tolist(),
        "B": m.B.tolist(),
        "C": m.C.tolist(),
        "D": m.D.tolist(),
        "sensor": m.sensor.tolist(),
        "alloc": m.alloc.tolist(),
        "alloc_inv": m.alloc_inv.tolist(),
        "kf": m.kf.tolist(),
        "f_peak_n": m.f_peak_n,
        "f_rms_n": m.f_rms_n,
        "thermal_a": m.thermal_a,
        "thermal_limit": bool(m.thermal_limit),
        "ramp_step": m.ramp_step,
        "transfer_integrator": bool(m.transfer_integrator),
        "u_limit": m.u_limit.tolist(),
        "integrator_active": [bool(v) for v in m.integrator_active],
        "delay_samples": m.delay_samples,
        "integrator_state": m.integrator_state,
    }


_STEP = r"""
typedef struct {
    double x[2][ESU_CTRL_NX];                   /* per DOF: integrator [N or N m], eta, eta'/omega_c */
    double delay[ESU_CTRL_DELAY_BUF][2];        /* forces [N] waiting to be output, oldest first */
    double p[2];                                /* thermal monitor: mean of F^2 [N^2] */
    double alpha;                               /* output scale 0..1 (enable/disable ramp) */
    double hold[2];                             /* forces [N] frozen at disable (integrator transfer) */
    double f_last[2];                           /* forces [N] computed at the previous sample */
    int enabled;
    unsigned long n_saturated, n_overload;
} esu_ctrl_state;

/* Rest state: zero filters, empty delay line, cold actuators. */
static inline void esu_ctrl_init(esu_ctrl_state *s, int enabled)
{
    int i, j;
    for (j = 0; j < 2; ++j) {
        for (i = 0; i < ESU_CTRL_NX; ++i) s->x[j][i] = 0.0;
        s->p[j] = 0.0;
        s->hold[j] = 0.0;
        s->f_last[j] = 0.0;
    }
    for (i = 0; i < ESU_CTRL_DELAY_BUF; ++i) { s->delay[i][0] = 0.0; s->delay[i][1] = 0.0; }
    s->alpha = enabled ? 1.0 : 0.0;
    s->enabled = enabled ? 1 : 0;
    s->n_saturated = 0; s->n_overload = 0;
}

/* One sample: sensor readings x_l, x_r [m], setpoints tau_d [m], phi_d [rad] ->
   desired currents i_des[2] [A] (left, right). saturated / overload (may be NULL) get flags. */
static inline void esu_ctrl_step(esu_ctrl_state *s, double x_l, double x_r, double tau_d, double phi_d,
                                 double i_des[2], int *saturated, int *overload)
{
    double y[2], r[2], e[2], u[2], f_cmd[2], f_sat[2], u_sat[2], f_out[2], out[2], x_new[2][ESU_CTRL_NX];
    double lim, acc, f2 = ESU_CTRL_F_RMS_N * ESU_CTRL_F_RMS_N;
    int i, j, m, any_sat = 0, any_over = 0, applied;
    for (j = 0; j < 2; ++j)                                   /* eq. 2: y = Phi [x_l, x_r] */
        y[j] = ESU_CTRL_SENSOR[j][0] * x_l + ESU_CTRL_SENSOR[j][1] * x_r;
    r[0] = tau_d; r[1] = phi_d;
    for (j = 0; j < 2; ++j) {                                 /* u_j = C_j x_j + D_j [r_j, y_j] */
        e[j] = r[j] - y[j];
        acc = 0.0;
        for (i = 0; i < ESU_CTRL_NX; ++i) acc += ESU_CTRL_C[j][i] * s->x[j][i];
        u[j] = acc + ESU_CTRL_D[j][0] * r[j] + ESU_CTRL_D[j][1] * y[j];
    }
    if (ESU_CTRL_TRANSFER_INTEGRATOR) {                       /* bumpless transfer */
        if (s->enabled) {
            if (s->alpha < 1.0) {                             /* start at the current output */
                double t0 = s->alpha * s->hold[0], t1 = s->alpha * s->hold[1], t_j, xi;
                for (j = 0; j < 2; ++j) if (ESU_CTRL_I_ACTIVE[j]) {
                    t_j = ESU_CTRL_ALLOC_INV[j][0] * t0 + ESU_CTRL_ALLOC_INV[j][1] * t1;
                    xi = s->x[j][ESU_CTRL_II] + (t_j - u[j]);
                    xi = xi < -ESU_CTRL_U_LIMIT[j] ? -ESU_CTRL_U_LIMIT[j] : (xi > ESU_CTRL_U_LIMIT[j] ? ESU_CTRL_U_LIMIT[j] : xi);
                    u[j] = u[j] + (xi - s->x[j][ESU_CTRL_II]);
                    s->x[j][ESU_CTRL_II] = xi;
                }
            }
            s->alpha = 1.0;
        } else {                                              /* cut; ramp the last output down */
            if (s->alpha >= 1.0) { s->hold[0] = s->f_last[0]; s->hold[1] = s->f_last[1]; }
            s->alpha -= ESU_CTRL_RAMP_STEP; if (s->alpha < 0.0) s->alpha = 0.0;
        }
    } else if (s->enabled) { s->alpha += ESU_CTRL_RAMP_STEP; if (s->alpha > 1.0) s->alpha = 1.0; }
    else { s->alpha -= ESU_CTRL_RAMP_STEP; if (s->alpha < 0.0) s->alpha = 0.0; }
    for (i = 0; i < 2; ++i) f_cmd[i] = ESU_CTRL_ALLOC[i][0] * u[0] + ESU_CTRL_ALLOC[i][1] * u[1];
    for (i = 0; i < 2; ++i) {                                 /* per-actuator saturation */
        lim = (ESU_CTRL_THERMAL_LIMIT && s->p[i] > f2) ? ESU_CTRL_F_RMS_N : ESU_CTRL_F_PEAK_N;
        f_sat[i] = f_cmd[i] < -lim ? -lim : (f_cmd[i] > lim ? lim : f_cmd[i]);
        if (f_sat[i] != f_cmd[i]) any_sat = 1;
    }
    for (j = 0; j < 2; ++j) u_sat[j] = ESU_CTRL_ALLOC_INV[j][0] * f_sat[0] + ESU_CTRL_ALLOC_INV[j][1] * f_sat[1];
    for (j = 0; j < 2; ++j)                                   /* x_j <- A_j x_j + B_j [r_j, y_j] */
        for (i = 0; i < ESU_CTRL_NX; ++i) {
            acc = 0.0;
            for (m = 0; m < ESU_CTRL_NX; ++m) acc += ESU_CTRL_A[j][i][m] * s->x[j][m];
            x_new[j][i] = acc + (ESU_CTRL_B[j][i][0] * r[j] + ESU_CTRL_B[j][i][1] * y[j]);
        }
    if (any_sat)                                              /* anti-windup: conditional integration */
        for (j = 0; j < 2; ++j)
            if ((u[j] - u_sat[j]) * e[j] > 0.0) x_new[j][ESU_CTRL_II] = s->x[j][ESU_CTRL_II];
    applied = ESU_CTRL_TRANSFER_INTEGRATOR ? s->enabled : (s->alpha > 0.0);
    if (!applied) { x_new[0][ESU_CTRL_II] = 0.0; x_new[1][ESU_CTRL_II] = 0.0; }
    for (j = 0; j < 2; ++j) for (i = 0; i < ESU_CTRL_NX; ++i) s->x[j][i] = x_new[j][i];
    for (i = 0; i < 2; ++i) {                                 /* thermal monitor on the applied force */
        f_out[i] = (ESU_CTRL_TRANSFER_INTEGRATOR && !s->enabled) ? s->alpha * s->hold[i] : s->alpha * f_sat[i];
        s->f_last[i] = f_out[i];
        s->p[i] = ESU_CTRL_THERMAL_A * s->p[i] + (1.0 - ESU_CTRL_THERMAL_A) * f_out[i] * f_out[i];
        if (s->p[i] > f2) any_over = 1;
    }
    if (ESU_CTRL_DELAY_SAMPLES > 0) {                         /* computation delay */
        out[0] = s->delay[0][0]; out[1] = s->delay[0][1];
        for (m = 0; m + 1 < ESU_CTRL_DELAY_SAMPLES; ++m) { s->delay[m][0] = s->delay[m + 1][0]; s->delay[m][1] = s->delay[m + 1][1]; }
        s->delay[ESU_CTRL_DELAY_BUF - 1][0] = f_out[0]; s->delay[ESU_CTRL_DELAY_BUF - 1][1] = f_out[1];
    } else { out[0] = f_out[0]; out[1] = f_out[1]; }
    i_des[0] = out[0] / ESU_CTRL_KF[0];
    i_des[1] = out[1] / ESU_CTRL_KF[1];
    if (any_sat && applied) s->n_saturated++;
    if (any_over) s->n_overload++;
    if (saturated) *saturated = any_sat;
    if (overload) *overload = any_over;
}
"""


def _packet_struct() -> str:
    """The UDP packet layout `esu record` reads (from logging_io.packet, the one definition of it)."""
    from logging_io.packet import c_struct

    return c_struct()


def c_header(config: ControllerConfig, *, guard: str = "ESU_CONTROLLER_H") -> str:
    """The C header text for ``config`` (C99; no dependencies; ``#include`` it once per program)."""
    m = stabilizer_matrices(config)
    nd = m.delay_samples
    lines = [
        "/* ESU stabilizer (PI + PPF per DOF), discrete coefficients for a real-time target.",
        " * Generated by `esu export --c-header` from a controller.ControllerConfig; do not edit.",
        f" * fs = {config.fs_hz} Hz, PPF discretization: {config.discretization}"
        + (" (prewarped at omega_c)" if config.discretization == "tustin" else "")
        + f", computation delay {nd} sample(s).",
        " * Per DOF j (0 = tau, 1 = phi), inputs w = [r_j, y_j]: x[k+1] = A x + B w, u = C x + D w;",
        " * forces F = ALLOC u [N] (saturated per actuator), currents i = F / KF [A].",
        " * Config JSON: " + json.dumps(config.to_dict(), separators=(",", ":")).replace("*/", "* /"),
        " */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        '#define ESU_CTRL_SCHEMA_VERSION "1.0"',
        f"#define ESU_CTRL_FS_HZ {_lit(config.fs_hz)}",
        f"#define ESU_CTRL_DT {_lit(m.dt)}",
        f"#define ESU_CTRL_NX {m.A.shape[1]}",
        f"#define ESU_CTRL_II {m.integrator_state}",
        f"#define ESU_CTRL_DELAY_SAMPLES {nd}",
        f"#define ESU_CTRL_DELAY_BUF {max(nd, 1)}",
        f"#define ESU_CTRL_F_PEAK_N {_lit(m.f_peak_n)}",
        f"#define ESU_CTRL_F_RMS_N {_lit(m.f_rms_n)}",
        f"#define ESU_CTRL_THERMAL_A {_lit(m.thermal_a)}",
        f"#define ESU_CTRL_THERMAL_LIMIT {1 if m.thermal_limit else 0}",
        f"#define ESU_CTRL_RAMP_STEP {_lit(m.ramp_step)}",
        f"#define ESU_CTRL_TRANSFER_INTEGRATOR {1 if m.transfer_integrator else 0}",
        "",
        f"static const double ESU_CTRL_A[2][{m.A.shape[1]}][{m.A.shape[2]}] = {_arr(m.A)};",
        f"static const double ESU_CTRL_B[2][{m.B.shape[1]}][2] = {_arr(m.B)};",
        f"static const double ESU_CTRL_C[2][{m.C.shape[1]}] = {_arr(m.C)};",
        f"static const double ESU_CTRL_D[2][2] = {_arr(m.D)};",
        f"static const double ESU_CTRL_SENSOR[2][2] = {_arr(m.sensor)};",
        f"static const double ESU_CTRL_ALLOC[2][2] = {_arr(m.alloc)};",
        f"static const double ESU_CTRL_ALLOC_INV[2][2] = {_arr(m.alloc_inv)};",
        f"static const double ESU_CTRL_KF[2] = {_arr(m.kf)};",
        f"static const double ESU_CTRL_U_LIMIT[2] = {_arr(m.u_limit)};",
        f"static const int ESU_CTRL_I_ACTIVE[2] = {{{int(m.integrator_active[0])}, {int(m.integrator_active[1])}}};",
        _STEP,
        _packet_struct(),
        f"#endif /* {guard} */",
        "",
    ]
    return "\n".join(lines)
