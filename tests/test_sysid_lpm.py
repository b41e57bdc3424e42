"""Local polynomial FRF (non-periodic excitation) against the exact discrete response of known plants."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

import sysid
from sysid import DofModel, PlantModel, PlatformMode, SysidError, frf_lpm, frf_welch
from sysid.ml import ml_fit
from sysid.synthetic import simulate_open_loop

FS = 5000.0
POLE_ZERO = PlantModel.nominal().tau  # 22.4 Hz platform (zeta 0.005) with a 13.7/14 Hz pole-zero pair


def exact_response(model: DofModel, f_hz: np.ndarray, fs_hz: float = FS) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` of the ZOH-discretised model that the simulation runs (closed-form truth)."""
    ss = model.to_discrete(fs_hz)
    z = np.exp(2j * math.pi * np.asarray(f_hz) / fs_hz)
    n = ss.A.shape[0]
    X = np.linalg.solve(z[:, None, None] * np.eye(n) - ss.A, np.broadcast_to(ss.B, (z.size,) + ss.B.shape))
    return (ss.C @ X)[:, 0, 0] + np.asarray(ss.D).ravel()[0]


def excitation(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    if kind == "noise":
        return rng.standard_normal(n)
    t = np.arange(n) / FS  # one logarithmic sweep 1 -> 100 Hz over the record: not periodic in it
    return scipy.signal.chirp(t, 1.0, t[-1], 100.0, method="logarithmic")


@pytest.mark.parametrize("kind", ["noise", "sweep"])
def test_lpm_lines_are_inside_their_sigma_at_the_expected_rate(kind):
    rng = np.random.default_rng(1)
    u = excitation(kind, int(40 * FS), rng)
    y = simulate_open_loop(POLE_ZERO, u, FS, rng, white_std=1e-6)
    frf = frf_lpm(u, y, FS, band_hz=(4.0, 60.0))
    assert frf.method == "lpm" and frf.var_dof == 14
    assert np.allclose(np.diff(frf.f_hz), FS / u.size)  # the full resolution of the record
    z2 = np.abs(frf.H - exact_response(POLE_ZERO, frf.f_hz)) ** 2 / frf.var
    # z-score spread ~ 1 (|z|^2 = |Re z|^2 + |Im z|^2 has mean 1 for an honest total variance)
    assert 0.9 < math.sqrt(np.mean(z2)) < 1.1
    # and the tail: lines beyond 3 sigma (|z|^2 > 9; 1.2e-4 for a Gaussian, 2.2e-3 for F(2, 14))
    assert np.mean(z2 > 9.0) < 5e-3
    # at the resonance (+- 4 half-power half-widths, narrower than the 13-bin window) the local model
    # error enters the residual: sigma is conservative there (rms z 0.53 noise, 0.20 sweep), never optimistic
    near = np.abs(frf.f_hz - POLE_ZERO.platform.f_hz) < 4 * POLE_ZERO.platform.zeta * POLE_ZERO.platform.f_hz
    assert near.sum() > 10 and math.sqrt(np.mean(z2[near])) < 1.0


@pytest.mark.parametrize("kind", ["noise", "sweep"])
def test_lpm_has_no_leakage_bias_on_a_lightly_damped_mode_unlike_welch(kind):
    """Noise-free data: what is left of the damping error is the estimator's own (leakage) bias."""
    truth = DofModel(PlatformMode(22.0, 0.002, 1e-4))
    rng = np.random.default_rng(3)
    u = excitation(kind, int(40 * FS), rng)
    y = simulate_open_loop(truth, u, FS, rng)
    zeta_err = {}
    for name, frf in (("lpm", frf_lpm(u, y, FS, band_hz=(4.0, 60.0))), ("welch", frf_welch(u, y, FS).band(4.0, 60.0))):
        fit = ml_fit(frf, truth, fit_delay=False)
        zeta_err[name] = abs(fit.model.platform.zeta / truth.platform.zeta - 1)
    # measured: lpm 5e-5 (noise) / 5e-5 (sweep), Welch (n/8 segments, Hann) 7e-2 / 3e-2
    assert zeta_err["lpm"] < 1e-3
    assert zeta_err["welch"] > 100 * zeta_err["lpm"]


def test_lpm_parameter_sigma_is_honest_over_seeds():
    """ML on LPM lines: the spread of the estimates over seeds matches their stated sigma."""
    truth = DofModel(PlatformMode(22.0, 0.005, 1e-4))
    z_f, z_zeta = [], []
    for seed in range(10):
        rng = np.random.default_rng(100 + seed)
        u = rng.standard_normal(int(30 * FS))
        y = simulate_open_loop(truth, u, FS, rng, white_std=2e-6)
        m = ml_fit(frf_lpm(u, y, FS, band_hz=(10.0, 40.0)), truth, fit_delay=False).model.platform
        z_f.append((m.f_hz - truth.platform.f_hz) / m.f_hz_std)
        z_zeta.append((m.zeta - truth.platform.zeta) / m.zeta_std)
    for z in (np.array(z_f), np.array(z_zeta)):
        assert np.all(np.abs(z) < 3.5)
        assert 0.5 < math.sqrt(np.mean(z**2)) < 1.5  # rms z-score of 10 draws: 1 +- 0.3 at 2 sigma


def test_lpm_refuses_what_it_cannot_estimate():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(4000)
    with pytest.raises(SysidError, match="constant"):
        frf_lpm(np.zeros(4000), u, FS)
    with pytest.raises(SysidError, match="same length"):
        frf_lpm(u, u[:-1], FS)
    with pytest.raises(SysidError, match="Record longer"):
        frf_lpm(u[:20], u[:20], FS)
    with pytest.raises(SysidError, match="degrees of freedom"):
        frf_lpm(u, u, FS, half_width=2)


def test_closed_loop_lpm_through_the_excitation_is_honest_and_identifies_the_plant():
    """The paper's PI + PPF loop around the nominal tau (the fixed tuning of tests/test_sysid_closed_loop.py),
    10 um sensor noise fed back, a low-passed random excitation r: H = (Y - t_y) / (U - t_u) against the plant."""
    import warnings

    import controller
    from sysid import DofIdentifier
    from sysid.controller_frf import controller_feedback
    from sysid.synthetic import simulate_closed_loop

    P = controller.DofControllerParams
    tau = P(kp=112703.79657409088, ki=885173.548372106, g=42825766882.8328, omega_c=753.9822369458446, zeta_c=0.5)
    cfg = controller.ControllerConfig(tau=tau, phi=tau, fs_hz=FS)
    rng = np.random.default_rng(3)
    b, a = scipy.signal.butter(4, 100 / (FS / 2))
    r = 8.0 * scipy.signal.lfilter(b, a, rng.standard_normal(int(40 * FS)))
    u, y = simulate_closed_loop(POLE_ZERO, controller_feedback(cfg, "tau"), r, FS, rng, white_std=10e-6)
    frf = frf_lpm(u, y, FS, r=r, band_hz=(4.0, 60.0))
    z2 = np.abs(frf.H - exact_response(POLE_ZERO, frf.f_hz)) ** 2 / frf.var
    assert 0.9 < math.sqrt(np.mean(z2)) < 1.1 and np.mean(z2 > 9.0) < 5e-3  # measured (60 s): 1.03, 0.03 %
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        idf = sysid.identify(u, y, FS, r=r, n_pairs=1, min_coherence=0.0, settle_s=5.0, return_identifier=True)
    assert isinstance(idf, DofIdentifier) and idf.estimator_ == "lpm"
    m, t = idf.model_, POLE_ZERO
    for est, std, true in ((m.platform.f_hz, m.platform.f_hz_std, t.platform.f_hz),
                           (m.robot_pairs[0].pole_f_hz, m.robot_pairs[0].pole_f_hz_std, t.robot_pairs[0].pole_f_hz),
                           (m.robot_pairs[0].zero_f_hz, m.robot_pairs[0].zero_f_hz_std, t.robot_pairs[0].zero_f_hz)):
        assert abs(est - true) < 3.5 * std and abs(est / true - 1) < 2e-3
