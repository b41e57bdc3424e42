"""Study (run once, not a test): does the Monte Carlo band cover the truth on unseen simulator rigs?

For each of ``--rigs`` rigs (truth seeds 9100, 9101, ...; no shipped log uses them) and each of the
three scenarios (0.03 m/s, 1 m/s, push), the simulator makes a reference run and a stabilized run
(run seeds 9300 + 100 i + j), and an open-loop identification run at pose b. The toolkit then does
what ``esu validate`` does:

* identify the plant from the identification run (``esu.workflows.identify_model``);
* reference path: the disturbance of the reference run, replayed under the controller that ran in
  the stabilized run (``replay.predict``, default 10 noise x 5 plant draws);
* stabilized path: the disturbance reconstructed from the stabilized run itself (Kalman, the
  reference run's sensor model), replayed under its own controller;

and compares the predicted band of max |e_tau| with the truth of the stabilized run (``/esu/truth``).
It also compares the sensor-noise estimates with the simulator's truth.

Targets (issue 12): truth inside the 5-95 % band in >= 85 % of cases, median within 10 % of the
truth in >= 80 %, sensor-noise estimates inside 3 sigma of the truth in >= 90 %.

Run: ``.venv/bin/python benchmarks/study_replay_coverage.py [--rigs 10] [--json out.json]``
(about a minute per rig on the 2-core machine).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

SCENARIOS = ("horizontal_003mps", "horizontal_1mps", "push")
TRUTH_SEED0 = 9100
RUN_SEED0 = 9300


def _sim_log(name: str, seed: int, truth_seed: int, out: Path, controller=None):
    import datasets
    from logging_io import read_log

    kw = {} if controller is None else {"controller_config": controller}
    path = datasets.simulate(name, seed, truth_seed=truth_seed, **kw).write(out / f"{name}_{seed}.mcap")
    return read_log(path)


def study_rig(i: int, out: Path, controller, say=print) -> dict:
    from controller.config import ControllerConfig
    from replay.disturbance import disturbance_from_log
    from esu.workflows import NamedLog, identify_model
    from replay.predict import predict
    from replay.validation import validate_prediction

    ts = TRUTH_SEED0 + i
    ident = _sim_log("ident_open_pose_b", RUN_SEED0 + 100 * i, ts, out)
    model, label = identify_model([NamedLog(f"ident rig {i}", ident)])
    rows = []
    sensors = []
    for j, sc in enumerate(SCENARIOS):
        seed = RUN_SEED0 + 100 * i + 1 + j
        ref = _sim_log(f"{sc}_reference", seed, ts, out)
        stab = _sim_log(f"{sc}_stabilized", seed, ts, out, controller)
        cfg = ControllerConfig.from_dict(stab.config["controller"])
        d_ref = disturbance_from_log(ref, model, source=f"{sc} reference", noise_logs=[("ident", ident)])
        d_stab = disturbance_from_log(stab, model, sensor=d_ref.sensor, source=f"{sc} stabilized")
        truth_p = ref.truth["params"]
        sensors.append({"rig": i, "scenario": sc, "sensor": d_ref.sensor.to_dict(), "corner_truth_hz": 5.0,
                        "truth_white_m": truth_p["sensor_white_noise_m"],
                        "truth_coloured_m": truth_p["sensor_coloured_noise_m"]})
        for path, dist in (("reference", d_ref), ("stabilized", d_stab)):
            p = predict(dist, model, cfg)
            v = validate_prediction(p, stab, name=sc)
            med, lo, hi = v.predicted_band
            t = v.truth.max_abs
            rows.append({"rig": i, "scenario": sc, "path": path, "median_um": med, "p05_um": lo, "p95_um": hi,
                         "truth_um": t, "in_band": bool(lo <= t <= hi), "median_dev_percent": 100 * (med / t - 1),
                         "p_exceed_20um": p.mc.p_exceed("max |e_tau|"), "verdict": p.verdict.label,
                         "truth_rms_um": v.truth.rms, "median_rms_um": v.predicted_true.rms})
            say(f"rig {i} {sc:18s} {path:10s} band {lo:6.2f} .. {med:6.2f} .. {hi:6.2f} µm  truth {t:6.2f}  "
                f"{'IN ' if lo <= t <= hi else 'OUT'} median {100 * (med / t - 1):+5.1f} %")
    return {"rows": rows, "sensors": sensors, "model": label}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rigs", type=int, default=10)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--json", help="write all rows to this file")
    a = ap.parse_args()
    from controller.tuning import tune
    from sysid.model import PlantModel

    controller = tune(PlantModel.nominal()).config  # what the simulator runs by default, tuned once
    rows, sensors = [], []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.first, a.first + a.rigs):
            r = study_rig(i, Path(tmp), controller)
            rows += r["rows"]
            sensors += r["sensors"]
            for f in Path(tmp).glob("*.mcap"):
                f.unlink()
    n = len(rows)
    in_band = sum(r["in_band"] for r in rows)
    within = sum(abs(r["median_dev_percent"]) <= 10 for r in rows)
    print(f"\n{a.rigs} rigs x {len(SCENARIOS)} scenarios x 2 paths = {n} cases ({time.perf_counter() - t0:.0f} s)")
    print(f"truth inside the 5-95 % band: {in_band}/{n} = {in_band / n:.0%} (target >= 85 %)")
    print(f"median within 10 % of the truth: {within}/{n} = {within / n:.0%} (target >= 80 %)")
    for path in ("reference", "stabilized"):
        sub = [r for r in rows if r["path"] == path]
        dev = np.array([r["median_dev_percent"] for r in sub])
        print(f"  {path:10s}: in band {sum(r['in_band'] for r in sub)}/{len(sub)}, within 10 % "
              f"{int(np.sum(np.abs(dev) <= 10))}/{len(sub)}, median deviation {np.median(dev):+.1f} % "
              f"(range {dev.min():+.1f} .. {dev.max():+.1f} %)")
    # sensor-noise estimates (each reference run: its own stillness + the identification run) vs the truth
    z_rows = []
    for s in sensors:
        x = s["sensor"]
        for key, truth in (("noise_std_m", s["truth_white_m"]), ("coloured_std_m", s["truth_coloured_m"]),
                           ("coloured_corner_hz", s["corner_truth_hz"])):
            sd = x.get(key + "_std")
            z_rows.append((key, (x[key] - truth) / sd if sd else float("inf")))
    for key in ("noise_std_m", "coloured_std_m", "coloured_corner_hz"):
        z = np.array([v for k, v in z_rows if k == key])
        print(f"sensor {key:18s}: inside 3 sigma of the truth {int(np.sum(np.abs(z) <= 3))}/{z.size}, "
              f"inside 2 sigma {int(np.sum(np.abs(z) <= 2))}/{z.size}, median z {np.median(z):+.2f}")
    z = np.array([v for _, v in z_rows])
    print(f"sensor, all parameters: inside 3 sigma {int(np.sum(np.abs(z) <= 3))}/{z.size} = "
          f"{np.mean(np.abs(z) <= 3):.0%} (target >= 90 %)")
    if a.json:
        Path(a.json).write_text(json.dumps({"rows": rows, "sensors": sensors}, indent=1))


if __name__ == "__main__":
    main()
