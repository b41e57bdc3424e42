"""Named simulation scenarios: what the robot does, what the unit does, which disturbances act.

Each shipped dataset is one scenario run with one seed (see ``datasets/data/manifest.json``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from datasets.errors import DatasetError, UnknownDatasetError
from datasets.kinematics import PATH_X_M, POSES
from datasets.trajectory import Move, Trajectory
from esu.core.modes import Mode

__all__ = ["Scenario", "SCENARIOS", "get_scenario", "MODES"]

#: The unit mode names (:class:`esu.core.Mode`).
MODES = Mode.names()


@dataclass(frozen=True)
class Scenario:
    """One simulated run.

    Parameters
    ----------
    name : str
    mode : str
        Unit mode (``docs/interfaces.md``): off, stabilizing, ident_open, ident_closed, blocked.
    duration_s : float
        Logged duration [s].
    pose : str
        Named pose (:data:`datasets.kinematics.POSES`) where the robot stands (ignored with a trajectory,
        which starts where it starts).
    trajectory : Trajectory or None
        Robot motion; ``None`` = standing at ``pose``.
    push_force_n : float
        Vertical push on the elbow (UR joint 3) between 4 s and 6 s [N]; 0 = none.
    gear_noise : bool
        Broadband gear torque noise on every joint.
    excitation_peak_n : float
        Peak of each DOF's multisine force for the identification modes [N] (phi: ``r_a`` times it
        in N m); ``0`` = scale to 25 % of the stroke on the nominal plant (open loop).
    preroll_s : float
        Simulated but not logged time before the log starts [s] (periodic steady state for
        identification; a whole number of excitation periods).
    description : str
    """

    name: str
    mode: str
    duration_s: float
    pose: str = "b"
    trajectory: Trajectory | None = None
    push_force_n: float = 0.0
    gear_noise: bool = True
    excitation_peak_n: float = 0.0
    excitation_period_s: float = 2.0
    excitation_band_hz: tuple[float, float] = (1.0, 250.0)
    preroll_s: float = 0.0
    description: str = ""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise DatasetError(f"scenario mode must be one of {MODES}; found {self.mode!r}")
        if self.pose not in POSES:
            raise DatasetError(f"scenario pose must be one of {sorted(POSES)}; found {self.pose!r}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise DatasetError(f"duration_s must be > 0 s; found {self.duration_s!r}")
        if self.preroll_s < 0 or self.push_force_n < 0 or self.excitation_peak_n < 0:
            raise DatasetError("preroll_s, push_force_n and excitation_peak_n must be >= 0")

    @property
    def excited(self) -> bool:
        return self.mode in ("ident_open", "ident_closed")

    @property
    def controlled(self) -> bool:
        return self.mode in ("stabilizing", "ident_closed")

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "mode": self.mode, "duration_s": self.duration_s, "pose": self.pose,
            "trajectory": None if self.trajectory is None else self.trajectory.to_dict(),
            "push_force_n": self.push_force_n, "gear_noise": self.gear_noise,
            "excitation_peak_n": self.excitation_peak_n, "excitation_period_s": self.excitation_period_s,
            "excitation_band_hz": list(self.excitation_band_hz), "preroll_s": self.preroll_s,
            "description": self.description,
        }


_X0, _X1 = PATH_X_M
_FAST = Trajectory(_X0, (Move(_X1, 1.0, "min_jerk", 0.6), Move(_X0, 1.0, "min_jerk", 0.6)), t_start_s=0.5)
_SLOW = Trajectory(0.88, (Move(0.96, 0.03, "min_jerk", 0.25),), t_start_s=0.25)
_FAST_CONST = Trajectory(_X0, (Move(_X1, 1.0, "constant", 0.6), Move(_X0, 1.0, "constant", 0.6)), t_start_s=0.5)
# the push run stops at pose b (0.78 m, where the identification runs stand) and is pushed standing there:
# the stroke budget (+-2.5 mm hard stops) is mostly the quasi-static sag relative to the start pose. Moving on to
# full stretch (1.0 m, the old end point) put the 0.1 m/s stop and the push on top of ~1.5 mm of sag: 2.38 mm
# of stroke on the soft corner of the truth ranges even with no push, and 9 of 12 drawn rigs hit the stops
# with 40 N (benchmarks/datasets_stroke_margin.py). Move 0.5 -> 3.3 s, standing 3.3 -> 7 s, push 4 -> 6 s.
_PUSH_X1 = POSES["b"]
_PUSH_FORCE_N = 40.0
_PUSH = Trajectory(_X0, (Move(_PUSH_X1, 0.1, "constant", 7.0 - 0.5 - (_PUSH_X1 - _X0) / 0.1),), t_start_s=0.5)


def _horizontal(speed: str, traj: Trajectory, mode: str, what: str) -> Scenario:
    return Scenario(f"horizontal_{speed}_{'reference' if mode == 'blocked' else 'stabilized'}", mode,
                    round(traj.duration_s, 3), trajectory=traj, description=what)


def _push(mode: str, what: str) -> Scenario:
    return Scenario(f"push_{'reference' if mode == 'blocked' else 'stabilized'}", mode, 7.0, trajectory=_PUSH,
                    push_force_n=_PUSH_FORCE_N,
                    description=f"0.1 m/s constant-velocity move (high jerk at start and stop) {_X0:.2f} -> "
                                f"{_PUSH_X1:.2f} m (pose b), {_PUSH_FORCE_N:g} N push on the elbow 4-6 s while "
                                f"standing there, {what}")


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in [
        *[
            Scenario(f"ident_open_pose_{p}", "ident_open", 6.0, pose=p, preroll_s=6.0,
                     description=f"open-loop identification at pose {p} (wrist X = {POSES[p]} m): periodic "
                                 "multisine, tau on even and phi on odd lines, 3 logged periods of 2 s")
            for p in ("a", "b", "c")
        ],
        # closed loop: the stiff stabilizer (kp ~ 90x the spring) cancels the excitation force, so the plant is
        # seen only through y ~ r / K; the information goes with |r|^2 and the record length. 25 N peak (the
        # controller's own peak current then ~26 N of the 35 N), only the lines where the plant's modes are
        # (5-50 Hz), 5 s periods (0.4 Hz per DOF: several lines in each mode's half-power band), 3 periods
        # (2 fitted, 1 held out) = 15 s, 7.4 MB
        Scenario("ident_closed_loop", "ident_closed", 15.0, pose="b", preroll_s=5.0, excitation_peak_n=25.0,
                 excitation_period_s=5.0, excitation_band_hz=(5.0, 50.0),
                 description="closed-loop identification at pose b: periodic multisine (25 N peak, 5-50 Hz, tau on "
                             "even and phi on odd lines, 3 logged periods of 5 s) added to the running stabilizer"),
        _horizontal("003mps", _SLOW, "blocked", "0.03 m/s (peak) minimum-jerk move over part of the path (0.88 -> 0.96 m), springs blocked"),
        _horizontal("003mps", _SLOW, "stabilizing", "0.03 m/s (peak) minimum-jerk move over part of the path (0.88 -> 0.96 m), stabilized"),
        _horizontal("1mps", _FAST, "blocked", "1 m/s (peak) minimum-jerk forward and backward over the whole path, springs blocked"),
        _horizontal("1mps", _FAST, "stabilizing", "1 m/s (peak) minimum-jerk forward and backward over the whole path, stabilized"),
        Scenario("horizontal_1mps_constant_reference", "blocked", round(_FAST_CONST.duration_s, 3), trajectory=_FAST_CONST,
                 description="1 m/s constant velocity (velocity steps: high jerk) forward and backward, springs blocked"),
        Scenario("horizontal_1mps_constant_stabilized", "stabilizing", round(_FAST_CONST.duration_s, 3),
                 trajectory=_FAST_CONST,
                 description="1 m/s constant velocity (velocity steps: high jerk) forward and backward, stabilized"),
        _push("blocked", "springs blocked"),
        _push("stabilizing", "stabilized"),
        Scenario("standstill_off", "off", 2.0, pose="b", description="robot standing at pose b, unit off (free platform)"),
    ]
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name`` (raises :class:`UnknownDatasetError` listing the known ones)."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise UnknownDatasetError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None
