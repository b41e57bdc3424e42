"""Synthetic frames in the log schema, for examples, tests and benchmarks (no physics).

Signals are random but plausible (micrometre sensor readings, sub-ampere currents), so the
checks pass on them; see ``datasets`` for the physical truth simulator.
"""

from __future__ import annotations

import numpy as np

from esu.core.rigconfig import DEFAULT_FS_HZ
from logging_io.modes import Mode
from logging_io.schema import ROBOT_STATE, STABILIZER, TRUTH

__all__ = ["synthetic_frames"]


def synthetic_frames(
    duration_s: float,
    rng: np.random.Generator,
    *,
    fs_hz: float = DEFAULT_FS_HZ,
    robot_fs_hz: float = 500.0,
    start_time_ns: int = 0,
    truth: bool = True,
    mode: Mode = Mode.stabilizing,
) -> dict[str, dict[str, np.ndarray]]:
    """Frames (dicts of arrays) for ``/esu/stabilizer``, ``/robot/state`` and ``/esu/truth``.

    Parameters
    ----------
    duration_s : float
        Length of the run [s].
    rng : numpy.random.Generator
        Source of the random signals.
    fs_hz, robot_fs_hz : float
        Sample rates [Hz] of the stabilizer/truth and the robot channel.
    start_time_ns : int
        Log time of the first sample [ns].

    Returns
    -------
    dict of topic -> dict of column -> ndarray, shape (n,)
    """
    n = int(round(duration_s * fs_hz))
    lt = start_time_ns + np.round(np.arange(n) * (1e9 / fs_hz)).astype(np.int64)
    stab: dict[str, np.ndarray] = {"log_time_ns": lt, "counter": np.arange(n, dtype=np.uint64)}
    for c in ("x_l", "x_r", "tau_d", "phi_d"):
        stab[c] = rng.normal(0.0, 1e-5, n)
    for c in ("i_des_l", "i_des_r", "i_meas_l", "i_meas_r", "exc_l", "exc_r"):
        stab[c] = rng.normal(0.0, 0.1, n)
    stab["mode"] = np.full(n, int(mode), np.uint8)
    m = int(round(duration_s * robot_fs_hz))
    rt = start_time_ns + np.round(np.arange(m) * (1e9 / robot_fs_hz)).astype(np.int64)
    robot: dict[str, np.ndarray] = {"log_time_ns": rt, "controller_time": rt * 1e-9}
    for k in range(6):
        robot[f"q_{k}"] = rng.uniform(-3.0, 3.0, m)
        robot[f"tcp_pose_{k}"] = rng.uniform(-1.0, 1.0, m)
    out = {STABILIZER.topic: stab, ROBOT_STATE.topic: robot}
    if truth:
        out[TRUTH.topic] = {"log_time_ns": lt.copy(), **{c: rng.normal(0.0, 1e-5, n) for c in TRUTH.columns}}
    return out
