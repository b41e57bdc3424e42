"""Real measured data: the SLFR flexible-link robot (../shared/real-data/slfr, see its README) through sysid.siso.

Closed loop under P control: the swept-sine reference ``u`` is the external excitation, so both FRFs
are two-stage estimates (``G_ry / G_ru``). ``theta -> a`` (tip acceleration over base angle: an
acceleration output, ``n_diff = 2``) has the link's modes near 2.5 and 17.5-18 Hz as poles; ``v ->
theta`` (base angle over motor command: an integrator) has them as antiresonances (zero pairs).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sysid import SysidWarning
from sysid.siso import identify_siso, prediction_fit
from tests.conftest import SHARED

SLFR = SHARED / "real-data" / "slfr"
REPEATS = [f"swept_amp{a}_test{t}.txt" for a in (25, 50, 75) for t in (1, 2, 3)]
FS = 500.0
BAND = (1.5, 20.0)  # the sweep reaches about 20 Hz; below 1.5 Hz the coherence is low
#: Welch two-stage with 5 s segments: the 2.5 Hz mode (half-power width ~0.07 Hz) is narrower than the
#: local polynomial window of a 20-40 s record (13 lines: 0.16-0.33 Hz), which smooths it away
OPTS = dict(r=None, holdout_fraction=0.0, estimator="welch", nperseg=2500, band_hz=BAND, subspace_check=False)


@pytest.fixture(scope="module")
def slfr():
    if not SLFR.is_dir():
        pytest.skip(f"SLFR real data not found at {SLFR} (the shared reference data next to the repository is absent)")
    return {name: np.loadtxt(SLFR / name, comments="#").T for name in REPEATS}


def _identify(d, inp: int, out: int, n_diffs):
    opts = dict(OPTS, r=d[2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SysidWarning)
        return identify_siso(d[inp], d[out], FS, n_diffs=n_diffs, **opts)


def test_theta_to_a_finds_both_modes_in_every_repeat_and_predicts_other_repeats(slfr):
    models = {}
    for name, d in slfr.items():
        m = _identify(d, 4, 5, (2,)).model
        f = m.modes[:, 0]
        assert np.any(np.abs(f - 2.5) < 0.1), (name, f)
        assert np.any((f > 17.5) & (f < 18.3)), (name, f)
        models[name] = m
    # the model of one repeat predicts another repeat's tip acceleration from its measured base angle
    # (in the fit band): measured VAF 50-78 % on the 50/75-count repeats (the 25-count records, with the
    # angle at 1-2 encoder counts for most of the sweep, are not predicted: VAF < 0, see docs/sysid.md)
    m = models["swept_amp75_test3.txt"]
    for name in ("swept_amp50_test1.txt", "swept_amp50_test3.txt", "swept_amp75_test1.txt", "swept_amp75_test2.txt"):
        d = slfr[name]
        _, vaf = prediction_fit(m, d[4], d[5], band_hz=BAND)
        assert vaf > 50.0, (name, vaf)


def test_v_to_theta_has_the_modes_as_antiresonances(slfr):
    for name in ("swept_amp25_test1.txt", "swept_amp50_test2.txt", "swept_amp75_test3.txt"):
        m = _identify(slfr[name], 3, 4, (-1,)).model
        zf = m.zero_pairs[:, 0]
        assert np.any(np.abs(zf - 2.5) < 0.1), (name, zf)
        assert np.any((zf > 17.5) & (zf < 18.5)), (name, zf)
