"""Controller core: config JSON, sensor transform and allocation, discretization, the step function."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from controller import (
    ConfigError,
    ControllerConfig,
    DofControllerParams,
    Stabilizer,
    discretize_dof,
    dof_controller_ss,
    dof_from_forces,
    dof_to_sensors,
    forces_from_dof,
    sensors_to_dof,
)
from controller.response import ss_response

P_TAU = DofControllerParams(kp=1.1e5, ki=3.5e6, g=4.7e10, omega_c=2 * math.pi * 120, zeta_c=0.5)
P_PHI = DofControllerParams(kp=110.0, ki=3.5e3, g=4.7e7, omega_c=2 * math.pi * 120, zeta_c=0.5)


def test_config_json_round_trip_and_schema():
    c = ControllerConfig(tau=P_TAU, phi=P_PHI, force_constant_n_per_a=(9.5, 10.5), delay_samples=2)
    d = c.to_dict()
    assert d["schema_version"] == "1.0" and d["schema"] == "esu.ControllerConfig"
    assert ControllerConfig.from_json(c.to_json()) == c
    d["schema_version"] = "2.0"
    with pytest.raises(ConfigError, match="schema_version 1.x expected"):
        ControllerConfig.from_dict(d)


@pytest.mark.parametrize(
    "kwargs, msg",
    [({"zeta_c": 0.0}, "zeta_c"), ({"omega_c": -1.0}, "omega_c"), ({"kp": math.nan}, "kp"), ({"g": -1.0}, "g")],
)
def test_params_validate(kwargs, msg):
    with pytest.raises(ConfigError, match=msg):
        DofControllerParams(**{"kp": 1.0, **kwargs})
    assert issubclass(ConfigError, ValueError)


def test_config_rejects_bad_fields():
    with pytest.raises(ConfigError, match="delay_samples"):
        ControllerConfig(tau=P_TAU, phi=P_PHI, delay_samples=1.5)
    with pytest.raises(ConfigError, match="Nyquist"):
        ControllerConfig(tau=P_TAU.replace(omega_c=2 * math.pi * 3000), phi=P_PHI)
    with pytest.raises(ConfigError, match=r"controller config: bogus: expected only the keys .*found unknown key"):
        ControllerConfig.from_dict({**ControllerConfig(tau=P_TAU, phi=P_PHI).to_dict(), "bogus": 1})


def test_sensor_transform_and_inverse():
    rng = np.random.default_rng(1)
    x_l, x_r = rng.normal(size=100) * 1e-3, rng.normal(size=100) * 1e-3
    tau, phi = sensors_to_dof(x_l, x_r, 0.06)
    np.testing.assert_allclose(tau, (x_l + x_r) / 2, rtol=0, atol=1e-18)  # eq. 2
    np.testing.assert_allclose(phi, (x_l - x_r) / 0.06, rtol=1e-14)
    back = dof_to_sensors(tau, phi, 0.06)
    np.testing.assert_allclose(back[0], x_l, atol=1e-18)
    np.testing.assert_allclose(back[1], x_r, atol=1e-18)


def test_allocation_and_inverse():
    f_l, f_r = forces_from_dof(10.0, 0.3, 0.03)  # u_tau 10 N, u_phi 0.3 N m
    assert f_l == pytest.approx(5.0 + 5.0) and f_r == pytest.approx(0.0)
    u_tau, u_phi = dof_from_forces(f_l, f_r, 0.03)
    assert u_tau == pytest.approx(10.0) and u_phi == pytest.approx(0.3)


def test_continuous_controller_matches_closed_form():
    f = np.array([1.0, 22.0, 120.0, 700.0])
    s = 2j * np.pi * f
    ss = dof_controller_ss(P_TAU)
    c_pi = P_TAU.kp + P_TAU.ki / s
    c_ppf = P_TAU.g / (s**2 + 2 * P_TAU.zeta_c * P_TAU.omega_c * s + P_TAU.omega_c**2)  # eq. 3
    np.testing.assert_allclose(ss_response(ss, f, input=0), c_pi, rtol=1e-12)
    np.testing.assert_allclose(ss_response(ss, f, input=1), c_ppf - c_pi, rtol=1e-12)


@pytest.mark.parametrize("method", ["tustin", "zoh"])
def test_discretization_matches_python_control(method):
    ss = dof_controller_ss(P_TAU)
    ref = control.ss(ss.A, ss.B, ss.C, ss.D)
    if method == "tustin":
        ref_d = control.sample_system(ref, 1 / 5000, method="tustin", prewarp_frequency=P_TAU.omega_c)
    else:
        ref_d = control.sample_system(ref, 1 / 5000, method="zoh")
    dis = discretize_dof(P_TAU, 5000.0, method)
    f = np.array([0.5, 14.0, 120.0, 900.0, 2400.0])
    z = np.exp(2j * np.pi * f / 5000)
    for k in (1,):  # the PPF/PI branch from y (the integrator part is ZOH in both for input r)
        mine = ss_response(dis, f, input=k)
        theirs = np.array([ref_d(zz)[0, k] for zz in z])
        if method == "tustin":
            # only the PPF part is Tustin here; compare the PPF branch alone (H_y + H_r)
            mine = mine + ss_response(dis, f, input=0)
            theirs = theirs + np.array([ref_d(zz)[0, 0] for zz in z])
        np.testing.assert_allclose(mine, theirs, rtol=1e-9 if method == "zoh" else 1e-9)


def test_tustin_prewarp_exact_at_omega_c():
    dis = discretize_dof(P_TAU.replace(kp=0.0, ki=0.0), 5000.0, "tustin")
    f_c = P_TAU.omega_c / (2 * math.pi)
    h_d = ss_response(dis, [f_c], input=1)[0]
    h_c = ss_response(dof_controller_ss(P_TAU.replace(kp=0.0, ki=0.0)), [f_c], input=1)[0]
    assert abs(h_d / h_c - 1) < 1e-12


def test_step_matches_hand_computation_without_delay():
    cfg = ControllerConfig(tau=DofControllerParams(kp=1000.0), phi=DofControllerParams(kp=2.0), delay_samples=0)
    st = Stabilizer(cfg)
    i_l, i_r = st.step(1e-3, -1e-3)  # tau = 0, phi = 2e-3/0.06 rad
    phi = 2e-3 / 0.06
    u_phi = -2.0 * phi
    assert i_l == pytest.approx(u_phi / (2 * 0.03) / 10.0, rel=1e-14)
    assert i_r == pytest.approx(-u_phi / (2 * 0.03) / 10.0, rel=1e-14)


def test_delay_shifts_output_by_whole_samples():
    base = ControllerConfig(tau=P_TAU, phi=P_PHI, delay_samples=0)
    rng = np.random.default_rng(2)
    x = rng.normal(size=(40, 2)) * 1e-6
    outs = {}
    for n in (0, 3):
        st = Stabilizer(base.replace(delay_samples=n))
        outs[n] = np.array([st.step(a, b) for a, b in x])
    np.testing.assert_array_equal(outs[3][:3], 0.0)
    np.testing.assert_array_equal(outs[3][3:], outs[0][:-3])


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_finite = st.floats(min_value=-1e-2, max_value=1e-2, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(_finite, _finite, st.floats(min_value=0.01, max_value=0.5), st.floats(min_value=0.005, max_value=0.2))
def test_transform_and_allocation_round_trips(a, b, d, r):
    tau, phi = sensors_to_dof(a, b, d)
    x_l, x_r = dof_to_sensors(tau, phi, d)
    assert x_l == pytest.approx(a, abs=1e-15) and x_r == pytest.approx(b, abs=1e-15)
    f_l, f_r = forces_from_dof(a * 1e3, b, r)
    u_tau, u_phi = dof_from_forces(f_l, f_r, r)
    assert u_tau == pytest.approx(a * 1e3, abs=1e-9) and u_phi == pytest.approx(b, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(min_value=0, max_value=1e7), st.floats(min_value=0, max_value=1e8),
       st.floats(min_value=0, max_value=1e11), st.floats(min_value=1.0, max_value=1e4),
       st.floats(min_value=1e-3, max_value=2.0), st.integers(min_value=0, max_value=5))
def test_config_json_round_trip_property(kp, ki, g, wc, zc, nd):
    p = DofControllerParams(kp=kp, ki=ki, g=g, omega_c=wc, zeta_c=zc)
    c = ControllerConfig(tau=p, phi=p, delay_samples=nd)
    assert ControllerConfig.from_json(c.to_json()) == c
