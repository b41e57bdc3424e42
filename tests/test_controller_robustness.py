"""Robustness over the plant family and the paper's robot-interaction claim (two-mass truth models)."""

from __future__ import annotations


import pytest

from controller import ControllerConfig, DofControllerParams, LoopSpec, closed_loop_poles, loop_spec, margins
from controller.robustness import (
    evaluate_family,
    first_mass_where_robot_matters,
    mass_interaction_study,
    plant_family,
)
from sysid.model import PlantModel

# close to tune(PlantModel.nominal()) (kp, ki exact; g rounded), fixed here to keep this file fast
TAU = DofControllerParams(kp=112703.79657409088, ki=3540694.193488424, g=4.7e10, omega_c=753.9822369458446, zeta_c=0.5)
CFG = ControllerConfig(tau=TAU, phi=TAU.replace(kp=TAU.kp * 1e-3, ki=TAU.ki * 1e-3, g=TAU.g * 1e-3))


@pytest.fixture(scope="module")
def study():
    return mass_interaction_study(CFG, 0.2, masses_kg=(0.2, 1.0, 2.0, 5.0, 10.0), robot_f_hz=(9.0, 14.0, 21.0))


def test_family_member_equals_direct_analysis():
    fam = plant_family((0.2,), (14.0,), (0.005,))
    nominal = PlantModel.nominal().tau
    assert fam[0][1] == nominal  # same two-mass construction as the nominal plant
    rep = evaluate_family(CFG, fam)
    direct = margins(loop_spec(nominal, CFG), n_grid=3000)
    assert rep.worst_modulus_margin.margins == direct


def test_worst_case_is_the_minimum_and_says_where():
    rep = evaluate_family(CFG, plant_family((0.2,), (9.0, 14.0, 21.0), (0.005, 0.02)))
    mms = [m.margins.modulus_margin for m in rep.members]
    assert rep.all_stable and len(rep.members) == 6
    assert rep.worst_modulus_margin.margins.modulus_margin == min(mms)
    assert rep.worst_phase_margin.margins.phase_margin_deg == min(m.margins.phase_margin_deg for m in rep.members)


def test_scaled_design_makes_robot_free_loop_mass_independent(study):
    """Gains proportional to m on a platform of the same frequency: L, hence margins, unchanged."""
    ref = study[0].robot_free
    for s in study[1:]:
        assert s.robot_free.modulus_margin == pytest.approx(ref.modulus_margin, rel=1e-6)
        assert s.robot_free.phase_margin_deg == pytest.approx(ref.phase_margin_deg, rel=1e-6)


def test_robot_interaction_negligible_at_the_units_mass_and_decisive_when_heavy(study):
    by_mass = {s.mass_kg: s for s in study}
    assert by_mass[0.2].modulus_margin_drop < 0.01 and not by_mass[0.2].matters
    assert by_mass[10.0].matters and by_mass[10.0].with_robot.unstable
    # with the nominal robot modal mass of 8 kg the threshold lies between 2 and 5 kg, below the paper's 10 kg
    assert first_mass_where_robot_matters(study) == 5.0


def test_collocated_p_control_pulls_robot_pole_onto_its_zero():
    """Paper III.A: with collocated control, the robot pole converges onto its zero (14 Hz)."""
    nominal = PlantModel.nominal().tau
    spec = LoopSpec(nominal, DofControllerParams(kp=TAU.kp), fs_hz=None, delay_samples=0)
    res = closed_loop_poles(spec).resonances(5.0, 40.0)
    assert res.f_hz.size == 1
    assert res.f_hz[0] == pytest.approx(nominal.robot_pairs[0].zero_f_hz, rel=0.005)
    assert nominal.robot_pairs[0].pole_f_hz < 13.8  # the open-loop pole sits 2 % lower
