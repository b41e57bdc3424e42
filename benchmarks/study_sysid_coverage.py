"""Are sysid's reported standard deviations honest on the truth simulator? A coverage study.

For each shipped identification scenario (open loop at poses a/b/c, closed loop at pose b) and
each seed ``s`` the simulator is run with ``truth_seed = s`` (a new rig drawn from the parameter
ranges) and noise seed ``1000 + s``, at the shipped duration; ``sysid.plant_id.identify_log``
identifies it and every estimate is compared with the simulator's exact linearization
(``run.truth["plant_model"]``): ``z = (estimate - truth) / sigma`` for the platform f and zeta
and, per observable truth pair (pole/zero separation > 0.3 %), its pole/zero f and zeta.

Run: ``.venv/bin/python benchmarks/study_sysid_coverage.py [n_seeds] [--jobs J] [--out FILE.json]
[--scenarios a,b,...] [--first S]``. ``--shipped-rig --seeds 1,2,3`` instead re-runs each scenario's
*shipped* rig (its ``truth_seed`` and logged controller) with the given noise seeds (e.g.
"seeds 1-5" of the closed-loop design); ``--shipped`` identifies the shipped logs themselves. Prints per scenario and quantity the coverage at 1/2/3 sigma,
the worst |z|, missed and spurious pairs; writes every row to ``--out`` (default
``/tmp/sysid_coverage.json``).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import multiprocessing  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

SCENARIOS = ("ident_open_pose_a", "ident_open_pose_b", "ident_open_pose_c", "ident_closed_loop")
OBSERVABLE = 3e-3
#: an estimated pair matches a truth pair when its pole is within this relative distance
MATCH = 0.05


def one_run(args: tuple[str, int, dict]) -> dict:
    """Simulate ``scenario`` with truth seed ``s`` and identify it; the z-score rows."""
    import datasets
    from sysid import PlantModel
    from sysid.plant_id import identify_log

    scenario, s, params = args
    params = dict(params)
    t0 = time.perf_counter()
    if params.pop("shipped", False):
        run = datasets.load(scenario)  # the shipped log itself
        s = int(run.config["seed"])
    elif params.pop("shipped_rig", False):
        # the shipped rig and controller, noise seed s
        from controller import ControllerConfig

        cfg = datasets.load(scenario).config
        ctl = cfg.get("controller")
        run = datasets.simulate(scenario, s, truth_seed=cfg["truth_seed"],
                                controller_config=ControllerConfig.from_dict(ctl) if ctl else None)
    else:
        run = datasets.simulate(scenario, 1000 + s, truth_seed=s)
    t1 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            pid = identify_log(run, name=f"{scenario}/{s}", **params)
        except Exception as exc:  # noqa: BLE001 - a study records failures
            return {"scenario": scenario, "seed": s, "error": f"{type(exc).__name__}: {exc}"}
    t2 = time.perf_counter()
    truth = PlantModel.from_dict(run.truth["plant_model"])
    rows = []
    dofs = {}
    for dof in ("tau", "phi"):
        m, t = pid.model_.dof(dof), truth.dof(dof)
        idf = pid.dof_[dof]

        def row(q, est, sd, true):
            rows.append({"dof": dof, "q": q, "est": est, "sd": sd, "true": true,
                         "z": (est - true) / sd if sd > 0 else math.inf, "rel": est / true - 1})

        row("platform f", m.platform.f_hz, m.platform.f_hz_std, t.platform.f_hz)
        row("platform zeta", m.platform.zeta, m.platform.zeta_std, t.platform.zeta)
        obs = [p for p in t.robot_pairs if abs(p.pole_f_hz / p.zero_f_hz - 1) > OBSERVABLE]
        used = set()
        missed = []
        for q in obs:
            cand = [(abs(math.log(p.pole_f_hz / q.pole_f_hz)), i) for i, p in enumerate(m.robot_pairs) if i not in used]
            if not cand or min(cand)[0] > MATCH:
                missed.append(q.pole_f_hz)
                continue
            i = min(cand)[1]
            used.add(i)
            p = m.robot_pairs[i]
            tag = f"pair {q.pole_f_hz:.0f}Hz"
            row("pole f", p.pole_f_hz, p.pole_f_hz_std, q.pole_f_hz)
            row("pole zeta", p.pole_zeta, p.pole_zeta_std, q.pole_zeta)
            row("zero f", p.zero_f_hz, p.zero_f_hz_std, q.zero_f_hz)
            row("zero zeta", p.zero_zeta, p.zero_zeta_std, q.zero_zeta)
            rows[-4]["pair"] = rows[-3]["pair"] = rows[-2]["pair"] = rows[-1]["pair"] = tag
        spurious = [(p.pole_f_hz, p.zero_f_hz) for i, p in enumerate(m.robot_pairs) if i not in used]
        v = idf.validation_
        dofs[dof] = {
            "order": idf.order_, "n_observable": len(obs), "missed": missed, "spurious": spurious,
            "reduced_chi2": idf.fits_[idf.order_].reduced_chi2,
            "chi2_by_order": {k: f.reduced_chi2 for k, f in idf.fits_.items()},
            "bic_by_order": {k: f.bic(idf.frf_.f_hz.size) for k, f in idf.fits_.items()},
            "nrmse_by_order": dict(idf.validation_by_order_),
            "auto_outside": None if v is None else v.frac_auto_outside,
            "cross_outside": None if v is None else v.frac_cross_outside,
            "order_reason": idf.order_reason_, "warnings": list(idf.warnings_),
            "truth_pairs": [(p.pole_f_hz, p.pole_zeta, p.zero_f_hz, p.zero_zeta) for p in t.robot_pairs],
        }
    return {"scenario": scenario, "seed": s, "rows": rows, "dofs": dofs, "sim_s": t1 - t0, "id_s": t2 - t1,
            "n_warnings": len(caught)}


def coupled(r: dict, dof: str) -> bool:
    """Whether sysid warned that the other DOF's mode lies inside this DOF's platform resonance."""
    return any("other DOF's mode" in w for w in r["dofs"][dof]["warnings"])


def table(results: list[dict]) -> str:
    """Coverage per scenario, DOF and quantity."""
    lines = []
    for sc in sorted({r["scenario"] for r in results}):
        rs = [r for r in results if r["scenario"] == sc and "rows" in r]
        errs = [r for r in results if r["scenario"] == sc and "error" in r]
        lines.append(f"== {sc}: {len(rs)} runs" + (f", {len(errs)} failed ({errs[0]['error']})" if errs else ""))
        lines.append(f"   {'dof':4} {'quantity':14} {'n':>3} {'1s':>5} {'2s':>5} {'3s':>5}  {'mean z':>7} {'std z':>6}  "
                     "worst (seed: z, rel err)   | without coupling warning: n, 3s")
        keys = sorted({(x["dof"], x["q"]) for r in rs for x in r["rows"]}, key=lambda k: (k[0] != "tau", k[1]))
        for dof, q in keys:
            zz = [(x["z"], x["rel"], r["seed"], coupled(r, dof)) for r in rs for x in r["rows"]
                  if x["dof"] == dof and x["q"] == q]
            z = np.array([a for a, *_ in zz])
            zu = np.array([a for a, _, _, c in zz if not c])
            n = z.size
            cov = [np.mean(np.abs(z) <= k) for k in (1, 2, 3)]
            worst = sorted(zz, key=lambda a: -abs(a[0]))[:2]
            w = ", ".join(f"{s}: {a:+.1f}s {100 * e:+.2f}%" for a, e, s, _ in worst)
            u = f"{zu.size:3d} {100 * np.mean(np.abs(zu) <= 3):4.0f}%" if zu.size else "  -"
            lines.append(f"   {dof:4} {q:14} {n:3d} {100 * cov[0]:4.0f}% {100 * cov[1]:4.0f}% {100 * cov[2]:4.0f}%  "
                         f"{np.mean(z):+7.2f} {np.std(z):6.2f}  {w:28} | {u}")
        for dof in ("tau", "phi"):
            missed = [(r["seed"], r["dofs"][dof]["missed"]) for r in rs if r["dofs"][dof]["missed"]]
            spur = [(r["seed"], [f"{a:.1f}/{b:.1f}" for a, b in r["dofs"][dof]["spurious"]]) for r in rs
                    if r["dofs"][dof]["spurious"]]
            nobs = sorted({r["dofs"][dof]["n_observable"] for r in rs})
            n_c = sum(coupled(r, dof) for r in rs)
            lines.append(f"   {dof}: observable pairs per run {nobs}; missed {missed or 'none'}; spurious {spur or 'none'}; "
                         f"coupling warning in {n_c} runs")
    return "\n".join(lines)


def per_run(results: list[dict]) -> str:
    """One line per run and DOF: platform errors, pairs found (pole/zero Hz), spurious pairs, BIC by order."""
    lines = []
    for r in results:
        if "rows" not in r:
            lines.append(f"{r['scenario']} seed {r['seed']}: {r['error']}")
            continue
        for dof in ("tau", "phi"):
            d = r["dofs"][dof]
            q = {x["q"]: x for x in r["rows"] if x["dof"] == dof and "pair" not in x}
            pz = [x for x in r["rows"] if x["dof"] == dof and x["q"] == "pole f"]
            bic = ", ".join(f"{k}: {v:.1f}" for k, v in sorted(d["bic_by_order"].items()))
            lines.append(
                f"{r['scenario']} seed {r['seed']:4d} {dof}: f {100 * q['platform f']['rel']:+.3f} % "
                f"({q['platform f']['z']:+.1f}s) zeta {100 * q['platform zeta']['rel']:+.2f} % "
                f"({q['platform zeta']['z']:+.1f}s); pairs "
                + (", ".join(f"{x['est']:.2f} Hz ({100 * x['rel']:+.2f} %, {x['z']:+.1f}s)" for x in pz) or "none")
                + f"; missed {d['missed'] or '-'}; spurious "
                + (", ".join(f"{a:.2f}/{b:.2f}" for a, b in d["spurious"]) or "-") + f"; BIC {bic}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("n_seeds", nargs="?", type=int, default=20)
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="/tmp/sysid_coverage.json")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--table", metavar="FILE.json", help="only print the table of an earlier run's rows")
    ap.add_argument("--shipped-rig", action="store_true",
                    help="re-run the shipped rig (truth seed, controller) with noise seeds --seeds")
    ap.add_argument("--shipped", action="store_true", help="identify the shipped logs themselves (one run per scenario)")
    ap.add_argument("--seeds", default=None, help="comma-separated seeds (default: --first .. --first + n_seeds - 1)")
    a = ap.parse_args()
    if a.table:
        with open(a.table) as fh:
            print(table(json.load(fh)))
        return
    seeds = [int(x) for x in a.seeds.split(",")] if a.seeds else list(range(a.first, a.first + a.n_seeds))
    params = {"shipped_rig": True} if a.shipped_rig else {}
    if a.shipped:
        params, seeds = {"shipped": True}, [0]
    tasks = [(sc, s, params) for sc in a.scenarios.split(",") for s in seeds]
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(a.jobs) as pool:
        results = pool.map(one_run, tasks, chunksize=1)
    with open(a.out, "w") as fh:
        json.dump(results, fh, default=float)
    if a.shipped_rig or a.shipped:
        print(per_run(results))
    print(table(results))
    load = os.getloadavg()
    print(f"{len(tasks)} runs in {time.perf_counter() - t0:.0f} s with {a.jobs} jobs; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; rows in {a.out}")


if __name__ == "__main__":
    main()
