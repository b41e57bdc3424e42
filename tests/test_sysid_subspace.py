"""Decimated PO-MOESP cross-check against known poles and zeros."""

from __future__ import annotations

import numpy as np
import pytest

from sysid import DofIdentifier, PlantModel, SysidError, multisine
from sysid.subspace import moesp, subspace_modes
from sysid.synthetic import simulate_open_loop

FS = 5000.0
TRUTH = PlantModel.nominal().tau


def test_moesp_recovers_the_eigenvalues_of_a_noise_free_system():
    rng = np.random.default_rng(0)
    A = np.array([[0.9, 0.3], [-0.3, 0.9]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[1.0, -0.2]])
    D = np.array([[0.1]])
    u = rng.standard_normal(3000)
    x = np.zeros(2)
    y = np.empty_like(u)
    for k, uk in enumerate(u):
        y[k] = (C @ x)[0] + D[0, 0] * uk
        x = A @ x + B[:, 0] * uk
    ss, sv = moesp(u, y, 2, block_rows=10)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(ss.A)), np.sort_complex(np.linalg.eigvals(A)),
                               atol=1e-8)
    assert ss.D[0, 0] == pytest.approx(0.1, abs=1e-8)
    assert sv[2] < 1e-8 * sv[1]  # the order shows as a gap in the singular values


def test_decimated_subspace_finds_the_platform_and_robot_pair():
    rng = np.random.default_rng(1)
    exc = multisine(FS, 2.0, 20, 3.0, 80.0, phase="random", rng=rng, amplitude=0.5)
    y = simulate_open_loop(TRUTH, exc.signal, FS, rng, white_std=1e-6)
    res = subspace_modes(exc.signal, y, FS, 4, band_hz=(4.0, 60.0))
    assert res.stable and res.fs_hz == 250.0
    q = TRUTH.robot_pairs[0]
    f = res.poles[:, 0]
    assert np.min(np.abs(f - TRUTH.platform.f_hz)) / TRUTH.platform.f_hz < 1e-3
    assert np.min(np.abs(f - q.pole_f_hz)) / q.pole_f_hz < 0.01
    assert np.min(np.abs(res.zeros[:, 0] - q.zero_f_hz)) / q.zero_f_hz < 0.01
    # the identifier reports the same cross-check against its own model
    idf = DofIdentifier().fit(exc.signal, y, FS, excitation=exc.description)
    assert idf.subspace_diff_["platform"] < 1e-3 and idf.subspace_diff_["zero_0"] < 0.01


def test_subspace_without_enough_samples_is_refused():
    with pytest.raises(SysidError, match="samples"):
        moesp(np.ones(100), np.ones(100), 4, block_rows=30)
