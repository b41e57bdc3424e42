"""Identification over time windows and robot poses: the robot pair's motion against truth."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sysid import DofModel, PlantModel, PlatformMode, RobotPair, SysidError, multisine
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


def test_pose_runs_of_the_shipped_datasets_show_the_pair_moving():
    datasets = pytest.importorskip("datasets")
    from sysid.plant_id import identify_log
    from sysid.windows import WindowResult

    rows, truths = [], []
    for pose in ("a", "b", "c"):
        try:
            log = datasets.load(f"ident_open_pose_{pose}")
        except Exception as exc:  # noqa: BLE001
            pytest.skip(f"datasets unavailable: {exc}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pid = identify_log(log)
        rows.append(WindowResult(pose, np.nan, np.nan, pid.model_.tau, pid.dof_["tau"].order_reason_))
        truths.append(PlantModel.from_dict(log.truth["plant_model"]).tau)
    table = track_table(rows)
    # the lowest robot pair (the arm's first mode) falls from pose a to c, as in the truth
    est = table["pair0_zero_f_hz"].to_numpy()
    true = np.array([min(p.zero_f_hz for p in t.robot_pairs if abs(p.pole_f_hz / p.zero_f_hz - 1) > 3e-3)
                     for t in truths])
    assert np.all(np.diff(true) < 0) and np.all(np.diff(est) < 0)
    np.testing.assert_allclose(est, true, rtol=0.01)
