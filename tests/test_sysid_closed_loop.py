"""Closed-loop identification: the direct estimate is biased, the excitation-based ones are not.

Truth: PlantModel.nominal() in a loop with a fixed PI + PPF stabilizer run through the controller
package's own discrete matrices and computation delay; sensor noise white + coloured.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

import controller

from sysid import DofIdentifier, PlantModel, multisine
from sysid.controller_frf import controller_feedback, controller_frf, ss_frf
from sysid.synthetic import simulate_closed_loop


FS = 5000.0
TRUTH = PlantModel.nominal()


@pytest.fixture(scope="module")
def config():
    """A fixed, known PI + PPF stabilizer of the nominal unit: the paper's tuning (P to a closed-loop
    resonance near 120 Hz, PPF at it with zeta_c 0.5, I corner 1.25 Hz), as controller.tune gave it on
    2026-12-12; fixed here so the tests do not follow later tuning changes. The phi gains scale with
    the inertia (2e-4 kg m^2 vs 0.2 kg)."""
    P = controller.DofControllerParams
    tau = P(kp=112703.79657409088, ki=885173.548372106, g=42825766882.8328, omega_c=753.9822369458446, zeta_c=0.5)
    phi = P(kp=tau.kp * 1e-3, ki=tau.ki * 1e-3, g=tau.g * 1e-3, omega_c=tau.omega_c, zeta_c=0.5)
    cfg = controller.ControllerConfig(tau=tau, phi=phi, fs_hz=FS)
    for dof in ("tau", "phi"):  # the loop with the delayed feedback is stable (eigenvalues inside |z| = 1)
        Pd, K = TRUTH.dof(dof).to_discrete(FS), controller_feedback(cfg, dof)
        A = np.block([[Pd.A + Pd.B @ K.D @ Pd.C, Pd.B @ K.C], [K.B @ Pd.C, K.A]])
        assert np.max(np.abs(np.linalg.eigvals(A))) < 1.0
    return cfg


def errors(model, truth):
    p, q = model.robot_pairs[0], truth.robot_pairs[0]
    return {
        "f": abs(model.platform.f_hz / truth.platform.f_hz - 1),
        "zeta": abs(model.platform.zeta / truth.platform.zeta - 1),
        "pole": abs(p.pole_f_hz / q.pole_f_hz - 1),
        "zero": abs(p.zero_f_hz / q.zero_f_hz - 1),
    }


#: open-loop targets (0.1 %, 10 %, 1 %, 1 %); closed loop must meet twice these
TWICE = {"f": 2e-3, "zeta": 0.2, "pole": 0.02, "zero": 0.02}


def test_controller_feedback_matches_the_controller_package_response(config):
    f = np.array([5.0, 22.0, 120.0, 400.0])
    K = ss_frf(controller_feedback(config, "tau"), f)
    c_pi, c_ppf = controller.response.controller_responses(config.tau, f, fs_hz=config.fs_hz,
                                                           method=config.discretization)
    delay = np.exp(-2j * np.pi * f * config.delay_samples / config.fs_hz)
    np.testing.assert_allclose(K, (c_ppf - c_pi) * delay, rtol=1e-9)


def test_direct_method_is_biased_and_closed_loop_methods_are_not(config):
    rng = np.random.default_rng(2)
    exc = multisine(FS, 2.0, 30, 3.0, 80.0, phase="random", rng=rng, amplitude=25.0)
    K = controller_feedback(config, "tau")
    u, y = simulate_closed_loop(TRUTH.tau, K, exc.signal, FS, rng, white_std=10e-6, coloured_std=5e-6)
    kw = dict(n_pairs=1, min_coherence=0.0)
    from sysid import SysidWarning

    with pytest.warns(SysidWarning, match="chi2/dof"):  # the direct fit says it does not explain the data
        direct = DofIdentifier(estimator="H1", nperseg=int(10 * FS), **kw).fit(u, y, FS)
    periodic = DofIdentifier(estimator="periodic", **kw).fit(u, y, FS, excitation=exc.description)
    indirect = DofIdentifier(estimator="indirect", **kw).fit(u, y, FS, excitation=exc.description, r=exc.signal,
                                                             controller_frf=controller_frf(config, "tau"))
    e_direct = errors(direct.model_, TRUTH.tau)
    # the direct estimate sees the noise fed back through the controller: far outside tolerance
    assert e_direct["f"] > 10 * TWICE["f"] and e_direct["zeta"] > 10 * TWICE["zeta"], e_direct
    for idf in (periodic, indirect):
        e = errors(idf.model_, TRUTH.tau)
        assert all(e[k] < TWICE[k] for k in TWICE), (idf.estimator_, e)


def test_two_stage_with_random_excitation(config):
    rng = np.random.default_rng(3)
    b, a = scipy.signal.butter(4, 100 / (FS / 2))
    r = 8.0 * scipy.signal.lfilter(b, a, rng.standard_normal(int(60 * FS)))
    K = controller_feedback(config, "tau")
    u, y = simulate_closed_loop(TRUTH.tau, K, r, FS, rng, white_std=10e-6)
    kw = dict(n_pairs=1, min_coherence=0.0, nperseg=int(10 * FS))
    two = DofIdentifier(estimator="two-stage", **kw).fit(u, y, FS, r=r)
    e = errors(two.model_, TRUTH.tau)
    assert all(e[k] < TWICE[k] for k in TWICE), e


def test_plant_identifier_on_a_closed_loop_stabilizer_frame(config):
    """mode 3 in the frame -> closed loop; r from exc_l/exc_r; periodic estimator; both DOF."""
    import pandas as pd

    from sysid import PlantIdentifier, dof_forces_to_currents

    rng = np.random.default_rng(6)
    out = {}
    descs = {}
    for dof, amp, noise in (("tau", 25.0, 5e-6), ("phi", 0.75, 5e-6 * np.sqrt(2) / 0.06)):
        exc = multisine(FS, 2.0, 25, 3.0, 80.0, phase="random", rng=rng, amplitude=amp)
        u, y = simulate_closed_loop(TRUTH.dof(dof), controller_feedback(config, dof), exc.signal, FS, rng,
                                    white_std=noise)
        out[dof] = (exc.signal, u, y)
        descs[dof] = exc.description
    (r_t, u_t, tau), (r_p, u_p, phi) = out["tau"], out["phi"]
    i_l, i_r = dof_forces_to_currents(u_t, u_p, 0.03, 10.0)
    e_l, e_r = dof_forces_to_currents(r_t, r_p, 0.03, 10.0)
    n = tau.size
    frame = pd.DataFrame({"x_l": tau + 0.03 * phi, "x_r": tau - 0.03 * phi, "i_des_l": i_l, "i_des_r": i_r,
                          "exc_l": e_l, "exc_r": e_r, "mode": np.full(n, 3, dtype=np.uint8)})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pid = PlantIdentifier(n_pairs=1).fit(frame, fs_hz=FS, excitation=descs)
    assert pid.closed_loop_ and "closed loop" in pid.model_.provenance.method
    for dof in ("tau", "phi"):
        e = errors(pid.model_.dof(dof), TRUTH.dof(dof))
        assert all(e[k] < TWICE[k] for k in TWICE), (dof, e)


def test_closed_loop_domain_fit_recovers_the_plant_from_exact_T(config):
    """ml_fit with feedback=K on the exact closed-loop response T = P/(1 - P K) returns P's parameters."""
    from sysid import Frf, ml_fit
    from sysid.ml import model_response, pack

    f = np.arange(4.0, 60.5, 0.5)
    K = controller_frf(config, "tau")(f)
    P = model_response(pack(TRUTH.tau, 1 / FS), f, 1 / FS)
    T = P / (1 - P * K)
    frf = Frf(f_hz=f, H=T, var=(1e-4 * np.abs(T)) ** 2, coherence=np.ones_like(f), n_avg=10, method="indirect",
              fs_hz=FS, u_power=np.ones_like(f))
    start = TRUTH.tau
    start = type(start)(type(start.platform)(start.platform.f_hz * 1.01, 0.007, start.platform.gain * 1.1),
                        start.robot_pairs, 0.0)
    fit = ml_fit(frf, start, feedback=K)
    e = errors(fit.model, TRUTH.tau)
    assert all(v < 1e-6 for v in e.values()), e
