"""Replay kernel vs a plain reference loop, and closed-form checks of the replay plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from replay.errors import ReplayInputError
from controller.config import ControllerConfig, DofControllerParams
from controller.matrices import stabilizer_matrices
from controller.stabilizer import Stabilizer
from controller.transform import sensor_matrix
from replay.loop import run_closed_loop, simulate_linear
from replay.plant import loop_plant, transmissibility_discrete
from replay.sensor import SensorModel
from sysid.model import PlantModel

FS = 5000.0


def paper_config(model: PlantModel, f_cl_hz: float = 120.0, **kw) -> ControllerConfig:
    """PI + PPF per DOF by the paper's recipe (closed-loop resonance near 120 Hz, PPF at that
    frequency with zeta_c 0.5, gain at half the PPF stability window, 5 Hz integral corner)."""
    dofs = []
    for dof in (model.tau, model.phi):
        k = 1.0 / dof.platform.gain
        wc = 2 * math.pi * f_cl_hz
        kp = dof.mass * wc**2 - k
        dofs.append(DofControllerParams(kp=kp, ki=kp * 2 * math.pi * 5.0, g=0.5 * (k + kp) * wc**2,
                                        omega_c=wc, zeta_c=0.5))
    return ControllerConfig(tau=dofs[0], phi=dofs[1], **kw)


def reference_loop(plant, config, w, noise, setpoint, quant, n_s):
    """The real Stabilizer stepped in Python inside a plain numpy plant and sensor loop."""
    st = Stabilizer(config)
    n = w.shape[0]
    xp = np.zeros(plant.A.shape[0])
    s_hist = []
    y_true = np.zeros((n, 2)); y_meas = np.zeros((n, 2)); force = np.zeros((n, 2)); sat = np.zeros(n, bool)
    Phi = sensor_matrix(config.d_m)
    Phi_inv = np.linalg.inv(Phi)
    r_a = config.actuator_arm_m
    for k in range(n):
        y = plant.C @ xp + w[k]
        y_true[k] = y
        s = Phi_inv @ y + noise[k]
        if quant > 0:
            s = quant * np.floor(s / quant + 0.5)
        s_hist.append(s)
        s_d = s_hist[k - n_s] if k >= n_s else np.zeros(2)
        y_meas[k] = Phi @ s_d
        st.step(s_d[0], s_d[1], setpoint[k, 0], setpoint[k, 1])
        Fa = np.array(st.last.force_n)
        sat[k] = any(st.last.saturated)
        force[k] = Fa
        xp = plant.A @ xp + plant.B @ np.array([Fa[0] + Fa[1], r_a * (Fa[0] - Fa[1])])
    return y_true, y_meas, force, sat


def _disturbance(n, rng):
    t = np.arange(n) / FS
    w = np.c_[200e-6 * np.sin(2 * math.pi * 3.0 * t) + 30e-6 * np.sin(2 * math.pi * 14 * t),
              1e-3 * np.sin(2 * math.pi * 5.0 * t)]
    return w + 1e-6 * rng.standard_normal((n, 2))


@pytest.mark.parametrize("quant,n_s,thermal", [(0.0, 0, "flag"), (0.5e-6, 1, "limit"), (1e-6, 2, "flag")])
def test_kernel_matches_stabilizer_reference_with_saturation(quant, n_s, thermal):
    rng = np.random.default_rng(1)
    model = PlantModel.nominal()
    plant = loop_plant(model, FS)
    # low limits so that this short run saturates and trips the thermal monitor
    config = paper_config(model, f_peak_n=2.0, f_rms_n=1.0, thermal_time_constant_s=0.05,
                          thermal_action=thermal, ramp_time_s=0.0)
    n = 3000
    w = _disturbance(n, rng) * 5.0
    noise = 5e-6 * rng.standard_normal((n, 2))
    sp = np.zeros((n, 2)); sp[:, 0] = 20e-6
    sensor = SensorModel(quantization_m=quant, delay_samples=n_s)
    got = run_closed_loop(plant, stabilizer_matrices(config), w, sensor, noise=noise, setpoint=sp)
    ref = reference_loop(plant, config, w, noise, sp, quant, n_s)
    assert ref[3].mean() > 0.05, "the case must actually saturate"
    np.testing.assert_array_equal(got.saturated, ref[3])
    for a, b in zip((got.y_true, got.y_meas, got.force), ref[:3]):
        scale = np.max(np.abs(b), axis=0)
        assert np.max(np.abs(a - b) / scale) < 1e-9


def _sine_amplitude(t, y, f_hz):
    """Least-squares amplitude of the f_hz component of y."""
    M = np.c_[np.sin(2 * math.pi * f_hz * t), np.cos(2 * math.pi * f_hz * t), np.ones_like(t)]
    c, *_ = np.linalg.lstsq(M, y, rcond=None)
    return math.hypot(c[0], c[1])


@pytest.mark.parametrize("f_hz", [2.0, 14.0, 40.0])
def test_linear_loop_matches_python_control_sensitivity(f_hz):
    """Steady-state sine response of the kernel vs |S| = |1 / (1 - P z^-1 K_y)| from python-control."""
    control = pytest.importorskip("control")
    model = PlantModel.nominal()
    plant = loop_plant(model, FS)
    m = stabilizer_matrices(paper_config(model))
    dt = 1 / FS
    P = model.tau.to_control(FS)
    K = control.ss(m.A[0], m.B[0][:, 1:2], m.C[0][None, :], m.D[0][None, 1:2], dt)
    S = control.feedback(control.ss([], [], [], [[1.0]], dt), P * control.tf([1], [1, 0], dt) * K, sign=1)
    s_expected = abs(complex(S(np.exp(2j * math.pi * f_hz * dt))))
    n = int(5 * FS)
    t = np.arange(n) / FS
    w = np.c_[100e-6 * np.sin(2 * math.pi * f_hz * t), np.zeros(n)]
    out = run_closed_loop(plant, m, w, SensorModel(noise_std_m=0.0))
    tail = t > 3.0
    amp = _sine_amplitude(t[tail], out.y_true[tail, 0], f_hz)
    assert abs(amp / 100e-6 - s_expected) / s_expected < 2e-3
    assert np.max(np.abs(out.y_true[:, 1])) == 0.0  # tau motion does not leak into phi


def _discrete_response(ss, f):
    z = np.exp(2j * math.pi * np.asarray(f) / FS)
    n = ss.A.shape[0]
    return np.array([(ss.C @ np.linalg.solve(zk * np.eye(n) - ss.A, ss.B))[0, 0] for zk in z])


def test_transmissibility_of_a_bare_platform_matches_closed_form():
    from sysid.model import DofModel, PlatformMode

    dof = DofModel(PlatformMode(f_hz=22.0, zeta=0.01, gain=1 / 3821.0))
    h = _discrete_response(transmissibility_discrete(dof, FS), [0.0, 22.0])
    # T(0) = 1; |T(j w_p)| = |(2 zeta j + 1)/(2 zeta j)| = sqrt(1 + 4 zeta^2)/(2 zeta)
    assert abs(h[0] - 1.0) < 1e-9
    assert abs(abs(h[1]) / (math.sqrt(1 + 4 * 0.01**2) / (2 * 0.01)) - 1) < 2e-3


def test_transmissibility_with_robot_pair_is_scaled_plant():
    dof = PlantModel.nominal().tau
    f = np.array([0.0, 5.0, 14.0, 22.0, 60.0])
    h = _discrete_response(transmissibility_discrete(dof, FS), f)
    p = dof.platform
    expected = (1 + 2j * p.zeta * f / p.f_hz) * dof.frequency_response(f, include_delay=False) / p.gain
    # ZOH vs continuous: equal to well under 1 % below 60 Hz at 5 kHz
    np.testing.assert_allclose(np.abs(h), np.abs(expected), rtol=1.5e-2)
    assert abs(h[0] - 1.0) < 1e-9


def test_simulate_linear_matches_dlsim():
    rng = np.random.default_rng(3)
    ss = PlantModel.nominal().tau.to_discrete(FS)
    u = rng.standard_normal((2000, 1))
    _, y_ref, _ = scipy.signal.dlsim((ss.A, ss.B, ss.C, ss.D, 1 / FS), u)
    y = simulate_linear(ss.A, ss.B, ss.C, ss.D, u)
    assert np.max(np.abs(y - y_ref)) <= 1e-9 * np.max(np.abs(y_ref))


def test_bad_shapes_raise_clear_errors():
    model = PlantModel.nominal()
    plant = loop_plant(model, FS)
    m = stabilizer_matrices(paper_config(model))
    with pytest.raises(ReplayInputError, match=r"shape \(n_samples, 2\)"):
        run_closed_loop(plant, m, np.zeros(10), SensorModel())
    with pytest.raises(ReplayInputError, match="NaN"):
        run_closed_loop(plant, m, np.full((10, 2), np.nan), SensorModel())
    with pytest.raises(ReplayInputError, match="controller rate"):
        run_closed_loop(loop_plant(model, 2500.0), m, np.zeros((10, 2)), SensorModel())


def _mixed_order_model() -> PlantModel:
    """tau: nominal with a 0.13 ms delay (fractional-delay states); phi: bare platform (order 2)."""
    from dataclasses import replace

    from sysid.model import DofModel, PlatformMode

    nom = PlantModel.nominal()
    return replace(nom, tau=replace(nom.tau, delay_s=0.13e-3),
                   phi=DofModel(PlatformMode(f_hz=22.0, zeta=0.005, gain=nom.phi.platform.gain)))


def test_kernel_matches_reference_for_other_plant_orders():
    """The compiled loop is specialised per plant order; a zero-padded mixed-order plant (one DOF
    with delay states, one bare platform) still equals the Stabilizer reference to 1e-9."""
    rng = np.random.default_rng(4)
    model = _mixed_order_model()
    plant = loop_plant(model, FS)
    orders = [s.A.shape[0] for s in plant.dofs]
    assert orders[0] > 4 and orders[1] == 2, orders
    config = paper_config(model, f_peak_n=2.0, f_rms_n=1.0, thermal_time_constant_s=0.05,
                          thermal_action="limit", ramp_time_s=0.0)
    n = 2000
    w = _disturbance(n, rng) * 5.0
    noise = 5e-6 * rng.standard_normal((n, 2))
    got = run_closed_loop(plant, stabilizer_matrices(config), w, SensorModel(), noise=noise)
    ref = reference_loop(plant, config, w, noise, np.zeros((n, 2)), 0.0, 0)
    assert ref[3].mean() > 0.05, "the case must actually saturate"
    np.testing.assert_array_equal(got.saturated, ref[3])
    for a, b in zip((got.y_true, got.y_meas, got.force), ref[:3]):
        assert np.max(np.abs(a - b) / np.max(np.abs(b), axis=0)) < 1e-9


@pytest.mark.parametrize("sensor", [
    SensorModel(noise_std_m=3e-6, quantization_m=0.5e-6, coloured_std_m=1.5e-6, coloured_corner_hz=5.0),
    SensorModel(noise_std_m=3e-6, noise_ar=(0.6, -0.2), delay_samples=1),
    SensorModel(noise_std_m=4e-6),
])
def test_noise_formed_in_the_loop_equals_the_vectorised_draw(sensor):
    """``rng=``: the kernel forms white + slow noise from the drawn normals; the same generator
    state through ``SensorModel.noise`` (numpy + scipy.signal.lfilter) gives the same run."""
    model = PlantModel.nominal()
    plant = loop_plant(model, FS)
    m = stabilizer_matrices(paper_config(model, f_peak_n=2.0, f_rms_n=2.0))
    n = 4000
    w = _disturbance(n, np.random.default_rng(5)) * 5.0
    fused = run_closed_loop(plant, m, w, sensor, rng=np.random.default_rng(6))
    noise = sensor.noise(n, np.random.default_rng(6), FS)
    given = run_closed_loop(plant, m, w, sensor, noise=noise)
    assert given.saturated.mean() > 0.05
    np.testing.assert_array_equal(fused.saturated, given.saturated)
    for a, b in zip((fused.y_true, fused.y_meas, fused.force, fused.p_thermal),
                    (given.y_true, given.y_meas, given.force, given.p_thermal)):
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))
    # and the noise it formed is the sensor model's: sensed minus true DOF = Phi (noise) without quantization
    if sensor.quantization_m == 0 and sensor.delay_samples == 0:
        Phi = sensor_matrix(paper_config(model).d_m)
        np.testing.assert_allclose(fused.y_meas - fused.y_true, noise @ Phi.T, rtol=0, atol=1e-18)


@pytest.mark.parametrize("bitgen", [np.random.PCG64, np.random.SFC64, np.random.MT19937])
def test_compiled_normal_fill_is_numpys_draw(bitgen):
    """The compiled fill gives numpy's standard normals and leaves the generator in numpy's state."""
    from replay.kernel import standard_normal_fill

    r_ours, r_np = np.random.Generator(bitgen(11)), np.random.Generator(bitgen(11))
    out = np.empty((5001, 2))
    standard_normal_fill(r_ours, out)
    np.testing.assert_array_equal(out, r_np.standard_normal((5001, 2)))
    np.testing.assert_array_equal(r_ours.standard_normal(9), r_np.standard_normal(9))
    assert r_ours.random() == r_np.random()
