"""Loop analysis against closed forms and python-control; the paper's stability claims."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from controller import DofControllerParams, LoopSpec, closed_loop_poles, dof_controller_ss, loop_response, margins
from controller.discretize import discretize_dof
from sysid.model import DofModel, PlantModel, PlatformMode

NOMINAL = PlantModel.nominal().tau
K_TAU = 1.0 / NOMINAL.platform.gain
WC = 2 * math.pi * 120.0
KP = 112703.8  # places the P-only resonance at 120 Hz (see test_controller_tuning)


def _params(ratio=0.0, fi_hz=0.0, kp=KP):
    return DofControllerParams(kp=kp, ki=kp * 2 * math.pi * fi_hz, g=ratio * (K_TAU + kp) * WC**2, omega_c=WC, zeta_c=0.5)


def _control_loop(plant: DofModel, p: DofControllerParams, fs_hz=None, delay_samples=0):
    """L = -H_y P (z^-n) built with python-control from the same state-space pieces."""
    if fs_hz is None:
        c = dof_controller_ss(p)
        C = control.ss(c.A, c.B, c.C, c.D)
        P = plant.to_control()
    else:
        c = discretize_dof(p, fs_hz)
        C = control.ss(c.A, c.B, c.C, c.D, 1 / fs_hz)
        P = plant.to_control(fs_hz)
        if delay_samples:
            P = P * control.tf([1], [1] + [0] * delay_samples, 1 / fs_hz)
    return -C[0, 1] * P, C[0, 0], P


@pytest.mark.parametrize("ratio, fi_hz", [(0.7, 5.0), (0.5, 2.0), (0.3, 0.0)])
def test_continuous_margins_equal_python_control(ratio, fi_hz):
    p = _params(ratio, fi_hz)
    mine = margins(LoopSpec(NOMINAL, p, fs_hz=None, delay_samples=0))
    L, _, _ = _control_loop(NOMINAL, p)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(L)
    assert mine.modulus_margin == pytest.approx(sm, rel=0.01)
    assert mine.phase_margin_deg == pytest.approx(pm, rel=0.01)
    if gm > 1e6:  # a crossover far above the analysed band (|L| < 1e-6 there): none in range
        assert mine.gain_margin > 1e6
    elif math.isfinite(gm):
        assert mine.gain_margin == pytest.approx(gm, rel=0.01)
        assert 2 * math.pi * mine.phase_crossover_hz == pytest.approx(wpc, rel=0.01)
    else:
        assert not math.isfinite(mine.gain_margin)
    assert 2 * math.pi * mine.gain_crossover_hz == pytest.approx(wgc, rel=0.01)


def test_continuous_poles_equal_python_control_feedback():
    p = _params(0.7, 5.0)
    L, _, _ = _control_loop(NOMINAL, p)
    ref = np.sort_complex(control.poles(control.feedback(L, 1)))
    mine = np.sort_complex(closed_loop_poles(LoopSpec(NOMINAL, p, fs_hz=None, delay_samples=0)).s)
    assert mine.size == ref.size
    for s in ref:
        assert np.min(np.abs(mine - s)) < 1e-6 * abs(s)


def test_discrete_poles_equal_python_control_feedback():
    p = _params(0.7, 5.0)
    L, _, _ = _control_loop(NOMINAL, p, 5000.0, 1)
    ref = control.poles(control.feedback(control.ss(L), 1))
    mine = closed_loop_poles(LoopSpec(NOMINAL, p, fs_hz=5000.0, delay_samples=1)).z
    for z in ref:
        assert np.min(np.abs(mine - z)) < 1e-7


def test_discrete_margins_match_dense_sweep():
    p = _params(0.7, 5.0)
    spec = LoopSpec(NOMINAL, p, fs_hz=5000.0, delay_samples=1)
    mine = margins(spec)
    L, _, _ = _control_loop(NOMINAL, p, 5000.0, 1)
    f = np.linspace(0.05, 2499.0, 400_001)
    # dense sweep of python-control's loop, evaluated by modal decomposition (independent of our solver)
    Ls = control.ss(L)
    lam, V = np.linalg.eig(Ls.A)
    cv = (Ls.C @ V)[0]
    wb = np.linalg.solve(V, Ls.B)[:, 0]
    z = np.exp(2j * np.pi * f / 5000.0)
    Lj = (cv * wb / (z[:, None] - lam[None, :])).sum(axis=1) + Ls.D[0, 0]
    d = np.abs(1 + Lj)
    assert mine.modulus_margin == pytest.approx(d.min(), rel=1e-3)
    assert mine.modulus_margin_hz == pytest.approx(f[d.argmin()], rel=1e-3)
    # gain crossover (|L| = 1) and phase margin at it
    k = np.nonzero(np.diff(np.sign(np.abs(Lj) - 1)))[0]
    pms = [math.degrees(np.angle(-Lj[i])) for i in k]
    j = int(np.argmin(np.abs(pms)))
    assert mine.phase_margin_deg == pytest.approx(pms[j], abs=0.05)
    assert mine.gain_crossover_hz == pytest.approx(f[k[j]], abs=0.02)
    # phase crossovers (Im L = 0, Re L < 0) and the gain margin closest to 1
    k = [i for i in np.nonzero(np.diff(np.sign(Lj.imag)))[0] if Lj[i].real < 0]
    gms = np.array([-1 / Lj[i].real for i in k])
    assert mine.gain_margin == pytest.approx(gms[np.argmin(np.abs(np.log(gms)))], rel=1e-3)
    # conditionally stable: a gain reduction margin below 1 as well as the increase margin above 1
    assert mine.gain_reduction_margin == pytest.approx(gms[gms < 1].max(), rel=1e-3)
    assert mine.gain_increase_margin == pytest.approx(gms[gms > 1].min(), rel=1e-3)
    assert 0 < mine.gain_reduction_margin < 1 < mine.gain_increase_margin


@pytest.mark.parametrize("kp", [0.0, 5e4])
def test_single_mode_ppf_boundary_static_loop_gain_one(kp):
    """Single mode + PPF (+ P): stable iff g / ((k + kp) w_c^2) < 1, i.e. static PPF loop gain < 1."""
    plant = DofModel(PlatformMode(f_hz=22.0, zeta=0.01, gain=1 / K_TAU))
    for ratio, stable in [(0.98, True), (1.02, False), (0.5, True), (1.5, False)]:
        p = DofControllerParams(kp=kp, g=ratio * (K_TAU + kp) * WC**2, omega_c=WC, zeta_c=0.5)
        assert closed_loop_poles(LoopSpec(plant, p, fs_hz=None, delay_samples=0)).stable is stable, ratio


def test_closed_loop_tfs_equal_closed_forms():
    p = _params(0.7, 5.0)
    f = np.array([0.7, 14.0, 22.0, 120.0, 400.0])
    r = loop_response(LoopSpec(NOMINAL, p, fs_hz=None, delay_samples=0), f)
    s = 2j * np.pi * f
    P = NOMINAL.frequency_response(f)
    c_pi = p.kp + p.ki / s
    c_ppf = p.g / (s**2 + 2 * p.zeta_c * p.omega_c * s + p.omega_c**2)
    np.testing.assert_allclose(r.P_m, P / (1 - c_ppf * P), rtol=1e-10)  # eq. 4
    np.testing.assert_allclose(r.G, c_pi * P / (1 - P * c_ppf + c_pi * P), rtol=1e-10)  # eq. 6
    np.testing.assert_allclose(r.G, c_pi * r.P_m / (1 + c_pi * r.P_m), rtol=1e-10)  # eq. 5
    np.testing.assert_allclose(r.S + r.T, 1.0, rtol=1e-12)
    np.testing.assert_allclose(r.noise_to_error, r.T)
    # I part removes the static offset: G -> 1 at low frequency
    low = loop_response(LoopSpec(NOMINAL, p, fs_hz=5000.0), [1e-4]).G[0]
    assert abs(low - 1) < 1e-3


def test_transmissibility_of_passive_mount_when_controller_off():
    plant = DofModel(PlatformMode(f_hz=22.0, zeta=0.01, gain=1 / K_TAU))
    p = DofControllerParams(kp=0.0)
    f = np.array([1.0, 22.0, 100.0])
    r = loop_response(LoopSpec(plant, p, fs_hz=None, delay_samples=0), f)
    w, z = 2 * np.pi * 22.0, 0.01
    s = 2j * np.pi * f
    T_p = (2 * z * w * s + w**2) / (s**2 + 2 * z * w * s + w**2)  # base excitation of a spring-damper mount
    np.testing.assert_allclose(r.robot_to_error, -T_p, rtol=1e-12)


@pytest.mark.parametrize("fs_hz", [None, 5000.0])
def test_paper_claim_p_plus_i_without_ppf_unstable(fs_hz):
    spec = LoopSpec(NOMINAL, _params(0.0, 5.0), fs_hz=fs_hz, delay_samples=0 if fs_hz is None else 1)
    assert not closed_loop_poles(spec).stable
    assert margins(spec).phase_margin_deg < 0


@pytest.mark.parametrize("fs_hz", [None, 5000.0])
def test_paper_claim_with_ppf_adding_i_keeps_stable(fs_hz):
    spec = LoopSpec(NOMINAL, _params(0.7, 0.0), fs_hz=fs_hz, delay_samples=0 if fs_hz is None else 1)
    spec_i = spec.with_params(_params(0.7, 5.0))
    assert closed_loop_poles(spec).stable and closed_loop_poles(spec_i).stable
    assert margins(spec_i).phase_margin_deg > 0


def test_p_only_delay_free_resonance_near_120_hz_lightly_damped():
    spec = LoopSpec(NOMINAL, _params(0.0, 0.0), fs_hz=None, delay_samples=0)
    poles = closed_loop_poles(spec).resonances(50.0, 500.0)
    assert poles.f_hz.size == 1
    # closed form for the decoupled platform: w^2 = (k + kp)/m, zeta = c / (2 sqrt((k+kp) m))
    m = NOMINAL.mass
    assert poles.f_hz[0] == pytest.approx(math.sqrt((K_TAU + KP) / m) / (2 * math.pi), rel=0.01)
    assert 0 < poles.zeta[0] < 0.002


@pytest.mark.parametrize("ratio, stable", [(0.03, False), (0.05, True), (0.95, True), (0.97, False)])
def test_ppf_gain_window_of_pi_plus_ppf(ratio, stable):
    """Design estimate: with a 5 Hz integral corner PI + PPF is stable for about 0.04 < g/((k+kp) w_c^2) < 0.96."""
    spec = LoopSpec(NOMINAL, _params(ratio, 5.0), fs_hz=None, delay_samples=0)
    assert closed_loop_poles(spec).stable is stable


def test_zoh_and_delay_phase_costs_at_crossover():
    """Phase margin lost to the ZOH ~ w_c T / 2 and to one sample of delay ~ w_c T, at the crossover."""
    p = _params(0.7, 5.0)
    free = margins(LoopSpec(NOMINAL, p, fs_hz=None, delay_samples=0))
    delayed = margins(LoopSpec(NOMINAL, p, fs_hz=None, delay_samples=1))
    sampled = margins(LoopSpec(NOMINAL, p, fs_hz=5000.0, delay_samples=1))
    T = 1 / 5000.0
    # one sample of delay: exactly w_gc T at the (unchanged) gain crossover
    assert delayed.gain_crossover_hz == pytest.approx(free.gain_crossover_hz, rel=1e-9)
    assert free.phase_margin_deg - delayed.phase_margin_deg == pytest.approx(
        360 * free.gain_crossover_hz * T, rel=1e-6)
    # ZOH: about half a sample more (Tustin PPF and the sampled plant shift the crossover slightly)
    zoh = 180 * sampled.gain_crossover_hz * T
    assert delayed.phase_margin_deg - sampled.phase_margin_deg == pytest.approx(zoh, abs=0.5)


def test_plain_state_space_plant_gives_the_same_analysis():
    p = _params(0.7, 5.0)
    ss = NOMINAL.to_state_space()
    for fs in (None, 5000.0):
        a = margins(LoopSpec(NOMINAL, p, fs_hz=fs, delay_samples=1), n_grid=4000)
        b = margins(LoopSpec(ss, p, fs_hz=fs, delay_samples=1), n_grid=4000)
        assert b.modulus_margin == pytest.approx(a.modulus_margin, rel=1e-9)
        assert b.phase_margin_deg == pytest.approx(a.phase_margin_deg, rel=1e-9)
        assert b.stable == a.stable


def test_noise_rms_gain_equals_h2_norm_from_lyapunov():
    import scipy.linalg

    from controller import noise_rms_gain

    p = _params(0.7, 5.0)
    spec = LoopSpec(NOMINAL, p, fs_hz=5000.0, delay_samples=1)
    L, _, _ = _control_loop(NOMINAL, p, 5000.0, 1)
    T = control.ss(control.feedback(control.ss(L), 1))  # e = T n
    W = scipy.linalg.solve_discrete_lyapunov(T.A, T.B @ T.B.T)
    h2 = math.sqrt(float((T.C @ W @ T.C.T + T.D @ T.D.T)[0, 0]))
    assert noise_rms_gain(spec) == pytest.approx(h2, rel=1e-4)


def test_continuous_poles_with_delay_match_python_control_pade():
    from controller.loop import _pade

    tau = 1 / 5000.0
    pd = _pade(tau, 3)
    f = np.array([1.0, 100.0, 500.0])
    from controller.response import ss_response

    np.testing.assert_allclose(ss_response(pd, f), np.exp(-2j * np.pi * f * tau), atol=1e-6)  # (w tau)^7 error
    num, den = control.pade(tau, 3)
    p = _params(0.7, 5.0)
    L, _, _ = _control_loop(NOMINAL, p)
    ref = control.poles(control.feedback(L * control.tf(num, den), 1))
    mine = closed_loop_poles(LoopSpec(NOMINAL, p, fs_hz=None, delay_samples=1)).s
    for s in ref:
        assert np.min(np.abs(mine - s)) < 1e-6 * abs(s)


def test_loop_spec_and_plant_errors_are_clear():
    from controller import AnalysisError

    with pytest.raises(AnalysisError, match="delay_samples"):
        LoopSpec(NOMINAL, _params(), delay_samples=-1)
    with pytest.raises(AnalysisError, match="DofModel or StateSpaceArrays"):
        closed_loop_poles(LoopSpec("not a plant", _params()))
    assert issubclass(AnalysisError, ValueError)


def test_gain_margins_bracket_the_stable_gain_range():
    """Scaling the whole controller by a factor inside (reduction, increase) margin keeps it stable."""
    p = _params(0.7, 5.0)
    spec = LoopSpec(NOMINAL, p, fs_hz=5000.0, delay_samples=1)
    m = margins(spec)

    def scaled(a):
        return spec.with_params(p.replace(kp=p.kp * a, ki=p.ki * a, g=p.g * a))

    lo, hi = m.gain_reduction_margin, m.gain_increase_margin
    assert closed_loop_poles(scaled(lo * 1.02)).stable and closed_loop_poles(scaled(hi * 0.98)).stable
    assert not closed_loop_poles(scaled(lo * 0.98)).stable and not closed_loop_poles(scaled(hi * 1.02)).stable
