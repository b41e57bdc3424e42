"""Identification over time windows and robot poses: the robot pair's motion against truth."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sysid import DofModel, PlatformMode, RobotPair, SysidError, multisine
from sysid.synthetic import simulate_open_loop
from sysid.windows import identify_windows, track_table

FS = 5000.0


def test_windows_follow_a_moving_robot_pair():
    # two poses: the robot mode (zero) at 14 Hz, then at 11 Hz; each segment starts from rest
    a = DofModel(PlatformMode(22.4, 0.006, 2.6e-4), (RobotPair(13.7, 0.02, 14.0, 0.02),))
    b = DofModel(PlatformMode(22.1, 0.006, 2.6e-4), (RobotPair(10.6, 0.02, 11.0, 0.02),))
    rng = np.random.default_rng(0)
    exc = multisine(FS, 2.0, 20, 3.0, 80.0, phase="random", rng=rng, amplitude=0.5)
    half = exc.signal.size // 2
    y = np.concatenate([simulate_open_loop(a, exc.signal[:half], FS, rng, white_std=1e-6),
                        simulate_open_loop(b, exc.signal[half:], FS, rng, white_std=1e-6)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = identify_windows(exc.signal, y, FS, windows=[(6.0, 20.0), (26.0, 40.0)],
                               excitation=exc.description, holdout_fraction=0.0)
    table = track_table(res)
    assert list(table["n_pairs"]) == [1, 1]
    for row, truth in zip(table.itertuples(), (a, b)):
        q = truth.robot_pairs[0]
        assert abs(row.pair0_pole_f_hz / q.pole_f_hz - 1) < 0.01 and abs(row.pair0_zero_f_hz / q.zero_f_hz - 1) < 0.01
        assert abs(row.platform_f_hz / truth.platform.f_hz - 1) < 1e-3
    # the zero moved by 3 Hz, far outside both standard deviations
    assert table.pair0_zero_f_hz[0] - table.pair0_zero_f_hz[1] > 100 * table.pair0_zero_f_hz_std.max()
    with pytest.raises(SysidError, match="periods"):
        identify_windows(exc.signal, y, FS, windows=[(6.0, 7.0)], excitation=exc.description)
