"""tune(): the paper's procedure on the nominal plant, its constraints, and its refusals."""

from __future__ import annotations

import math

import pytest

from controller import (
    LoopSpec,
    DofControllerParams,
    TuningError,
    TuningOptions,
    closed_loop_poles,
    loop_response,
    loop_spec,
    margins,
    tune,
)
from controller.tuning import tune_dof
from sysid.model import DofModel, PlantModel, PlatformMode


@pytest.fixture(scope="module")
def nominal_result():
    return tune(PlantModel.nominal(), TuningOptions(strategy="paper"))


def test_paper_strategy_follows_the_paper(nominal_result):
    r = nominal_result
    plant = PlantModel.nominal()
    o = r.options
    for dof in ("tau", "phi"):
        t = getattr(r, dof)
        p = r.config.dof(dof)
        spec = loop_spec(plant.dof(dof), r.config, dof)
        # 1. the P gain alone puts the closed-loop resonance at the target
        res = closed_loop_poles(spec.with_params(DofControllerParams(kp=p.kp))).resonances(40, 360)
        assert res.f_hz[res.zeta < 0.3].max() == pytest.approx(o.target_resonance_hz, abs=0.01)
        # 2. PPF at that frequency, zeta_c = 0.5
        assert p.omega_c == pytest.approx(2 * math.pi * 120.0, rel=1e-6) and p.zeta_c == 0.5
        # 3. inside the single-mode PPF window and the damping target reached
        k = 1.0 / plant.dof(dof).platform.gain
        ratio = p.g / ((k + p.kp) * p.omega_c**2)
        assert ratio == pytest.approx(t.ppf_ratio) and 0 < ratio < 1
        assert t.resonance_damping >= o.target_damping
        # 4. stable with the stated margins, verified by a fresh dense analysis
        m = margins(spec)
        assert m.stable
        assert m.gain_margin_db >= o.min_gain_margin_db
        assert m.phase_margin_deg >= o.min_phase_margin_deg
        assert m.modulus_margin >= o.min_modulus_margin * (1 - 1e-3)
        # the I part removes the static offset the PPF adds
        assert abs(t.static_offset_without_i) > 0.1
        assert abs(loop_response(spec, [1e-4]).G[0] - 1) < 1e-3
    text = "\n".join(r.steps)
    for word in ("kp =", "omega_c", "PPF ratio", "I part", "GM"):
        assert word in text


def test_result_json_round_trip(nominal_result):
    from controller import ControllerConfig

    d = nominal_result.to_dict()
    assert ControllerConfig.from_dict(d["config"]) == nominal_result.config
    assert d["steps"] == list(nominal_result.steps)


def test_p_gain_matches_closed_form_without_delay():
    """Single mode, no delay, continuous: the closed-loop resonance is sqrt((k + kp)/m)."""
    m, f_p = 0.2, 22.0
    k = m * (2 * math.pi * f_p) ** 2
    plant = DofModel(PlatformMode(f_hz=f_p, zeta=0.005, gain=1 / k))
    t = tune_dof(plant, "tau", TuningOptions(strategy="paper"), fs_hz=50_000.0, delay_samples=0)
    assert t.params.kp == pytest.approx(m * (2 * math.pi * 120.0) ** 2 - k, rel=2e-3)


def test_refuses_unreachable_damping_with_reason():
    with pytest.raises(TuningError, match="reaches resonance damping 0.4"):
        tune(PlantModel.nominal(), TuningOptions(strategy="paper", target_damping=0.4, min_target_resonance_hz=110.0))


def test_refuses_when_delay_leaves_no_stable_design():
    with pytest.raises(TuningError, match="tau: at 120 Hz: no PPF gain in the window .* gives a stable loop.* at 100 Hz: "):
        tune(PlantModel.nominal(), TuningOptions(strategy="paper", min_target_resonance_hz=100.0), delay_samples=6)


def test_lowers_the_target_when_a_sub_sample_delay_costs_the_margins():
    """0.5 sample of plant delay (a current loop) on top of the computation delay: 120 Hz misses the
    margins; the tuner lowers the target, says so, and the result meets the margins."""
    import dataclasses

    base = PlantModel.nominal()
    slow = dataclasses.replace(base, tau=dataclasses.replace(base.tau, delay_s=1e-4))
    o = TuningOptions(strategy="paper")
    t = tune_dof(slow.tau, "tau", o)
    assert "target resonance lowered from 120 Hz" in t.steps[0]
    f_p = t.params.omega_c / (2 * math.pi)
    assert f_p < 120.0 and f_p >= o.min_target_resonance_hz
    m = margins(LoopSpec(slow.tau, t.params, fs_hz=5000.0, delay_samples=1))
    assert m.stable and m.phase_margin_deg >= o.min_phase_margin_deg and m.gain_margin_db >= o.min_gain_margin_db
    with pytest.raises(TuningError, match="at 120 Hz"):
        tune_dof(slow.tau, "tau", TuningOptions(strategy="paper", min_target_resonance_hz=120.0))
