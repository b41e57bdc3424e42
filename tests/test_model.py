"""PlantModel: state space vs. the factored frequency response, JSON round trip, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from sysid import DofModel, ModelError, PlantModel, PlatformMode, RobotPair


def _ss_freq(ss, f_hz):
    s = 2j * np.pi * f_hz
    n = ss.A.shape[0]
    return np.array([(ss.C @ np.linalg.solve(si * np.eye(n) - ss.A, ss.B) + ss.D)[0, 0] for si in s])


def test_state_space_matches_factored_response():
    m = PlantModel.nominal()
    f = np.logspace(0, 3, 200)
    for dof in (m.tau, m.phi):
        H_ss = _ss_freq(dof.to_state_space(), f)
        H = dof.frequency_response(f, include_delay=False)
        np.testing.assert_allclose(H_ss, H, rtol=1e-10)


def test_two_mass_nominal_closed_form():
    # x_p/F = (M s^2 + K)/((m s^2+k)(M s^2+K+k) - k^2): static gain 1/k, high-frequency 1/(m s^2)
    tau = PlantModel.nominal().tau
    k = 0.2 * (2 * math.pi * 22.0) ** 2
    assert tau.frequency_response(np.array([1e-6]))[0].real == pytest.approx(1 / k, rel=1e-9)
    assert tau.mass == pytest.approx(0.2, rel=1e-9)
    assert tau.robot_pairs[0].zero_f_hz == 14.0
    assert tau.robot_pairs[0].pole_f_hz < 14.0 < 22.0 < tau.platform.f_hz


def test_discrete_zoh_matches_scipy_cont2discrete():
    dof = PlantModel.nominal().tau
    ss = dof.to_state_space()
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((ss.A, ss.B, ss.C, ss.D), 1 / 5000, method="zoh")
    d = dof.to_discrete(5000.0)
    np.testing.assert_allclose(d.A, Ad, atol=1e-12)
    np.testing.assert_allclose(d.B, Bd, atol=1e-15)


def test_discrete_delay_is_whole_samples():
    base = PlantModel.nominal().tau
    delayed = DofModel(base.platform, base.robot_pairs, delay_s=2 / 5000)
    u = np.zeros(50)
    u[0] = 1.0
    y0 = scipy.signal.dlsim(base.to_scipy(5000.0), u)[1][:, 0]
    y2 = scipy.signal.dlsim(delayed.to_scipy(5000.0), u)[1][:, 0]
    np.testing.assert_allclose(y2[2:], y0[:-2], atol=1e-18)


def test_json_round_trip_and_version_check():
    m = PlantModel.nominal()
    assert PlantModel.from_json(m.to_json()) == m
    d = m.to_dict()
    d["schema_version"] = "2.0"
    with pytest.raises(ModelError, match="schema_version"):
        PlantModel.from_dict(d)


@pytest.mark.parametrize(
    "kwargs",
    [dict(f_hz=-1.0, zeta=0.01, gain=1.0), dict(f_hz=22.0, zeta=-0.1, gain=1.0), dict(f_hz=float("nan"), zeta=0.1, gain=1.0)],
)
def test_invalid_modes_refused(kwargs):
    with pytest.raises(ModelError):
        PlatformMode(**kwargs)


def test_robot_pairs_sorted():
    a = RobotPair(30.0, 0.02, 31.0, 0.02)
    b = RobotPair(14.0, 0.02, 14.5, 0.02)
    d = DofModel(PlatformMode(22.0, 0.01, 1e-4), (a, b))
    assert [p.pole_f_hz for p in d.robot_pairs] == [14.0, 30.0]
