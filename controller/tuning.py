"""Tuning per the paper (section III.A): P to a closed-loop resonance, PPF onto it, g for damping, then I.

Per DOF, on the loop as implemented (discrete at ``fs_hz``, ZOH plant, computation delay):

1. raise ``kp`` until the P-only closed-loop resonance sits at ``target_resonance_hz``
   (start ``kp = m w_t^2 - k`` with ``m`` the plant's high-frequency mass and ``k = 1/P(0)``;
   then root finding on the resonant closed-loop pole frequency);
2. ``omega_c`` = that resonance, ``zeta_c`` = 0.5;
3. raise ``g`` (as the PPF ratio ``rho = g / ((k + kp) omega_c^2)``, the single-mode PPF
   condition being ``rho < 1``) until the least damped closed-loop pole near the resonance
   reaches ``target_damping``;
4. add the I part ``ki = kp 2 pi f_i`` with the largest corner ``f_i <= integral_corner_hz``
   (halving it) that keeps the loop stable with the stated margins; it removes the static
   offset ``1 - G(0)`` that the PPF adds.

That is ``TuningOptions(strategy="paper")``. The default ``strategy="rejection"`` keeps the steps
but makes their free choices (target resonance, omega_c relative to it, zeta_c, g, the integral
corner) by a search that minimises the weighted transmissibility robot motion -> tool error over
the vibration band subject to the same margins, on the plant and on the plant with
``robust_delay_s`` more delay (see :mod:`controller.rejection`); ``steps`` say what was chosen
with the attenuation and margins.

Paper strategy: if a step cannot meet its constraint (damping target, margins: GM, PM, modulus margin) the
procedure is repeated with the target resonance lowered by ``target_step_hz`` down to
``min_target_resonance_hz`` (set it equal to the target for the paper's fixed 120 Hz); the
steps record it. Refuses with :class:`TuningError` and the reason at every target when none works.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import scipy.optimize

from controller.config import ControllerConfig, DofControllerParams
from controller.errors import TuningError
from controller.loop import LoopSpec, Margins, closed_loop_poles, loop_response, margins, noise_rms_gain
from controller.response import plant_response
from esu.core.dofs import DOFS
from esu.core.plant import DofModel, PlantModel
from esu.core.rigconfig import DEFAULT_FS_HZ

__all__ = ["STRATEGIES", "TuningOptions", "DofTuning", "TuningResult", "tune", "tune_dof", "resonance"]

#: ``"rejection"``: the free choices minimise robot motion -> tool error (controller.rejection);
#: ``"paper"``: the paper's fixed choices (120 Hz, omega_c at the resonance, zeta_c 0.5, least g, I <= 5 Hz)
STRATEGIES = ("rejection", "paper")


@dataclass(frozen=True)
class TuningOptions:
    """Targets and constraints of :func:`tune` (frequencies in Hz, angles in degrees, delays in s).

    ``strategy`` picks the procedure (:data:`STRATEGIES`). The paper strategy uses
    ``target_resonance_hz`` .. ``target_step_hz`` and ``ppf_ratio_grid``; the rejection strategy
    searches ``resonance_grid_hz`` x ``ppf_frequency_ratios`` (omega_c / resonance) x ``zeta_c_grid`` x
    ``rejection_ratio_grid`` PPF ratios in [0.02, 0.98] x ``integral_corner_grid_hz``, minimising
    ``max_{f in band_hz} w |e/z_f|`` (``w = robot_weight`` in ``robot_band_hz``, default around the
    plant's robot poles), with the margins required also with ``robust_delay_s`` more plant delay,
    and a conditionally stable design must survive a loop-gain reduction of
    ``min_gain_reduction_margin_db`` (saturation lowers the effective gain).
    Both use ``min_gain_margin_db``, ``min_phase_margin_deg``, ``min_modulus_margin`` and ``margin_grid``.
    """

    target_resonance_hz: float = 120.0
    zeta_c: float = 0.5
    target_damping: float = 0.05
    integral_corner_hz: float = 5.0
    min_integral_corner_hz: float = 0.05
    min_gain_margin_db: float = 2.0
    min_phase_margin_deg: float = 10.0
    min_modulus_margin: float = 0.15
    min_target_resonance_hz: float = 60.0
    target_step_hz: float = 10.0
    ppf_ratio_grid: int = 48
    margin_grid: int = 4000
    rejection_ratio_grid: int = 25
    strategy: str = "rejection"
    resonance_grid_hz: tuple[float, ...] = (100.0, 120.0, 140.0, 160.0, 180.0, 200.0)
    ppf_frequency_ratios: tuple[float, ...] = (1.0, 1.2, 1.4, 1.7)
    zeta_c_grid: tuple[float, ...] = (0.3, 0.5, 0.8)
    integral_corner_grid_hz: tuple[float, ...] = (1.0, 2.0, 5.0, 10.0, 14.0, 20.0, 28.0)
    band_hz: tuple[float, float] = (1.0, 50.0)
    robot_band_hz: tuple[float, float] | None = None
    robot_weight: float = 4.0
    robust_delay_s: float = 1.0e-4
    min_gain_reduction_margin_db: float = 6.0

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise TuningError(f"tuning strategy must be one of {STRATEGIES}; found {self.strategy!r}")
        for n in ("resonance_grid_hz", "ppf_frequency_ratios", "zeta_c_grid", "integral_corner_grid_hz"):
            v = tuple(float(x) for x in getattr(self, n))
            if not v or not all(math.isfinite(x) and x > 0 for x in v):
                raise TuningError(f"tuning option {n} must be a non-empty list of finite positive numbers; found {v!r}")
            object.__setattr__(self, n, v)
        for n in ("band_hz", "robot_band_hz"):
            v = getattr(self, n)
            if v is None and n == "robot_band_hz":
                continue
            v = tuple(float(x) for x in v)
            if len(v) != 2 or not (0 < v[0] < v[1] and math.isfinite(v[1])):
                raise TuningError(f"tuning option {n} must be (f_lo_hz, f_hi_hz) with 0 < f_lo < f_hi; found {v!r}")
            object.__setattr__(self, n, v)
        if not (math.isfinite(self.robot_weight) and self.robot_weight >= 1.0):
            raise TuningError(f"robot_weight must be a finite number >= 1; found {self.robot_weight!r}")
        if not (math.isfinite(self.min_gain_reduction_margin_db) and self.min_gain_reduction_margin_db >= 0):
            raise TuningError(f"min_gain_reduction_margin_db must be a finite number >= 0 dB; found "
                              f"{self.min_gain_reduction_margin_db!r}")
        if not (math.isfinite(self.robust_delay_s) and self.robust_delay_s >= 0):
            raise TuningError(f"robust_delay_s must be a finite delay >= 0 s; found {self.robust_delay_s!r}")
        for n in ("target_resonance_hz", "zeta_c", "target_damping", "integral_corner_hz", "min_integral_corner_hz"):
            v = getattr(self, n)
            if not (math.isfinite(v) and v > 0):
                raise TuningError(f"tuning option {n} must be a finite positive number; found {v!r}")
        if self.target_step_hz <= 0 or not math.isfinite(self.min_target_resonance_hz):
            raise TuningError(
                f"target_step_hz must be > 0 and min_target_resonance_hz finite; found {self.target_step_hz}, "
                f"{self.min_target_resonance_hz}"
            )
        if self.target_damping >= 1:
            raise TuningError(f"target_damping must be < 1; found {self.target_damping}")


@dataclass(frozen=True)
class DofTuning:
    """What :func:`tune` did for one DOF: the numbers behind each step."""

    dof: str
    params: DofControllerParams
    resonance_hz: float
    resonance_damping: float
    ppf_ratio: float
    integral_corner_hz: float
    static_offset_without_i: float
    margins: Margins
    steps: tuple[str, ...]
    strategy: str = "paper"
    robot_attenuation: float = math.nan
    robot_band_hz: tuple[float, float] = (14.0, 16.0)
    band_attenuation: float = math.nan
    robust_margins: Margins | None = None


@dataclass(frozen=True)
class TuningResult:
    """Result of :func:`tune`: the configuration, what was done (``steps``) and per-DOF details."""

    config: ControllerConfig
    steps: tuple[str, ...]
    tau: DofTuning
    phi: DofTuning
    options: TuningOptions = field(default_factory=TuningOptions)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: the config (with schema version), the steps and per-DOF details
        (non-finite numbers become ``None``)."""

        def clean(v: Any) -> Any:  # NaN / inf -> None through a strict JSON round trip
            return json.loads(json.dumps(v), parse_constant=lambda _c: None)

        return {
            "schema": "esu.TuningResult",
            "schema_version": "1.0",
            "config": self.config.to_dict(),
            "steps": list(self.steps),
            "tau": clean(dataclasses.asdict(self.tau)),
            "phi": clean(dataclasses.asdict(self.phi)),
            "options": clean(dataclasses.asdict(self.options)),
        }


def resonance(spec: LoopSpec, f_lo_hz: float, f_hi_hz: float) -> tuple[float, float]:
    """``(f_hz, zeta)`` of the least damped closed-loop pole with ``f_lo_hz <= f <= f_hi_hz``."""
    r = closed_loop_poles(spec).resonances(f_lo_hz, f_hi_hz)
    if r.f_hz.size == 0:
        return math.nan, math.nan
    i = int(np.argmin(r.zeta))
    return float(r.f_hz[i]), float(r.zeta[i])


def _p_resonance_hz(spec: LoopSpec, kp: float, band: tuple[float, float]) -> float:
    r = closed_loop_poles(spec.with_params(DofControllerParams(kp=kp))).resonances(*band)
    r_f = r.f_hz[r.zeta < 0.3]
    return float(r_f.max()) if r_f.size else math.nan


def tune_dof(
    plant: DofModel,
    dof: str,
    options: TuningOptions,
    *,
    fs_hz: float = DEFAULT_FS_HZ,
    delay_samples: int = 1,
    method: str = "tustin",
) -> DofTuning:
    """Tune one DOF (see the module docstring); raises :class:`TuningError` with the reason.

    When the design at ``target_resonance_hz`` misses a constraint, the target is lowered in steps
    of ``target_step_hz`` down to ``min_target_resonance_hz`` (the steps say so); the error lists
    the reason at every target tried.
    """
    o = options
    if o.strategy == "rejection":
        return _tune_dof_rejection(plant, dof, o, fs_hz=fs_hz, delay_samples=delay_samples, method=method)
    targets = [o.target_resonance_hz]
    while targets[-1] - o.target_step_hz >= o.min_target_resonance_hz - 1e-9:
        targets.append(targets[-1] - o.target_step_hz)
    reasons = []
    for t in targets:
        try:
            res = _tune_dof_at(plant, dof, dataclasses.replace(o, target_resonance_hz=t),
                               fs_hz=fs_hz, delay_samples=delay_samples, method=method)
        except TuningError as exc:
            reasons.append((t, str(exc).removeprefix(f"{dof}: ")))
            continue
        if reasons:
            short = "; ".join(f"at {tt:g} Hz {r.split(';')[0].split('. ')[0]}" for tt, r in reasons)
            note = f"{dof}: target resonance lowered from {o.target_resonance_hz:g} Hz to {t:g} Hz ({short})"
            res = dataclasses.replace(res, steps=(note,) + res.steps)
        return res
    raise TuningError(f"{dof}: " + " | ".join(f"at {tt:g} Hz: {r}" for tt, r in reasons))


def _meets(mg: Margins, o: TuningOptions, reduction: bool = False) -> bool:
    """Stable with ``|GM| >= min_gain_margin_db``, ``|PM| >= min_phase_margin_deg``, MM >= ``min_modulus_margin``
    (and with ``reduction``: any gain-reduction margin at least ``min_gain_reduction_margin_db`` below 0 dB)."""
    red_ok = not reduction or mg.gain_reduction_margin <= 10.0 ** (-o.min_gain_reduction_margin_db / 20.0)
    return (
        mg.stable
        and red_ok
        and abs(mg.gain_margin_db) >= o.min_gain_margin_db
        and abs(mg.phase_margin_deg) >= o.min_phase_margin_deg
        and mg.modulus_margin >= o.min_modulus_margin
    )


def _fmt_margins(mg: Margins) -> str:
    red = (f", gain-reduction margin {20 * math.log10(mg.gain_reduction_margin):.1f} dB"
           if mg.gain_reduction_margin > 0 else "")
    return (f"GM {mg.gain_margin_db:.2f} dB at {mg.phase_crossover_hz:.1f} Hz, PM {mg.phase_margin_deg:.1f} deg at "
            f"{mg.gain_crossover_hz:.1f} Hz, MM {mg.modulus_margin:.3f} at {mg.modulus_margin_hz:.1f} Hz{red}")


@dataclass(frozen=True)
class RejectionSearch:
    """What the rejection strategy's grid search runs on (see :func:`rejection_search_inputs`).

    ``search_args`` are the positional arguments after ``ls`` of
    :func:`controller.rejection.search_design` (and of its reference path).
    """

    ls: Any
    search_args: tuple
    plants: tuple
    specs: tuple
    robot_band_hz: tuple[float, float]
    p_gains: dict[float, tuple[float, float]]
    refused: tuple[str, ...]


def rejection_search_inputs(plant: DofModel, dof: str, options: TuningOptions, *, fs_hz: float,
                            delay_samples: int, method: str) -> RejectionSearch:
    """The P gain per target resonance, the loop search and the exact margin check of one DOF.

    One place for the set-up :func:`tune`'s rejection strategy searches on; the benchmark and the
    tests that compare its fast and reference search paths use it too.
    """
    from controller.rejection import LoopSearch, robot_band_hz, with_extra_delay

    o = options
    rb = o.robot_band_hz or robot_band_hz(plant)
    plants = [plant] + ([with_extra_delay(plant, o.robust_delay_s)] if o.robust_delay_s > 0 and isinstance(plant, DofModel) else [])
    # 1. P gain per candidate target resonance (the paper's step 1 at each target)
    p_gains: dict[float, tuple[float, float]] = {}
    refused = []
    k = 0.0
    for f_t in o.resonance_grid_hz:
        try:
            _, k, _, _, kp, f_res, _, _ = _p_gain(plant, dof, f_t, fs_hz=fs_hz, delay_samples=delay_samples, method=method)
        except TuningError as exc:
            refused.append(f"{f_t:g} Hz: {str(exc).removeprefix(f'{dof}: ')}")
            continue
        p_gains[f_t] = (kp, f_res)
    if not p_gains:
        raise TuningError(f"{dof}: no target resonance gives a P gain: " + "; ".join(refused))
    ls = LoopSearch(plants, fs_hz, delay_samples, method, o.band_hz, rb, o.robot_weight, o.min_modulus_margin,
                    o.min_gain_margin_db, o.min_phase_margin_deg, o.min_gain_reduction_margin_db)
    specs = tuple(LoopSpec(p, DofControllerParams(kp=0.0), fs_hz, delay_samples, method, fs_hz) for p in plants)

    def verify(p: DofControllerParams) -> bool:
        return all(_meets(margins(sp.with_params(p), n_grid=o.margin_grid), o, reduction=True) for sp in specs)

    args = (k, p_gains, o.ppf_frequency_ratios, o.zeta_c_grid, np.linspace(0.02, 0.98, o.rejection_ratio_grid),
            np.asarray(o.integral_corner_grid_hz), verify)
    return RejectionSearch(ls=ls, search_args=args, plants=tuple(plants), specs=specs, robot_band_hz=tuple(rb),
                           p_gains=p_gains, refused=tuple(refused))


def _tune_dof_rejection(
    plant: DofModel,
    dof: str,
    options: TuningOptions,
    *,
    fs_hz: float,
    delay_samples: int,
    method: str,
) -> DofTuning:
    """The paper's steps with the free choices picked for disturbance rejection (controller.rejection)."""
    from controller.rejection import robot_attenuation, search_design

    o = options
    steps: list[str] = []
    default_target = TuningOptions.__dataclass_fields__["target_resonance_hz"].default
    if o.target_resonance_hz != default_target:
        steps.append(f"{dof}: target_resonance_hz = {o.target_resonance_hz:g} Hz is not used by the rejection "
                     "strategy (it searches resonance_grid_hz); use strategy='paper' for a fixed target")
    rs = rejection_search_inputs(plant, dof, o, fs_hz=fs_hz, delay_samples=delay_samples, method=method)
    rb, plants, specs, p_gains, refused = rs.robot_band_hz, rs.plants, rs.specs, rs.p_gains, rs.refused
    best, n_eval = search_design(rs.ls, *rs.search_args)
    robust = f" and on the plant with {o.robust_delay_s * 1e6:.0f} us more delay" if len(plants) > 1 else ""
    if best is None:
        raise TuningError(
            f"{dof}: none of {n_eval} designs (target resonances {', '.join(f'{f:g}' for f in p_gains)} Hz, "
            f"omega_c/resonance {o.ppf_frequency_ratios}, zeta_c {o.zeta_c_grid}, PPF ratio 0.02..0.98, "
            f"integral corners {o.integral_corner_grid_hz} Hz) is stable with GM >= {o.min_gain_margin_db} dB, "
            f"PM >= {o.min_phase_margin_deg} deg, MM >= {o.min_modulus_margin}, gain-reduction margin >= "
            f"{o.min_gain_reduction_margin_db:g} dB{robust}. Relax the margins, "
            "reduce robust_delay_s or the computation delay, or use strategy='paper'."
        )
    p = best.params
    kp, f_res = p_gains[best.target_hz]
    spec = specs[0].with_params(p)
    mg = margins(spec, n_grid=o.margin_grid)
    mg_r = margins(specs[1].with_params(p), n_grid=o.margin_grid) if len(specs) > 1 else None
    att = robot_attenuation(spec, *rb)
    f_b = np.linspace(o.band_hz[0], o.band_hz[1], 200)
    te = np.abs(loop_response(spec, f_b).robot_to_error)
    att_band = float(1.0 / te.max())
    f_worst = float(f_b[int(np.argmax(te))])
    steps.append(
        f"{dof}: strategy 'rejection': searched {n_eval} designs (target resonance {', '.join(f'{f:g}' for f in p_gains)} Hz "
        f"-> kp by the paper's step 1; omega_c / resonance {', '.join(f'{x:g}' for x in o.ppf_frequency_ratios)}; "
        f"zeta_c {', '.join(f'{x:g}' for x in o.zeta_c_grid)}; PPF ratio g/((k+kp) w_c^2) 0.02..0.98; integral corner "
        f"{', '.join(f'{x:g}' for x in o.integral_corner_grid_hz)} Hz), refined by pattern search; objective: "
        f"max over {o.band_hz[0]:g}-{o.band_hz[1]:g} Hz of w |e/z_f| with w = {o.robot_weight:g} in the robot band "
        f"{rb[0]:.1f}-{rb[1]:.1f} Hz, 1 elsewhere; constraints: stable, GM >= {o.min_gain_margin_db} dB, "
        f"PM >= {o.min_phase_margin_deg} deg, MM >= {o.min_modulus_margin}, any gain-reduction margin "
        f">= {o.min_gain_reduction_margin_db:g} dB on the plant{robust}"
        + (f" (targets refused: {'; '.join(refused)})" if refused else "")
    )
    steps.append(
        f"{dof}: chose target resonance {best.target_hz:g} Hz: kp = {kp:.6g} (P-only closed-loop resonance "
        f"{f_res:.2f} Hz)"
    )
    steps.append(
        f"{dof}: PPF omega_c = {best.nu:.3f} x 2 pi {f_res:.2f} Hz = 2 pi {p.f_c_hz:.2f} Hz, zeta_c = {p.zeta_c:.3f}, "
        f"ratio g/((k+kp) w_c^2) = {best.rho:.4f} (g = {p.g:.6g})"
    )
    steps.append(f"{dof}: I part ki = kp 2 pi {best.f_i_hz:.3g} Hz = {p.ki:.6g}")
    steps.append(
        f"{dof}: robot motion -> tool error attenuated {att:.1f}x (worst case) in the robot band {rb[0]:.1f}-{rb[1]:.1f} Hz, "
        f"at least {att_band:.1f}x over {o.band_hz[0]:g}-{o.band_hz[1]:g} Hz (worst at {f_worst:.1f} Hz); "
        f"sensor-noise gain ||T||_2 = {noise_rms_gain(spec):.3f}; margins: {_fmt_margins(mg)}"
        + (f"; with {o.robust_delay_s * 1e6:.0f} us more delay: {_fmt_margins(mg_r)}" if mg_r is not None else "")
    )
    band = (best.target_hz / 2.0, min(2.5 * best.target_hz, 0.45 * fs_hz))
    f_fin, z_fin = resonance(spec, *band)
    G0 = loop_response(spec.with_params(p.replace(ki=0.0)), np.array([1e-3])).G[0]
    return DofTuning(
        dof=dof, params=p, resonance_hz=f_fin, resonance_damping=z_fin, ppf_ratio=float(best.rho),
        integral_corner_hz=float(best.f_i_hz), static_offset_without_i=float(1.0 - G0.real), margins=mg,
        steps=tuple(steps), strategy="rejection", robot_attenuation=att, robot_band_hz=tuple(rb),
        band_attenuation=att_band, robust_margins=mg_r,
    )


def _p_gain(plant: DofModel, dof: str, target_hz: float, *, fs_hz: float, delay_samples: int, method: str):
    """Step 1: the P gain that puts the P-only closed-loop resonance at ``target_hz``.

    Returns ``(spec, k, m, kp0, kp, f_res, zeta_res, band)`` with ``k = 1/P(0)``, ``m`` the plant's
    high-frequency mass, ``kp0 = m w_t^2 - k`` the first guess and ``band`` the resonance search band [Hz].
    """
    spec = LoopSpec(plant, DofControllerParams(kp=0.0), fs_hz, delay_samples, method, fs_hz)
    k = 1.0 / float(plant_response(plant, np.array([0.0]))[0].real)
    m = plant.mass
    wt = 2 * math.pi * target_hz
    if target_hz >= 0.25 * fs_hz:
        raise TuningError(f"{dof}: target resonance {target_hz} Hz must be below fs/4 = {fs_hz / 4} Hz; lower it")
    kp0 = m * wt**2 - k  # (k + kp) / m = w_t^2
    if kp0 <= 0:
        raise TuningError(
            f"{dof}: the plant's own resonance (k = {k:.4g}, m = {m:.4g}) is already above "
            f"{target_hz} Hz; a P gain cannot place the closed-loop resonance there. Raise the target."
        )
    # the resonance is looked for within [f_t / 2, 2.5 f_t]: away from the robot pairs (cancelled by
    # collocated control, damped only by the robot itself) and from the PPF filter's own pole pair
    band = (target_hz / 2.0, min(2.5 * target_hz, 0.45 * fs_hz))

    def f_err(kp: float) -> float:
        return _p_resonance_hz(spec, kp, band) - target_hz

    lo, hi = 0.3 * kp0, 3.0 * kp0
    try:
        kp = scipy.optimize.brentq(f_err, lo, hi, xtol=1e-9 * kp0)
    except ValueError as exc:
        raise TuningError(
            f"{dof}: no P gain in [{lo:.4g}, {hi:.4g}] places the closed-loop resonance at "
            f"{target_hz} Hz (plant mass {m:.4g}, stiffness {k:.4g})"
        ) from exc
    f_res = _p_resonance_hz(spec, kp, band)
    _, z_p = resonance(spec.with_params(DofControllerParams(kp=kp)), *band)
    return spec, k, m, kp0, kp, f_res, z_p, band


def _tune_dof_at(
    plant: DofModel,
    dof: str,
    options: TuningOptions,
    *,
    fs_hz: float,
    delay_samples: int,
    method: str,
) -> DofTuning:
    """The procedure at one target resonance (``options.target_resonance_hz``)."""
    o = options
    steps: list[str] = []
    spec, k, m, kp0, kp, f_res, z_p, band = _p_gain(plant, dof, o.target_resonance_hz, fs_hz=fs_hz,
                                                     delay_samples=delay_samples, method=method)
    steps.append(
        f"{dof}: kp = {kp:.6g} places the P-only closed-loop resonance at {f_res:.2f} Hz "
        f"(damping {z_p:.4f}; first guess m w^2 - k = {kp0:.6g})"
    )
    # 2. PPF onto the resonance
    wc = 2 * math.pi * f_res
    steps.append(f"{dof}: PPF omega_c = 2 pi {f_res:.2f} Hz = {wc:.2f} rad/s, zeta_c = {o.zeta_c}")

    # 3. PPF gain for damping
    def with_ratio(rho: float, ki: float = 0.0) -> DofControllerParams:
        return DofControllerParams(kp=kp, ki=ki, g=rho * (k + kp) * wc**2, omega_c=wc, zeta_c=o.zeta_c)

    def damping(rho: float) -> tuple[float, bool]:
        poles = closed_loop_poles(spec.with_params(with_ratio(rho)))
        r = poles.resonances(*band)
        return (float(r.zeta.min()) if r.zeta.size else math.nan), poles.stable

    grid = np.linspace(0.02, 0.98, o.ppf_ratio_grid)
    damp = []
    rho = math.nan
    for r in grid:
        zr, st = damping(r)
        damp.append(zr if st else -math.inf)
        if st and zr >= o.target_damping:
            rho = float(r)
            break
    if not math.isfinite(rho):
        best = int(np.argmax(damp))
        if not math.isfinite(damp[best]):
            raise TuningError(
                f"{dof}: no PPF gain in the window 0 < g/((k+kp) w_c^2) < 1 gives a stable loop with kp = {kp:.4g} "
                f"({delay_samples} samples of computation delay plus the plant's {plant.delay_s * 1e3:.3f} ms at "
                f"{fs_hz} Hz). Lower target_resonance_hz or reduce the delay."
            )
        raise TuningError(
            f"{dof}: no PPF gain below the PPF limit (ratio g/((k+kp) w_c^2) < 1) reaches resonance damping "
            f"{o.target_damping}; best stable damping {damp[best]:.4f} at ratio {grid[best]:.2f}. "
            "Lower target_damping or target_resonance_hz, or reduce the delay."
        )
    i = list(grid).index(rho)
    if i > 0:  # refine between the last grid point below target and the first above
        a = grid[i - 1]
        try:
            rho = scipy.optimize.brentq(lambda r: damping(r)[0] - o.target_damping, a, rho, xtol=1e-6)
        except ValueError:
            pass
    f_d, z_d = resonance(spec.with_params(with_ratio(rho)), *band)
    G0 = loop_response(spec.with_params(with_ratio(rho)), np.array([1e-3])).G[0]
    offset = float(1.0 - G0.real)
    steps.append(
        f"{dof}: PPF ratio g/((k+kp) w_c^2) = {rho:.4f} (g = {with_ratio(rho).g:.6g}) damps the resonance to "
        f"{z_d:.4f} at {f_d:.2f} Hz; static offset 1 - G(0) = {offset:.4f}"
    )
    # 4. I part with margins: largest corner <= integral_corner_hz; if none at this PPF gain, raise g
    def check(rho_: float, fi_: float) -> tuple[bool, DofControllerParams, Margins]:
        p_ = with_ratio(rho_, ki=kp * 2 * math.pi * fi_)
        mg_ = margins(spec.with_params(p_), n_grid=o.margin_grid)
        return _meets(mg_, o), p_, mg_

    # raise the PPF ratio in coarse steps until the margins hold, then bisect back to the least ratio
    coarse = [rho] + [float(r) for r in grid[::2] if r > rho + 1e-9]
    rhos = [coarse[0], coarse[-1]]
    tried = []
    found = False
    fi = o.integral_corner_hz
    # the I part only costs margin: if no ratio works even at the smallest corner, stop right away
    fi_min = o.integral_corner_hz * 0.5 ** math.floor(math.log2(o.integral_corner_hz / o.min_integral_corner_hz))
    if not any(check(r, fi_min)[0] for r in coarse[::-1]):
        _, _, mg = check(coarse[-1], fi_min)
        tried.append(
            f"even f_i {fi_min:.3g} Hz with PPF ratio up to {coarse[-1]:.2f} misses them (there: stable={mg.stable}, "
            f"GM {mg.gain_margin_db:.2f} dB, PM {mg.phase_margin_deg:.1f} deg, MM {mg.modulus_margin:.3f})"
        )
        fi = 0.0
    while fi >= o.min_integral_corner_hz and not found:
        prev = None
        for r in coarse:
            ok, p, mg = check(r, fi)
            if ok:
                found = True
                break
            prev = r
        if not found:
            tried.append(
                f"f_i {fi:.3g} Hz, PPF ratio {coarse[0]:.2f}..{coarse[-1]:.2f}: last stable={mg.stable}, "
                f"GM {mg.gain_margin_db:.2f} dB, PM {mg.phase_margin_deg:.1f} deg, MM {mg.modulus_margin:.3f}"
            )
            fi /= 2.0
            continue
        if prev is not None:
            lo_r, hi_r = prev, r
            while hi_r - lo_r > 0.005:
                mid = 0.5 * (lo_r + hi_r)
                ok_m, p_m, mg_m = check(mid, fi)
                if ok_m:
                    hi_r, p, mg = mid, p_m, mg_m
                else:
                    lo_r = mid
            steps.append(
                f"{dof}: margins not met at PPF ratio {rho:.4f}; raised it to {hi_r:.4f} "
                f"(resonance damping {resonance(spec.with_params(with_ratio(hi_r)), *band)[1]:.4f})"
            )
            rho = hi_r
    if not found:
        raise TuningError(
            f"{dof}: no integral corner between {o.min_integral_corner_hz} and {o.integral_corner_hz} Hz and no PPF "
            f"ratio in [{rhos[0]:.2f}, {rhos[-1]:.2f}] keeps the loop stable with GM >= {o.min_gain_margin_db} dB, "
            f"PM >= {o.min_phase_margin_deg} deg, MM >= {o.min_modulus_margin}; tried: " + "; ".join(tried)
            + ". Relax the margins, lower target_resonance_hz or reduce the computation delay."
        )
    steps.append(
        f"{dof}: I part ki = kp 2 pi {fi:.3g} Hz = {p.ki:.6g} removes the static offset; margins: "
        f"GM {mg.gain_margin_db:.2f} dB at {mg.phase_crossover_hz:.1f} Hz, PM {mg.phase_margin_deg:.1f} deg at "
        f"{mg.gain_crossover_hz:.1f} Hz, MM {mg.modulus_margin:.3f} at {mg.modulus_margin_hz:.1f} Hz"
    )
    f_fin, z_fin = resonance(spec.with_params(p), *band)
    from controller.rejection import robot_attenuation, robot_band_hz

    rb = o.robot_band_hz or robot_band_hz(plant)
    att = robot_attenuation(spec.with_params(p), *rb)
    steps.append(f"{dof}: robot motion -> tool error attenuated {att:.1f}x (worst case) in the robot band "
                 f"{rb[0]:.1f}-{rb[1]:.1f} Hz")
    return DofTuning(
        dof=dof,
        params=p,
        resonance_hz=f_fin,
        resonance_damping=z_fin,
        ppf_ratio=float(rho),
        integral_corner_hz=float(fi),
        static_offset_without_i=offset,
        margins=mg,
        steps=tuple(steps),
        strategy="paper",
        robot_attenuation=att,
        robot_band_hz=tuple(rb),
    )


def tune(
    plant: PlantModel,
    options: TuningOptions | None = None,
    *,
    base: ControllerConfig | None = None,
    progress: Callable[[str], None] | None = None,
    **config_fields: Any,
) -> TuningResult:
    """Tune both DOF of ``plant`` (the paper's steps; free choices per ``options.strategy``); see the module docstring.

    Parameters
    ----------
    plant : sysid.PlantModel
    options : TuningOptions, optional
        Strategy, targets and constraints (default: the rejection search; ``strategy="paper"``:
        120 Hz, zeta_c 0.5, damping 0.05, I corner <= 5 Hz).
    base : ControllerConfig, optional
        Geometry, limits, rate and delay to keep (its gains are replaced).
    progress : callable, optional
        Called with a short message (str) as each DOF starts and ends (the rejection search takes
        about half a second per DOF).
    **config_fields
        Further :class:`ControllerConfig` fields (``fs_hz``, ``delay_samples``, ``d_m``, ...).

    Returns
    -------
    TuningResult
    """
    if not isinstance(plant, PlantModel):
        raise TuningError(f"tune needs a sysid.PlantModel; found {type(plant).__name__}")
    o = options or TuningOptions()
    placeholder = DofControllerParams(kp=0.0)
    cfg = (base or ControllerConfig(tau=placeholder, phi=placeholder)).replace(**config_fields)
    say = progress or (lambda _msg: None)
    res = {}
    # many small dense problems: BLAS threads give nothing and cost 2.5x the CPU (spinning) on 2 cores
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        for dof in DOFS:
            say(f"{dof}: {o.strategy} strategy" + (": searching the design grid" if o.strategy == "rejection" else ""))
            res[dof] = tune_dof(plant.dof(dof), dof, o, fs_hz=cfg.fs_hz, delay_samples=cfg.delay_samples,
                                method=cfg.discretization)
            say(f"{dof}: done")
    cfg = cfg.replace(tau=res["tau"].params, phi=res["phi"].params)
    steps = res["tau"].steps + res["phi"].steps
    return TuningResult(config=cfg, steps=steps, tau=res["tau"], phi=res["phi"], options=o)
