"""Horizontal test trajectories of the wrist (retracted <-> stretched out) and their joint references.

A trajectory is a sequence of straight horizontal moves of the wrist-1 point (the tool points down,
so the flange moves on the same line). Profiles:

* ``"constant"``: constant velocity ``v`` from standstill -- the velocity jumps at start and end
  (infinite jerk; what the paper's simulation used to excite the structure);
* ``"min_jerk"``: ``x = x0 + L (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / T``, with ``T = 1.875 L / v``
  so that ``v`` is the peak speed (how the real robot moves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from datasets import robot as R
from datasets.errors import DatasetError
from datasets.kinematics import PATH_Y_M, ik_wrist, wrist_jacobian

__all__ = ["Move", "Trajectory", "PROFILES", "JointReference"]

PROFILES = ("constant", "min_jerk")


@dataclass(frozen=True)
class Move:
    """One horizontal move of the wrist point.

    Parameters
    ----------
    x_end_m : float
        Target wrist ``X`` [m] (the start is where the previous move ended).
    speed_m_s : float
        Constant speed, or the peak speed of a minimum-jerk move [m/s].
    profile : {"constant", "min_jerk"}
    dwell_s : float
        Standstill after the move [s].
    """

    x_end_m: float
    speed_m_s: float
    profile: str = "min_jerk"
    dwell_s: float = 0.5

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise DatasetError(f"profile must be one of {PROFILES}; found {self.profile!r}")
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0):
            raise DatasetError(f"speed_m_s must be > 0 m/s; found {self.speed_m_s!r}")
        if not (math.isfinite(self.dwell_s) and self.dwell_s >= 0):
            raise DatasetError(f"dwell_s must be >= 0 s; found {self.dwell_s!r}")

    def duration(self, x_start_m: float) -> float:
        """Duration of the motion itself [s] (without the dwell)."""
        L = abs(self.x_end_m - x_start_m)
        return (1.875 if self.profile == "min_jerk" else 1.0) * L / self.speed_m_s


@dataclass(frozen=True)
class JointReference:
    """Sampled joint reference, shapes (n, 3): angles [rad], rates [rad/s], accelerations [rad/s^2]."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    x_wrist_m: np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """A start position, an initial dwell and a sequence of moves.

    Parameters
    ----------
    x_start_m : float
        Initial wrist ``X`` [m].
    moves : tuple of Move
    t_start_s : float
        Standstill before the first move [s].
    """

    x_start_m: float
    moves: tuple[Move, ...] = ()
    t_start_s: float = 0.5

    @property
    def duration_s(self) -> float:
        """Total duration including all dwells [s]."""
        t, x = self.t_start_s, self.x_start_m
        for m in self.moves:
            t += m.duration(x) + m.dwell_s
            x = m.x_end_m
        return t

    def wrist(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wrist ``X`` position [m], velocity [m/s] and acceleration [m/s^2] at times ``t`` [s], shape (n,)."""
        t = np.asarray(t, dtype=float)
        x = np.full(t.shape, float(self.x_start_m))
        v = np.zeros(t.shape)
        a = np.zeros(t.shape)
        t0, x0 = self.t_start_s, self.x_start_m
        for m in self.moves:
            T = m.duration(x0)
            L = m.x_end_m - x0
            if T > 0:
                s = np.clip((t - t0) / T, 0.0, 1.0)
                inside = (t >= t0) & (t < t0 + T)
                if m.profile == "min_jerk":
                    pos = x0 + L * (10 * s**3 - 15 * s**4 + 6 * s**5)
                    vel = L / T * (30 * s**2 - 60 * s**3 + 30 * s**4)
                    acc = L / T**2 * (60 * s - 180 * s**2 + 120 * s**3)
                else:
                    pos = x0 + L * s
                    vel = np.full(t.shape, L / T)
                    acc = np.zeros(t.shape)  # velocity steps at both ends (infinite jerk)
                after = t >= t0
                x = np.where(after, pos, x)
                v = np.where(inside, vel, v)
                a = np.where(inside, acc, a)
            t0 += T + m.dwell_s
            x0 = m.x_end_m
        return x, v, a

    def joint_reference(self, t: np.ndarray, y_m: float = PATH_Y_M) -> JointReference:
        """Joint reference by inverse kinematics: ``qdot = J^-1 xdot``, ``qddot = J^-1 (xddot - Jdot qdot)``."""
        x, v, a = self.wrist(t)
        q = ik_wrist(x, y_m)
        J = wrist_jacobian(q)
        xd = np.stack([v, np.zeros_like(v)], axis=1)
        qd12 = np.linalg.solve(J, xd[:, :, None])[:, :, 0]
        a1, a2 = q[:, 0], q[:, 0] + q[:, 1]
        w1, w2 = qd12[:, 0], qd12[:, 0] + qd12[:, 1]
        # Jdot qdot of the wrist point: -(L1 w1^2 u1 + L2 w2^2 u2)
        jdqd = -np.stack([R.L_UPPER_M * w1**2 * np.cos(a1) + R.L_FORE_M * w2**2 * np.cos(a2),
                          R.L_UPPER_M * w1**2 * np.sin(a1) + R.L_FORE_M * w2**2 * np.sin(a2)], axis=1)
        xdd = np.stack([a, np.zeros_like(a)], axis=1) - jdqd
        qdd12 = np.linalg.solve(J, xdd[:, :, None])[:, :, 0]
        qd = np.column_stack([qd12, -qd12.sum(axis=1)])
        qdd = np.column_stack([qdd12, -qdd12.sum(axis=1)])
        return JointReference(q, qd, qdd, x)

    def to_dict(self) -> dict:
        return {
            "x_start_m": self.x_start_m,
            "t_start_s": self.t_start_s,
            "moves": [{"x_end_m": m.x_end_m, "speed_m_s": m.speed_m_s, "profile": m.profile, "dwell_s": m.dwell_s}
                      for m in self.moves],
        }
