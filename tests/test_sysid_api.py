"""``sysid.identify(u, y, fs_hz)`` on arrays and DataFrames, and the refusals of bad input (each built here)."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
import scipy.signal

import sysid
from sysid import DofModel, PlatformMode, SysidError
from sysid.synthetic import simulate_open_loop

FS = 5000.0
TRUTH = DofModel(PlatformMode(22.0, 0.01, 1e-4))  # force [N] -> displacement [m]


@pytest.fixture(scope="module")
def record():
    rng = np.random.default_rng(5)
    u = rng.standard_normal(int(20 * FS))
    y = simulate_open_loop(TRUTH, u, FS, rng, white_std=2e-7)
    return u, y


def _identify(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sysid.SysidWarning)
        return sysid.identify(*args, **kw)


def test_identify_arrays_and_dataframes_give_the_model_with_sigma(record):
    u, y = record
    m = _identify(u, y, FS, band_hz=(5.0, 60.0), max_pairs=1)
    p = m.platform
    assert isinstance(m, DofModel) and m.robot_pairs == ()
    for est, std, true in ((p.f_hz, p.f_hz_std, 22.0), (p.zeta, p.zeta_std, 0.01), (p.gain, p.gain_std, 1e-4)):
        assert np.isfinite(std) and 0 < std < 0.01 * true
        assert abs(est - true) < 3.5 * std
    frame = pd.DataFrame({"force": u, "x": y})
    m2 = _identify(frame, fs_hz=FS, input="force", output="x", band_hz=(5.0, 60.0), max_pairs=1)
    m3 = _identify(frame[["force"]], frame["x"], FS, band_hz=(5.0, 60.0), max_pairs=1)
    assert m2.platform.f_hz == m3.platform.f_hz == p.f_hz
    idf = _identify(u[:, None], y[:, None], FS, band_hz=(5.0, 60.0), max_pairs=1, return_identifier=True)
    assert idf.estimator_ == "lpm" and idf.model_.platform.f_hz == p.f_hz


def test_identify_detects_a_periodic_excitation_on_the_input():
    rng = np.random.default_rng(6)
    e = sysid.multisine(FS, 2.0, 10, 3.0, 80.0, rng=rng, phase="random")
    y = simulate_open_loop(TRUTH, e.signal, FS, rng, white_std=2e-7)
    idf = _identify(e.signal, y, FS, band_hz=(5.0, 60.0), max_pairs=1, return_identifier=True)
    assert idf.estimator_ == "periodic" and idf.excitation_["period_samples"] == 10_000
    p = idf.model_.platform
    assert abs(p.f_hz - 22.0) < 3.5 * p.f_hz_std and abs(p.zeta - 0.01) < 3.5 * p.zeta_std


def test_nans_are_refused_with_where_and_what_to_do(record):
    u, y = record
    y = y.copy()
    y[1000:1010] = np.nan
    with pytest.raises(SysidError, match=r"y \(the output\) contains 10 NaN/inf samples of 100000 \(first at sample 1000\).*fill the gaps"):
        _identify(u, y, FS)


def test_a_constant_channel_is_refused(record):
    u, y = record
    with pytest.raises(SysidError, match=r"u \(the input\) is constant .*Check the channel"):
        _identify(np.full(u.size, 0.3), y, FS)


def test_a_too_short_record_is_refused(record):
    u, y = record
    with pytest.raises(SysidError, match=r"too short: 5000 samples \(1 s at 5000 Hz\); expected at least 10 cycles"):
        _identify(u[:5000], y[:5000], FS, band_hz=(4.0, 60.0))


def test_no_excitation_in_the_band_is_refused():
    rng = np.random.default_rng(7)
    sos = scipy.signal.butter(8, (150.0, 400.0), btype="bandpass", fs=FS, output="sos")
    u = scipy.signal.sosfilt(sos, rng.standard_normal(int(20 * FS)))  # excites 150-400 Hz only
    y = simulate_open_loop(TRUTH, u, FS, rng, white_std=2e-7)
    with pytest.raises(SysidError, match=r"no excitation in the band 4-60 Hz.*peaks at (1[5-9]\d|[23]\d\d)"):
        _identify(u, y, FS, band_hz=(4.0, 60.0))


def test_swapped_input_and_output_are_refused(record):
    u, y = record
    with pytest.raises(SysidError, match=r"rises as f\^\d\.\d over .*look swapped"):
        _identify(y, u, FS, band_hz=(5.0, 60.0), max_pairs=1)


@pytest.mark.parametrize("which", ["u", "y"])
def test_saturated_or_clipped_channels_are_refused(record, which):
    u, y = record
    if which == "u":  # an actuator at its force limit
        u = np.clip(u, -1.5, 1.5)
    else:  # a sensor at the end of its range
        y = np.clip(y, None, 0.6 * y.max())
    name = "the input" if which == "u" else "the output"
    with pytest.raises(SysidError, match=rf"{which} \({name}\) looks clipped: .* at its (maximum|minimum)"):
        _identify(u, y, FS)


def test_dataframe_misuse_is_refused_with_the_columns_found(record):
    u, y = record
    frame = pd.DataFrame({"force": u, "x": y})
    with pytest.raises(SysidError, match=r"found 2 \(force, x\).*input="):
        _identify(frame, frame["x"], FS)
    with pytest.raises(SysidError, match=r"no column 'F'.*\['force', 'x'\]"):
        _identify(frame, fs_hz=FS, input="F", output="x")
    with pytest.raises(SysidError, match="fs_hz must be the sample rate"):
        _identify(u, y)
