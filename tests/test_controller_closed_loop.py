"""The Stabilizer in a closed loop with the sampled plant equals the analysis' closed loop (python-control)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controller import ControllerConfig, DofControllerParams, Stabilizer, discretize_dof
from controller.response import discrete_plant
from sysid.model import PlantModel


@pytest.fixture(scope="module")
def design():
    # tune(PlantModel.nominal()) rounded (the tuner is tested in test_controller_tuning)
    plant = PlantModel.nominal()
    tau = DofControllerParams(kp=112703.8, ki=3540694.0, g=4.699e10, omega_c=753.98224, zeta_c=0.5)
    phi = DofControllerParams(kp=112.7038, ki=3540.694, g=4.699e7, omega_c=753.98224, zeta_c=0.5)
    return plant, ControllerConfig(tau=tau, phi=phi)


def _simulate(plant, cfg, tau_d, enable_at=0):
    """Stabilizer + ZOH plant (tau and phi), x_l = x_r = tau; returns tau[k] and currents."""
    pt, pp = discrete_plant(plant.tau, cfg.fs_hz), discrete_plant(plant.phi, cfg.fs_hz)
    xt, xp = np.zeros(pt.A.shape[0]), np.zeros(pp.A.shape[0])
    st = Stabilizer(cfg, enabled=enable_at == 0)
    d, r = cfg.d_m, cfg.actuator_arm_m
    N = tau_d.size
    tau = np.zeros(N)
    cur = np.zeros((N, 2))
    for k in range(N):
        if k == enable_at and not st.enabled:
            st.enable()
        y_t, y_p = float((pt.C @ xt)[0]), float((pp.C @ xp)[0])
        tau[k] = y_t
        i_l, i_r = st.step(y_t + y_p * d / 2, y_t - y_p * d / 2, tau_d[k], 0.0)
        cur[k] = i_l, i_r
        f_l, f_r = i_l * cfg.force_constant_n_per_a[0], i_r * cfg.force_constant_n_per_a[1]
        xt = pt.A @ xt + pt.B[:, 0] * (f_l + f_r)
        xp = pp.A @ xp + pp.B[:, 0] * (r * (f_l - f_r))
    return tau, cur


def test_stabilizer_loop_equals_linear_closed_loop(design):
    plant, cfg = design
    N = 1500
    tau_d = np.full(N, 2e-6)  # 2 um setpoint step: far from saturation
    tau, _ = _simulate(plant, cfg, tau_d)
    # the same loop from python-control: G = H_r z^-n P / (1 - H_y z^-n P)
    dt = 1 / cfg.fs_hz
    c = discretize_dof(cfg.tau, cfg.fs_hz, cfg.discretization)
    H = control.ss(c.A, c.B, c.C, c.D, dt)
    Pd = discrete_plant(plant.tau, cfg.fs_hz)
    DP = control.ss(Pd.A, Pd.B, Pd.C, Pd.D, dt) * control.tf([1], [1] + [0] * cfg.delay_samples, dt)
    G = control.feedback(DP, H[0, 1], sign=1) * H[0, 0]
    ref = control.forced_response(G, T=np.arange(N) * dt, U=tau_d).outputs
    np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-9 * 2e-6)
    assert abs(G(np.exp(2j * np.pi * 1e-4 * dt)) - 1.0) < 1e-4  # the I part removes the static offset
    assert tau[-1] == pytest.approx(2e-6, rel=1e-2)  # and the loop is getting there after 0.3 s


@pytest.mark.parametrize("transfer", ["integrator", "ramp"])
def test_bumpless_enable_in_closed_loop(design, transfer):
    """Enabled at 20 ms with a 2 um setpoint: no current jump (a hard switch jumps by kp e), then it settles."""
    plant, cfg = design
    N = 3000
    tau, cur = _simulate(plant, cfg.replace(transfer=transfer), np.full(N, 2e-6), enable_at=100)
    _, cur_hard = _simulate(plant, cfg.replace(transfer="ramp", ramp_time_s=0.0), np.full(N, 2e-6), enable_at=100)
    assert np.all(cur[:101] == 0.0)
    jump_hard = np.max(np.abs(np.diff(cur_hard[:, 0])))
    jump = np.max(np.abs(np.diff(cur[:, 0])))
    assert jump_hard == pytest.approx(cfg.tau.kp * 2e-6 / 2 / 10.0, rel=0.05)
    assert jump < 0.05 * jump_hard
    assert tau[-1] == pytest.approx(2e-6, rel=1e-2)
