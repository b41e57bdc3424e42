"""Replay speed: our compiled closed loop (saturation, sensor noise formed in the loop) and the
fixed-gain Kalman smoother of the disturbance extraction vs peers, one run, one core.

60 s at 5 kHz on the nominal plant with the tuned stabilizer, force limit lowered so that the run
saturates:

* ours, the replay: ``replay.run_closed_loop(..., rng=...)`` = the sensor-noise draw (standard
  normals) + the compiled loop (plant, stabilizer with anti-windup and thermal monitor, sensor
  noise white + slow part formed in the loop, quantization, force saturation, delay). This is what
  ``replay.predict`` runs per replay; ``predict`` end to end (plant sampling, controller matrices,
  metrics and verdict included) is timed as well;
* ours, the extraction pre-step (once per logged run, not per replay): fixed-gain Kalman filter +
  RTS smoother + ``T`` of a reference run, both DOF;
* scipy.signal.dlsim on the linear part (the same closed loop without saturation as one
  state-space system; its output is also compared with ours, in a run that never saturates);
* a Python loop: ``controller.Stabilizer.step`` + numpy plant (the test suite's reference), and
  filterpy's ``KalmanFilter.predict/update`` per sample for the filter; both timed on a shorter
  span and scaled per step.

Single thread: ``NUMBA_NUM_THREADS=1`` (set before numba loads) and one BLAS thread
(threadpoolctl), except the Monte Carlo: 50 draws of the same 60 s on one Python thread and on one
thread per core (``replay.montecarlo.default_workers``; the compiled kernels release the GIL). Each of our timings is the median (and best) of 7 repetitions of the full 60 s;
the machine's load is printed alongside.

Run: ``.venv/bin/python benchmarks/bench_replay.py``. Prints times, real-time factors and ratios.
"""

from __future__ import annotations

import math
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # before numba loads: one core

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from controller import Stabilizer, stabilizer_matrices, tune  # noqa: E402
from replay.disturbance import Disturbance  # noqa: E402
from replay.kalman import SCALE, fixed_gain_smoother, kalman_model, steady_state, tool_motion  # noqa: E402
from replay.loop import run_closed_loop  # noqa: E402
from replay.metrics import Spec  # noqa: E402
from replay.montecarlo import Draws, default_workers, monte_carlo  # noqa: E402
from replay.plant import loop_plant  # noqa: E402
from replay.predict import predict  # noqa: E402
from replay.sensor import SensorModel  # noqa: E402
from sysid.model import PlantModel  # noqa: E402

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


def _with_sigmas(model: PlantModel, rel: float = 0.02) -> PlantModel:
    """The model with 2 % standard deviations on its frequencies and gains, 20 % on the damping."""
    import dataclasses

    def dof(x):
        p = dataclasses.replace(x.platform, f_hz_std=rel * x.platform.f_hz, zeta_std=0.2 * x.platform.zeta,
                                gain_std=rel * x.platform.gain)
        pairs = tuple(dataclasses.replace(r, pole_f_hz_std=rel * r.pole_f_hz, zero_f_hz_std=rel * r.zero_f_hz)
                      for r in x.robot_pairs)
        return dataclasses.replace(x, platform=p, robot_pairs=pairs)

    return dataclasses.replace(model, tau=dof(model.tau), phi=dof(model.phi))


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


def _repeat(fn, n_rep: int = 7) -> tuple[float, float]:
    """Median and best wall time of ``n_rep`` calls [s]."""
    times = [_timed(fn) for _ in range(n_rep)]
    return float(np.median(times)), min(times)


def main() -> None:
    with threadpool_limits(limits=1):
        _main()


def _main() -> None:
    import numba

    rng = np.random.default_rng(0)
    model = PlantModel.nominal()
    config = tune(model).config
    m = stabilizer_matrices(config)
    # the timed run saturates: peak force limited to 0.8 N per actuator against the 0.5 Hz, 0.5 mm motion (about 1 N each)
    config_sat = config.replace(f_peak_n=0.8, f_rms_n=0.8)
    m_sat = stabilizer_matrices(config_sat)
    plant = loop_plant(model, FS)
    n = int(DURATION_S * FS)
    w = _disturbance(n, rng)
    sensor = SensorModel(noise_std_m=3e-6, quantization_m=2.0**-23, coloured_std_m=1.5e-6, coloured_corner_hz=5.0)
    run_closed_loop(plant, m_sat, w[:100], sensor, rng=rng)  # compile / load cache
    load = os.getloadavg()
    print(f"replay of {DURATION_S:.0f} s at {FS:.0f} Hz ({n} steps), nominal plant, tuned stabilizer; "
          f"numba threads {numba.get_num_threads()}, BLAS threads 1; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print("  (times: median and best of 7 runs of the full 60 s)")
    t_draw, b_draw = _repeat(lambda: sensor.draw(n, rng, FS))
    t_rep, b_rep = _repeat(lambda: run_closed_loop(plant, m_sat, w, sensor, rng=rng))
    out = run_closed_loop(plant, m_sat, w, sensor, rng=np.random.default_rng(1))
    noise = sensor.noise(n, np.random.default_rng(1), FS)
    t_kernel, b_kernel = _repeat(lambda: run_closed_loop(plant, m_sat, w, sensor, noise=noise))
    print(f"  ours  sensor-noise draw alone (1.2 M standard normals, compiled fill):    {t_draw * 1e3:7.1f} ms "
          f"(best {b_draw * 1e3:.1f})")
    print(f"  ours  closed loop alone, noise given (saturation, anti-windup, thermal, quantization): "
          f"{t_kernel * 1e3:7.1f} ms (best {b_kernel * 1e3:.1f}) = {t_kernel / n * 1e9:5.1f} ns/step")
    print(f"  ours  REPLAY = noise draw + closed loop with the noise formed in the loop:  {t_rep * 1e3:7.1f} ms "
          f"(best {b_rep * 1e3:.1f}) -> {DURATION_S / t_rep:,.0f}x real time (best {DURATION_S / b_rep:,.0f}x; "
          f"target >= 1000x: {'met' if DURATION_S / t_rep >= 1000 else 'NOT met'})")
    print(f"  saturated samples in this run (peak force limited to 0.8 N): {out.saturated.mean():.1%}")
    # predict() end to end on the same motion (plant sampling, controller matrices, metrics, verdict)
    dist = Disturbance(np.arange(n) / FS, w, w, FS, True, sensor, (1.0, 1.0), "bench")
    predict(dist, model, config_sat, draws=None)
    t_pred, b_pred = _repeat(lambda: predict(dist, model, config_sat, rng=rng, draws=None), 5)
    print(f"  ours  predict() end to end, one draw (+ ZOH sampling, matrices, metrics, verdict): {t_pred * 1e3:7.1f} ms "
          f"(best {b_pred * 1e3:.1f}) -> {DURATION_S / t_pred:,.0f}x real time")
    # the Monte Carlo: 50 draws of the same 60 s, parallel over draws (threads; kernels release the GIL)
    mc_one = lambda workers: monte_carlo(dist, model, m_sat, sensor, Spec(), draws=Draws(50, 1),  # noqa: E731
                                         workers=workers)
    mc_one(2)
    t_mc1, b_mc1 = _repeat(lambda: mc_one(1), 3)
    t_mc, b_mc = _repeat(lambda: mc_one(default_workers()), 3)
    print(f"  ours  MONTE CARLO, 50 sensor-noise draws, 1 thread:  {t_mc1:6.2f} s (best {b_mc1:.2f}) "
          f"= {t_mc1 / 50 * 1e3:.1f} ms/draw vs one replay {t_rep * 1e3:.1f} ms")
    print(f"  ours  MONTE CARLO, 50 sensor-noise draws, {default_workers()} threads: {t_mc:6.2f} s (best {b_mc:.2f}) "
          f"-> {t_mc1 / t_mc:.2f}x the 1-thread speed; target <= 2 s: {'met' if t_mc <= 2.0 else 'NOT met'}")
    unc = _with_sigmas(model)
    predict(dist, unc, config_sat, draws=Draws(2, 2))
    t_mcp, b_mcp = _repeat(lambda: predict(dist, unc, config_sat, draws=Draws(10, 5)), 3)
    print(f"  ours  predict() end to end, 10 noise x 5 plant draws (2 % sigmas; T_m redrawn), {default_workers()} "
          f"threads: {t_mcp:6.2f} s (best {b_mcp:.2f})")
    # the extraction pre-step: fixed-gain Kalman filter + RTS smoother + T, both DOF (reference run)
    kms = [kalman_model(dof, FS, 1e-7, 10.0, blocked=True) for dof in (model.tau, model.phi)]
    sss = [steady_state(km) for km in kms]
    y_ref = w * SCALE

    def extract(sl):
        return [tool_motion(kms[j], fixed_gain_smoother(kms[j], sss[j], y_ref[sl, j])) for j in range(2)]

    extract(slice(0, 100))
    t_filter, b_filter = _repeat(lambda: extract(slice(0, n)))
    print(f"  ours  extraction pre-step: Kalman filter + RTS smoother + T, 2 DOF (reference run): "
          f"{t_filter * 1e3:7.1f} ms (best {b_filter * 1e3:.1f}) -> {DURATION_S / t_filter:,.0f}x real time")
    t_all = t_rep + t_filter
    print(f"  ours  extraction + replay together: {t_all * 1e3:.1f} ms -> {DURATION_S / t_all:,.0f}x real time "
          f"(best {DURATION_S / (b_rep + b_filter):,.0f}x)")
    print(f"  machine load now: a dependent multiply-add chain takes {_chain_ns():.2f} ns/iteration "
          "(4 cycles, about 1.9 ns, on an idle core of this 2.1 GHz machine); "
          f"load average {os.getloadavg()[0]:.2f}")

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
          f"  -> ours (closed loop, noise given) is {t_dlsim / t_kernel:.1f}x faster; max rel. difference of y {rel:.1e}")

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
          f"  -> ours (closed loop, noise given) is {t_py / t_kernel:,.0f}x faster (max rel. difference {rel_py:.1e})")
    print(f"  Python loop, filterpy predict/update, 2 DOF (scaled, filter only):    {t_fp:8.1f} s"
          f"  -> ours (filter + smoother) is {t_fp / t_filter:,.0f}x faster")


if __name__ == "__main__":
    main()
