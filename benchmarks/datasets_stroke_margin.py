"""Platform stroke of the stabilized scenarios over truth draws: how close do they come to the hard stops?

For each scenario and each seed ``N`` this runs what ``esu simulate SCENARIO --seed N`` runs (truth
parameters drawn from ``N``, the default stabilizer ``controller.tune(PlantModel.nominal())``) and
reads the truth summary: ``stroke_max_m`` = max over the run of ``|s| + r_a |psi|`` (the platform's
excursion at the actuator points, the hard stops sit at ``RigConfig.stroke_m`` = 2.5 mm), the
blocked-equivalent flange drop (``-flange_tau_min_m``) and the true max ``|e_tau|``. It also runs the
soft corner of the documented ranges (every joint stiffness at 0.85x its nominal, the joint dampers
at 0.8x; the rest nominal), which bounds the quasi-static sag that sets the stroke.

Run: ``.venv/bin/python benchmarks/datasets_stroke_margin.py [--seeds 0-11] [--scenarios ...]``
(about 3-5 s per 7 s run on the shared 2-core machine).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from datasets import PARAM_RANGES, RigConfig, TruthParams, get_scenario, simulate

STABILIZED = ("horizontal_003mps_stabilized", "horizontal_1mps_stabilized", "push_stabilized")


def soft_corner() -> TruthParams:
    """Nominal truth with every joint stiffness and joint damper at the low end of its range in
    :data:`datasets.PARAM_RANGES` (0.85 K, 0.8 of both Rayleigh terms): the most sag, the least damping."""
    names = ("joint_stiffness_nm_per_rad", "joint_damping_s", "joint_damping_alpha_per_s")
    values = {}
    for name in names:
        nom, lo = PARAM_RANGES[name][:2]
        values[name] = tuple(lo * v for v in nom) if isinstance(nom, tuple) else lo * nom
    return dataclasses.replace(TruthParams.nominal(), **values)


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-11", help="seeds, e.g. 0-11 or 1,5,9 (default 0-11)")
    ap.add_argument("--scenarios", nargs="+", default=list(STABILIZED))
    ap.add_argument("--push-force", type=float, default=None, help="override the scenario's push [N]")
    args = ap.parse_args()
    stroke = RigConfig().stroke_m
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}; hard stops at {stroke * 1e3:.2f} mm")
    for name in args.scenarios:
        sc = get_scenario(name)
        if args.push_force is not None and sc.push_force_n > 0:
            sc = dataclasses.replace(sc, push_force_n=args.push_force)
        rows = []
        t0 = time.perf_counter()
        for seed in _seeds(args.seeds):
            s = simulate(sc, seed).truth["summary"]
            rows.append((f"seed {seed}", s))
        rows.append(("soft corner", simulate(sc, 0, truth=soft_corner()).truth["summary"]))
        wall = time.perf_counter() - t0
        print(f"\n{name} (push {sc.push_force_n:g} N), {len(rows)} runs in {wall:.0f} s")
        print(f"  {'truth':<12} {'stroke [mm]':>11} {'drop [mm]':>9} {'max|e_tau| [um]':>15}  stops")
        for label, s in rows:
            hit = "TOUCHED" if s["stroke_max_m"] >= stroke else ""
            print(f"  {label:<12} {s['stroke_max_m'] * 1e3:11.3f} {-s['flange_tau_min_m'] * 1e3:9.3f} "
                  f"{s['e_tau_max_abs_m'] * 1e6:15.1f}  {hit}")
        st = np.array([s["stroke_max_m"] for label, s in rows if label.startswith("seed")])
        print(f"  seeds: stroke min/median/max {st.min() * 1e3:.3f} / {np.median(st) * 1e3:.3f} / "
              f"{st.max() * 1e3:.3f} mm, stops touched in {int(np.sum(st >= stroke))} of {st.size}; "
              f"soft corner {rows[-1][1]['stroke_max_m'] * 1e3:.3f} mm")


if __name__ == "__main__":
    main()
