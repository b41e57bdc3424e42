"""Robustness map: a rigid robot gives the margins of the platform alone (the two-mass model's limit),
the cells agree with controller.evaluate_family, and the paper design retuned per mass is unstable at
10 kg on an 8 kg robot mode (the controller issue's finding) while it passes at its design mass."""

from __future__ import annotations

import math

import pytest

from controller.loop import LoopSpec, margins
from controller.robustness import evaluate_family, plant_family
from controller.tuning import TuningOptions, tune
from esu.core.plant import DofModel, PlantModel, PlatformMode
from esu.workflows.sweep import robustness_figure, robustness_map
from esu.workflows.sweep.errors import StudyError


@pytest.fixture(scope="module")
def config():
    return tune(PlantModel.nominal(), TuningOptions(strategy="paper")).config


def test_rigid_robot_gives_the_platform_alone(config):
    # masses whose platform stays above the 14 Hz robot mode (esu.core.plant.two_mass_dof gives the
    # upper coupled root the platform's damping, so below it the damping ratios swap)
    tab = robustness_map(config, [0.2, 0.35], [1e9])
    for r in tab.itertuples():
        k = 0.2 * (2 * math.pi * 22.0) ** 2  # same springs as the 0.2 kg design
        free = DofModel(PlatformMode(f_hz=math.sqrt(k / r.mass_kg) / (2 * math.pi), zeta=0.005, gain=1.0 / k))
        m = margins(LoopSpec(free, config.tau, config.fs_hz, config.delay_samples, config.discretization, config.fs_hz))
        assert r.f_platform_hz == pytest.approx(22.0 * math.sqrt(0.2 / r.mass_kg), rel=1e-12)
        assert r.stable == m.stable
        assert r.modulus_margin == pytest.approx(m.modulus_margin, rel=1e-4)
        if m.stable:
            assert r.phase_margin_deg == pytest.approx(m.phase_margin_deg, rel=1e-3)


def test_retuned_design_is_unstable_at_10_kg_on_an_8_kg_robot(config, tmp_path):
    tab = robustness_map(config, [0.2, 10.0], [8.0], same_springs=False, scale_gains=True)
    fam = plant_family([0.2, 10.0], [14.0], [0.005], robot_mass_kg=8.0, f_platform_hz=22.0)
    rep = evaluate_family(config, fam, "tau", design_mass_kg=0.2)
    for r, member in zip(tab.itertuples(), rep.members):
        assert r.mass_kg == member.mass_kg and r.stable == member.margins.stable
        assert r.modulus_margin == member.margins.modulus_margin
    assert list(tab["status"]) == ["pass", "unstable"]
    png = robustness_figure(tab, tmp_path / "map.png")
    assert open(png, "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def test_bad_masses_are_refused(config):
    with pytest.raises(StudyError, match="masses_kg must be a non-empty list"):
        robustness_map(config, [], [8.0])
    with pytest.raises(StudyError, match="robot_masses_kg"):
        robustness_map(config, [0.2], [-1.0])
