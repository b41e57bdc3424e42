"""Replay kernel vs a plain reference loop, and closed-form checks of the replay plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from replay.errors import ReplayInputError
from replay.loop import DiscreteController, run_closed_loop, simulate_linear
from replay.plant import loop_plant, transmissibility_discrete, zoh
from replay.sensor import SensorModel
from sysid.model import PlantModel

FS = 5000.0


def placeholder_controller(model: PlantModel, fs_hz: float = FS, f_cl_hz: float = 120.0, aw: float = 0.0):
    """PI + PPF per DOF (paper's tuning recipe), ZOH-discretized; tests only (no controller package yet).

    u = kp e + ki int(e) + g/(s^2 + 2 zeta_c w_c s + w_c^2) y_m, e = r - y_m.
    """
    blocks = []
    for dof in (model.tau, model.phi):
        m = dof.mass
        k = 1.0 / dof.platform.gain
        wc = 2 * math.pi * f_cl_hz
        kp = m * wc**2 - k
        ki = kp * 2 * math.pi * 5.0
        g = 0.5 * (k + kp) * wc**2
        # states [xi, z1, z2]; z1'' + 2 zc wc z1' + wc^2 z1 = wc^2 (g/wc^2) y ; scaled section
        A = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, wc], [0.0, -wc, -2 * 0.5 * wc]])
        B = np.array([[1.0, -1.0], [0.0, 0.0], [0.0, wc * g / wc**2]])  # inputs [r, y]
        C = np.array([[ki, 1.0, 0.0]])
        D = np.array([[kp, -kp]])
        Ad, Bd = zoh(A, B, 1.0 / fs_hz)
        blocks.append((Ad, Bd, C, D))
    (A1, B1, C1, D1), (A2, B2, C2, D2) = blocks
    A = np.zeros((6, 6)); A[:3, :3] = A1; A[3:, 3:] = A2
    B = np.zeros((6, 4)); B[:3, [0, 2]] = B1; B[3:, [1, 3]] = B2
    C = np.zeros((2, 6)); C[0, :3] = C1; C[1, 3:] = C2
    D = np.zeros((2, 4)); D[0, [0, 2]] = D1; D[1, [1, 3]] = D2
    Baw = np.zeros((6, 2)); Baw[0, :] = aw; Baw[3, 0] = aw; Baw[3, 1] = -aw
    return DiscreteController(A, B, C, D, Baw, fs_hz, delay_samples=1)


def reference_loop(plant, c, w, noise, setpoint, quant, n_s):
    """The kernel's equations written plainly with numpy (one step at a time)."""
    n = w.shape[0]
    xp = np.zeros(plant.A.shape[0]); xk = np.zeros(c.A.shape[0])
    s_hist, f_hist = [], []
    y_true = np.zeros((n, 2)); y_meas = np.zeros((n, 2)); force = np.zeros((n, 2)); sat = np.zeros(n, bool)
    Phi = np.array([[0.5, 0.5], [1 / c.d_m, -1 / c.d_m]])
    Phi_inv = np.linalg.inv(Phi)
    Alloc = np.array([[0.5, 1 / (2 * c.actuator_arm_m)], [0.5, -1 / (2 * c.actuator_arm_m)]])
    for k in range(n):
        y = plant.C @ xp + w[k]
        y_true[k] = y
        s = Phi_inv @ y + noise[k]
        if quant > 0:
            s = quant * np.floor(s / quant + 0.5)
        s_hist.append(s)
        s_d = s_hist[k - n_s] if k >= n_s else np.zeros(2)
        v = np.r_[setpoint[k], Phi @ s_d]
        y_meas[k] = v[2:]
        F = Alloc @ (c.C @ xk + c.D @ v)
        Fs = np.clip(F, -c.f_max_n, c.f_max_n)
        sat[k] = np.any(Fs != F)
        xk = c.A @ xk + c.B @ v + c.B_aw @ (Fs - F)
        f_hist.append(Fs)
        Fa = f_hist[k - c.delay_samples] if k >= c.delay_samples else np.zeros(2)
        force[k] = Fa
        xp = plant.A @ xp + plant.B @ np.array([Fa[0] + Fa[1], c.actuator_arm_m * (Fa[0] - Fa[1])])
    return y_true, y_meas, force, sat


def _disturbance(n, rng):
    t = np.arange(n) / FS
    w = np.c_[200e-6 * np.sin(2 * math.pi * 3.0 * t) + 30e-6 * np.sin(2 * math.pi * 14 * t),
              1e-3 * np.sin(2 * math.pi * 5.0 * t)]
    return w + 1e-6 * rng.standard_normal((n, 2))


@pytest.mark.parametrize("quant,n_s,aw", [(0.0, 0, 0.0), (0.5e-6, 1, 2e-8), (1e-6, 2, 0.0)])
def test_kernel_matches_reference_with_saturation(quant, n_s, aw):
    rng = np.random.default_rng(1)
    model = PlantModel.nominal()
    plant = loop_plant(model, FS)
    c = placeholder_controller(model, aw=aw)
    c = DiscreteController(c.A, c.B, c.C, c.D, c.B_aw, FS, delay_samples=1, f_max_n=2.0)
    n = 3000
    w = _disturbance(n, rng) * 5.0  # large enough to saturate at 2 N
    noise = 5e-6 * rng.standard_normal((n, 2))
    sp = np.zeros((n, 2))
    sensor = SensorModel(quantization_m=quant, delay_samples=n_s)
    got = run_closed_loop(plant, c, w, sensor, noise=noise, setpoint=sp)
    ref = reference_loop(plant, c, w, noise, sp, quant, n_s)
    assert ref[3].mean() > 0.05, "the case must actually saturate"
    np.testing.assert_array_equal(got.saturated, ref[3])
    for a, b in zip((got.y_true, got.y_meas, got.force), ref[:3]):
        scale = np.max(np.abs(b), axis=0)
        assert np.max(np.abs(a - b) / scale) < 1e-9


def test_nominal_loop_is_stable_and_attenuates():
    model = PlantModel.nominal()
    plant = loop_plant(model, FS)
    c = placeholder_controller(model)
    n = 25000
    t = np.arange(n) / FS
    w = np.c_[100e-6 * np.sin(2 * math.pi * 2.0 * t), np.zeros(n)]
    out = run_closed_loop(plant, c, w, SensorModel(noise_std_m=0.0))
    # closed form: at 2 Hz the sensitivity |S| = |1/(1+L)|, L = (C_pi + C_ppf-free) ... checked via attenuation ratio
    tail = slice(n // 2, n)
    ratio = np.max(np.abs(out.y_true[tail, 0])) / 100e-6
    assert ratio < 0.05


def test_transmissibility_static_gain_and_resonance():
    model = PlantModel.nominal()
    ss = transmissibility_discrete(model.tau, FS)
    sys = scipy.signal.StateSpace(ss.A, ss.B, ss.C, ss.D, dt=1 / FS)
    f = np.array([0.0, model.tau.platform.f_hz])
    _, h = scipy.signal.dfreqresp(sys, w=2 * math.pi * f / FS)
    zeta = model.tau.platform.zeta
    # T(0) = 1; |T(j w_p)| = |(2 zeta j + 1)/(2 zeta j)| = sqrt(1 + 4 zeta^2)/(2 zeta)
    assert abs(h.ravel()[0] - 1.0) < 1e-6
    assert abs(abs(h.ravel()[1]) / (math.sqrt(1 + 4 * zeta**2) / (2 * zeta)) - 1) < 2e-3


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
    c = placeholder_controller(model)
    with pytest.raises(ReplayInputError, match=r"shape \(n_samples, 2\)"):
        run_closed_loop(plant, c, np.zeros(10), SensorModel())
    with pytest.raises(ReplayInputError, match="NaN"):
        run_closed_loop(plant, c, np.full((10, 2), np.nan), SensorModel())
    with pytest.raises(ValueError, match="B must have shape"):
        DiscreteController(c.A, c.B[:, :2], c.C, c.D, c.B_aw, FS)
