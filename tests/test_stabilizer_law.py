"""One control law, four implementations: every implementation of the stabilizer sample is checked
against the single definition, :func:`controller.stabilizer_step`, on the same inputs.

The implementations: the Python step (``controller.Stabilizer.step`` over ``stabilizer_step``), the
compiled open-loop kernel (``controller.kernel.run_stabilizer``, behind ``Stabilizer.run``), the C99
header (``controller.export.c_header``, compiled with the machine's C compiler) and the compiled
closed-loop replay kernel (``replay.loop.run_closed_loop``, always enabled, here with a plant whose
output is zero so that the controller sees exactly the given motion). The matrix: random gains,
rates of saturation and thermal overload that exercise anti-windup and the thermal limit, 0-3
samples of computation delay, Tustin and ZOH, both bumpless transfers with off periods, unequal
force constants.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess

import numpy as np
import pytest

from controller import ControllerConfig, DofControllerParams
from controller.export import c_header
from controller.kernel import run_stabilizer
from controller.matrices import stabilizer_matrices
from controller.stabilizer import initial_state, stabilizer_step
from replay.loop import run_closed_loop
from replay.plant import LoopPlant
from replay.sensor import SensorModel
from sysid.model import StateSpaceArrays

FS = 5000.0
N = 1500

C_PROGRAM = r"""
#include <stdio.h>
#include "controller.h"
int main(void) {
    esu_ctrl_state s; double xl, xr, td, pd, i[2]; int en, sat, over;
    esu_ctrl_init(&s, 1);
    while (scanf("%lf %lf %lf %lf %d", &xl, &xr, &td, &pd, &en) == 5) {
        s.enabled = en;
        esu_ctrl_step(&s, xl, xr, td, pd, i, &sat, &over);
        printf("%.17g %.17g %d %d\n", i[0], i[1], sat, over);
    }
    printf("%lu %lu\n", s.n_saturated, s.n_overload);
    return 0;
}
"""


def _random_config(seed: int) -> ControllerConfig:
    """Random PI + PPF gains around the paper's unit, low force limits so that the run saturates."""
    rng = np.random.default_rng(seed)
    dofs = []
    for scale in (1.0, 1e-3):  # tau [N/m], phi [N m/rad]
        kp = scale * 1e5 * rng.uniform(0.5, 3.0)
        wc = 2 * math.pi * rng.uniform(100.0, 400.0)
        k = scale * 4000.0
        dofs.append(
            DofControllerParams(
                kp=kp,
                ki=kp * 2 * math.pi * rng.uniform(1.0, 20.0),
                g=rng.uniform(0.1, 0.9) * (k + kp) * wc**2,
                omega_c=wc,
                zeta_c=rng.uniform(0.3, 0.8),
            )
        )
    return ControllerConfig(
        tau=dofs[0],
        phi=dofs[1],
        fs_hz=FS,
        delay_samples=int(rng.choice([0, 1, 3])),
        discretization=str(rng.choice(["tustin", "zoh"])),
        transfer=str(rng.choice(["integrator", "ramp"])),
        thermal_action=str(rng.choice(["flag", "limit"])),
        f_peak_n=float(rng.uniform(1.0, 3.0)),
        f_rms_n=float(rng.uniform(0.5, 1.0)),
        thermal_time_constant_s=0.01,
        ramp_time_s=float(rng.uniform(0.0, 0.01)),
        force_constant_n_per_a=(float(rng.uniform(8.0, 12.0)), float(rng.uniform(8.0, 12.0))),
    )


def _inputs(seed: int, with_off: bool):
    """Sensor readings [m] (random walk, ~10 µm), a setpoint step and, optionally, two off periods."""
    rng = np.random.default_rng(1000 + seed)
    x = np.cumsum(rng.normal(size=(N, 2)), axis=0) * 1e-6
    tau_d = np.where(np.arange(N) > 1100, 5e-6, 0.0)
    phi_d = np.where(np.arange(N) > 1300, -2e-5, 0.0)
    en = np.ones(N, dtype=np.uint8)
    if with_off:
        en[400:520] = 0
        en[900:903] = 0
    return x[:, 0], x[:, 1], tau_d, phi_d, en


def _definition(m, x_l, x_r, tau_d, phi_d, en):
    """The single definition stepped sample by sample: currents, forces, flags (saturated while applied,
    as the compiled kernel reports it; any actuator saturated, as the C step reports it; overload) and
    the final state."""
    s = initial_state(m)
    i_des, force = np.zeros((N, 2)), np.zeros((N, 2))
    sat, sat_any, over = np.zeros(N, bool), np.zeros(N, bool), np.zeros(N, bool)
    for k in range(N):
        if bool(en[k]) != s.enabled:
            s = dataclasses.replace(s, enabled=bool(en[k]))
        s, out = stabilizer_step(m, s, x_l[k], x_r[k], tau_d[k], phi_d[k])
        i_des[k], force[k] = out.i_des, out.force_n
        sat_any[k] = any(out.saturated)
        sat[k] = sat_any[k] and (s.enabled if m.transfer_integrator else s.alpha > 0.0)
        over[k] = any(out.overload)
    return i_des, force, sat, over, s, sat_any


def _compiler() -> str:
    for cc in ("cc", "gcc", "clang"):
        if shutil.which(cc):
            return cc
    pytest.skip("no C compiler (cc/gcc/clang) on this machine: the header cannot be compiled here")


SEEDS = list(range(6))


@pytest.fixture(scope="module", params=SEEDS, ids=lambda s: f"seed{s}")
def case(request):
    seed = request.param
    cfg = _random_config(seed)
    m = stabilizer_matrices(cfg)
    inp = _inputs(seed, with_off=True)
    ref = _definition(m, *inp)
    assert ref[2].sum() > 50 and ref[3].sum() > 50, "the case must saturate and trip the thermal monitor"
    return seed, cfg, m, inp, ref


def test_compiled_kernel_is_the_definition_bit_for_bit(case):
    _, _, m, inp, (i_ref, _, sat_ref, over_ref, s_ref, _) = case
    s, i_des, sat, over = run_stabilizer(m, initial_state(m), *inp)
    np.testing.assert_array_equal(i_des, i_ref)
    np.testing.assert_array_equal(sat, sat_ref)
    np.testing.assert_array_equal(over, over_ref)
    assert s == s_ref  # every state variable, bit for bit


def test_c_header_is_the_definition_bit_for_bit(case, tmp_path):
    cc = _compiler()
    _, cfg, _, (x_l, x_r, tau_d, phi_d, en), (i_ref, _, _, over_ref, s_ref, sat_ref) = case
    (tmp_path / "controller.h").write_text(c_header(cfg))
    (tmp_path / "main.c").write_text(C_PROGRAM)
    exe = tmp_path / "step"
    subprocess.run(
        [cc, "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "main.c")],
        check=True,
        capture_output=True,
    )
    text = "".join(
        f"{a!r} {b!r} {t!r} {p!r} {e}\n"
        for a, b, t, p, e in zip(x_l.tolist(), x_r.tolist(), tau_d.tolist(), phi_d.tolist(), en.tolist())
    )
    rows = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True).stdout.split("\n")
    out = np.array([[float(v) for v in r.split()] for r in rows[:N]])
    np.testing.assert_array_equal(out[:, :2], i_ref)  # %.17g round-trips a double exactly
    np.testing.assert_array_equal(out[:, 2].astype(bool), sat_ref)
    np.testing.assert_array_equal(out[:, 3].astype(bool), over_ref)
    assert rows[N].split() == [str(s_ref.n_saturated), str(s_ref.n_overload)]


def _zero_plant() -> LoopPlant:
    """A plant whose output is zero: the replay loop's controller then reads exactly the open-loop motion."""
    z = StateSpaceArrays(np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), 1.0 / FS)
    return LoopPlant(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)), FS, (0, 0), dofs=(z, z))


def test_replay_kernel_is_the_definition_to_machine_precision(case):
    """Always enabled (the replay has no transfer); its sums run in another order, so equal to a few ulp."""
    seed, cfg, m, _, _ = case
    x_l, x_r, tau_d, phi_d, _ = _inputs(seed, with_off=False)
    Phi = np.ascontiguousarray(m.sensor, dtype=float)
    w = np.c_[Phi[0, 0] * x_l + Phi[0, 1] * x_r, Phi[1, 0] * x_l + Phi[1, 1] * x_r]  # the motion the sensors read
    got = run_closed_loop(
        _zero_plant(), m, w, SensorModel(noise_std_m=0.0), noise=np.zeros((N, 2)), setpoint=np.c_[tau_d, phi_d]
    )
    Pi = np.linalg.inv(Phi)  # the replay's sensors: x = Phi^-1 w (+ zero noise)
    xs = (Pi[0, 0] * w[:, 0] + Pi[0, 1] * w[:, 1], Pi[1, 0] * w[:, 0] + Pi[1, 1] * w[:, 1])
    _, f_ref, sat_ref, _, _, _ = _definition(m, *xs, tau_d, phi_d, np.ones(N, np.uint8))
    assert sat_ref.sum() > 50
    np.testing.assert_array_equal(got.saturated, sat_ref)
    scale = np.abs(f_ref).max(axis=0)
    assert np.max(np.abs(got.force - f_ref) / scale) < 1e-14  # measured up to 1.2e-15


def test_bilinear_is_scipy_cont2discrete_bit_for_bit():
    """The controller's Tustin map (no scipy.signal import at start-up) equals scipy's, element for element."""
    import scipy.signal

    from controller.discretize import bilinear, ppf_state_space

    rng = np.random.default_rng(3)
    for _ in range(200):
        p = DofControllerParams(
            kp=rng.uniform(1e3, 1e6),
            ki=rng.uniform(0, 1e7),
            g=rng.uniform(1e6, 1e13),
            omega_c=rng.uniform(100.0, 3000.0),
            zeta_c=rng.uniform(0.05, 2.0),
        )
        ss, dt = ppf_state_space(p), rng.uniform(1e-5, 1e-3)
        for ours, ref in zip(
            bilinear(ss.A, ss.B, ss.C, ss.D, dt), scipy.signal.cont2discrete(tuple(ss), dt, method="bilinear")[:4]
        ):
            np.testing.assert_array_equal(ours, ref)
