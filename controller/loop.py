"""Loop analysis of one DOF: loop and closed-loop transfer functions, margins, closed-loop poles.

With the implemented law ``u = C_pi (r - y) + C_ppf y`` and the plant ``y = P z^-n u`` (``n``
computation-delay samples, ``exp(-s n T)`` in continuous time), broken at the plant input:

    L   = (C_pi - C_ppf) P_n                       loop transfer function, P_n = P * delay
    P_m = P_n / (1 - C_ppf P_n)                    plant seen by the PI (eq. 4)
    G   = C_pi P_n / (1 - P_n C_ppf + C_pi P_n)    tau_d -> tau (eqs. 5, 6)
    S   = 1 / (1 + L),  T = L / (1 + L)
    noise n on the sensors -> error e = tau_d - tau:  e = T n
    robot (flange) motion z_f -> error:  e = -S T_p z_f,  T_p = (1 + 2 zeta_p s / w_p) P / P(0)
          (passive transmissibility of the spring mount; P / P(0) for a plain state-space plant)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from controller.config import ControllerConfig, DofControllerParams
from controller.discretize import discretize_dof, dof_controller_ss
from controller.errors import AnalysisError
from controller.response import (
    PlantLike,
    continuous_plant,
    controller_responses,
    discrete_plant,
    plant_response,
    ss_response,
)
from esu.core.plant import DofModel, StateSpaceArrays
from esu.core.rigconfig import DEFAULT_FS_HZ

__all__ = [
    "LoopSpec",
    "LoopResponse",
    "Margins",
    "ClosedLoopPoles",
    "loop_spec",
    "loop_response",
    "margins",
    "closed_loop_poles",
    "default_grid_hz",
    "noise_rms_gain",
]


@dataclass(frozen=True, eq=False)
class LoopSpec:
    """One DOF's loop: plant, gains and how it is implemented.

    ``fs_hz=None`` is the continuous design loop (controller delay as ``exp(-s n T)`` with
    ``T = 1/controller_fs_hz``); otherwise the sampled loop (ZOH plant, discrete controller).
    """

    plant: PlantLike
    params: DofControllerParams
    fs_hz: float | None = DEFAULT_FS_HZ
    delay_samples: int = 1
    method: str = "tustin"
    controller_fs_hz: float = DEFAULT_FS_HZ

    def __post_init__(self) -> None:
        if not isinstance(self.params, DofControllerParams):
            raise AnalysisError(f"params must be DofControllerParams; found {type(self.params).__name__}")
        for name in ("fs_hz", "controller_fs_hz"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise AnalysisError(f"{name} must be a positive rate [Hz] (or fs_hz=None: continuous); found {v!r}")
        if isinstance(self.delay_samples, bool) or int(self.delay_samples) != self.delay_samples or self.delay_samples < 0:
            raise AnalysisError(f"delay_samples must be a whole number >= 0; found {self.delay_samples!r}")
        if self.method not in ("tustin", "zoh"):
            raise AnalysisError(f"method must be 'tustin' or 'zoh'; found {self.method!r}")

    @property
    def discrete(self) -> bool:
        return self.fs_hz is not None

    def with_params(self, params: DofControllerParams) -> "LoopSpec":
        return LoopSpec(self.plant, params, self.fs_hz, self.delay_samples, self.method, self.controller_fs_hz)

    def nyquist_hz(self) -> float:
        return (self.fs_hz if self.discrete else self.controller_fs_hz) / 2.0


def loop_spec(plant: PlantLike, config: ControllerConfig, dof: str = "tau", *, discrete: bool = True) -> LoopSpec:
    """The :class:`LoopSpec` of DOF ``dof`` of ``config`` on ``plant`` (a DofModel or SISO model)."""
    return LoopSpec(
        plant,
        config.dof(dof),
        config.fs_hz if discrete else None,
        config.delay_samples,
        config.discretization,
        config.fs_hz,
    )


def default_grid_hz(spec: LoopSpec, n: int = 6000) -> np.ndarray:
    """Log grid from 0.1 Hz to just below Nyquist (discrete) or to 20x Nyquist (continuous)."""
    top = spec.nyquist_hz() * (0.999 if spec.discrete else 20.0)
    return np.logspace(-1.0, math.log10(top), n)


@dataclass(frozen=True, eq=False)
class LoopResponse:
    """All transfer functions of one loop on a frequency grid (arrays of shape (n,), complex)."""

    f_hz: np.ndarray
    P: np.ndarray
    C_pi: np.ndarray
    C_ppf: np.ndarray
    L: np.ndarray
    P_m: np.ndarray
    G: np.ndarray
    S: np.ndarray
    T: np.ndarray
    noise_to_error: np.ndarray
    robot_to_error: np.ndarray


def _delay_factor(spec: LoopSpec, f: np.ndarray) -> np.ndarray:
    n = spec.delay_samples
    if spec.discrete:
        return np.exp(-1j * 2 * math.pi * f * n / spec.fs_hz)
    return np.exp(-1j * 2 * math.pi * f * n / spec.controller_fs_hz)


def _transmissibility(plant: PlantLike, f: np.ndarray) -> np.ndarray:
    if isinstance(plant, DofModel):
        P = plant.frequency_response(f, include_delay=False)
        pm = plant.platform
        return (1.0 + 2j * pm.zeta * f / pm.f_hz) * P / pm.gain
    P = ss_response(plant, f)
    return P / ss_response(plant, np.array([0.0]))[0]


def loop_evaluator(spec: LoopSpec):
    """A function ``f_hz -> L`` with the plant and controller realizations built once (for root finding)."""
    if spec.discrete:
        plant_ss = discrete_plant(spec.plant, spec.fs_hz)
        ctrl = discretize_dof(spec.params, spec.fs_hz, spec.method)

        def P_of(f):
            return ss_response(plant_ss, f)
    else:
        ctrl = dof_controller_ss(spec.params)

        def P_of(f):
            return plant_response(spec.plant, f)

    def L_of(f_hz) -> np.ndarray:
        f = np.asarray(f_hz, dtype=float).reshape(-1)
        h_y = ss_response(ctrl, f, input=1)  # H_y = C_ppf - C_pi
        return -h_y * P_of(f) * _delay_factor(spec, f)

    return L_of


def loop_L(spec: LoopSpec, f_hz) -> np.ndarray:
    """Only the loop transfer function ``L = (C_pi - C_ppf) P z^-n`` on ``f_hz``."""
    return loop_evaluator(spec)(f_hz)


def loop_response(spec: LoopSpec, f_hz=None) -> LoopResponse:
    """Evaluate every transfer function of the loop (see the module docstring) on ``f_hz``."""
    f = default_grid_hz(spec) if f_hz is None else np.asarray(f_hz, dtype=float).reshape(-1)
    P0 = plant_response(spec.plant, f, fs_hz=spec.fs_hz)
    Pn = P0 * _delay_factor(spec, f)
    c_pi, c_ppf = controller_responses(spec.params, f, fs_hz=spec.fs_hz, method=spec.method)
    L = (c_pi - c_ppf) * Pn
    S = 1.0 / (1.0 + L)
    T = L * S
    return LoopResponse(
        f_hz=f,
        P=P0,
        C_pi=c_pi,
        C_ppf=c_ppf,
        L=L,
        P_m=Pn / (1.0 - c_ppf * Pn),  # eq. 4
        G=c_pi * Pn * S,  # eqs. 5-6
        S=S,
        T=T,
        noise_to_error=T,
        robot_to_error=-S * _transmissibility(spec.plant, f),
    )


# -- margins -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Margins:
    """Stability margins of a loop (python-control's conventions).

    ``gain_margin`` is the gain factor closest to 1 (in log) that destabilizes the loop at a
    phase crossover (``inf`` without crossover; < 1 means a gain *reduction* destabilizes);
    ``phase_margin_deg`` the smallest in magnitude over all gain crossovers; ``modulus_margin``
    ``min |1 + L|`` (= 1 / max |S|). Frequencies in Hz (NaN when absent). ``stable`` is from the
    closed-loop poles. All crossovers are listed in ``gain_crossovers_hz`` / ``phase_crossovers_hz``.
    ``gain_increase_margin`` is the smallest factor > 1 and ``gain_reduction_margin`` the largest
    factor < 1 (0 when none) at which the Nyquist curve passes -1: a stable loop stays stable
    for loop-gain factors between the two (a conditionally stable loop has a reduction margin > 0).
    """

    gain_margin: float
    gain_margin_db: float
    phase_crossover_hz: float
    phase_margin_deg: float
    gain_crossover_hz: float
    modulus_margin: float
    modulus_margin_hz: float
    stable: bool
    gain_crossovers_hz: tuple[float, ...] = ()
    phase_crossovers_hz: tuple[float, ...] = ()
    gain_increase_margin: float = math.inf
    gain_reduction_margin: float = 0.0


def _roots_on_grid(fun, f: np.ndarray, vals: np.ndarray) -> list[float]:
    out = []
    idx = np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]
    for i in idx:
        try:
            out.append(scipy.optimize.brentq(fun, f[i], f[i + 1], xtol=1e-12 * f[i], rtol=1e-14))
        except ValueError:  # pragma: no cover - sign change lost to rounding
            out.append(0.5 * (f[i] + f[i + 1]))
    return out


def margins(spec: LoopSpec, f_hz=None, *, n_grid: int = 20000) -> Margins:
    """Gain, phase and modulus margins of the loop on a dense grid, crossovers refined by root finding.

    Parameters
    ----------
    spec : LoopSpec
    f_hz : array_like, optional
        Search grid [Hz]; default ``n_grid`` log-spaced points from 0.1 Hz to just below Nyquist
        (discrete) or 20x the controller's Nyquist frequency (continuous).
    """
    f = default_grid_hz(spec, n_grid) if f_hz is None else np.asarray(f_hz, dtype=float).reshape(-1)
    L_of = loop_evaluator(spec)
    L = L_of(f)

    def L1(x: float) -> complex:
        return complex(L_of(np.array([x]))[0])

    wgc = _roots_on_grid(lambda x: abs(L1(x)) - 1.0, f, np.abs(L) - 1.0)
    # phase crossovers: Im L = 0 with Re L < 0
    wpc = [x for x in _roots_on_grid(lambda x: L1(x).imag, f, L.imag) if L1(x).real < 0]
    gms = [-1.0 / L1(x).real for x in wpc]
    pms = [math.degrees(np.angle(-L1(x))) for x in wgc]
    if gms:
        i = int(np.argmin(np.abs(np.log(gms))))
        gm, fgm = gms[i], wpc[i]
    else:
        gm, fgm = math.inf, math.nan
    if pms:
        i = int(np.argmin(np.abs(pms)))
        pm, fpm = pms[i], wgc[i]
    else:
        pm, fpm = math.inf, math.nan
    d = np.abs(1.0 + L)
    i = int(np.argmin(d))
    lo, hi = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
    if hi > lo:
        res = scipy.optimize.minimize_scalar(lambda x: abs(1.0 + L1(x)), bounds=(lo, hi), method="bounded",
                                             options={"xatol": 1e-10 * lo})
        mm, fmm = (float(res.fun), float(res.x)) if res.fun < d[i] else (float(d[i]), float(f[i]))
    else:
        mm, fmm = float(d[i]), float(f[i])
    poles = closed_loop_poles(spec)
    return Margins(
        gain_margin=float(gm),
        gain_margin_db=20.0 * math.log10(gm) if math.isfinite(gm) and gm > 0 else math.inf,
        phase_crossover_hz=float(fgm),
        phase_margin_deg=float(pm),
        gain_crossover_hz=float(fpm),
        modulus_margin=mm,
        modulus_margin_hz=fmm,
        stable=poles.stable,
        gain_crossovers_hz=tuple(float(x) for x in wgc),
        phase_crossovers_hz=tuple(float(x) for x in wpc),
        gain_increase_margin=float(min((g for g in gms if g > 1.0), default=math.inf)),
        gain_reduction_margin=float(max((g for g in gms if 0.0 < g < 1.0), default=0.0)),
    )


# -- closed-loop poles -------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ClosedLoopPoles:
    """Closed-loop poles: ``s`` [rad/s] (for discrete loops ``s = ln(z) / T``), ``z`` (discrete
    only, else empty), natural frequency ``f_hz`` and damping ratio ``zeta`` (shape (n,) each)."""

    s: np.ndarray
    z: np.ndarray
    f_hz: np.ndarray
    zeta: np.ndarray
    stable: bool
    A: np.ndarray

    def resonances(self, f_lo_hz: float = 0.0, f_hi_hz: float = math.inf) -> "ClosedLoopPoles":
        """Only the poles with ``Im s > 0`` and ``f_lo_hz <= f_hz <= f_hi_hz``."""
        k = (self.s.imag > 0) & (self.f_hz >= f_lo_hz) & (self.f_hz <= f_hi_hz)
        return ClosedLoopPoles(self.s[k], self.z[k] if self.z.size else self.z, self.f_hz[k], self.zeta[k],
                               self.stable, self.A)


def _series(a: StateSpaceArrays, b: StateSpaceArrays) -> StateSpaceArrays:
    """``b`` after ``a`` (SISO): ``u -> a -> b -> y``."""
    na, nb = a.A.shape[0], b.A.shape[0]
    A = np.zeros((na + nb, na + nb))
    A[:na, :na] = a.A
    A[na:, :na] = b.B @ a.C
    A[na:, na:] = b.A
    B = np.vstack([a.B, b.B @ a.D])
    C = np.hstack([b.D @ a.C, b.C])
    return StateSpaceArrays(A, B, C, b.D @ a.D, a.dt)


def _shift_register(n: int, dt: float) -> StateSpaceArrays:
    """``z^-n`` in state space (``n >= 1``)."""
    A = np.eye(n, k=-1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = np.zeros((1, n))
    C[0, -1] = 1.0
    return StateSpaceArrays(A, B, C, np.zeros((1, 1)), dt)


def _pade(delay_s: float, order: int) -> StateSpaceArrays:
    """[order/order] Pade approximant of ``exp(-s delay)`` as a state-space model (order small).

    From the Taylor series ``exp(-x) = sum (-x)^k / k!`` (``scipy.interpolate.pade``), ``x = s delay``.
    """
    import scipy.interpolate
    import scipy.signal

    taylor = [(-delay_s) ** k / math.factorial(k) for k in range(2 * order + 1)]
    num, den = scipy.interpolate.pade(taylor, order)
    A, B, C, D = scipy.signal.tf2ss(num.coeffs, den.coeffs)
    return StateSpaceArrays(A, B, C, D, None)


def _closed_A(plant_u_to_y: StateSpaceArrays, ctrl: StateSpaceArrays) -> np.ndarray:
    """State matrix of the loop ``u = Cc xc + Dr r + Dy y``, ``y = G u`` (controller inputs ``[r, y]``)."""
    G = plant_u_to_y
    Ac, Bc, Cc, Dc = ctrl.A, ctrl.B, ctrl.C, ctrl.D
    By, Dy = Bc[:, 1:2], Dc[0, 1]
    Dg = G.D[0, 0]
    k = 1.0 - Dy * Dg
    if abs(k) < 1e-12:
        raise AnalysisError("the loop has an algebraic loop (controller and plant feedthrough cancel)")
    # u = (Cc xc + Dy Cg xg) / k (r = 0);  y = Cg xg + Dg u
    ng, nc = G.A.shape[0], Ac.shape[0]
    Ku_g = Dy * G.C / k  # (1, ng)
    Ku_c = Cc / k  # (1, nc)
    Ky_g = G.C + Dg * Ku_g
    Ky_c = Dg * Ku_c
    A = np.zeros((ng + nc, ng + nc))
    A[:ng, :ng] = G.A + G.B @ Ku_g
    A[:ng, ng:] = G.B @ Ku_c
    A[ng:, :ng] = By @ Ky_g
    A[ng:, ng:] = Ac + By @ Ky_c
    return A


def _closed_loop(plant_u_to_y: StateSpaceArrays, ctrl: StateSpaceArrays):
    """:func:`_closed_A`'s loop with measurement noise ``n`` as input (the controller reads ``y + n``) and
    ``y`` as output: ``(A, B, C, D)``, states ``[xg, xc]``."""
    G = plant_u_to_y
    A = _closed_A(G, ctrl)
    By, Dy, Dg = ctrl.B[:, 1:2], ctrl.D[0, 1], G.D[0, 0]
    k = 1.0 - Dy * Dg
    # u = (Cc xc + Dy Cg xg + Dy n) / k;  y = Cg xg + Dg u;  xc' = Ac xc + By (y + n)
    ku_n = Dy / k
    B = np.vstack([G.B * ku_n, By * (Dg * ku_n + 1.0)])
    C = np.hstack([G.C + Dg * Dy * G.C / k, Dg * ctrl.C / k])
    return A, B, C, np.array([[Dg * ku_n]])


def _sampled_loop(spec: LoopSpec) -> tuple[StateSpaceArrays, StateSpaceArrays]:
    """The sampled plant with the computation delay in front and the minimal discrete controller."""
    G = discrete_plant(spec.plant, spec.fs_hz)
    if spec.delay_samples:
        G = _series(_shift_register(spec.delay_samples, G.dt), G)
    return G, _minimal(discretize_dof(spec.params, spec.fs_hz, spec.method), spec.params)


def _minimal(ctrl: StateSpaceArrays, p: DofControllerParams) -> StateSpaceArrays:
    """Drop the integrator when ``ki == 0`` and the PPF states when ``g == 0`` (both uncontrollable
    then, and the integrator's pole at s = 0 / z = 1 would read as 'not stable')."""
    keep = [i for i in range(3) if not ((i == 0 and p.ki == 0.0) or (i > 0 and p.g == 0.0))]
    return StateSpaceArrays(ctrl.A[np.ix_(keep, keep)], ctrl.B[keep], ctrl.C[:, keep], ctrl.D, ctrl.dt)


def closed_loop_poles(spec: LoopSpec, *, pade_order: int = 3) -> ClosedLoopPoles:
    """Closed-loop poles, continuous (delays as Pade approximants of ``pade_order``) or discrete (exact)."""
    if spec.discrete:
        A = _closed_A(*_sampled_loop(spec))
        z = np.linalg.eigvals(A)
        nz = np.abs(z) > 1e-300
        s = np.full(z.shape, -np.inf + 0j)
        s[nz] = np.log(z[nz]) * spec.fs_hz
        stable = bool(np.all(np.abs(z) < 1.0))
    else:
        G, delay = continuous_plant(spec.plant)
        delay = delay + spec.delay_samples / spec.controller_fs_hz
        if delay > 0:
            G = _series(_pade(delay, pade_order), G)
        A = _closed_A(G, _minimal(dof_controller_ss(spec.params), spec.params))
        s = np.linalg.eigvals(A)
        z = np.zeros(0, dtype=complex)
        stable = bool(np.all(s.real < 0))
    with np.errstate(invalid="ignore", divide="ignore"):
        wn = np.abs(s)
        zeta = np.where(wn > 0, -s.real / wn, 1.0)
    zeta = np.where(np.isfinite(zeta), zeta, 1.0)
    return ClosedLoopPoles(s, z, wn / (2 * math.pi), zeta, stable, A)


def noise_rms_gain(spec: LoopSpec, n_grid: int = 200_001) -> float:
    """Error RMS per RMS of white measurement noise on the DOF: ``||T||_2`` of the sampled loop.

    ``e = T n`` (module docstring); for white noise of standard deviation ``sigma`` per sample,
    ``std(e) = sigma ||T||_2`` with ``||T||_2^2 = (1/pi) int_0^pi |T(e^{j theta})|^2 d theta`` (Parseval).
    A stable loop gives it exactly, from the discrete Lyapunov equation of the closed loop with the
    noise as input; for an unstable loop (no RMS exists) the integral is evaluated with Simpson's rule
    on ``n_grid`` uniform points up to Nyquist. Only for discrete loops. (Each sensor's noise
    ``sigma_x`` gives ``sigma_x / sqrt(2)`` on tau and ``sqrt(2) sigma_x / d`` on phi.)
    """
    import scipy.integrate
    import scipy.linalg

    if not spec.discrete:
        raise AnalysisError("noise_rms_gain needs the sampled loop (fs_hz set): white noise has no continuous H2 here")
    A, B, C, D = _closed_loop(*_sampled_loop(spec))
    if np.all(np.abs(np.linalg.eigvals(A)) < 1.0):
        W = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
        return float(math.sqrt(float((C @ W @ C.T + D @ D.T)[0, 0])))
    nyq = spec.fs_hz / 2.0
    f = np.linspace(0.0, nyq, n_grid)
    f[0] = 1e-9 * nyq  # the integrator makes L infinite at 0 Hz (T = 1 there)
    L = loop_evaluator(spec)(f)
    T2 = np.abs(L / (1.0 + L)) ** 2
    return float(math.sqrt(scipy.integrate.simpson(T2, x=f) / nyq))
