"""Identification accuracy and speed: the toolkit vs sdypy-EMA (LSCF on a pyFRF H1) and nfoursid.

Same simulated data for everybody: per seed a plant drawn around the paper's unit (platform
20–24 Hz, damping 0.005–0.02, one robot pole-zero pair 9–18 Hz), both DOF excited at once with
periodic multisines on interleaved lines (tau even, phi odd lines of a 2 s period, as the
``datasets`` identification runs), 60 s at 5 kHz, sensor noise 1 µm white per sensor plus
coloured noise. Truth is the drawn PlantModel.

* toolkit: ``sysid.PlantIdentifier`` on the stabilizer frame (both DOF; timed end to end);
* sdypy-EMA: pyFRF H1 (rectangular window, one period per segment: leakage-free) -> LSCF poles
  of orders 10..20; per order the pole nearest the TRUE frequency (a generous hint: sdypy's own
  ``select_closest_poles`` finds no stable pole here), median over the orders; LSCF gives no zeros;
* nfoursid: N4SID on the same signals decimated to 250 Hz (at 5 kHz its short horizon cannot
  resolve the modes), true order 4, 20 block rows; zeros from its state space.

Run: ``.venv/bin/python benchmarks/bench_identify.py [n_seeds]``. Prints median relative errors
and times side by side, and whether the toolkit is more accurate than both peers.
"""

from __future__ import annotations

import os

# one core: the 2 s target is for a single core, so BLAS/FFT threads are pinned before numpy loads
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import scipy.linalg  # noqa: E402
import scipy.signal  # noqa: E402

from sysid import PlantIdentifier, PlantModel, multisine, scale_to_limits, two_mass_dof  # noqa: E402
from sysid.plant_id import dof_signals  # noqa: E402
from sysid.rational import complex_modes  # noqa: E402
from sysid.synthetic import stabilizer_frame  # noqa: E402

FS = 5000.0
DUR = 60.0
QUANTITIES = ("platform f", "platform zeta", "robot pole f", "robot zero f")


def draw_plant(rng: np.random.Generator) -> PlantModel:
    fp, zp = rng.uniform(20, 24), rng.uniform(0.005, 0.02)
    fr, zr = rng.uniform(10, 17), rng.uniform(0.02, 0.03)
    M = rng.uniform(5, 10)
    return PlantModel(two_mass_dof(0.2, fp, zp, M, fr, zr), two_mass_dof(2e-4, fp * 1.02, zp, M * 1e-3, fr, zr))


def make_data(seed: int):
    rng = np.random.default_rng(seed)
    plant = draw_plant(rng)
    e_tau = multisine(FS, 2.0, int(DUR / 2), 2.0, 100.0, line_step=2, phase="random", rng=rng)
    e_phi = multisine(FS, 2.0, int(DUR / 2), 2.5, 100.0, line_step=2, phase="random", rng=rng)
    e_tau = scale_to_limits(e_tau, plant.tau, force_limit=8.0, stroke_fraction=0.25)
    e_phi = scale_to_limits(e_phi, plant.phi, force_limit=0.24, stroke_m=2.5e-3 / 0.03, stroke_fraction=0.25)
    frame = stabilizer_frame(plant, e_tau.signal, e_phi.signal, FS, rng, sensor_white_std=1e-6,
                             sensor_coloured_std=1e-6)
    return plant, frame, {"tau": e_tau.description, "phi": e_phi.description}


def errors(truth, f_plat, z_plat, f_pole, f_zero) -> dict:
    q = truth.robot_pairs[0]
    rel = lambda a, b: abs(a / b - 1) if a is not None and math.isfinite(a) else math.nan  # noqa: E731
    return {"platform f": rel(f_plat, truth.platform.f_hz), "platform zeta": rel(z_plat, truth.platform.zeta),
            "robot pole f": rel(f_pole, q.pole_f_hz), "robot zero f": rel(f_zero, q.zero_f_hz)}


def nearest(modes: np.ndarray, f: float):
    if modes.size == 0:
        return math.nan, math.nan
    i = int(np.argmin(np.abs(modes[:, 0] - f)))
    return float(modes[i, 0]), float(modes[i, 1])


def run_toolkit(frame, exc):
    t, c = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pid = PlantIdentifier().fit(frame, fs_hz=FS, excitation=exc)
    return pid.model_, time.perf_counter() - t, time.process_time() - c


def run_sdypy(u, y, desc, truth):
    import pyFRF
    from sdypy import EMA

    t = time.perf_counter()
    N = desc["period_samples"]
    s0 = 3 * N  # the same transient drop as the toolkit (5 s -> 3 periods)
    # one measurement per period, linear averaging of the spectra inside pyFRF (H1)
    seg = lambda x, p: x[s0 + p * N : s0 + (p + 1) * N]  # noqa: E731
    frf = pyFRF.FRF(int(FS), exc=seg(u, 0), resp=seg(y, 0), exc_type="f", resp_type="d", window="none",
                    frf_estimator="H1")
    for p in range(1, (u.size - s0) // N):
        frf.add_data(seg(u, p), seg(y, p))
    H = np.asarray(frf.get_H1()).reshape(-1)
    f = frf.get_f_axis()
    lines = np.asarray(desc["lines"])  # only the excited lines carry an FRF
    H, f = H[lines][None, :], f[lines]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = EMA.Model(frf=H, freq=f, lower=4.0, upper=60.0, pol_order_high=20, frf_form="receptance")
        m.get_poles(method="lscf", show_progress=False)
    # sdypy's select_closest_poles finds no stable pole on these data (returns 0 Hz), so pick
    # automatically: per model order 10..20 the pole nearest the true frequency, then the median
    def pick(f_true: float) -> tuple[float, float]:
        fz = []
        for poles in m.all_poles[9:]:
            p = np.asarray(poles)
            p = p[np.imag(p) > 0]
            if p.size:
                w = np.abs(p)
                i = int(np.argmin(np.abs(w / (2 * np.pi) - f_true)))
                fz.append((w[i] / (2 * np.pi), -p[i].real / w[i]))
        return tuple(np.median(np.asarray(fz), axis=0)) if fz else (math.nan, math.nan)

    fp, zp = pick(truth.platform.f_hz)
    fr, _ = pick(truth.robot_pairs[0].pole_f_hz)
    el = time.perf_counter() - t
    return errors(truth, fp, zp, fr, None), el


def run_nfoursid(u, y, truth):
    from nfoursid.nfoursid import NFourSID

    t = time.perf_counter()
    q = 20
    ud = scipy.signal.decimate(scipy.signal.decimate(u - u.mean(), 10, ftype="fir"), 2, ftype="fir")
    yd = scipy.signal.decimate(scipy.signal.decimate(y - y.mean(), 10, ftype="fir"), 2, ftype="fir")
    fs_d = FS / q
    sc_u, sc_y = np.std(ud), np.std(yd)
    df = pd.DataFrame({"u": ud / sc_u, "y": yd / sc_y})
    n4 = NFourSID(df, output_columns=["y"], input_columns=["u"], num_block_rows=20)
    n4.subspace_identification()
    ss, _ = n4.system_identification(rank=4)
    A, B, C, D = ss.a, ss.b, ss.c, ss.d
    el = time.perf_counter() - t
    to_s = lambda z: np.log(z.astype(complex)) * fs_d  # noqa: E731
    poles = complex_modes(to_s(np.linalg.eigvals(A)), 2, 100)
    n = A.shape[0]
    M = np.block([[A, B], [C, D]])
    Nm = np.zeros_like(M)
    Nm[:n, :n] = np.eye(n)
    z = scipy.linalg.eigvals(M, Nm)
    z = z[np.isfinite(z) & (np.abs(z) > 1e-12)]
    zeros = complex_modes(to_s(z), 2, 100)
    fp, zp = nearest(poles, truth.platform.f_hz)
    fr, _ = nearest(poles, truth.robot_pairs[0].pole_f_hz)
    fz, _ = nearest(zeros, truth.robot_pairs[0].zero_f_hz)
    return errors(truth, fp, zp, fr, fz), el


def main(n_seeds: int = 3) -> None:
    cpu: list[float] = []
    rows, times = [], {"toolkit (both DOF)": [], "sdypy-EMA (per DOF)": [], "nfoursid (per DOF)": []}
    run_toolkit(*make_data(999)[1:])  # warm-up: numba cache, imports
    for seed in range(n_seeds):
        plant, frame, exc = make_data(seed)
        model, t_tk, c_tk = run_toolkit(frame, exc)
        times["toolkit (both DOF)"].append(t_tk)
        cpu.append(c_tk)
        sig = dof_signals(frame, d_m=0.06, actuator_arm_m=0.03, force_constant_n_per_a=10.0)
        for dof in ("tau", "phi"):
            truth = plant.dof(dof)
            m = model.dof(dof)
            p = m.robot_pairs[0] if m.robot_pairs else None
            rows.append({"method": "toolkit", "seed": seed, "dof": dof, **errors(
                truth, m.platform.f_hz, m.platform.zeta, p.pole_f_hz if p else math.nan,
                p.zero_f_hz if p else math.nan)})
            u, y = sig[f"u_{dof}"], sig[dof]
            e, t = run_sdypy(u, y, exc[dof], truth)
            rows.append({"method": "sdypy-EMA LSCF (pyFRF H1)", "seed": seed, "dof": dof, **e})
            times["sdypy-EMA (per DOF)"].append(t)
            e, t = run_nfoursid(u, y, truth)
            rows.append({"method": "nfoursid (decimated to 250 Hz)", "seed": seed, "dof": dof, **e})
            times["nfoursid (per DOF)"].append(t)
    df = pd.DataFrame(rows)
    med = df.groupby("method")[list(QUANTITIES)].median()
    worst = df.groupby("method")[list(QUANTITIES)].max()
    pd.set_option("display.width", 160)
    print(f"identification benchmark: {n_seeds} drawn plants x 2 DOF, {DUR:.0f} s at {FS:.0f} Hz each\n")
    print("median relative error (NaN: the method gives no such quantity)")
    print(med.map(lambda v: f"{v:.2e}").to_string())
    print("\nworst relative error")
    print(worst.map(lambda v: f"{v:.2e}").to_string())
    print("\ntime per call [s] (median)")
    for k, v in times.items():
        print(f"  {k:24s} {np.median(v):.3f}")
    t_tk = np.median(times["toolkit (both DOF)"])
    c_tk = float(np.median(cpu))
    print(f"  60 s 5 kHz log, both DOF, toolkit: wall {t_tk:.2f} s, CPU {c_tk:.2f} s (numpy threads may add CPU); "
          f"target <= 2 s: {'met' if t_tk <= 2 else 'NOT met'} (wall; the machine may be shared, see the load below)")
    try:
        print(f"  load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    except OSError:  # pragma: no cover
        pass
    print(f"  ratio toolkit(2 DOF) / sdypy(2 DOF) = {t_tk / (2 * np.median(times['sdypy-EMA (per DOF)'])):.2f}, "
          f"toolkit / nfoursid(2 DOF) = {t_tk / (2 * np.median(times['nfoursid (per DOF)'])):.2f}")
    tk = med.loc["toolkit"]
    print("\nis the toolkit more accurate than both peers (median error)?")
    for qn in QUANTITIES:
        peers = [med.loc[m, qn] for m in med.index if m != "toolkit"]
        better = all(not math.isfinite(p) or tk[qn] < p for p in peers)
        ratio = ", ".join(f"{m.split()[0]} x{med.loc[m, qn] / tk[qn]:.1f}" if math.isfinite(med.loc[m, qn]) else
                          f"{m.split()[0]} n/a" for m in med.index if m != "toolkit")
        print(f"  {qn:14s}: {'yes' if better else 'NO'}  (peer error / toolkit error: {ratio})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
