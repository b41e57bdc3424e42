"""The Stabilizer's nonlinear parts against closed forms, and the compiled matrix loop against the step function."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import ControllerConfig, DofControllerParams, Stabilizer, initial_state, stabilizer_step

TAU = DofControllerParams(kp=1.127e5, ki=3.54e6, g=4.73e10, omega_c=754.0, zeta_c=0.5)
PHI = DofControllerParams(kp=112.7, ki=3540.0, g=4.73e7, omega_c=754.0, zeta_c=0.5)


def _p_only(kp=1000.0, **kw):
    return ControllerConfig(tau=DofControllerParams(kp=kp), phi=DofControllerParams(kp=1.0), delay_samples=0, **kw)


def test_step_is_pure():
    st = Stabilizer(ControllerConfig(tau=TAU, phi=PHI))
    s0 = st.state
    s1, out1 = stabilizer_step(st.matrices, s0, 1e-5, -2e-5)
    s1b, out1b = stabilizer_step(st.matrices, s0, 1e-5, -2e-5)
    assert s0 == initial_state(st.matrices) and s1 == s1b and out1 == out1b


def test_saturation_per_actuator_at_peak_force():
    st = Stabilizer(_p_only(kp=1e6))
    st.step(-1e-3, -1e-3)  # tau = -1 mm: 1000 N commanded, 500 N per actuator
    assert st.last.force_cmd_n == pytest.approx((500.0, 500.0))
    assert st.last.force_n == (35.0, 35.0) and st.last.saturated == (True, True)
    assert st.last.i_des == pytest.approx((3.5, 3.5))


def test_anti_windup_freezes_integrator_and_avoids_overshoot():
    ki = 1e5
    cfg = ControllerConfig(tau=DofControllerParams(kp=1e5, ki=ki), phi=DofControllerParams(kp=1.0), delay_samples=0)
    big = cfg.replace(f_peak_n=1e9, f_rms_n=1e9)
    e = 1e-3  # tau = -1 mm -> kp e = 100 N > 2 x 35 N
    n = 200
    st, free = Stabilizer(cfg), Stabilizer(big)
    for _ in range(n):
        st.step(-e, -e)
        free.step(-e, -e)
    # unsaturated: exact ZOH integrator x_i = ki T e n; saturated: frozen at zero
    assert free.state.x[0][0] == pytest.approx(ki * e * n / 5000.0, rel=1e-12)
    assert st.state.x[0][0] == 0.0
    assert st.state.n_saturated == n
    # error removed: the clamped controller is back inside the limits at once (no wound-up integrator)
    i_l, _ = st.step(0.0, 0.0)
    assert i_l == 0.0


def test_thermal_monitor_matches_first_order_closed_form():
    tau_th = 0.01
    cfg = _p_only(kp=1e5, thermal_time_constant_s=tau_th)
    F = 30.0  # per actuator, below the 35 N peak, above the 20 N continuous force
    x = -2 * F / 1e5  # tau = x -> u_tau = 2F
    st = Stabilizer(cfg)
    a = math.exp(-cfg.dt / tau_th)
    k_star = math.ceil(math.log(1 - 20.0**2 / F**2) / math.log(a))  # first k with F^2 (1 - a^k) > 20^2
    flags = []
    for k in range(1, 200):
        st.step(x, x)
        assert st.state.p[0] == pytest.approx(F**2 * (1 - a**k), rel=1e-10)
        flags.append(st.last.overload[0])
    assert flags.index(True) + 1 == k_star
    assert st.last.force_n[0] == pytest.approx(F)  # "flag" only: force unchanged


def test_thermal_limit_caps_force_at_continuous_rating():
    st = Stabilizer(_p_only(kp=1e5, thermal_time_constant_s=0.01, thermal_action="limit"))
    x = -2 * 30.0 / 1e5
    forces = [st.step(x, x) and st.last.force_n[0] for _ in range(400)]
    assert max(forces) == pytest.approx(30.0)
    assert forces[-1] == pytest.approx(20.0)  # limited once the monitor reads overload
    assert st.state.p[0] < 30.0**2


def test_ramp_transfer_enables_and_disables_linearly():
    cfg = _p_only(kp=1000.0, ramp_time_s=0.002, transfer="ramp")  # 10 samples
    st = Stabilizer(cfg, enabled=False)
    x = 1e-4
    i0 = -1000.0 * x / 2 / 10.0  # steady current per actuator when fully on
    assert st.step(x, x) == (0.0, 0.0)
    st.enable()
    on = [st.step(x, x)[0] for _ in range(15)]
    np.testing.assert_allclose(on, [min(1.0, (k + 1) / 10) * i0 for k in range(15)], rtol=1e-12)
    st.disable()
    off = [st.step(x, x)[0] for _ in range(15)]
    np.testing.assert_allclose(off, [max(0.0, 1 - (k + 1) / 10) * i0 for k in range(15)], rtol=1e-12, atol=1e-15)
    assert max(np.abs(np.diff([0.0] + on + off))) <= abs(i0) / 10 * (1 + 1e-12)


def test_integrator_transfer_starts_at_the_current_output_and_ramps_the_hold_down():
    kp, ki = 1000.0, 2e5
    cfg = ControllerConfig(tau=DofControllerParams(kp=kp, ki=ki), phi=DofControllerParams(kp=1.0),
                           delay_samples=0, ramp_time_s=0.002)  # transfer="integrator" is the default
    assert cfg.transfer == "integrator"
    st = Stabilizer(cfg, enabled=False)
    x = -1e-4  # tau = -0.1 mm, e = +0.1 mm
    e, T = 1e-4, cfg.dt
    assert st.step(x, x) == (0.0, 0.0)
    st.enable()
    on = np.array([st.step(x, x)[0] for _ in range(20)])
    # full controller at once, integrator set to -kp e: the output grows from 0 as ki T e k (per actuator / 2 / k_f)
    np.testing.assert_allclose(on, [ki * T * e * k / 2 / 10.0 for k in range(20)], rtol=1e-9, atol=1e-15)
    last = on[-1]  # the last output before disable is held and ramped down
    st.disable()
    off = np.array([st.step(x * (1 + k), x * (1 + k))[0] for k in range(15)])  # input changes: ignored
    np.testing.assert_allclose(off, [max(0.0, 1 - (k + 1) / 10) * last for k in range(15)], rtol=1e-9, atol=1e-15)
    assert st.state.x[0][0] == 0.0


def test_disabled_clears_integrator():
    cfg = ControllerConfig(tau=TAU, phi=PHI, ramp_time_s=0.0)
    st = Stabilizer(cfg)
    for _ in range(10):
        st.step(1e-6, 1e-6)
    assert st.state.x[0][0] != 0.0
    st.disable()
    st.step(1e-6, 1e-6)
    assert st.state.x[0][0] == 0.0 and st.state.x[1][0] == 0.0


def test_combined_matrices_equal_linear_step():
    """The 6-state linear model [x_l, x_r, tau_d, phi_d] -> [F_l, F_r] reproduces the unsaturated step."""
    cfg = ControllerConfig(tau=TAU, phi=PHI, delay_samples=0, f_peak_n=1e9, f_rms_n=1e9)
    st = Stabilizer(cfg)
    ss = st.matrices.combined()
    rng = np.random.default_rng(3)
    w = rng.normal(size=(200, 4)) * np.array([1e-5, 1e-5, 1e-6, 1e-5])
    xs = np.zeros(6)
    for k in range(200):
        f_ref = ss.C @ xs + ss.D @ w[k]
        xs = ss.A @ xs + ss.B @ w[k]
        st.step(*w[k])
        np.testing.assert_allclose(st.last.force_n, f_ref, rtol=1e-10, atol=1e-12)


def test_wrapper_run_continues_from_step_state():
    cfg = ControllerConfig(tau=TAU, phi=PHI)
    a, b = Stabilizer(cfg), Stabilizer(cfg)
    rng = np.random.default_rng(5)
    x = rng.normal(size=(300, 2)) * 1e-5
    ref = np.array([a.step(*row) for row in x])
    for row in x[:100]:
        b.step(*row)
    out = b.run(x[100:, 0], x[100:, 1])
    np.testing.assert_allclose(out, ref[100:], rtol=0, atol=1e-12 * np.abs(ref).max())
