"""PlantModel in other tools' forms, each checked against an independent computation.

Truths: the model's closed-form frequency response (factored second-order sections times
``exp(-j w T)``), scipy's own ``cont2discrete``/``step``/``ss2tf``/``freqresp``, python-control's
``pade`` and ``forced_response``, and a ``.mat`` file read back with ``scipy.io.loadmat``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.io
import scipy.linalg
import scipy.signal

from esu.core.errors import EsuDependencyError
from esu.core.interop import PADE_ORDER, import_control, pade_ss
from esu.core.plant import PlantModel

FS = 5000.0
DELAY_S = 0.42 / FS  # the 0.42-sample delay (rounding it dropped it entirely)
MODEL = PlantModel.nominal()
MODEL = dataclasses.replace(MODEL, tau=dataclasses.replace(MODEL.tau, delay_s=DELAY_S),
                            phi=dataclasses.replace(MODEL.phi, delay_s=2.3 / FS))
F = np.array([1.0, 14.0, 22.0, 120.0, 500.0, 2000.0])


def _freq(sys, f_hz):
    """Complex response C (j w I - A)^-1 B + D of a SISO continuous state space at f_hz (a direct solve;
    scipy's freqresp goes through ss2tf, whose polynomials lose ~1e-7 here)."""
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    return np.array([(C @ np.linalg.solve(2j * np.pi * f * np.eye(n) - A, B) + D)[0, 0] for f in f_hz])


def test_continuous_delay_as_pade_matches_the_exact_delay():
    dof = MODEL.tau
    exact = dof.frequency_response(F)
    with_pade = _freq(dof.to_scipy(), F)
    no_delay = _freq(dof.to_scipy(pade_order=None), F)
    rel = np.abs(with_pade - exact) / np.abs(exact)
    assert rel.max() < 1e-9  # order 6 at omega T <= 1.06 rad
    # dropping the delay (what to_scipy did before) is wrong by |1 - exp(-j w T)|: 97 % at 2 kHz here
    assert np.abs(no_delay - exact)[-1] / np.abs(exact)[-1] == pytest.approx(abs(1 - np.exp(-2j * np.pi * 2000 * DELAY_S)))
    # a low order is visibly worse at 2 kHz: the order is what the caller states
    low = _freq(dof.to_scipy(pade_order=1), F)
    assert np.abs(low - exact)[-1] / np.abs(exact)[-1] > 1e-3


def test_pade_equals_python_controls_pade():
    control = pytest.importorskip("control")
    for order in (1, 3, PADE_ORDER):
        num, den = control.pade(3.3e-4, order)
        w = 2 * np.pi * np.array([10.0, 300.0, 2000.0])
        ref = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
        mine = _freq(pade_ss(3.3e-4, order), w / (2 * np.pi))
        np.testing.assert_allclose(mine, ref, rtol=1e-10)


def test_to_control_continuous_and_mimo_equal_the_closed_form():
    control = pytest.importorskip("control")
    sys = MODEL.to_control()
    assert sys.ninputs == 2 and sys.noutputs == 2 and list(sys.input_labels) == ["u_tau", "u_phi"]
    for j, name in enumerate(("tau", "phi")):
        h = np.array([complex(sys(2j * np.pi * f)[j, j]) for f in F])
        # python-control's pade vs this package's own Pade realisation: the same approximant
        np.testing.assert_allclose(h, _freq(MODEL.dof(name).to_continuous(), F), rtol=1e-9)
        # vs the exact delay while omega T <= 1.5 (phi: 2.3 samples = 0.46 ms, so up to 500 Hz)
        ok = 2 * np.pi * F * MODEL.dof(name).delay_s <= 1.5
        np.testing.assert_allclose(h[ok], MODEL.dof(name).frequency_response(F[ok]), rtol=1e-6)
        off = np.array([complex(sys(2j * np.pi * f)[j, 1 - j]) for f in F])
        assert np.all(off == 0)
    with pytest.raises(EsuDependencyError, match="pip install"):
        import builtins
        real = builtins.__import__

        def fake(name, *a, **k):
            if name == "control":
                raise ImportError("no control")
            return real(name, *a, **k)

        builtins.__import__ = fake
        try:
            import_control()
        finally:
            builtins.__import__ = real
    assert control is not None


def test_discrete_forms_are_exact_zoh_with_the_fractional_delay():
    control = pytest.importorskip("control")
    for name in ("tau", "phi"):
        dof = MODEL.dof(name)
        ss = dof.to_state_space()
        k = np.arange(80)
        # held unit step = exact step: samples of the continuous step response C A^-1 (e^{A t} - I) B at t - delay
        t = k / FS - dof.delay_s
        a_b = np.linalg.solve(ss.A, ss.B)
        ref = np.array([0.0 if x <= 0 else float((ss.C @ (scipy.linalg.expm(ss.A * x) @ a_b - a_b))[0, 0]) for x in t])
        resp = control.forced_response(MODEL.to_control(FS)[name, "u_" + name], T=k / FS, U=np.ones(k.size))
        np.testing.assert_allclose(resp.outputs, ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max())
        y = scipy.signal.dlsim(dof.to_scipy(FS), np.ones(k.size))[1][:, 0]
        np.testing.assert_allclose(y, ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max())
    # without delay: scipy's cont2discrete
    d = MODEL.tau.to_discrete(FS, include_delay=False)
    ss = MODEL.tau.to_state_space()
    Ad, Bd, *_ = scipy.signal.cont2discrete(tuple(ss), 1 / FS, method="zoh")
    np.testing.assert_allclose(d.A, Ad, atol=1e-12)
    np.testing.assert_allclose(d.B, Bd, atol=1e-15)


def test_tf_and_zpk_equal_scipy_ss2tf():
    dof = MODEL.tau
    num, den = dof.tf()
    ss = dof.to_state_space()
    n_ref, d_ref = scipy.signal.ss2tf(ss.A, ss.B, ss.C, ss.D)
    np.testing.assert_allclose(den, d_ref, rtol=1e-9)
    np.testing.assert_allclose(np.trim_zeros(n_ref[0], "f"), num, rtol=1e-6, atol=1e-12 * abs(num).max())
    z, p, k = dof.zpk()
    s = 2j * np.pi * F
    h = k * np.prod(s[:, None] - z[None, :], axis=1) / np.prod(s[:, None] - p[None, :], axis=1)
    np.testing.assert_allclose(h, dof.frequency_response(F, include_delay=False), rtol=1e-10)
    np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(np.linalg.eigvals(ss.A)), rtol=1e-9)


def test_matlab_file_round_trip(tmp_path):
    p = MODEL.to_matlab(tmp_path / "plant.mat", fs_hz=FS)
    m = scipy.io.loadmat(p, squeeze_me=True, struct_as_record=False)
    for name in ("tau", "phi"):
        s = m[name]
        dof = MODEL.dof(name)
        ss = dof.to_state_space()
        np.testing.assert_array_equal(np.atleast_2d(s.A), ss.A)
        assert s.delay_s == dof.delay_s and s.pade_order == PADE_ORDER and s.Ts == 1 / FS
        sys = scipy.signal.StateSpace(np.atleast_2d(s.A_pade), np.atleast_2d(s.B_pade).reshape(-1, 1),
                                      np.atleast_2d(s.C_pade), np.atleast_2d(s.D_pade))
        np.testing.assert_allclose(_freq(sys, F), _freq(dof.to_continuous(), F), rtol=1e-12)
        ok = 2 * np.pi * F * dof.delay_s <= 1.5
        np.testing.assert_allclose(_freq(sys, F[ok]), dof.frequency_response(F[ok]), rtol=1e-6)
        h = np.polyval(s.num, 2j * np.pi * F) / np.polyval(s.den, 2j * np.pi * F)
        np.testing.assert_allclose(h, dof.frequency_response(F, include_delay=False), rtol=1e-9)
        d = dof.to_discrete(FS)
        np.testing.assert_array_equal(np.atleast_2d(s.Ad), d.A)
