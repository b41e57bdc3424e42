"""Identification of the shipped simulator datasets against their exact linearized truth.

Truth: ``log.truth["plant_model"]`` (the simulator's linearization at the pose). Robot pairs whose
pole and zero lie within 0.3 % of each other (e.g. the other DOF's platform mode, coupled in
at 1e-4 relative separation) shape the FRF by less than the noise and are not identifiable from
any data; only the "observable" pairs (separation > 0.3 %) are compared.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from sysid import PlantModel
from sysid.plant_id import identify_log

import datasets

OBSERVABLE = 3e-3


def _load(name):
    # the datasets ship with the repository: a load failure is a defect, never a skip
    return datasets.load(name)


def observable_pairs(dof_model):
    return [p for p in dof_model.robot_pairs if abs(p.pole_f_hz / p.zero_f_hz - 1) > OBSERVABLE]


def check(model: PlantModel, truth: PlantModel, tol_f: float, tol_zeta: float, tol_pair: float) -> list[str]:
    bad = []
    for dof in ("tau", "phi"):
        m, t = model.dof(dof), truth.dof(dof)
        ef = abs(m.platform.f_hz / t.platform.f_hz - 1)
        ez = abs(m.platform.zeta / t.platform.zeta - 1)
        if ef > tol_f:
            bad.append(f"{dof} platform f error {ef:.2e}")
        if ez > tol_zeta:
            bad.append(f"{dof} platform zeta error {ez:.2e}")
        for q in observable_pairs(t):
            if not m.robot_pairs:
                bad.append(f"{dof} pair at {q.pole_f_hz:.2f} Hz not found")
                continue
            p = min(m.robot_pairs, key=lambda r: abs(r.pole_f_hz - q.pole_f_hz))
            ep, ez_ = abs(p.pole_f_hz / q.pole_f_hz - 1), abs(p.zero_f_hz / q.zero_f_hz - 1)
            if ep > tol_pair or ez_ > tol_pair:
                bad.append(f"{dof} pair {q.pole_f_hz:.2f}/{q.zero_f_hz:.2f} Hz errors {ep:.2e}/{ez_:.2e}")
    return bad


POSES = ("ident_open_pose_a", "ident_open_pose_b", "ident_open_pose_c")
_CACHE: dict = {}


def identified(name):
    """``(PlantIdentifier, truth PlantModel)`` of a shipped run, identified once per test session."""
    if name not in _CACHE:
        log = _load(name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _CACHE[name] = (identify_log(log, name=name), PlantModel.from_dict(log.truth["plant_model"]))
    return _CACHE[name]


@pytest.mark.parametrize("name", POSES)
def test_open_loop_datasets_meet_the_targets(name):
    pid, truth = identified(name)
    bad = check(pid.model_, truth, 1e-3, 0.10, 0.01)
    assert not bad, bad
    _assert_observable_pair_counts(pid, truth)


def _assert_observable_pair_counts(pid, truth) -> None:
    """The number of pairs found equals the number of observable truth pairs, per DOF."""
    for dof in ("tau", "phi"):
        assert len(pid.model_.dof(dof).robot_pairs) == len(observable_pairs(truth.dof(dof))), \
            pid.dof_[dof].order_reason_


def test_closed_loop_dataset_meets_twice_the_targets():
    pid, truth = identified("ident_closed_loop")
    assert pid.closed_loop_
    assert {pid.dof_[d].estimator_ for d in ("tau", "phi")} == {"indirect"}
    bad = check(pid.model_, truth, 2e-3, 0.20, 0.02)
    assert not bad, bad
    _assert_observable_pair_counts(pid, truth)


def test_pose_runs_show_the_robot_pair_moving_as_in_the_truth():
    from sysid.windows import WindowResult, track_table

    rows, true = [], []
    for name in POSES:
        pid, truth = identified(name)
        rows.append(WindowResult(name, math.nan, math.nan, pid.model_.tau, pid.dof_["tau"].order_reason_))
        true.append(min(p.zero_f_hz for p in observable_pairs(truth.tau)))
    est = track_table(rows)["pair0_zero_f_hz"].to_numpy()
    # the arm's first mode falls from pose a (retracted) to c (stretched), as in the truth
    assert np.all(np.diff(true) < 0) and np.all(np.diff(est) < 0)
    np.testing.assert_allclose(est, true, rtol=0.01)


def test_closed_loop_rerun_with_a_wider_band_and_other_noise_finds_both_pairs():
    """The shipped closed-loop rig (truth seed, controller) re-run in memory with a 4-60 Hz multisine and
    another noise seed. On the earlier rig (two observable tau pairs at pose b) the one-pair fit there was
    a trap (a "pair" at 21.9/22.3 Hz correcting the platform); growing only the best lower-order fit at
    its largest residual peak stayed in it (tau f 0.87 % off, one pair, chi2 630 vs 172 at the truth
    basin). Growth from several peaks and fits finds every observable pair (the rig of schema 1.2 has
    one at pose b: its second mode, 27.8 Hz, barely moves the tool's tau)."""
    import dataclasses

    from controller import ControllerConfig

    shipped = _load("ident_closed_loop")
    sc = dataclasses.replace(datasets.get_scenario("ident_closed_loop"), excitation_band_hz=(4.0, 60.0))
    run = datasets.simulate(sc, 8, truth_seed=shipped.config["truth_seed"],
                            controller_config=ControllerConfig.from_dict(shipped.config["controller"]))
    assert_closed_loop_run_meets_twice_the_targets(run, "rerun")


def assert_closed_loop_run_meets_twice_the_targets(run, name: str) -> None:
    """Identify a simulated closed-loop run: twice the open-loop targets, as many pairs per DOF as are observable."""
    truth = PlantModel.from_dict(run.truth["plant_model"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pid = identify_log(run, name=name)
    bad = check(pid.model_, truth, 2e-3, 0.20, 0.02)
    assert not bad, bad
    _assert_observable_pair_counts(pid, truth)


def test_closed_loop_pair_found_when_no_residual_peak_points_at_it():
    """Closed-loop design on drawn rig 22 (noise seed 1022): the 0-pair fit's whitened residual peaks all lie
    away from the robot pair, and growing a pair only there ended on a "pair" at 250-500 Hz or none (5 of 25
    rigs; chi2 365 where the true basin has 94). The grid pass of the order search finds the pair.

    Its phi has no observable pair (the robot's mode at 27.23 Hz has pole and zero 0.01 % apart). With 2 fitted
    periods each line's variance is an estimate of 14 degrees of freedom; fitted as if known (Gaussian likelihood:
    weights 14/12 too large on average, heavy-tailed) BIC took a "pair" at 42.3 Hz there (305.3 vs 307.5 without);
    the Student-t likelihood that estimated variances imply keeps none (301.9 vs 304.9), as on the shipped rig's
    noise seeds 1-3."""
    run = datasets.simulate("ident_closed_loop", 1022, truth_seed=22)
    assert_closed_loop_run_meets_twice_the_targets(run, "rig 22")   # one observable tau pair, no phi pair
