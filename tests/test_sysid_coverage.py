"""Are the reported standard deviations honest? Coverage of the truth on the truth simulator.

Truth: the simulator's exact linearization (``run.truth["plant_model"]``) of rigs drawn from the
parameter ranges (``truth_seed``) at the shipped pose b open-loop design (6 s, 3 periods of 2 s,
2 fitted). ``benchmarks/study_sysid_coverage.py`` runs the same comparison on 25 rigs at every
pose and in closed loop (numbers in docs/sysid.md).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import datasets
from sysid import MlFit, PlantModel, PlatformMode, coupling_warning
from sysid.model import DofModel
from sysid.plant_id import identify_log

OBSERVABLE = 3e-3   # pole/zero separation of the truth pairs compared (as tests/test_sysid_datasets.py)


def z_scores(seed: int) -> dict[str, list[float]]:
    """Per DOF ``(estimate - truth) / sigma`` of platform f, zeta and each observable pair's pole/zero f and zeta,
    plus whether the DOF carries the coupling warning."""
    run = datasets.simulate("ident_open_pose_b", 1000 + seed, truth_seed=seed)
    truth = PlantModel.from_dict(run.truth["plant_model"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pid = identify_log(run, name=f"pose b, rig {seed}")
    out = {}
    for dof in ("tau", "phi"):
        m, t = pid.model_.dof(dof), truth.dof(dof)
        z = [(m.platform.f_hz - t.platform.f_hz) / m.platform.f_hz_std,
             (m.platform.zeta - t.platform.zeta) / m.platform.zeta_std]
        for q in (q for q in t.robot_pairs if abs(q.pole_f_hz / q.zero_f_hz - 1) > OBSERVABLE):
            assert m.robot_pairs, f"rig {seed} {dof}: pair at {q.pole_f_hz:.2f} Hz not found"
            p = min(m.robot_pairs, key=lambda r: abs(math.log(r.pole_f_hz / q.pole_f_hz)))
            z += [(p.pole_f_hz - q.pole_f_hz) / p.pole_f_hz_std, (p.pole_zeta - q.pole_zeta) / p.pole_zeta_std,
                  (p.zero_f_hz - q.zero_f_hz) / p.zero_f_hz_std, (p.zero_zeta - q.zero_zeta) / p.zero_zeta_std]
        coupled = any("other DOF's mode" in w for w in pid.dof_[dof].warnings_)
        out[dof] = (z, coupled)
    return out


@pytest.fixture(scope="module")
def rigs():
    return {seed: z_scores(seed) for seed in range(1, 6)}


def test_reported_std_covers_the_truth_where_sysid_does_not_warn(rigs):
    """Five rigs: the truth lies within 3 sigma in >= 90 % of the checks and the z-scores have an RMS < 2.
    Were every sigma 3x too small, the RMS would be about 3x larger and only ~2/3 inside 3 sigma."""
    z = np.array([v for r in rigs.values() for (zs, coupled) in r.values() if not coupled for v in zs])
    assert z.size >= 25   # 5 rigs x (2 + 4 + 2) checks, less the DOFs that carry the coupling warning (30 here)
    inside = np.mean(np.abs(z) <= 3.0)
    rms = float(np.sqrt(np.mean(z**2)))
    assert inside >= 0.9 and rms < 2.0, (inside, rms, np.round(z, 1))
    # the same z-scores with sigma 3x smaller fail both criteria: the test has the power it claims
    assert np.mean(np.abs(3 * z) <= 3.0) < 0.9 and float(np.sqrt(np.mean((3 * z) ** 2))) > 2.0


def test_joint_cancellation_test_uses_the_correlation_of_the_two_differences():
    """``cancelling_zeros`` on a hand-made covariance: differences of 2.5 sigma in ln f and ln zeta are
    each within 3 sigma, but with correlation -0.9 between them and equal signs they lie at Mahalanobis
    distance^2 (2.5^2 + 2.5^2 + 2 0.9 2.5^2) / (1 - 0.81) = 125 >> 11.8 (chi2_2 at the 3-sigma level):
    not cancelling. One sigma each with correlation +0.9 and equal signs: (1 + 1 - 1.8) / 0.19 = 1.05."""
    model = DofModel(PlatformMode(22.0, 0.01, 1e-4))
    s1, s2 = 1e-3, 2e-2

    def fit(d1, d2, rho):
        th = np.array([math.log(1e-4), math.log(22.0), math.log(0.01), math.log(14.0), math.log(0.02),
                       math.log(14.0) + d1 * s1, math.log(0.02) + d2 * s2, 0.0])
        C = np.zeros((8, 8))
        C[5, 5], C[6, 6], C[5, 6] = s1**2, s2**2, rho * s1 * s2
        C[6, 5] = C[5, 6]
        return MlFit(model=model, theta=th, cov=C, chi2=0.0, dof=10, n_pairs=1, success=True)

    assert fit(2.5, 2.5, -0.9).cancelling_zeros() == []
    assert fit(1.0, 1.0, 0.9).cancelling_zeros() == [0]
    # uncorrelated: d^2 = 2 x 2.5^2 = 12.5 > 11.8 (the former per-component test called it cancelling), 8 < 11.8
    assert fit(2.5, 2.5, 0.0).cancelling_zeros() == []
    assert fit(2.0, 2.0, 0.0).cancelling_zeros() == [0]


def test_coupling_warning_when_the_other_mode_is_inside_the_resonance():
    own = PlatformMode(22.0, 0.01, 2.6e-4)                # half-power half-width zeta f = 0.22 Hz
    assert "0.91 half-power half-widths" in coupling_warning(own, PlatformMode(22.2, 0.02, 0.26))
    assert coupling_warning(own, PlatformMode(22.5, 0.02, 0.26)) == ""      # 2.3 half-widths away
