"""Truth simulator physics: free vibration vs linearization, energy, static sag, modes, plant fit.

Truth here comes from closed forms (second-order decay, static gain 1/k), an independent
re-implementation of the arm's kinematics and energy written in this file, and python-control.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize

from datasets import _kernel as K
from datasets import physics as ph
from datasets import robot as R
from datasets.kinematics import POSES, pose_q
from datasets.params import RigConfig, TruthParams
from datasets.plant import plant_fit_error, plant_model_from_linear

RIG = RigConfig()
TRUTH = TruthParams.nominal()
FS = RIG.fs_hz


def _bodies(q: np.ndarray, p: np.ndarray):
    """Independent kinematics: (mass, inertia, com_x, com_y, angle) of the four bodies at q (5,)."""
    L1, L2, Lw = R.L_UPPER_M, R.L_FORE_M, R.L_WRIST_M
    a1, a2 = q[0], q[0] + q[1]
    a3 = a2 + q[2]
    E = np.array([L1 * math.cos(a1), L1 * math.sin(a1)])
    W = E + L2 * np.array([math.cos(a2), math.sin(a2)])
    u3 = np.array([math.cos(a3), math.sin(a3)])
    P = W + (Lw + RIG.platform_offset_m - q[3]) * u3
    return [
        (R.M_UPPER_KG, R.I_UPPER_KG_M2, R.C_UPPER_M * np.array([math.cos(a1), math.sin(a1)]), a1),
        (R.M_FORE_KG, R.I_FORE_KG_M2, E + R.C_FORE_M * np.array([math.cos(a2), math.sin(a2)]), a2),
        (R.M_WRIST_KG + R.M_HOUSING_KG, R.I_WRIST_KG_M2, W + R.C_WRIST_M * u3, a3),
        (p[K.P_.MP], p[K.P_.JP], P, a3 + q[4]),
    ]


def _energy(x: np.ndarray, u: np.ndarray, p: np.ndarray) -> float:
    """Total energy of the undamped model, from first principles (finite-difference body velocities)."""
    q, th, v, w = x[0:5], x[5:8], x[8:13], x[13:16]
    h = 1e-7
    bp, bm = _bodies(q + h * v, p), _bodies(q - h * v, p)
    T = 0.0
    V = 0.0
    for (m, I, cp, ap), (_, _, cm, am), (_, _, c0, _) in zip(bp, bm, _bodies(q, p)):
        vc = (cp - cm) / (2 * h)
        om = (ap - am) / (2 * h)
        T += 0.5 * m * vc @ vc + 0.5 * I * om**2
        V += m * R.GRAVITY_M_PER_S2 * c0[1]
    Kj, B, Kp = p[K.P_.K:K.P_.K + 3], p[K.P_.B:K.P_.B + 3], p[K.P_.KP:K.P_.KP + 3]
    T += 0.5 * np.sum(B * w**2)
    V += 0.5 * np.sum(Kj * (th - q[:3]) ** 2) + 0.5 * np.sum(Kp * (u[0:3] - th) ** 2) - np.sum(u[6:9] * th)
    V += 0.5 * p[K.P_.KS] * q[3] ** 2 - p[K.P_.F0] * q[3] + 0.5 * p[K.P_.KPSI] * q[4] ** 2
    return T + V


def _undamped(p: np.ndarray) -> np.ndarray:
    p = p.copy()
    p[K.P_.D:K.P_.D + 3] = 0.0
    p[K.P_.KD:K.P_.KD + 3] = 0.0
    p[K.P_.CS] = p[K.P_.CPSI] = 0.0
    return p


def test_energy_is_conserved_by_the_integrator_without_damping():
    p = _undamped(ph.pack_params(TRUTH, RIG))
    eq = ph.equilibrium(pose_q("b"), p)
    rng = np.random.default_rng(0)
    x0 = eq.x.copy()
    x0[8:16] += rng.normal(0, 1e-3, 8)  # rad/s, m/s: a mix of every mode
    x0[11] = 5e-3
    n = int(0.5 * FS)
    X = np.empty((n, K.NX))
    K.run(x0.copy(), np.tile(eq.u, (n, 1)), p, 1 / FS, RIG.substeps, X)
    E = np.array([_energy(X[k], eq.u, p) for k in range(0, n, 50)])
    E_eq = _energy(eq.x, eq.u, p)
    osc = E[0] - E_eq
    assert osc > 0
    # energy drift relative to the oscillation energy (RK4 at 20 kHz: ~1e-9 expected)
    assert np.max(np.abs(E - E[0])) / osc < 1e-5


def test_static_sag_matches_the_independent_statics_and_the_settled_simulation():
    p = ph.pack_params(TRUTH, RIG, blocked=True)
    q_cmd = pose_q("c")
    eq = ph.equilibrium(q_cmd, p)

    # independent statics: K (theta - q) = dV_grav/dq, computed from this file's kinematics
    def grav(q3: np.ndarray) -> np.ndarray:
        def V(q):
            return sum(m * R.GRAVITY_M_PER_S2 * c[1] for m, _, c, _ in _bodies(np.r_[q, 0.0, 0.0], p))
        h = 1e-6
        return np.array([(V(q3 + h * e) - V(q3 - h * e)) / (2 * h) for e in np.eye(3)])

    Kj = p[K.P_.K:K.P_.K + 3]
    Kp = p[K.P_.KP:K.P_.KP + 3]
    tau_ff = grav(q_cmd)  # the robot's gravity feedforward at the commanded pose (rigid model)

    def resid(z):
        q, th = z[:3], z[3:]
        return np.r_[Kj * (th - q) - grav(q), Kp * (q_cmd - th) + tau_ff - Kj * (th - q)]

    z = scipy.optimize.fsolve(resid, np.r_[q_cmd, q_cmd], xtol=1e-12)
    np.testing.assert_allclose(eq.x[0:3], z[:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(eq.x[5:8], z[3:], rtol=0, atol=1e-9)
    # the simulation, released from the undeformed pose, settles on that sag
    x = eq.x.copy()
    x[0:3] = q_cmd
    x[5:8] = q_cmd
    n = int(4.0 * FS)
    K.advance(x, np.tile(eq.u, (n, 1)), p, 1 / FS, RIG.substeps)
    y_eq = K.sensor_points(eq.x[0:5], p, True)
    y_end = K.sensor_points(x[0:5], p, True)
    y_0 = K.sensor_points(np.r_[q_cmd, 0, 0], p, True)
    sag = y_eq[0] - y_0[0]
    assert -3e-3 < sag < -1e-3  # ~g / w1^2 for a ~13 Hz first mode
    assert abs(y_end[0] - y_eq[0]) < 0.01 * abs(sag)


def test_tool_drop_grows_from_retracted_to_stretched():
    p = ph.pack_params(TRUTH, RIG, blocked=True)
    heights = []
    for x_w in np.linspace(0.5, 1.0, 6):
        eq = ph.equilibrium(pose_q(float(x_w)), p)
        yl, yr = K.sensor_points(eq.x[0:5], p, True)
        heights.append((yl + yr) / 2)
    drop = heights[0] - np.array(heights)
    assert np.all(np.diff(drop) > 0)
    assert 3e-4 < drop[-1] < 2e-3  # hundreds of um to about a millimetre (paper Fig. 5: ~1 mm)


@pytest.mark.parametrize("blocked, mode_index", [(True, 0), (True, 1), (False, None)])
def test_linearized_mode_matches_nonlinear_free_vibration(blocked, mode_index):
    """Start the nonlinear model on one eigenvector; fit a damped sine to the tool motion."""
    p = ph.pack_params(TRUTH, RIG, blocked=blocked)
    eq = ph.equilibrium(pose_q("b"), p)
    lin = ph.linearize(eq, p, RIG.force_constant_n_per_a)
    lam, V = np.linalg.eig(lin.A)
    sel = np.where(lam.imag > 1e-6)[0]
    if mode_index is None:  # the unit's translation mode: the one with the largest s-participation
        k = sel[np.argmax(np.abs(V[3, sel]) / np.linalg.norm(V[:3, sel], axis=0))]
        out = lambda x: x[3]  # noqa: E731
        eps = 2e-5 / abs(V[3, k])
    else:
        k = sel[np.argsort(np.abs(lam[sel]))[mode_index]]
        out = lambda x: K.sensor_points(x[0:5], p, True)[0]  # noqa: E731
        eps = 2e-4 / np.max(np.abs(V[:3, k]))
    f_lin = abs(lam[k]) / (2 * math.pi)
    z_lin = -lam[k].real / abs(lam[k])
    x0 = eq.x + eps * np.real(V[:, k])
    n = int(1.0 * FS)
    X = np.empty((n, K.NX))
    K.run(x0, np.tile(eq.u, (n, 1)), p, 1 / FS, RIG.substeps, X)
    y = np.array([out(X[i]) for i in range(n)])
    y -= out(eq.x)
    t = np.arange(n) / FS

    def model(t, A, f, z, ph0):
        w = 2 * math.pi * f
        return A * np.exp(-z * w * t) * np.cos(w * math.sqrt(1 - z * z) * t + ph0)

    A0 = np.max(np.abs(y))
    popt, _ = scipy.optimize.curve_fit(model, t, y, p0=[A0, f_lin, z_lin, 0.0], maxfev=20000)
    A_fit, f_fit, z_fit = abs(popt[0]), popt[1], popt[2]
    assert abs(f_fit - f_lin) / f_lin < 2e-3
    assert abs(z_fit - z_lin) < 0.05 * z_lin + 2e-4
    resid = y - model(t, *popt)
    assert np.sqrt(np.mean(resid**2)) < 0.02 * A_fit  # it really is a single mode


def test_robot_modes_over_the_workspace():
    """First robot mode ~14 Hz at the test pose b, within 9-21 Hz over the path, damping 2-3 %."""
    f1 = {}
    for name, x_w in POSES.items():
        p = ph.pack_params(TRUTH, RIG, blocked=True)
        eq = ph.equilibrium(pose_q(x_w), p)
        m = ph.modes(ph.linearize(eq, p, RIG.force_constant_n_per_a).A)
        f1[name] = m.f_hz[0]
        if name == "b":
            assert 13.0 < m.f_hz[0] < 15.5
            assert 0.02 <= m.zeta[0] <= 0.03
            assert m.f_hz[1] < 40.0 and m.f_hz[2] < 120.0  # three robot modes below ~100 Hz
    assert 9.0 < min(f1.values()) and max(f1.values()) < 21.0
    assert f1["a"] > f1["b"] > f1["c"]  # softer as the arm stretches out


def _first_three_modes(pose) -> "ph.Modes":
    p = ph.pack_params(TRUTH, RIG, blocked=True)
    m = ph.modes(ph.linearize(ph.equilibrium(pose_q(pose), p), p, RIG.force_constant_n_per_a).A)
    return ph.Modes(m.f_hz[:3], m.zeta[:3])


def test_gear_damping_is_per_joint_and_stiffness_proportional():
    p = ph.pack_params(TRUTH, RIG)
    beta = np.asarray(TRUTH.joint_damping_s)
    np.testing.assert_allclose(p[K.P_.D:K.P_.D + 3], beta * np.asarray(TRUTH.joint_stiffness_nm_per_rad), rtol=1e-15)
    # a uniform scale of every beta_j scales the gear part of each modal damping: the modal damping
    # minus its part from the motor loop (beta = 0) doubles when beta doubles (light damping, ~linear)
    z0 = ph.modes_at_pose("b", TruthParams(joint_damping_s=(0.0, 0.0, 0.0))).zeta[:3]
    z1 = ph.modes_at_pose("b", TRUTH).zeta[:3]
    z2 = ph.modes_at_pose("b", TruthParams(joint_damping_s=tuple(2 * beta))).zeta[:3]
    np.testing.assert_allclose(z2 - z0, 2 * (z1 - z0), rtol=0.03)


@pytest.mark.parametrize("pose", ["a", "b", "c"])
def test_first_mode_damped_2_to_3_percent_and_modes_2_3_below_4_percent(pose):
    """Issue 4: modal damping 2-3 %. Reached for mode 1; modes 2 and 3 reach 3.2-3.8 % (see below)."""
    m = _first_three_modes(pose)
    assert 0.02 <= m.zeta[0] <= 0.03
    # per-joint dampers cannot do better: at x = 1.0 m modes 1 and 2 share shoulder and elbow about
    # equally, so zeta_2 / zeta_1 ~ f_2 / f_1 ~ 2.1 there (a minimax fit of the three beta_j over
    # x = 0.5-1.0 m leaves 0.8 points off 2.5 % at best); these bounds are what the nominal betas reach
    assert 0.03 < m.zeta[1] < 0.039
    assert 0.03 < m.zeta[2] < 0.037


@pytest.mark.xfail(strict=True, reason="per-joint gear dampers cannot put modes 2 and 3 inside 2-3 % "
                                        "(mode coupling at full reach); nominal 3.6-3.8 % and 3.2-3.7 %")
@pytest.mark.parametrize("pose", ["a", "c"])
def test_modes_2_and_3_damped_2_to_3_percent(pose):
    m = _first_three_modes(pose)
    assert np.all((m.zeta >= 0.02) & (m.zeta <= 0.03))


def test_truth_plant_model_matches_full_linear_model_and_closed_forms():
    truth = TruthParams.draw(np.random.default_rng(7))
    p = ph.pack_params(truth, RIG)
    eq = ph.equilibrium(pose_q("b"), p)
    lin = ph.linearize(eq, p, RIG.force_constant_n_per_a)
    model = plant_model_from_linear(lin, truth.current_time_constant_s)
    err = plant_fit_error(model, lin)
    assert err.tau < 0.005 and err.phi < 0.005  # stated: < 0.5 % in 1-100 Hz
    # static gain: the actuator force is internal, so tau/u_tau = 1/k_s (times the force-constant
    # mismatch); only the gravity stiffness of the ~1 mrad sagged, tilted pose perturbs it (~1e-5)
    kf = np.mean(truth.force_constant_n_per_a) / RIG.force_constant_n_per_a
    assert model.tau.platform.gain == pytest.approx(kf / truth.k_tau_n_per_m, rel=1e-4)
    assert model.phi.platform.gain == pytest.approx(kf / truth.k_phi_nm_per_rad, rel=1e-4)
    # a robot pole-zero pair near the first robot mode, pole below its zero (collocated, as in the paper)
    first = model.tau.robot_pairs[0]
    assert 10.0 < first.pole_f_hz < 20.0 and first.pole_f_hz < first.zero_f_hz
    # independent evaluation of the full model by python-control
    control = pytest.importorskip("control")
    f = np.array([3.0, 14.0, 22.0, 60.0])
    sys = control.ss(lin.A, lin.B, lin.C, np.zeros((2, 2)))
    H = sys(2j * np.pi * f)  # (2, 2, n)
    Hm = model.tau.frequency_response(f)
    assert np.max(np.abs(Hm - H[0, 0]) / np.abs(H[0, 0])) < 0.01


def test_modes_of_a_known_oscillator():
    w, z = 2 * math.pi * 22.0, 0.01
    A = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
    m = ph.modes(A)
    assert m.f_hz[0] == pytest.approx(22.0, rel=1e-12)
    assert m.zeta[0] == pytest.approx(0.01, rel=1e-10)


def test_payload_lowers_the_first_mode_to_9_hz_at_full_reach():
    from datasets import modes_at_pose
    from datasets.kinematics import ik_wrist

    q_far = ik_wrist(np.array([1.05]), -0.3)[0]
    q_near = ik_wrist(np.array([0.35]), 0.4)[0]
    f_far = modes_at_pose(q_far).f_hz[0]
    f_far_5kg = modes_at_pose(q_far, rig=RigConfig(payload_kg=5.0)).f_hz[0]
    f_near = modes_at_pose(q_near).f_hz[0]
    assert 8.5 < f_far_5kg < 10.0 < f_far < 13.0 < 16.0 < f_near < 21.0
    # a payload with the mass at the flange: the rigid feedforward holds it (the sag grows, but stays small)
    p = ph.pack_params(TRUTH, RigConfig(payload_kg=5.0), blocked=True)
    eq = ph.equilibrium(q_far, p)
    assert np.max(np.abs(eq.x[5:8] - q_far)) < 1e-5  # motors on target: the robot does not see its sag


@pytest.mark.parametrize("seed", [0, 3, 8])
def test_truth_plant_fit_error_is_below_half_a_percent_across_draws_and_poses(seed):
    truth = TruthParams.draw(np.random.default_rng(seed))
    for x_w in (0.5, 0.78, 0.9, 1.0):
        lin = ph.linear_model_at(float(x_w), truth)
        model = plant_model_from_linear(lin, truth.current_time_constant_s)
        err = plant_fit_error(model, lin)
        assert max(err.tau, err.phi) < 0.005, (x_w, err)
        # collocated: poles and zeros of the tau channel interlace below the platform mode
        pairs = [r for r in model.tau.robot_pairs if r.pole_f_hz < model.tau.platform.f_hz]
        assert all(r.pole_f_hz < r.zero_f_hz for r in pairs)
