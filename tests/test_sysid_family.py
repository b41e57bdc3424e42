"""The any-shape model family (sysid.family, sysid.family_fit, sysid.siso) against closed-form truth."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.signal

from sysid import SysidError, SysidWarning
from sysid.family import FamilyModel, Structure, family_response_jac
from sysid.foreign import draw_foreign_plant, foreign_data, z_scores
from sysid.siso import identify_siso


def member(st: Structure, th, fs: float) -> FamilyModel:
    th = np.asarray(th, float)
    return FamilyModel(st, th, np.zeros((th.size, th.size)), fs)


@pytest.mark.parametrize("n_diff", [-1, 0, 1, 2])
def test_sampled_response_equals_scipy_zoh_and_the_simulation(n_diff):
    fs = 500.0
    st = Structure(n_modes=2, n_zero_pairs=1, n_real_poles=1, n_rhp_zeros=1 if n_diff >= 1 else 0, n_diff=n_diff,
                   sign=-1)
    th = [math.log(2.0), math.log(3.0), math.log(0.03), math.log(19.0), math.log(0.02), math.log(2.5), -0.03,
          math.log(8.0)] + ([math.log(40.0)] if n_diff >= 1 else []) + [2.0]
    m = member(st, th, fs)
    f = np.array([0.7, 2.5, 17.0, 60.0, 200.0])
    # scipy's ZOH discretization of the same continuous transfer function, delayed 2 samples
    from sysid.family import _roots_and_derivatives

    P, _, Z, _, g, _ = _roots_and_derivatives(st, np.asarray(th))
    bd, ad, _ = scipy.signal.cont2discrete((g * np.poly(Z).real, np.poly(P).real), 1 / fs, method="zoh")
    _, Hd = scipy.signal.freqz(bd.ravel(), ad, worN=2 * np.pi * f / fs)
    Hd = Hd * np.exp(-2j * np.pi * f / fs * 2)
    H = m.sampled_response(f)
    assert np.max(np.abs(H - Hd) / np.abs(Hd)) < 1e-6
    # the time simulation has that frequency response (steady state of a cosine)
    n = np.arange(40000)
    for f0, H0 in zip(f[1:4], H[1:4]):
        y = m.simulate(np.cos(2 * np.pi * f0 * n / fs))[-3000:]
        pred = np.real(H0 * np.exp(2j * np.pi * f0 * n[-3000:] / fs))
        e = y - pred
        assert np.max(np.abs(e - e.mean())) < 1e-8 * abs(H0)


def test_family_jacobian_matches_central_differences():
    fs = 1000.0
    st = Structure(n_modes=2, n_zero_pairs=1, n_real_poles=1, n_lhp_zeros=1, n_rhp_zeros=1, n_diff=1, sign=-1)
    th = np.array([math.log(2.0), math.log(30), math.log(0.02), math.log(120), math.log(0.03), math.log(60), -0.05,
                   math.log(200), math.log(90), math.log(300), 2.3])
    f = np.linspace(5, 400, 300)
    _, J = family_response_jac(st, th, f, 1 / fs)
    for i in range(th.size):
        d = np.zeros_like(th)
        d[i] = 1e-6
        Jn = (family_response_jac(st, th + d, f, 1 / fs, jac=False)[0]
              - family_response_jac(st, th - d, f, 1 / fs, jac=False)[0]) / 2e-6
        assert np.max(np.abs(Jn - J[:, i])) < 1e-6 * np.max(np.abs(J[:, i]))


#: (seed, excitation) of the in-suite foreign-shape family (benchmarks/study_sysid_family.py runs the big one)
FAMILY_CASES = [(0, "multisine"), (2, "multisine"), (3, "white"), (6, "multisine"), (8, "sweep"), (11, "white")]


def test_foreign_shape_family_orders_and_3_sigma():
    right, z = 0, []
    for seed, kind in FAMILY_CASES:
        rng = np.random.default_rng(seed)
        truth, band = draw_foreign_plant(rng)
        u, y, desc = foreign_data(truth, band, kind, rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SysidWarning)
            res = identify_siso(u, y, truth.fs_hz, band_hz=band, excitation=desc,
                                holdout_fraction=0.0 if kind == "sweep" else 0.2, subspace_check=False)
        m = res.model
        assert m.structure.sign == truth.structure.sign or m.structure.n_rhp_zeros != truth.structure.n_rhp_zeros
        if m.structure.n_modes == truth.structure.n_modes:
            right += 1
            z += z_scores(truth, m)
        if kind != "sweep":
            assert res.fit_percent > 80.0  # 1-10 % output noise: the held-out prediction is near the noise floor
    z = np.abs(np.asarray(z))
    assert right >= 0.9 * len(FAMILY_CASES)
    assert np.mean(z <= 3.0) >= 0.95, np.round(z, 2)


def test_unrelated_output_is_refused_or_warned():
    rng = np.random.default_rng(5)
    fs = 1000.0
    u = rng.standard_normal(20000)
    y = scipy.signal.lfilter([1.0], [1.0, -0.9], rng.standard_normal(20000))  # not driven by u
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        try:
            res = identify_siso(u, y, fs, band_hz=(5.0, 200.0), subspace_check=False)
        except SysidError as exc:
            assert "no member of the model family fits" in str(exc)
            return
    assert res.fit_percent < 50.0
    assert any("held-out prediction fit" in str(w.message) for w in rec)
