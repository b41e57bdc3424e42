"""Robustness of a design over a family of plants, and the paper's robot-interaction claim.

The family is built with :func:`sysid.model.two_mass_dof`: a platform of stabilized mass ``m``
on its springs (uncoupled eigenfrequency ``f_platform_hz``, damping ``zeta_p``) mounted on a
robot mode of modal mass ``M`` and frequency ``f_robot_hz``. Each member is analysed as the
loop is implemented (discrete, ZOH plant, computation delay).

The paper (III.A) claims that the interaction with the robot's structure only has to be
considered above about 10 kg of stabilized mass. :func:`mass_interaction_study` checks it: for
each mass the design is scaled to that mass (gains proportional to ``m``, which keeps the
robot-free loop identical) and evaluated over the robot modes and platform dampings; the robot
"matters" where the loop goes unstable or its modulus margin drops by more than
``threshold`` (relative) against the robot-free plant of the same mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

from controller.config import ControllerConfig, DofControllerParams
from controller.errors import AnalysisError
from controller.loop import LoopSpec, Margins, margins
from esu.core.plant import DofModel, PlatformMode, two_mass_dof

__all__ = [
    "FamilyMember",
    "RobustnessReport",
    "MassInteraction",
    "plant_family",
    "evaluate_family",
    "mass_interaction_study",
    "scale_params",
    "first_mass_where_robot_matters",
]


@dataclass(frozen=True)
class FamilyMember:
    """One plant of the family: its parameters and the margins of the design on it."""

    mass_kg: float
    robot_f_hz: float
    zeta_p: float
    margins: Margins


@dataclass(frozen=True)
class RobustnessReport:
    """Worst cases over a family (``None`` where no member qualifies).

    ``worst_gain_margin`` has the gain margin closest to 0 dB, ``worst_phase_margin`` the
    smallest phase margin, ``worst_modulus_margin`` the smallest ``min |1 + L|`` of the stable
    members; ``unstable`` lists the members whose closed loop is unstable.
    """

    members: tuple[FamilyMember, ...]
    worst_gain_margin: FamilyMember | None
    worst_phase_margin: FamilyMember | None
    worst_modulus_margin: FamilyMember | None
    unstable: tuple[FamilyMember, ...]

    @property
    def all_stable(self) -> bool:
        return not self.unstable


def plant_family(
    mass_kg: Iterable[float] = (0.2, 1.0, 2.0, 5.0, 10.0),
    robot_f_hz: Iterable[float] = (9.0, 12.0, 14.0, 17.0, 21.0),
    zeta_p: Iterable[float] = (0.005, 0.02),
    *,
    robot_mass_kg: float = 8.0,
    f_platform_hz: float = 22.0,
    robot_zeta: float = 0.02,
    inertia_scale: float = 1.0,
) -> list[tuple[dict[str, float], DofModel]]:
    """Plants over the grid ``mass_kg x robot_f_hz x zeta_p`` (tau; ``inertia_scale`` [m^2] turns
    masses into inertias for phi, e.g. 1e-3 for the nominal unit's 2e-4 kg m^2 per 0.2 kg)."""
    out = []
    for m in mass_kg:
        for fr in robot_f_hz:
            for z in zeta_p:
                if not (m > 0 and fr > 0 and z >= 0):
                    raise AnalysisError(f"family parameters must be positive; found m={m}, f_robot={fr}, zeta={z}")
                plant = two_mass_dof(
                    m=m * inertia_scale, f_platform_hz=f_platform_hz, zeta_platform=z,
                    M=robot_mass_kg * inertia_scale, f_robot_hz=fr, zeta_robot=robot_zeta,
                )
                out.append(({"mass_kg": float(m), "robot_f_hz": float(fr), "zeta_p": float(z)}, plant))
    return out


def scale_params(p: DofControllerParams, factor: float) -> DofControllerParams:
    """Gains ``kp, ki, g`` scaled by ``factor`` (filter frequency and damping unchanged)."""
    return p.replace(kp=p.kp * factor, ki=p.ki * factor, g=p.g * factor)


def _report(members: Sequence[FamilyMember]) -> RobustnessReport:
    stable = [m for m in members if m.margins.stable]
    unstable = tuple(m for m in members if not m.margins.stable)

    def pick(seq, key):
        return min(seq, key=key) if seq else None

    return RobustnessReport(
        members=tuple(members),
        worst_gain_margin=pick(
            [m for m in stable if math.isfinite(m.margins.gain_margin_db)], lambda m: abs(m.margins.gain_margin_db)
        ),
        worst_phase_margin=pick(stable, lambda m: m.margins.phase_margin_deg),
        worst_modulus_margin=pick(stable, lambda m: m.margins.modulus_margin),
        unstable=unstable,
    )


def evaluate_family(
    config: ControllerConfig,
    family: Sequence[tuple[dict[str, float], DofModel]],
    dof: str = "tau",
    *,
    design_mass_kg: float | None = None,
    n_grid: int = 3000,
) -> RobustnessReport:
    """Margins of ``config``'s ``dof`` loop on every plant of ``family`` and the worst cases.

    With ``design_mass_kg`` the gains are scaled by ``mass_kg / design_mass_kg`` for each member
    (a design retuned to the member's mass); without, the design is used as it is.
    """
    base = config.dof(dof)
    members = []
    for info, plant in family:
        p = base if design_mass_kg is None else scale_params(base, info["mass_kg"] / design_mass_kg)
        spec = LoopSpec(plant, p, config.fs_hz, config.delay_samples, config.discretization, config.fs_hz)
        members.append(FamilyMember(info["mass_kg"], info["robot_f_hz"], info["zeta_p"], margins(spec, n_grid=n_grid)))
    return _report(members)


@dataclass(frozen=True)
class MassInteraction:
    """Per stabilized mass: robot-free margins, the worst case with the robot, and the verdict."""

    mass_kg: float
    robot_free: Margins
    with_robot: RobustnessReport
    modulus_margin_drop: float
    matters: bool


def mass_interaction_study(
    config: ControllerConfig,
    design_mass_kg: float,
    masses_kg: Sequence[float] = (0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0),
    robot_f_hz: Sequence[float] = (9.0, 12.0, 14.0, 17.0, 21.0),
    zeta_p: Sequence[float] = (0.005, 0.02),
    *,
    robot_mass_kg: float = 8.0,
    f_platform_hz: float = 22.0,
    threshold: float = 0.1,
    dof: str = "tau",
    n_grid: int = 3000,
) -> tuple[MassInteraction, ...]:
    """For each mass: does the robot's structure change the loop (see the module docstring)?

    ``modulus_margin_drop`` is ``1 - MM_worst / MM_free`` (``inf`` when a member is unstable).
    """
    out = []
    for m in masses_kg:
        p = scale_params(config.dof(dof), m / design_mass_kg)
        zeta_ref = min(zeta_p)
        free = DofModel(PlatformMode(f_hz=f_platform_hz, zeta=zeta_ref, gain=1.0 / (m * (2 * math.pi * f_platform_hz) ** 2)))
        mf = margins(LoopSpec(free, p, config.fs_hz, config.delay_samples, config.discretization, config.fs_hz),
                     n_grid=n_grid)
        fam = plant_family((m,), robot_f_hz, zeta_p, robot_mass_kg=robot_mass_kg, f_platform_hz=f_platform_hz)
        rep = evaluate_family(config.replace(**{dof: p}), fam, dof, n_grid=n_grid)
        if rep.unstable or rep.worst_modulus_margin is None:
            drop = math.inf
        else:
            drop = 1.0 - rep.worst_modulus_margin.margins.modulus_margin / mf.modulus_margin
        out.append(MassInteraction(float(m), mf, rep, float(drop), bool(drop > threshold)))
    return tuple(out)


def first_mass_where_robot_matters(study: Sequence[MassInteraction]) -> float | None:
    """The smallest mass of a :func:`mass_interaction_study` where the robot matters (None: nowhere)."""
    hits = [s.mass_kg for s in study if s.matters]
    return min(hits) if hits else None

