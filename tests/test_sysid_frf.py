"""FRF estimators against the exact ZOH frequency response and closed-form noise effects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sysid import (
    DofModel,
    PlantModel,
    PlatformMode,
    RobotPair,
    SysidError,
    currents_to_dof_forces,
    dof_forces_to_currents,
    frf_periodic,
    frf_welch,
    frf_welch_matrix,
    multisine,
    sensors_to_dof,
)
from sysid.synthetic import simulate_open_loop

FS = 5000.0
# a well-damped plant so transients die within the first period
PLANT = DofModel(PlatformMode(22.0, 0.05, 2.6e-4), (RobotPair(13.0, 0.05, 14.0, 0.05),))


def exact_zoh_frf(model: DofModel, f_hz: np.ndarray) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` at ``z = exp(j w T)`` of the ZOH-discretised model (independent of sysid.frf)."""
    ss = model.to_discrete(FS)
    z = np.exp(2j * math.pi * np.asarray(f_hz) / FS)
    n = ss.A.shape[0]
    return np.array([(ss.C @ np.linalg.solve(zk * np.eye(n) - ss.A, ss.B) + ss.D)[0, 0] for zk in z])


def test_periodic_frf_is_exact_without_noise():
    exc = multisine(FS, 1.0, 8, 2.0, 100.0)
    y = simulate_open_loop(PLANT, exc.signal, FS, np.random.default_rng(0))
    frf = frf_periodic(exc.signal, y, FS, exc.description["period_samples"], lines=exc.description["lines"],
                       discard_periods=4)
    assert frf.n_avg == 4 and frf.f_hz[0] == 2.0
    np.testing.assert_allclose(frf.H, exact_zoh_frf(PLANT, frf.f_hz), rtol=1e-6)


def test_periodic_frf_variance_matches_the_spread_over_seeds():
    exc = multisine(FS, 0.5, 10, 5.0, 60.0)
    y0 = simulate_open_loop(PLANT, exc.signal, FS, np.random.default_rng(0))
    ratios = []
    for seed in range(30):
        rng = np.random.default_rng(seed)
        y = y0 + 2e-6 * rng.standard_normal(y0.size)
        frf = frf_periodic(exc.signal, y, FS, 2500, discard_periods=2)
        ratios.append(np.abs(frf.H - exact_zoh_frf(PLANT, frf.f_hz)) ** 2 / frf.var)
    # |H_hat - H|^2 ~ var chi2_2 / 2 and var_hat ~ var chi2_2(P-1) / (2 (P-1)), independent (Gaussian),
    # so E[|H_hat - H|^2 / var_hat] = (P - 1) / (P - 2) = 7/6 for P = 8 periods (closed form)
    assert np.mean(ratios) == pytest.approx(7.0 / 6.0, rel=0.05)


def test_h1_h2_hv_under_input_and_output_noise():
    rng = np.random.default_rng(4)
    n = 200_000
    u = rng.standard_normal(n)
    y = simulate_open_loop(PLANT, u, FS, rng)
    H0 = lambda f: exact_zoh_frf(PLANT, f)  # noqa: E731
    # noise-free: every estimator is exact up to window leakage (largest at the anti-resonance)
    for est in ("H1", "H2", "Hv"):
        frf = frf_welch(u, y, FS, nperseg=25_000, estimator=est).band(5, 100)
        rel = np.abs(frf.H / H0(frf.f_hz) - 1)
        assert np.median(rel) < 0.005 and np.quantile(rel, 0.95) < 0.03
    # white input-measurement noise of variance s2: H1 = H0 / (1 + s2 / Suu) (closed form), H2 unbiased
    s2 = 0.25
    um = u + math.sqrt(s2) * rng.standard_normal(n)
    h1 = frf_welch(um, y, FS, nperseg=10_000, estimator="H1").band(5, 100)
    h2 = frf_welch(um, y, FS, nperseg=10_000, estimator="H2").band(5, 100)
    np.testing.assert_allclose(np.median(np.abs(h1.H / H0(h1.f_hz))), 1 / (1 + s2), rtol=0.02)
    np.testing.assert_allclose(np.median(np.abs(h2.H / H0(h2.f_hz))), 1.0, rtol=0.02)
    assert np.median(h1.coherence) < 0.85


def test_welch_matrix_recovers_the_2x2_actuator_frf():
    rng = np.random.default_rng(5)
    n = 150_000
    i_l, i_r = rng.standard_normal(n), rng.standard_normal(n)
    u_tau, u_phi = currents_to_dof_forces(i_l, i_r, 0.03, 10.0)
    phi_plant = DofModel(PlatformMode(25.0, 0.05, 0.26))
    tau = simulate_open_loop(PLANT, u_tau, FS, rng)
    phi = simulate_open_loop(phi_plant, u_phi, FS, rng)
    x_l, x_r = tau + 0.03 * phi, tau - 0.03 * phi
    f, H, coh = frf_welch_matrix(np.column_stack([i_l, i_r]), np.column_stack([x_l, x_r]), FS, nperseg=10_000)
    m = (f > 5) & (f < 80)
    Pt, Pp = exact_zoh_frf(PLANT, f[m]), exact_zoh_frf(phi_plant, f[m])
    # x_l/i_l = k_f (P_tau + d/2 r_a P_phi) ... from the allocation and eq. 2 (closed form)
    for Hij, truth in ((H[m, 0, 0], 10 * (Pt + 0.03 * 0.03 * Pp)), (H[m, 0, 1], 10 * (Pt - 0.03 * 0.03 * Pp)),
                       (H[m, 1, 0], 10 * (Pt - 0.03 * 0.03 * Pp))):
        # error relative to the size of the two contributions (the off-diagonal terms partly cancel)
        rel = np.abs(Hij - truth) / (10 * (np.abs(Pt) + 0.03 * 0.03 * np.abs(Pp)))
        assert np.median(rel) < 0.01 and np.quantile(rel, 0.9) < 0.05
    assert np.median(coh[m]) > 0.999 and np.min(coh[m]) > 0.9
    with pytest.raises(SysidError):
        frf_welch_matrix(np.column_stack([i_l, i_l]), np.column_stack([x_l, x_r]), FS, nperseg=10_000)


def test_coordinate_transforms_round_trip_and_follow_eq2():
    rng = np.random.default_rng(0)
    ut, up = rng.standard_normal(100), rng.standard_normal(100)
    il, ir = dof_forces_to_currents(ut, up, 0.03, (10.0, 9.5))
    ut2, up2 = currents_to_dof_forces(il, ir, 0.03, (10.0, 9.5))
    np.testing.assert_allclose(ut2, ut)
    np.testing.assert_allclose(up2, up)
    tau, phi = sensors_to_dof(np.array([1e-3]), np.array([-1e-3]), 0.06)
    assert tau[0] == 0.0 and phi[0] == pytest.approx(2e-3 / 0.06)
    with pytest.raises(SysidError):
        sensors_to_dof(np.zeros(3), np.zeros(3), -1.0)


def test_bad_frf_input_is_refused_with_a_reason():
    with pytest.raises(SysidError, match="2 whole periods"):
        frf_periodic(np.ones(1000), np.ones(1000), FS, 600)
    with pytest.raises(SysidError, match="non-finite"):
        frf_welch(np.array([1.0, np.nan] * 100), np.ones(200), FS)
    with pytest.raises(SysidError, match="H1"):
        frf_welch(np.ones(2000), np.ones(2000), FS, estimator="H3")


def test_transient_periods_drops_exactly_the_periods_whose_transient_exceeds_the_noise():
    """From rest, the nominal platform (zeta 0.005: envelope exp(-0.7 t)) rings for seconds. The exact
    transient is the difference to the same input in periodic steady state (pre-rolled 20 periods);
    its energy per period on the excited lines, in units of the noise there, says which periods a
    noise-level test must drop: the first kept one carries < 1.5 noise units, the last dropped > 0.5."""
    from sysid.frf import transient_periods

    rng = np.random.default_rng(11)
    plant = PlantModel.nominal().tau
    N, P, pre, sd = int(FS), 12, 20, 2e-5
    exc = multisine(FS, 1.0, P + pre, 5.0, 50.0)
    u = exc.signal
    y_ss = simulate_open_loop(plant, u, FS, rng)[pre * N :]      # periodic steady state
    y_rest = simulate_open_loop(plant, u[: P * N], FS, rng)       # from rest: steady state + transient
    noise = sd * rng.standard_normal(P * N)
    lines = exc.description["lines"]
    d = transient_periods([y_rest + noise], N, lines=lines)
    X = np.fft.rfft((y_rest - y_ss).reshape(P, N), axis=1)[:, lines]
    units = np.sum(np.abs(X) ** 2, axis=1) / (len(lines) * N * sd**2)  # E|noise bin|^2 = N sd^2
    assert d >= 2 and units[d] < 1.5 and units[d - 1] > 0.5, (d, units[: d + 2])
    # in steady state nothing is dropped
    assert transient_periods([u[: P * N], y_ss + noise], N, lines=lines) == 0


def test_settle_s_must_be_a_time_or_auto():
    from sysid import DofIdentifier

    u = np.random.default_rng(0).standard_normal(5000)
    with pytest.raises(SysidError, match="settle_s must be a time >= 0"):
        DofIdentifier(settle_s=-1.0).fit(u, u, FS)
    with pytest.raises(ValueError, match="'auto'"):
        DofIdentifier(settle_s="first").fit(u, u, FS)


def test_two_period_variance_is_honest_at_the_platform_and_bounded_at_a_disturbance_peak():
    """Two fitted periods (as the shipped runs), white sensor noise plus a disturbance ringing at a 2 %-damped
    14 Hz robot mode (the plant shows only its pole-zero wiggle there). Truth: the spread of H over 200 noise
    seeds on the same excitation in periodic steady state. Measured: at the platform resonance and over the
    band the variance is honest (the former relative pooling over 13 excited lines overstated it 10-100x at
    the platform); on the one line where the disturbance peak (0.56 Hz wide, narrower than the 7-bin = 3.5 Hz
    pooling window) sits, it is still 3.9x too small (former scheme 12x): a known limit of 2 periods."""
    import scipy.signal

    rng = np.random.default_rng(8)
    plant = PlantModel.nominal().tau                  # 22 Hz platform (zeta 0.005), pair at ~13.7/14.3 Hz
    N = int(2 * FS)
    exc = multisine(FS, 2.0, 14, 3.0, 80.0, line_step=2)
    y0 = simulate_open_loop(plant, exc.signal, FS, rng)[-2 * N :]     # the last 2 periods: steady state
    u = exc.signal[-2 * N :]
    lines = exc.description["lines"]
    w0 = 2 * math.pi * 14.0
    b, a = scipy.signal.bilinear([w0**2], [1.0, 2 * 0.02 * w0, w0**2], FS)   # disturbance at the robot mode
    H, V = [], []
    rng = np.random.default_rng(9)
    for _ in range(200):
        v = 2e-6 * rng.standard_normal(u.size) + 0.4e-6 * scipy.signal.lfilter(b, a, rng.standard_normal(u.size))
        frf = frf_periodic(u, y0 + v, FS, N, lines=lines, discard_periods=0)
        H.append(frf.H)
        V.append(frf.var)
    f = frf.f_hz
    ratio = np.var(np.array(H), axis=0, ddof=1) / np.mean(V, axis=0)   # 1 = honest variance
    at_platform = (f > 20.5) & (f < 23.5)
    # sampling error of a 200-seed variance ~10 %
    assert 0.75 < np.min(ratio[at_platform]) and np.max(ratio[at_platform]) < 1.3, ratio[at_platform]
    assert 0.85 < np.median(ratio) < 1.15
    peak = ratio[np.argmin(np.abs(f - 14.0))]
    assert 2.5 < peak < 4.5, peak
    with pytest.raises(SysidError, match="pool_bins"):
        frf_periodic(u, y0, FS, N, lines=lines, discard_periods=0, pool_bins=-1)
