"""Excitation generators: spectra, periodicity and amplitude limits against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from esu.errors import EsuError
from sysid import PlantModel, SysidError, log_chirp, multisine, prbs, scale_to_limits
from sysid.synthetic import simulate_open_loop

FS = 5000.0


def test_multisine_excites_exactly_the_listed_lines_and_is_periodic():
    exc = multisine(FS, 0.5, 4, 5.0, 60.0, amplitude=2.0, phase="random", rng=np.random.default_rng(0))
    x, d = exc
    N = d["period_samples"]
    assert N == 2500 and x.size == 4 * N
    np.testing.assert_array_equal(x[:N], x[3 * N :])
    X = np.abs(np.fft.rfft(x[:N]))
    lines = np.asarray(d["lines"])
    assert lines[0] == 3 and lines[-1] == 30  # 5 Hz / 2 Hz spacing rounds up to 6 Hz; 60 Hz = bin 30
    off = np.setdiff1d(np.arange(X.size), lines)
    assert X[off].max() < 1e-9 * X[lines].max()
    np.testing.assert_allclose(X[lines], X[lines].mean(), rtol=1e-9)  # flat amplitude spectrum
    assert np.max(np.abs(x)) == pytest.approx(2.0)


def test_schroeder_phases_give_a_lower_crest_factor_than_random_phases():
    crest = lambda x: np.max(np.abs(x)) / np.sqrt(np.mean(x**2))  # noqa: E731
    s = multisine(FS, 2.0, 1, 3.0, 80.0).signal
    r = multisine(FS, 2.0, 1, 3.0, 80.0, phase="random", rng=np.random.default_rng(3)).signal
    assert crest(s) < 2.0
    assert crest(s) < crest(r)


def test_prbs_has_the_flat_mls_spectrum():
    x, d = prbs(FS, 9, 2, amplitude=0.5)
    N = 2**9 - 1
    assert d["period_samples"] == N and x.size == 2 * N
    assert set(np.unique(x)) == {-0.5, 0.5}
    # MLS of +-1: |X_k|^2 = N + 1 for every k != 0 (closed form)
    X2 = np.abs(np.fft.fft(x[:N] / 0.5)) ** 2
    np.testing.assert_allclose(X2[1:], N + 1, rtol=1e-9)


def test_log_chirp_sweeps_from_f0_to_f1():
    x, d = log_chirp(FS, 10.0, 2.0, 100.0, amplitude=1.5)
    assert d["kind"] == "log_chirp" and x.size == 50000
    # instantaneous frequency from zero crossings in the first and last 0.5 s
    def freq(seg):
        z = np.flatnonzero(np.diff(np.signbit(seg)))
        return (z.size - 1) / 2 / ((z[-1] - z[0]) / FS)
    assert freq(x[:2500]) == pytest.approx(2.0 * 100.0 ** (0.25 / 10), rel=0.1)
    assert freq(x[-2500:]) == pytest.approx(100.0 * 50.0 ** (-0.25 / 10), rel=0.05)


def test_scale_to_limits_respects_stroke_and_force():
    plant = PlantModel.nominal().tau
    exc = scale_to_limits(multisine(FS, 1.0, 12, 3.0, 80.0), plant, force_limit=10.0, stroke_fraction=0.4)
    d = exc.description
    assert d["limited_by"] == "stroke"
    assert d["predicted_peak_displacement"] == pytest.approx(0.4 * 2.5e-3, rel=1e-9)
    y = simulate_open_loop(plant, exc.signal, FS, np.random.default_rng(0))
    # steady state (last period) of the true simulation: peak within 2 % of the prediction
    assert np.max(np.abs(y[-5000:])) == pytest.approx(1e-3, rel=0.02)
    exc_f = scale_to_limits(multisine(FS, 1.0, 2, 3.0, 80.0), plant, force_limit=0.1)
    assert exc_f.description["limited_by"] == "force" and np.max(np.abs(exc_f.signal)) == pytest.approx(0.1)


@pytest.mark.parametrize("call", [
    lambda: multisine(FS, 1.0, 2, 60.0, 5.0),
    lambda: multisine(FS, 1.0, 2, 5.0, 60.0, phase="random"),
    lambda: prbs(FS, 1, 2),
    lambda: log_chirp(FS, 1.0, 10.0, 1.0),
])
def test_bad_excitation_parameters_raise_sysid_error(call):
    with pytest.raises(SysidError) as ei:
        call()
    assert isinstance(ei.value, EsuError) and isinstance(ei.value, ValueError)


def test_multisine_with_explicit_lines():
    x, d = multisine(FS, 1.0, 2, 1.0, 100.0, lines=[7, 3, 19])
    assert d["lines"] == [3, 7, 19] and d["f_min_hz"] == 3.0 and d["f_max_hz"] == 19.0
    X = np.abs(np.fft.rfft(x[:5000]))
    assert set(np.flatnonzero(X > 1e-9 * X.max())) == {3, 7, 19}
    with pytest.raises(SysidError, match="FFT bins"):
        multisine(FS, 1.0, 2, 1.0, 100.0, lines=[0, 5])
