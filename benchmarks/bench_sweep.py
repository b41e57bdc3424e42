"""Sweep throughput: cases per second serially and on a 2-worker Dask LocalCluster.

The study: the shipped reference run ``horizontal_1mps_reference`` (first ``--seconds`` s), the paper
controller tuned on the nominal plant, ``--draws`` Monte Carlo draws per case, axes
``controller.kp_scale`` (``--kp`` values) x ``plant.extra_delay_s`` (2) x ``sensor.noise_scale`` (2).
Each executor writes into its own fresh directory (nothing is resumed); the serial run starts with
the kernels compiled but no log read, as a fresh worker does when numba's cache is warm. Reported: wall time and
cases/s serially, on the cluster with and without its start-up, the scaling efficiency
(speed-up / 2), the serial time with BLAS's default threads, the resident memory per worker after the run, and the per-case cost.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--kp 16] [--seconds 1.0] [--draws 2x1]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from esu.workflows.sweep import parse_study, run_study

REF = Path(__file__).resolve().parents[1] / "datasets" / "data" / "horizontal_1mps_reference.mcap"


def _study(n_kp: int, seconds: float, draws: str):
    kp = ", ".join(f"{0.85 + 0.3 * i / max(1, n_kp - 1):.4f}" for i in range(n_kp))
    text = f"""[study]
name = "bench"
logs = ["{REF}"]
draws = "{draws}"
duration_s = {seconds}
[axes]
"controller.kp_scale" = [{kp}]
"plant.extra_delay_s" = [0.0, 5e-5]
"sensor.noise_scale" = [1.0, 2.0]
"""
    return parse_study(text, path="bench.toml")


def _rss_mb() -> float:
    import psutil

    return psutil.Process(os.getpid()).memory_info().rss / 2**20


def _forget() -> None:
    from esu.workflows.sweep import evaluate as ev

    ev._read.cache_clear()
    ev._base_disturbance.cache_clear()
    ev._varied_disturbance.cache_clear()


def _unlimited(study, case):
    """evaluate_case with BLAS's default thread count (run_study's serial loop limits it to 1)."""
    from threadpoolctl import threadpool_limits

    from esu.workflows.sweep import evaluate_case

    with threadpool_limits(limits=os.cpu_count()):
        return evaluate_case(study, case)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kp", type=int, default=16)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--draws", default="2x1")
    a = ap.parse_args()
    from distributed import Client, LocalCluster

    study = _study(a.kp, a.seconds, a.draws)
    n = len(study.cases())
    print(f"study: {n} cases, {a.seconds} s of {REF.name}, draws {a.draws}; load average {os.getloadavg()[0]:.1f}")
    # warm-up: compile the replay kernels once (numba), then forget the read logs, so the serial run pays
    # what each worker pays (one read and fit per log) but not the compilation
    from esu.workflows.sweep import evaluate as ev

    ev.evaluate_case(study, study.cases()[0])
    _forget()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        s = run_study(study, Path(tmp) / "serial")
        t_serial = time.perf_counter() - t0
        _forget()
        t0 = time.perf_counter()
        serial_default = run_study(study, Path(tmp) / "serial_blas", evaluate=_unlimited)
        t_blas = time.perf_counter() - t0
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, memory_limit="1GiB",
                               dashboard_address=":0")
        client = Client(cluster)
        t_start = time.perf_counter() - t0
        t1 = time.perf_counter()
        cold = run_study(study, Path(tmp) / "dask_cold", client=client)
        t_cold = time.perf_counter() - t1
        client.run(_forget)  # workers keep their compiled kernels, forget the logs: like the serial run
        t1 = time.perf_counter()
        d = run_study(study, Path(tmp) / "dask", client=client)
        t_dask = time.perf_counter() - t1
        same = cold.table.equals(s.table)
        rss = client.run(_rss_mb)
        client.close()
        cluster.close()
        same = same and s.table.equals(d.table)
    print(f"serial: {t_serial:.2f} s = {n / t_serial:.2f} cases/s ({t_serial / n * 1e3:.0f} ms per case; kernels "
          "compiled before, log read and fitted in the run)")
    print(f"serial with BLAS's default threads ({os.cpu_count()} cores): {t_blas:.2f} s = {n / t_blas:.2f} cases/s "
          f"= {t_blas / t_serial:.2f}x the time with 1 thread (run_study's serial path uses 1)")
    print(f"2-worker LocalCluster: start-up {t_start:.2f} s; first run (workers compile the kernels) {t_cold:.2f} s "
          f"= {n / t_cold:.2f} cases/s; warm run {t_dask:.2f} s = {n / t_dask:.2f} cases/s; "
          f"start-up + first run {n / (t_cold + t_start):.2f} cases/s")
    sp = t_serial / t_dask
    same = same and serial_default.table.equals(s.table)
    print(f"speed-up vs serial {sp:.2f}x = scaling efficiency {sp / 2:.0%} (2 workers); tables identical: {same}")
    print("memory per worker after the run: " + ", ".join(f"{v:.0f} MB" for v in rss.values()))
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
