"""Identification over time windows of one record, or over several runs at different robot poses.

Reports how the robot pole-zero pairs (and the platform mode) move: one row per window or run
with every frequency and its standard deviation, plus the mean joint angles when robot states
are given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from sysid.errors import SysidError
from sysid.identify import DofIdentifier
from sysid.model import DofModel

__all__ = ["WindowResult", "identify_windows", "track_table"]


@dataclass(frozen=True, eq=False)
class WindowResult:
    """One window's (or run's) identification.

    Attributes
    ----------
    label : str
        Window ``"t0-t1 s"`` or run name.
    t_start_s, t_end_s : float
        Time span [s] (NaN for runs).
    model : DofModel
    order_reason : str
    q_mean : ndarray or None, shape (6,)
        Mean joint angles [rad] over the window (when robot states were given).
    """

    label: str
    t_start_s: float
    t_end_s: float
    model: DofModel
    order_reason: str
    q_mean: np.ndarray | None = None


def identify_windows(u: np.ndarray, y: np.ndarray, fs_hz: float, *, windows: Sequence[tuple[float, float]] | None = None,
                     window_s: float | None = None, excitation: Mapping[str, Any] | None = None,
                     robot: Any = None, settle_s: float = 5.0, **params: Any) -> list[WindowResult]:
    """Identify the DOF separately in each time window.

    Parameters
    ----------
    u, y : ndarray, shape (n,)
        Force and DOF, time-first, sampled at ``fs_hz`` from ``t = 0``.
    windows : sequence of (t0, t1), optional
        Explicit windows [s].
    window_s : float, optional
        Else: consecutive windows of this length after the first ``settle_s`` (rounded to whole
        excitation periods when the excitation is periodic).
    excitation : dict, optional
        Excitation description (periodic windows start on period boundaries).
    robot : pandas.DataFrame, optional
        Robot states with ``t`` and ``q_0..q_5`` (``/robot/state``): the window's mean pose is reported.
    settle_s : float
        Transient skipped at the record start (not inside the windows: the excitation runs on).
    **params
        Passed to :class:`DofIdentifier` (``band_hz``, ``max_pairs``...).
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    n = u.size
    desc = dict(excitation or {})
    N = int(desc["period_samples"]) if desc.get("periodic") and "period_samples" in desc else 1
    if windows is None:
        if not window_s or window_s <= 0:
            raise SysidError("give windows=[(t0, t1), ...] or a positive window_s [s]")
        s0 = int(math.ceil(settle_s * fs_hz / N)) * N
        w = max(N, int(round(window_s * fs_hz / N)) * N)
        spans = [(a, a + w) for a in range(s0, n - w + 1, w)]
    else:
        spans = []
        for t0, t1 in windows:
            a = int(math.ceil(t0 * fs_hz / N - 1e-9)) * N
            b = a + int((min(t1 * fs_hz, n) - a) // N) * N
            spans.append((a, b))
    if not spans:
        raise SysidError(f"no window fits into the record of {n / fs_hz:.1f} s (window {window_s} s after {settle_s} s)")
    out = []
    for a, b in spans:
        if b - a < 2 * N or b > n:
            raise SysidError(f"window {a / fs_hz:.2f}-{b / fs_hz:.2f} s holds fewer than 2 excitation periods")
        idf = DofIdentifier(settle_s=0.0, **params).fit(u[a:b], y[a:b], fs_hz, excitation=desc or None)
        q = None
        if robot is not None and "t" in robot:
            t = np.asarray(robot["t"], dtype=float)
            m = (t >= a / fs_hz) & (t < b / fs_hz)
            cols = [f"q_{i}" for i in range(6) if f"q_{i}" in robot]
            if m.any() and cols:
                q = np.asarray(robot.loc[m, cols] if hasattr(robot, "loc") else
                               np.column_stack([np.asarray(robot[c])[m] for c in cols])).mean(axis=0)
        out.append(WindowResult(f"{a / fs_hz:.2f}-{b / fs_hz:.2f} s", a / fs_hz, b / fs_hz, idf.model_,
                                idf.order_reason_, q))
    return out


def track_table(results: Sequence[WindowResult]):
    """A pandas DataFrame, one row per window/run: platform and each robot pair with standard deviations."""
    import pandas as pd

    rows = []
    for r in results:
        m = r.model
        row: dict[str, Any] = {"label": r.label, "t_start_s": r.t_start_s, "t_end_s": r.t_end_s,
                               "platform_f_hz": m.platform.f_hz, "platform_f_hz_std": m.platform.f_hz_std,
                               "platform_zeta": m.platform.zeta, "platform_zeta_std": m.platform.zeta_std,
                               "n_pairs": len(m.robot_pairs)}
        for i, p in enumerate(m.robot_pairs):
            row.update({f"pair{i}_pole_f_hz": p.pole_f_hz, f"pair{i}_pole_f_hz_std": p.pole_f_hz_std,
                        f"pair{i}_zero_f_hz": p.zero_f_hz, f"pair{i}_zero_f_hz_std": p.zero_f_hz_std,
                        f"pair{i}_pole_zeta": p.pole_zeta})
        if r.q_mean is not None:
            row.update({f"q_{i}": float(v) for i, v in enumerate(r.q_mean)})
        rows.append(row)
    return pd.DataFrame(rows)
