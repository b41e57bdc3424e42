"""Replay speed: our compiled closed loop (saturation) + fixed-gain Kalman smoother vs peers, one run.

60 s at 5 kHz on the nominal plant with the tuned stabilizer:

* ours: ``replay.run_closed_loop`` (plant, stabilizer with anti-windup and thermal monitor, sensor
  noise and quantization, force saturation, delay) and the fixed-gain Kalman filter + RTS smoother
  of the disturbance extraction (both DOF);
* scipy.signal.dlsim on the linear part (the same closed loop without saturation as one
  state-space system; its output is also compared with ours, in a run that never saturates);
* a Python loop: ``controller.Stabilizer.step`` + numpy plant (the test suite's reference), and
  filterpy's ``KalmanFilter.predict/update`` per sample for the filter; both timed on a shorter
  span and scaled per step.

Run: ``.venv/bin/python benchmarks/bench_replay.py``. Prints times, real-time factors and ratios.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.signal

from controller import Stabilizer, stabilizer_matrices, tune
from replay.kalman import SCALE, fixed_gain_smoother, kalman_model, steady_state, tool_motion
from replay.loop import run_closed_loop
from replay.plant import loop_plant
from replay.sensor import SensorModel
from sysid.model import PlantModel

FS = 5000.0
DURATION_S = 60.0


def _disturbance(n: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(n) / FS
    return np.c_[500e-6 * np.sin(2 * math.pi * 0.5 * t) + 20e-6 * np.sin(2 * math.pi * 14 * t),
                 300e-6 * np.sin(2 * math.pi * 0.3 * t)] + 0.2e-6 * rng.standard_normal((n, 2))


def linear_closed_loop(plant, m):
    """The loop of :mod:`replay.kernel` without saturation as one discrete system, inputs [w, n_dof]."""
    n_p, n_k = plant.A.shape[0], m.A.shape[1]
    N = n_p + 2 * n_k + 2 * m.delay_samples
    assert m.delay_samples == 1
    A = np.zeros((N, N)); B = np.zeros((N, 4)); C = np.zeros((2, N)); D = np.zeros((2, 4))
    ip, ik, idl = slice(0, n_p), n_p, n_p + 2 * n_k
    # measured DOF: y_m = Cp xp + w + n  (n already in DOF coordinates)
    # controller output u_j = Ck_j xk_j + Dk_j[1] y_m,j ; F = alloc u ; delay register holds F
    for j in range(2):
        kj = slice(ik + j * n_k, ik + (j + 1) * n_k)
        A[kj, kj] = m.A[j]
        A[kj, ip] = np.outer(m.B[j][:, 1], plant.C[j])
        B[kj, j] = m.B[j][:, 1]
        B[kj, 2 + j] = m.B[j][:, 1]
        for i in range(2):  # F_i = sum_j alloc[i, j] u_j  -> delay register
            A[idl + i, kj] += m.alloc[i, j] * m.C[j]
            A[idl + i, ip] += m.alloc[i, j] * m.D[j, 1] * plant.C[j]
            B[idl + i, j] += m.alloc[i, j] * m.D[j, 1]
            B[idl + i, 2 + j] += m.alloc[i, j] * m.D[j, 1]
    A[ip, ip] = plant.A
    A[ip, idl:idl + 2] = plant.B @ m.alloc_inv
    C[:, ip] = plant.C
    D[:, :2] = np.eye(2)
    return A, B, C, D


def python_loop(plant, config, w, noise, quant):
    st = Stabilizer(config)
    xp = np.zeros(plant.A.shape[0])
    Phi_inv = np.linalg.inv(stabilizer_matrices(config).sensor)
    r_a = config.actuator_arm_m
    y = np.empty_like(w)
    for k in range(w.shape[0]):
        y[k] = plant.C @ xp + w[k]
        s = quant * np.floor((Phi_inv @ y[k] + noise[k]) / quant + 0.5)
        st.step(s[0], s[1])
        F = st.last.force_n
        xp = plant.A @ xp + plant.B @ np.array([F[0] + F[1], r_a * (F[0] - F[1])])
    return y


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _chain_ns() -> float:
    import numba

    @numba.njit(cache=True)
    def chain(n):
        a = 0.0
        for _ in range(n):
            a = a * 0.999999 + 1.0
        return a

    chain(10)
    return min(_timed(lambda: chain(2_000_000)) for _ in range(20)) / 2_000_000 * 1e9


def main() -> None:
    rng = np.random.default_rng(0)
    model = PlantModel.nominal()
    config = tune(model).config
    m = stabilizer_matrices(config)
    # the timed run saturates: peak force limited to 0.8 N per actuator against the 0.5 Hz, 0.5 mm motion (about 1 N each)
    m_sat = stabilizer_matrices(config.replace(f_peak_n=0.8, f_rms_n=0.8))
    plant = loop_plant(model, FS)
    n = int(DURATION_S * FS)
    w = _disturbance(n, rng)
    sensor = SensorModel(noise_std_m=3e-6, quantization_m=2.0**-23, coloured_std_m=1.5e-6, coloured_corner_hz=5.0)
    run_closed_loop(plant, m_sat, w[:100], sensor, noise=sensor.noise(100, rng))  # compile / load cache
    t0 = time.perf_counter()
    noise = sensor.noise(n, rng, FS)  # the noise draw is part of a replay
    t_noise = time.perf_counter() - t0
    out = run_closed_loop(plant, m_sat, w, sensor, noise=noise)
    t_loop = time.perf_counter() - t0
    t_kernel = t_loop - t_noise
    # the filter part: fixed-gain Kalman filter + RTS smoother, both DOF (disturbance extraction)
    kms = [kalman_model(dof, FS, 1e-7, 10.0, blocked=True) for dof in (model.tau, model.phi)]
    sss = [steady_state(km) for km in kms]
    y_ref = w * SCALE
    def extract(sl):
        return [tool_motion(kms[j], fixed_gain_smoother(kms[j], sss[j], y_ref[sl, j])) for j in range(2)]

    extract(slice(0, 100))
    t0 = time.perf_counter()
    extract(slice(0, n))
    t_filter = time.perf_counter() - t0
    t_ours = t_loop + t_filter
    print(f"replay of {DURATION_S:.0f} s at {FS:.0f} Hz ({n} steps), nominal plant, tuned stabilizer")
    print(f"  ours  sensor-noise draw (white + slow part, 2 sensors):                {t_noise * 1e3:8.1f} ms")
    print(f"  ours  closed loop (saturation, anti-windup, thermal, quantization):    {t_kernel * 1e3:8.1f} ms"
          f"  = {t_kernel / n * 1e9:6.1f} ns/step -> {DURATION_S / t_kernel:,.0f}x real time alone")
    print(f"  ours  fixed-gain Kalman filter + RTS smoother + T, 2 DOF (reference run): {t_filter * 1e3:8.1f} ms")
    print(f"  ours  total: {t_ours * 1e3:.1f} ms -> {DURATION_S / t_ours:,.0f}x faster than real time "
          f"(target >= 1000x: {'met' if DURATION_S / t_ours >= 1000 else 'NOT met'})")
    print(f"  saturated samples in this run (peak force limited to 0.8 N): {out.saturated.mean():.1%}")
    # the machine is shared: the best of many short chunks estimates the per-step cost of an
    # uninterrupted core (time slices of other processes fall into some chunks, not all)
    chunk = int(0.5 * FS)
    best_loop = min(_timed(lambda: run_closed_loop(plant, m_sat, w[:chunk], sensor, noise=sensor.noise(chunk, rng, FS)))
                    for _ in range(40))
    best_filt = min(_timed(lambda: extract(slice(0, chunk))) for _ in range(40))
    best = (best_loop + best_filt) / chunk * n
    print(f"  best of 40 chunks of {chunk} steps: loop {best_loop / chunk * 1e9:.1f} ns/step, filter+smoother "
          f"{best_filt / chunk * 1e9:.1f} ns/step (2 DOF) -> 60 s in {best * 1e3:.1f} ms = "
          f"{DURATION_S / best:,.0f}x real time")
    print(f"  machine load now: a dependent multiply-add chain takes {_chain_ns():.2f} ns/iteration "
          "(4 cycles, about 1.9 ns, on an idle core of this 2.1 GHz machine)")

    # peer 1: scipy.signal.dlsim on the linear closed loop (no saturation, no quantization)
    A, B, C, D = linear_closed_loop(plant, m)
    n_dof = noise @ m.sensor.T
    u_lin = np.c_[w, n_dof]
    t0 = time.perf_counter()
    _, y_dlsim, _ = scipy.signal.dlsim((A, B, C, D, 1 / FS), u_lin)
    t_dlsim = time.perf_counter() - t0
    lin = run_closed_loop(plant, m, w, SensorModel(), noise=noise)
    rel = np.max(np.abs(y_dlsim - lin.y_true)) / np.max(np.abs(lin.y_true))
    print(f"  scipy.signal.dlsim, linear part (one state-space system):              {t_dlsim * 1e3:8.1f} ms"
          f"  -> ours (closed loop) is {t_dlsim / t_kernel:.1f}x faster; max rel. difference of y {rel:.1e}")

    # peer 2: Python loops (Stabilizer.step + numpy plant; filterpy per sample), scaled per step
    n_py = int(1.0 * FS)
    t0 = time.perf_counter()
    y_py = python_loop(plant, config.replace(f_peak_n=0.8, f_rms_n=0.8), w[:n_py], noise[:n_py], sensor.quantization_m)
    t_py = (time.perf_counter() - t0) / n_py * n
    rel_py = np.max(np.abs(y_py - out.y_true[:n_py])) / np.max(np.abs(out.y_true[:n_py]))
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=kms[0].F.shape[0], dim_z=1)
    kf.F, kf.H, kf.Q, kf.R = kms[0].F, kms[0].H, kms[0].Q, kms[0].R
    t0 = time.perf_counter()
    for k in range(n_py):
        kf.predict()
        kf.update(y_ref[k, 0])
    t_fp = (time.perf_counter() - t0) / n_py * n * 2  # two DOF
    print(f"  Python loop, Stabilizer.step + numpy plant (scaled from {n_py} steps):   {t_py:8.1f} s"
          f"  -> ours is {t_py / t_kernel:,.0f}x faster (max rel. difference {rel_py:.1e})")
    print(f"  Python loop, filterpy predict/update, 2 DOF (scaled, filter only):    {t_fp:8.1f} s"
          f"  -> ours (filter + smoother) is {t_fp / t_filter:,.0f}x faster")


if __name__ == "__main__":
    main()
