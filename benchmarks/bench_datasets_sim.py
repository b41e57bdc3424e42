"""Truth simulator speed and accuracy: our compiled fixed-step RK4 vs scipy.integrate.solve_ivp.

Same model (``datasets._kernel.accel``), same initial state (free vibration from a perturbed
equilibrium at pose b, unit free, no noise), same span. Accuracy against a reference run of our
integrator at 8x the step. Also times 10 s of simulated run: springs blocked (compiled loop
only) and stabilized (``controller.Stabilizer`` stepping in Python each sample).
Run: ``.venv/bin/python benchmarks/bench_datasets_sim.py``.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.integrate
from numba import njit

from datasets import _kernel as K
from datasets import physics as ph
from datasets import simulate
from datasets.kinematics import pose_q
from datasets.params import RigConfig, TruthParams
from datasets.simulator import nominal_controller


@njit(cache=True)
def _semi_implicit_euler(x, u, p, h, n):
    """Symplectic (semi-implicit) Euler: v += h a(q, v); q += h v -- the usual cheap alternative."""
    dx = np.zeros(K.NX)
    for _ in range(n):
        K.accel(x, u, p, dx)
        for i in range(8, 16):
            x[i] += h * dx[i]
        for i in range(8):
            x[i] += h * x[8 + i]
        for i in range(16, 18):
            x[i] += h * dx[i]


def main() -> None:
    rig, truth = RigConfig(), TruthParams.nominal()
    p = ph.pack_params(truth, rig)
    eq = ph.equilibrium(pose_q("b"), p)
    x0 = eq.x.copy()
    x0[8:16] += np.random.default_rng(0).normal(0, 1e-3, 8)
    span, fs = 0.2, rig.fs_hz
    n = int(span * fs)
    U = np.tile(eq.u, (n, 1))

    def ours(substeps: int) -> tuple[np.ndarray, float]:
        x = x0.copy()
        K.advance(x, U[:1], p, 1 / fs, substeps)  # compile / load cache
        x = x0.copy()
        t = time.perf_counter()
        K.advance(x, U, p, 1 / fs, substeps)
        return x, time.perf_counter() - t

    ref, _ = ours(8 * rig.substeps)
    x_rk4, t_rk4 = ours(rig.substeps)
    dx = np.zeros(K.NX)

    def f(_t, x):
        K.accel(x, eq.u, p, dx)
        return dx.copy()

    rows = [("datasets RK4 @ 20 kHz (numba)", t_rk4, x_rk4)]
    for mult in (1, 4):
        h = 1 / (fs * rig.substeps * mult)
        x = x0.copy()
        _semi_implicit_euler(x, eq.u, p, h, 1)
        x = x0.copy()
        t = time.perf_counter()
        _semi_implicit_euler(x, eq.u, p, h, n * rig.substeps * mult)
        rows.append((f"semi-implicit Euler @ {20 * mult} kHz (numba)", time.perf_counter() - t, x))
    for method in ("RK45", "DOP853", "LSODA"):
        t = time.perf_counter()
        sol = scipy.integrate.solve_ivp(f, (0, span), x0, method=method, rtol=1e-9, atol=1e-12)
        rows.append((f"scipy solve_ivp {method} (rtol 1e-9)", time.perf_counter() - t, sol.y[:, -1]))
    print(f"free vibration, {span} s of simulated time; error = max |q - q_ref| over link/unit coordinates")
    for name, dt, x in rows:
        err = np.max(np.abs(x[:5] - ref[:5]))
        print(f"  {name:<36} {dt * 1e3:9.1f} ms  ratio {dt / t_rk4:8.1f}x  error {err:.2e}")

    ctrl = nominal_controller(rig)
    for scenario in ("push_reference", "push_stabilized"):
        t = time.perf_counter()
        simulate(scenario, 0, controller_config=ctrl, duration_s=10.0)
        dt = time.perf_counter() - t
        print(f"10 s of {scenario:<16}: {dt:6.2f} s wall ({dt / 10:.2f} x real time; target <= 3 x)")


if __name__ == "__main__":
    main()
