"""C header export: compiled with the machine's C compiler, stepped, compared with the Python step function."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from controller import ControllerConfig, DofControllerParams, Stabilizer
from controller.export import c_header

TAU = DofControllerParams(kp=1.127e5, ki=3.54e6, g=4.73e10, omega_c=754.0, zeta_c=0.5)
PHI = DofControllerParams(kp=112.7, ki=3540.0, g=4.73e7, omega_c=754.0, zeta_c=0.5)

PROGRAM = r"""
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


def _compiler():
    for cc in ("cc", "gcc", "clang"):
        if shutil.which(cc):
            return cc
    pytest.skip("no C compiler (cc/gcc/clang) on this machine: the header cannot be compiled here")


@pytest.mark.parametrize("delay_samples, method, transfer", [(1, "tustin", "integrator"), (0, "zoh", "ramp"),
                                                               (3, "tustin", "ramp")])
def test_c_header_steps_like_python(tmp_path, delay_samples, method, transfer):
    cc = _compiler()
    cfg = ControllerConfig(tau=TAU, phi=PHI, delay_samples=delay_samples, discretization=method, transfer=transfer,
                           thermal_action="limit", thermal_time_constant_s=0.01, force_constant_n_per_a=(9.5, 10.5))
    (tmp_path / "controller.h").write_text(c_header(cfg))
    (tmp_path / "main.c").write_text(PROGRAM)
    exe = tmp_path / "step"
    subprocess.run([cc, "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Werror", "-o", str(exe),
                    str(tmp_path / "main.c")], check=True, capture_output=True)
    rng = np.random.default_rng(7)
    N = 2000
    x = np.cumsum(rng.normal(size=(N, 2)), axis=0) * 2e-6
    tau_d = np.where(np.arange(N) > 1500, 3e-6, 0.0)
    en = np.ones(N, dtype=int)
    en[700:900] = 0
    inp = "\n".join(f"{float(a)!r} {float(b)!r} {float(t)!r} 0.0 {e}" for (a, b), t, e in zip(x, tau_d, en)) + "\n"
    res = subprocess.run([str(exe)], input=inp, capture_output=True, text=True, check=True)
    rows = res.stdout.strip().splitlines()
    c_out = np.array([[float(v) for v in r.split()[:2]] for r in rows[:-1]])
    st = Stabilizer(cfg)
    py = np.zeros((N, 2))
    for k in range(N):
        (st.enable if en[k] else st.disable)()
        py[k] = st.step(x[k, 0], x[k, 1], tau_d[k], 0.0)
    assert st.state.n_saturated > 50 and st.state.n_overload > 50  # nonlinear paths exercised
    np.testing.assert_allclose(c_out, py, rtol=0, atol=1e-12)
    assert rows[-1].split() == [str(st.state.n_saturated), str(st.state.n_overload)]


def test_header_contains_limits_and_sample_time():
    h = c_header(ControllerConfig(tau=TAU, phi=PHI))
    assert "#define ESU_CTRL_DT 0.0002" in h and "#define ESU_CTRL_F_PEAK_N 35.0" in h
    assert "static const double ESU_CTRL_A[2][3][3]" in h and "ESU_CTRL_F_RMS_N 20.0" in h
