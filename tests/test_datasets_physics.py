"""Truth simulator physics: free vibration vs linearization, energy, static sag, modes, plant fit.

Truth here comes from closed forms (second-order decay, static gain 1/k), an independent
re-implementation of the arm's kinematics and energy written in this file, and python-control.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

from datasets import _kernel as K
from datasets import physics as ph
from datasets import robot as R
from datasets.kinematics import PATH_X_M, POSES, WORKSPACE, pose_q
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
    p[K.P_.ALPHA] = 0.0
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


@pytest.mark.parametrize("blocked, mode_index", [(True, 0), (True, 1), (True, 2), (False, None)])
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


def test_first_robot_mode_at_the_test_poses():
    """Issue 4: first mode ~14 Hz at the test pose b, softer as the arm stretches out; three modes below ~100 Hz."""
    f = {name: ph.modes_at_pose(name).f_hz for name in POSES}
    assert 13.5 < f["b"][0] < 14.5
    assert f["a"][0] > f["b"][0] > f["c"][0]
    assert f["b"][1] < 40.0 and 80.0 < f["b"][2] < 110.0  # nominal 14.0, 26.8, 92.3 Hz


def _workspace_modes(n_reach: int = 8, n_height: int = 8) -> np.ndarray:
    """(f1, f2, f3, zeta1, zeta2, zeta3) of the blocked robot on the workspace grid, every payload end."""
    rows = []
    for payload in (WORKSPACE.payload_kg[0], float(np.mean(WORKSPACE.payload_kg)), WORKSPACE.payload_kg[1]):
        rig = RigConfig(payload_kg=payload)
        for q in WORKSPACE.grid(n_reach, n_height):
            m = ph.modes_at_pose(q, rig=rig)
            rows.append(np.r_[m.f_hz[:3], m.zeta[:3]])
    return np.array(rows)


def test_first_mode_spans_9_to_21_hz_over_the_workspace():
    """Issue 4: the first mode moves between about 9 and 21 Hz over the workspace.

    Workspace (``datasets.WORKSPACE``): wrist reach 0.35-1.05 m, height -0.3..+0.4 m, payload 0-5 kg.
    Reached 8.66-21.5 Hz (21.6 Hz on a finer grid): the minimum at 1.05 m reach with 5 kg, the maximum
    at 0.35 m reach, 0.3 m high without payload.
    """
    f1 = _workspace_modes()[:, 0]
    assert 8.5 < f1.min() < 9.5
    assert 20.5 < f1.max() < 22.5


def _robot_modes(pose, blocked: bool, truth: TruthParams = TRUTH) -> "ph.Modes":
    m = ph.modes_at_pose(pose, truth, blocked=blocked, robot_only=True)
    return ph.Modes(m.f_hz[:3], m.zeta[:3])


@pytest.mark.parametrize("blocked", [True, False])
@pytest.mark.parametrize("pose", ["a", "b", "c"])
def test_robot_modes_1_to_3_damped_2_to_3_percent_at_the_test_poses(pose, blocked):
    """Issue 4: modal damping 2-3 % (unit attached, springs blocked and free). Nominal 2.1-2.9 %."""
    m = _robot_modes(pose, blocked)
    assert np.all((m.zeta >= 0.02) & (m.zeta <= 0.03)), m
    if not blocked:  # the two unit modes are what was left out: both near 22 Hz, lightly damped
        every = ph.modes_at_pose(pose, blocked=False)
        unit = [k for k, f in enumerate(every.f_hz[:5]) if not np.any(np.isclose(f, m.f_hz, rtol=1e-12))]
        assert len(unit) == 2 and np.all(np.abs(every.f_hz[unit] - 22.0) < 0.5) and np.all(every.zeta[unit] < 0.01)


def test_robot_modes_1_to_3_damped_2_to_3_percent_along_the_path():
    """x = 0.5-1.0 m in 2 cm steps, blocked and free: 2.05-2.91 % nominal."""
    z = np.array([_robot_modes(float(x), b).zeta for x in np.linspace(*PATH_X_M, 26) for b in (True, False)])
    assert z.min() >= 0.02 and z.max() <= 0.03, (z.min(), z.max())


def test_robot_modes_1_to_3_damped_2_to_3_percent_over_the_workspace():
    """Workspace with 0, 2.5 and 5 kg payload: 2.04-2.97 % nominal (also on a 29 x 36 grid, 0-5 kg in 1 kg steps)."""
    z = _workspace_modes()[:, 3:]
    assert z.min() >= 0.02 and z.max() <= 0.03, (z.min(), z.max())


def test_joint_damping_is_rayleigh_on_the_deflection_rates():
    p = ph.pack_params(TRUTH, RIG)
    beta = np.asarray(TRUTH.joint_damping_s)
    np.testing.assert_allclose(p[K.P_.D:K.P_.D + 3], beta * np.asarray(TRUTH.joint_stiffness_nm_per_rad), rtol=1e-15)
    assert p[K.P_.ALPHA] == TRUTH.joint_damping_alpha_per_s
    # light damping is linear in the dampers: doubling alpha and every beta_j doubles what they add
    # to each modal damping ratio on top of the motor loop's share (alpha = beta = 0)
    off = TruthParams(joint_damping_s=(0.0, 0.0, 0.0), joint_damping_alpha_per_s=0.0)
    double = TruthParams(joint_damping_s=tuple(2 * beta), joint_damping_alpha_per_s=2 * TRUTH.joint_damping_alpha_per_s)
    z0, z1, z2 = (ph.modes_at_pose("b", t).zeta[:3] for t in (off, TRUTH, double))
    np.testing.assert_allclose(z2 - z0, 2 * (z1 - z0), rtol=0.03)
    # Rayleigh shape: the mass-proportional part gives zeta = alpha / (2 omega) times the share of the
    # link motion that is joint deflection (the motors follow by ~6 %: (1 - 0.06)^2 ~ 0.88) ...
    only_alpha = TruthParams(joint_damping_s=(0.0, 0.0, 0.0))
    m_a = ph.modes_at_pose("b", only_alpha)
    gain = m_a.zeta[:3] - z0
    assert gain[0] > gain[1] > gain[2] > 0
    share = gain * 2 * (2 * np.pi * m_a.f_hz[:3]) / TRUTH.joint_damping_alpha_per_s
    np.testing.assert_allclose(share[:2], 0.88, rtol=0.02)
    assert 0.88 < share[2] < 1.0  # the 92 Hz wrist mode: the wrist motor follows less
    # ... and exactly alpha / (2 omega) with the motors locked (a 3 kHz motor loop, no motor damping)
    stiff = RigConfig(motor_bandwidth_hz=3000.0, motor_damping=1e-9)
    m_l = ph.modes_at_pose("b", only_alpha, stiff)
    np.testing.assert_allclose(m_l.zeta[:3] * 2 * (2 * np.pi * m_l.f_hz[:3]), TRUTH.joint_damping_alpha_per_s, rtol=2e-3)


def test_joint_damper_does_not_act_on_rigid_motion():
    """Motor and link turning together (thetadot = qdot): the damper adds nothing, whatever alpha."""
    rng = np.random.default_rng(4)
    p = ph.pack_params(TRUTH, RIG)
    p_off = p.copy()
    p_off[K.P_.ALPHA] = 0.0
    p_off[K.P_.D:K.P_.D + 3] = 0.0
    eq = ph.equilibrium(pose_q("b"), p)
    for _ in range(5):
        x = eq.x.copy()
        x[0:5] += rng.normal(0, 1e-3, 5)
        x[8:13] = rng.normal(0, 0.5, 5)
        x[5:8] = x[0:3] + rng.normal(0, 1e-4, 3)
        x[13:16] = x[8:11]  # deflection rates zero
        a, b = np.zeros(K.NX), np.zeros(K.NX)
        K.accel(x, eq.u, p, a)
        K.accel(x, eq.u, p_off, b)
        np.testing.assert_array_equal(a, b)


def _link_mass_matrix(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Robot block M_rr (3, 3) from this file's kinematics: T(v) = v^T M v / 2, by polarization."""
    def T(v3):
        v = np.r_[v3, 0.0, 0.0]
        h = 1e-7
        t = 0.0
        for (m, I, cp, ap), (_, _, cm, am) in zip(_bodies(q + h * v, p), _bodies(q - h * v, p)):
            vc, om = (cp - cm) / (2 * h), (ap - am) / (2 * h)
            t += 0.5 * m * vc @ vc + 0.5 * I * om**2
        return t
    e = np.eye(3)
    d = np.array([T(e[i]) for i in range(3)])
    M = np.diag(2 * d)
    for i in range(3):
        for j in range(i + 1, 3):
            M[i, j] = M[j, i] = T(e[i] + e[j]) - d[i] - d[j]
    return M


def test_mass_proportional_damper_dissipates_exactly_its_power():
    """Only the alpha damper on: E(0) - E(t) = int alpha dth^T M_rr(q) dth dt (independent M_rr and E)."""
    p = _undamped(ph.pack_params(TRUTH, RIG))
    p[K.P_.ALPHA] = TRUTH.joint_damping_alpha_per_s
    eq = ph.equilibrium(pose_q("b"), p)
    x0 = eq.x.copy()
    x0[8:11] += np.array([2e-3, -3e-3, 4e-3])  # links moving, motors at rest: deflection rates
    x0[11] = 2e-3
    n = int(0.3 * FS)
    X = np.empty((n, K.NX))
    K.run(x0, np.tile(eq.u, (n, 1)), p, 1 / FS, RIG.substeps, X)
    E = np.array([_energy(X[k], eq.u, p) for k in range(n)])
    power = np.empty(n)
    for k in range(n):
        dd = X[k, 13:16] - X[k, 8:11]
        power[k] = p[K.P_.ALPHA] * dd @ _link_mass_matrix(X[k, 0:5], p) @ dd
    assert np.all(power >= 0)
    lost = E[0] - E[-1]
    dissipated = scipy.integrate.simpson(power, dx=1 / FS)
    assert lost > 0.2 * (E[0] - _energy(eq.x, eq.u, p))  # a clear decay
    assert dissipated == pytest.approx(lost, rel=2e-3)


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

    r_far, y_far = WORKSPACE.reach_m[1], WORKSPACE.height_m[0]
    q_far = ik_wrist(np.array([math.sqrt(r_far**2 - y_far**2)]), y_far)[0]  # the workspace's farthest, lowest corner
    q_near = ik_wrist(np.array([math.sqrt(0.35**2 - 0.3**2)]), 0.3)[0]       # retracted, 0.3 m high
    f_far = modes_at_pose(q_far).f_hz[0]
    f_far_5kg = modes_at_pose(q_far, rig=RigConfig(payload_kg=5.0)).f_hz[0]
    f_near = modes_at_pose(q_near).f_hz[0]
    assert 8.5 < f_far_5kg < 9.0 < 10.5 < f_far < 12.0 < 21.0 < f_near < 22.0  # nominal 8.66, 11.2, 21.5 Hz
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
