"""The 2-DOF stabilizer: a pure step function over a small state, and a thin stateful wrapper.

One sample ``k`` (all in SI; ``j`` runs over the DOF tau, phi):

    y = Phi [x_l, x_r],  r = [tau_d, phi_d],  e = r - y                      sensor transform (eq. 2)
    u_j = C_j x_j + D_j [r_j, y_j]                                           PI + PPF (eqs. 3-6)
    F = clip(alloc u, -F_lim, F_lim)                                         per-actuator saturation
    x_j <- A_j x_j + B_j [r_j, y_j]; integrator row frozen when the
          saturated DOF force is short of u_j on the side e_j pushes to      anti-windup (clamping)
    p <- a p + (1 - a) F_out^2, overload = p > F_rms^2                       continuous-force monitor
    output F_out delayed by ``delay_samples``; i = F / k_f                  computation delay

``F_lim`` is ``f_peak_n``, or ``f_rms_n`` for an actuator whose monitor reads overload when
``thermal_action == "limit"``. Bumpless transfer (``transfer``):

* ``"integrator"`` (default): at the first sample after enable the integrator of each DOF with
  an I part is moved by ``u_target - u`` (clamped to what the actuators can give), so the full
  controller starts exactly at the current output ``u_target`` (zero from off); at disable the
  controller is cut and its last forces ``hold`` ramp to zero, ``F_out = alpha hold`` with
  ``alpha`` falling by ``ramp_step`` per sample.
* ``"ramp"``: ``F_out = alpha F`` with ``alpha`` rising/falling by ``ramp_step`` per sample.

While the controller is off the PPF filter keeps tracking the measurement and the integrator is
held at zero.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from controller.config import ControllerConfig
from controller.matrices import DOFS, StabilizerMatrices, stabilizer_matrices

__all__ = ["StabilizerState", "StepOutput", "initial_state", "stabilizer_step", "Stabilizer"]


@dataclass(frozen=True)
class StabilizerState:
    """The stabilizer's whole state between two samples (immutable; plain floats).

    Attributes
    ----------
    x : tuple of 2 tuples of 3 floats
        Controller states per DOF (tau, phi): ``(x_i [N or N m], eta, eta'/omega_c)``.
    delay : tuple of ``delay_samples`` pairs
        Actuator forces ``(F_l, F_r)`` [N] waiting to be output, oldest first.
    p : tuple of 2 floats
        Thermal monitor: running mean of ``F^2`` [N^2] per actuator.
    alpha : float
        Output scale in [0, 1] (1 = fully enabled).
    enabled : bool
    n_saturated, n_overload : int
        Samples so far with any actuator saturated / any monitor above ``f_rms_n``.
    hold : tuple of 2 floats
        ``transfer="integrator"``: the forces [N] frozen at disable, ramped down by ``alpha``.
    f_last : tuple of 2 floats
        Forces [N] computed at the previous sample (before the delay line).
    """

    x: tuple[tuple[float, ...], tuple[float, ...]]
    delay: tuple[tuple[float, float], ...]
    p: tuple[float, float]
    alpha: float
    enabled: bool
    n_saturated: int = 0
    n_overload: int = 0
    hold: tuple[float, float] = (0.0, 0.0)
    f_last: tuple[float, float] = (0.0, 0.0)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x (2, 3), delay (n, 2), p (2,), hold (2,), f_last (2,))`` as new float arrays."""
        return (np.array(self.x, dtype=float), np.array(self.delay, dtype=float).reshape(-1, 2), np.array(self.p),
                np.array(self.hold, dtype=float), np.array(self.f_last, dtype=float))


@dataclass(frozen=True)
class StepOutput:
    """What one sample produced.

    ``i_des`` [A] and ``force_n`` [N] are the (delayed) outputs (left, right); ``force_cmd_n`` is
    this sample's force before saturation; ``saturated`` and ``overload`` flag each actuator.
    """

    i_des: tuple[float, float]
    force_n: tuple[float, float]
    force_cmd_n: tuple[float, float]
    saturated: tuple[bool, bool]
    overload: tuple[bool, bool]


def initial_state(m: StabilizerMatrices, *, enabled: bool = True) -> StabilizerState:
    """The rest state: zero filters, empty delay line, cold actuators."""
    nk = m.A.shape[1]
    return StabilizerState(
        x=((0.0,) * nk, (0.0,) * nk),
        delay=((0.0, 0.0),) * m.delay_samples,
        p=(0.0, 0.0),
        alpha=1.0 if enabled else 0.0,
        enabled=enabled,
    )


def _dot(row, vec) -> float:
    """``sum(row[i] vec[i])`` accumulated left to right (the order the kernel and the C code use)."""
    acc = 0.0
    for a, b in zip(row, vec):
        acc += a * b
    return acc


def stabilizer_step(
    m: StabilizerMatrices, s: StabilizerState, x_l: float, x_r: float, tau_d: float = 0.0, phi_d: float = 0.0
) -> tuple[StabilizerState, StepOutput]:
    """Advance the stabilizer by one sample (pure: returns a new state; see the module docstring).

    Parameters
    ----------
    m : StabilizerMatrices
    s : StabilizerState
    x_l, x_r : float
        Sensor readings [m].
    tau_d, phi_d : float
        Setpoints [m], [rad].
    """
    A, B, C, D, Phi, Al, Ai, kf, u_lim, i_act = m.py_lists()
    ii = m.integrator_state
    x_l, x_r = float(x_l), float(x_r)
    y = (Phi[0][0] * x_l + Phi[0][1] * x_r, Phi[1][0] * x_l + Phi[1][1] * x_r)  # eq. 2
    r = (float(tau_d), float(phi_d))
    e = (r[0] - y[0], r[1] - y[1])
    x = s.x
    u = [_dot(C[0], x[0]) + D[0][0] * r[0] + D[0][1] * y[0],  # u_j = C_j x_j + D_j [r_j, y_j]
         _dot(C[1], x[1]) + D[1][0] * r[1] + D[1][1] * y[1]]
    hold = s.hold
    if m.transfer_integrator:
        if s.enabled:
            alpha = 1.0
            if s.alpha < 1.0:
                # bumpless start: the integrator takes up the difference to the current output
                target = (s.alpha * hold[0], s.alpha * hold[1])
                x = [list(x[0]), list(x[1])]
                for j in (0, 1):
                    if i_act[j]:
                        t_j = Ai[j][0] * target[0] + Ai[j][1] * target[1]
                        xi = min(max(x[j][ii] + (t_j - u[j]), -u_lim[j]), u_lim[j])
                        u[j] = u[j] + (xi - x[j][ii])
                        x[j][ii] = xi
        else:
            if s.alpha >= 1.0:
                hold = s.f_last  # the controller is cut now; its last output ramps to zero
            alpha = max(0.0, s.alpha - m.ramp_step)
    else:
        alpha = min(1.0, s.alpha + m.ramp_step) if s.enabled else max(0.0, s.alpha - m.ramp_step)
    f_cmd = (Al[0][0] * u[0] + Al[0][1] * u[1], Al[1][0] * u[0] + Al[1][1] * u[1])  # F = alloc u
    f_rms, f_peak = m.f_rms_n, m.f_peak_n
    f2 = f_rms * f_rms
    lim_l = f_rms if (m.thermal_limit and s.p[0] > f2) else f_peak
    lim_r = f_rms if (m.thermal_limit and s.p[1] > f2) else f_peak
    f_sat = (min(max(f_cmd[0], -lim_l), lim_l), min(max(f_cmd[1], -lim_r), lim_r))
    sat = (f_sat[0] != f_cmd[0], f_sat[1] != f_cmd[1])
    # x_j <- A_j x_j + B_j [r_j, y_j]
    x_new = [[_dot(Aji, x[j]) + (Bji[0] * r[j] + Bji[1] * y[j]) for Aji, Bji in zip(A[j], B[j])] for j in (0, 1)]
    if sat[0] or sat[1]:
        u_sat = (Ai[0][0] * f_sat[0] + Ai[0][1] * f_sat[1], Ai[1][0] * f_sat[0] + Ai[1][1] * f_sat[1])
        for j in (0, 1):
            # conditional integration: freeze when the integrator would push further into the limit
            if (u[j] - u_sat[j]) * e[j] > 0.0:
                x_new[j][ii] = x[j][ii]
    applied = s.enabled if m.transfer_integrator else alpha > 0.0
    if not applied:
        x_new[0][ii] = 0.0  # controller off: integrator held at zero
        x_new[1][ii] = 0.0
    if m.transfer_integrator and not s.enabled:
        f_out = (alpha * hold[0], alpha * hold[1])
    else:
        f_out = (alpha * f_sat[0], alpha * f_sat[1])
    a = m.thermal_a
    p = (a * s.p[0] + (1.0 - a) * f_out[0] * f_out[0], a * s.p[1] + (1.0 - a) * f_out[1] * f_out[1])
    over = (p[0] > f2, p[1] > f2)
    if m.delay_samples:
        out = s.delay[0]
        delay = s.delay[1:] + (f_out,)
    else:
        out = f_out
        delay = s.delay
    new = StabilizerState(
        (tuple(x_new[0]), tuple(x_new[1])),
        delay,
        p,
        alpha,
        s.enabled,
        s.n_saturated + ((sat[0] or sat[1]) and applied),
        s.n_overload + (over[0] or over[1]),
        hold,
        f_out,
    )
    step = StepOutput((out[0] / kf[0], out[1] / kf[1]), out, f_cmd, sat, over)
    return new, step


class Stabilizer:
    """Stateful wrapper around :func:`stabilizer_step`.

    Parameters
    ----------
    config : ControllerConfig
    enabled : bool
        Start enabled (default) or off.

    Examples
    --------
    >>> st = Stabilizer(ControllerConfig(tau=DofControllerParams(kp=1e5), phi=DofControllerParams(kp=100.0)))
    >>> i_l, i_r = st.step(1e-4, 1e-4)
    """

    def __init__(self, config: ControllerConfig, enabled: bool = True) -> None:
        self.config = config
        self.matrices: StabilizerMatrices = stabilizer_matrices(config)
        self._start_enabled = enabled
        self.reset()

    def reset(self) -> None:
        """Back to the rest state (zero filters, empty delay line, cold actuators)."""
        self.state: StabilizerState = initial_state(self.matrices, enabled=self._start_enabled)
        self.last: StepOutput | None = None

    @property
    def enabled(self) -> bool:
        """Whether the controller is (being) switched on."""
        return self.state.enabled

    def enable(self) -> None:
        """Switch on, bumpless (see ``ControllerConfig.transfer``)."""
        self.state = dataclasses.replace(self.state, enabled=True)

    def disable(self) -> None:
        """Switch off: the output ramps to zero over ``ramp_time_s``; the integrator is cleared."""
        self.state = dataclasses.replace(self.state, enabled=False)

    def step(self, x_l: float, x_r: float, tau_d: float = 0.0, phi_d: float = 0.0) -> tuple[float, float]:
        """One sample: sensor readings [m] and setpoints -> desired currents ``(i_des_l, i_des_r)`` [A]."""
        self.state, self.last = stabilizer_step(self.matrices, self.state, x_l, x_r, tau_d, phi_d)
        return self.last.i_des

    def run(self, x_l, x_r, tau_d=None, phi_d=None, enable=None) -> np.ndarray:
        """Step over whole arrays (shape (N,)) in compiled code; returns ``i_des (N, 2)`` [A].

        Same result as calling :meth:`step` N times (``enable`` (N,) switches per sample);
        the wrapper's state advances accordingly.
        """
        from controller.kernel import run_stabilizer

        self.state, i_des, _, _ = run_stabilizer(self.matrices, self.state, x_l, x_r, tau_d, phi_d, enable)
        self.last = None
        return i_des

    # per-DOF discrete matrices (contract: "discrete matrices per DOF for compiled loops")
    def dof_matrices(self, dof: str):
        """Discrete controller of ``dof`` as :class:`sysid.StateSpaceArrays` (inputs ``[r, y]``)."""
        self.config.dof(dof)  # validates the name
        return self.matrices.dof(DOFS.index(dof))
