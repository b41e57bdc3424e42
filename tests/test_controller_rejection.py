"""tune() with the rejection strategy: attenuation of robot motion and margins checked against an
independent closed loop built with python-control (discrete plant, Tustin PPF, delay), and the
fast search machinery checked against the exact analysis."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from controller import (
    DofControllerParams,
    LoopSearch,
    LoopSpec,
    TuningError,
    TuningOptions,
    closed_loop_poles,
    discretize_dof,
    loop_response,
    loop_spec,
    margins,
    robot_attenuation,
    tune,
    with_extra_delay,
)
from sysid.model import PlantModel

FS = 5000.0
T = 1.0 / FS


@pytest.fixture(scope="module")
def nominal():
    return PlantModel.nominal()


@pytest.fixture(scope="module")
def rejection(nominal):
    return tune(nominal)


@pytest.fixture(scope="module")
def paper(nominal):
    return tune(nominal, TuningOptions(strategy="paper"))


def _pc_loop(plant, p: DofControllerParams):
    """python-control: L(z) = (C_pi - C_ppf) z^-1 P_zoh(z) as a discrete state-space system."""
    A, B, C, D = plant.to_state_space()
    Pd = control.sample_system(control.ss(A, B, C, D), T, method="zoh")
    z = control.tf([1, 0], [1], T)
    c_pi = p.kp + p.ki * T / (z - 1)  # the implemented integrator x[k+1] = x[k] + T ki e[k]
    ppf = control.sample_system(
        control.tf([p.g], [1.0, 2 * p.zeta_c * p.omega_c, p.omega_c**2]), T, method="bilinear",
        prewarp_frequency=p.omega_c,
    )
    delay = control.tf([1], [1, 0], T)
    return control.ss(c_pi - ppf) * control.ss(delay) * Pd


def _pc_robot_to_error(plant, L, f_hz: np.ndarray) -> np.ndarray:
    """e / z_f = -T_p S with T_p = (1 + 2 zeta_p s / w_p) P(s) / P(0) (passive spring mount)."""
    A, B, C, D = plant.to_state_space()
    Pc = control.ss(A, B, C, D)
    w = 2 * math.pi * f_hz
    pm = plant.platform
    Tp = (1 + 2j * pm.zeta * w / pm.omega) * Pc(1j * w) / Pc(0).real
    S = 1.0 / (1.0 + L(np.exp(1j * w * T)))
    return -Tp * S


def test_rejection_attenuation_and_margins_against_python_control(nominal, rejection, paper):
    f = np.linspace(14.0, 16.0, 41)
    for dof in ("tau", "phi"):
        plant = nominal.dof(dof)
        p = rejection.config.dof(dof)
        L = _pc_loop(plant, p)
        att_pc = 1.0 / np.abs(_pc_robot_to_error(plant, L, f)).max()
        spec = loop_spec(plant, rejection.config, dof)
        assert robot_attenuation(spec, 14.0, 16.0) == pytest.approx(att_pc, rel=1e-6)
        # the paper's design on the same oracle: ~10x; the rejection design must beat it by far
        att_paper = 1.0 / np.abs(_pc_robot_to_error(plant, _pc_loop(plant, paper.config.dof(dof)), f)).max()
        assert 8.0 < att_paper < 13.0
        assert att_pc > 60.0 and att_pc > 6 * att_paper
        # stable closed loop, also with the loop gain lowered by the required reduction margin
        # (6 dB) or raised by the gain margin's minimum (2 dB), by python-control
        o = rejection.options
        for scale_db in (0.0, -o.min_gain_reduction_margin_db, o.min_gain_margin_db * 0.99):
            cl = control.feedback(L * 10 ** (scale_db / 20), 1)
            assert np.all(np.abs(control.poles(cl)) < 1.0), scale_db
        gm, pm, sm, *_ = control.stability_margins(L)
        assert abs(20 * math.log10(gm)) >= o.min_gain_margin_db
        assert abs(pm) >= o.min_phase_margin_deg
        assert sm >= o.min_modulus_margin
        t = getattr(rejection, dof)
        assert t.margins.modulus_margin == pytest.approx(sm, rel=2e-3)
        assert t.strategy == "rejection"


def test_rejection_margins_hold_with_the_robust_delay(nominal, rejection):
    o = rejection.options
    for dof in ("tau", "phi"):
        m = margins(LoopSpec(with_extra_delay(nominal.dof(dof), o.robust_delay_s), rejection.config.dof(dof)))
        assert m.stable
        assert abs(m.gain_margin_db) >= o.min_gain_margin_db
        assert abs(m.phase_margin_deg) >= o.min_phase_margin_deg
        assert m.modulus_margin >= o.min_modulus_margin * (1 - 1e-3)
    text = "\n".join(rejection.steps)
    for word in ("chose target resonance", "attenuated", "robot band", "GM", "100 us more delay", "||T||_2",
                 "gain-reduction margin"):
        assert word in text


def test_loop_search_matches_the_exact_analysis(nominal):
    plant = nominal.tau
    k = 1.0 / plant.platform.gain
    ls = LoopSearch([plant], FS, 1, "tustin", (1.0, 50.0), (12.0, 17.0), 4.0, 0.0)
    p = DofControllerParams(kp=1.5e5, ki=1.5e5 * 2 * math.pi * 10, g=0.5 * (k + 1.5e5) * (2 * math.pi * 150) ** 2,
                            omega_c=2 * math.pi * 150, zeta_c=0.6)
    ref = discretize_dof(p, FS, "tustin")
    got = ls.controller_ss(p.kp, p.ki, p.g, p.omega_c, p.zeta_c)
    for a, b in zip(got, ref):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    spec = LoopSpec(plant, p)
    _, mm, att = ls.figures(p, k)
    # same grid points: the scaled unit-gain responses equal the exact loop response
    f_r = ls.f_b[ls.in_robot]
    assert att == pytest.approx(1.0 / np.abs(loop_response(spec, f_r).robot_to_error).max(), rel=1e-9)
    # the grid is coarse (0.4 Hz): within 3 % of the dense worst case
    assert att == pytest.approx(robot_attenuation(spec, 12.0, 17.0, n=400), rel=3e-2)
    assert mm == pytest.approx(margins(spec).modulus_margin, rel=2e-2)
    assert ls.stable(p) == closed_loop_poles(spec).stable
    unstable = p.replace(g=0.0)  # P + I without PPF: unstable (the paper's observation)
    assert not closed_loop_poles(LoopSpec(plant, unstable)).stable and not ls.stable(unstable)


def test_rejection_refuses_with_reason(nominal):
    o = TuningOptions(min_phase_margin_deg=60.0, resonance_grid_hz=(120.0,), ppf_frequency_ratios=(1.0,),
                      zeta_c_grid=(0.5,), integral_corner_grid_hz=(5.0,))
    with pytest.raises(TuningError, match="none of 25 designs .* PM >= 60.0 deg"):
        tune(nominal, o)


def test_options_validate():
    with pytest.raises(TuningError, match="strategy"):
        TuningOptions(strategy="fast")
    with pytest.raises(TuningError, match="robot_band_hz"):
        TuningOptions(robot_band_hz=(16.0, 14.0))
    with pytest.raises(TuningError, match="robust_delay_s"):
        TuningOptions(robust_delay_s=-1.0)
