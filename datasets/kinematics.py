"""Planar kinematics of the arm: inverse kinematics of the wrist-1 point and the named poses.

Coordinates relative to the shoulder joint: ``X`` horizontal (towards the stretched-out
direction), ``Y`` vertical (up). The tool always points down: ``a3 = q1 + q2 + q3 = -pi/2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from datasets.errors import DatasetError
from datasets.robot import L_FORE_M, L_UPPER_M

__all__ = ["ik_wrist", "wrist_jacobian", "POSES", "PATH_X_M", "PATH_Y_M", "pose_q", "Workspace", "WORKSPACE"]

#: the horizontal test path of the wrist-1 point: retracted -> stretched out, at shoulder height [m]
PATH_X_M = (0.50, 1.00)
PATH_Y_M = 0.0

#: named robot poses (wrist-1 ``X`` [m] on the path); ``b`` is the test pose (first mode ~14 Hz)
POSES: dict[str, float] = {"a": 0.55, "b": 0.78, "c": 1.00}


@dataclass(frozen=True)
class Workspace:
    """The region over which the robot's modes are specified (tool pointing down, elbow up).

    Attributes
    ----------
    reach_m : (float, float)
        Distance of the wrist-1 point from the shoulder axis [m] (the arm reaches 1.184 m;
        1.05 m keeps the elbow 30 deg off the stretched singularity).
    height_m : (float, float)
        Height of the wrist-1 point relative to the shoulder [m].
    payload_kg : (float, float)
        Extra payload at the flange besides the unit [kg] (:attr:`RigConfig.payload_kg`; UR10: up to 10 kg).
    """

    reach_m: tuple[float, float] = (0.35, 1.05)
    height_m: tuple[float, float] = (-0.3, 0.4)
    payload_kg: tuple[float, float] = (0.0, 5.0)

    def grid(self, n_reach: int = 5, n_height: int = 3) -> np.ndarray:
        """Joint angles (n, 3) [rad] on a reach x height grid (points outside the reach annulus dropped).

        Reaches and heights are evenly spaced including the ends; a height beyond a reach (the wrist
        cannot be higher than its distance from the shoulder) is left out.
        """
        pts = [(math.sqrt(r * r - y * y), y)
               for r in np.linspace(*self.reach_m, n_reach) for y in np.linspace(*self.height_m, n_height)
               if abs(y) < r]
        x, y = np.array(pts).T
        return ik_wrist(x, y)


#: the documented workspace (first robot mode 8.7-21.6 Hz over it with the nominal rig)
WORKSPACE = Workspace()


def ik_wrist(x: np.ndarray, y: np.ndarray | float = PATH_Y_M) -> np.ndarray:
    """Joint angles (elbow up, tool down) that put wrist-1 at ``(x, y)`` [m].

    Parameters
    ----------
    x : array_like, shape (n,)
        Horizontal wrist-1 position(s) from the shoulder [m].
    y : float or array_like, shape (n,)
        Vertical position(s) [m].

    Returns
    -------
    ndarray, shape (n, 3)
        ``q1, q2, q3`` [rad].
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    y = np.broadcast_to(np.asarray(y, dtype=float), x.shape)
    r2 = x**2 + y**2
    L1, L2 = L_UPPER_M, L_FORE_M
    c2 = (r2 - L1**2 - L2**2) / (2 * L1 * L2)
    if np.any(np.abs(c2) > 1.0):
        raise DatasetError(f"wrist position out of reach: |r| must lie in [{abs(L1 - L2):.3f}, {L1 + L2:.3f}] m; "
                              f"found up to {math.sqrt(float(r2.max())):.3f} m")
    q2 = -np.arccos(np.clip(c2, -1.0, 1.0))  # elbow up
    q1 = np.arctan2(y, x) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    q3 = -math.pi / 2 - q1 - q2
    return np.stack([q1, q2, q3], axis=1)


def wrist_jacobian(q: np.ndarray) -> np.ndarray:
    """Jacobian ``d(x_w, y_w)/d(q1, q2)`` of the wrist-1 point, shape (n, 2, 2)."""
    q = np.atleast_2d(q)
    a1, a2 = q[:, 0], q[:, 0] + q[:, 1]
    L1, L2 = L_UPPER_M, L_FORE_M
    J = np.empty((q.shape[0], 2, 2))
    J[:, 0, 0] = -L1 * np.sin(a1) - L2 * np.sin(a2)
    J[:, 0, 1] = -L2 * np.sin(a2)
    J[:, 1, 0] = L1 * np.cos(a1) + L2 * np.cos(a2)
    J[:, 1, 1] = L2 * np.cos(a2)
    return J


def pose_q(pose: str | float) -> np.ndarray:
    """Joint angles (3,) of a named pose (``"a"``, ``"b"``, ``"c"``) or a wrist ``X`` [m] on the path."""
    if isinstance(pose, str):
        if pose not in POSES:
            raise DatasetError(f"pose must be one of {sorted(POSES)} or a wrist X in metres; found {pose!r}")
        pose = POSES[pose]
    return ik_wrist(np.array([float(pose)]))[0]
