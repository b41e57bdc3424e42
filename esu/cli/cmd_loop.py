"""``esu loop controller.json --plant MODEL.json [--plot DIR] [--json]``: margins, poles, Fig. 4 cases."""

from __future__ import annotations

import argparse

from esu.core.dofs import DOFS
from esu.cli._options import number, output_dir

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``esu loop``."""
    parser.add_argument("controller", metavar="controller.json", help="controller (esu tune -o controller.json)")
    parser.add_argument("--plant", required=True, metavar="MODEL.json", help="plant model (esu identify -o)")
    parser.add_argument("--plot", metavar="DIR", type=output_dir("--plot"), help="write the figures (Fig. 4 cases, loop) into DIR")
    parser.add_argument("--robustness", action="store_true",
                        help="also: worst-case margins over the plant family and the robot-interaction-vs-mass check")
    parser.add_argument("--robot-mass-kg", type=number(float, 0, 1e4, lo_open=True, unit="kg"), default=8.0,
                        help="robot modal mass [kg] of the family's two-mass models (default 8, as PlantModel.nominal)")
    parser.add_argument("--json", action="store_true", help="print the analysis as JSON")


def run(args: argparse.Namespace) -> int:
    """Analyse the design on the plant, print, and optionally plot."""
    from pathlib import Path

    from controller.fig4 import fig4_cases, loop_summary
    from controller.files import load_controller, load_plant
    from controller.loop import loop_response, loop_spec
    from esu.cli._common import print_json, progress, to_jsonable, writing

    config = load_controller(args.controller)
    plant = load_plant(args.plant)
    out: dict = {"controller": args.controller, "plant": args.plant, "dof": {}}
    figures = []
    for dof in DOFS:
        progress(f"loop: analysing {dof}")
        pd = plant.dof(dof)
        cases, f, G = fig4_cases(pd, config, dof)
        out["dof"][dof] = {**loop_summary(pd, config, dof), "fig4_cases": to_jsonable(cases)}
        if args.plot:
            from controller.plots import plot_fig4, plot_loop

            d = Path(args.plot)
            with writing(d, "figure"):
                d.mkdir(parents=True, exist_ok=True)
                figures.append(plot_fig4(cases, f, G, d / f"fig4_{dof}.png", dof=dof))
                figures.append(plot_loop(loop_response(loop_spec(pd, config, dof)), config, d / f"loop_{dof}.png",
                                         title=f"{dof}: loop as implemented ({config.fs_hz:.0f} Hz, ZOH plant, "
                                               f"{config.delay_samples} sample(s) delay)"))
    if args.robustness:
        from controller.robustness import evaluate_family, first_mass_where_robot_matters, mass_interaction_study, plant_family

        progress("loop: robustness over the plant family (robot mode 9-21 Hz, zeta_p 0.005-0.02)")
        m0 = plant.tau.mass
        families = {}
        for dof, scale in (("tau", 1.0), ("phi", plant.phi.mass / m0)):
            fam = plant_family((m0,), zeta_p=(0.005, 0.01, 0.02), inertia_scale=scale, robot_mass_kg=args.robot_mass_kg)
            rep = evaluate_family(config, fam, dof)
            families[dof] = {
                "worst_gain_margin": rep.worst_gain_margin, "worst_phase_margin": rep.worst_phase_margin,
                "worst_modulus_margin": rep.worst_modulus_margin, "unstable": rep.unstable,
            }
        progress("loop: robot interaction vs stabilized mass (tau)")
        study = mass_interaction_study(config, m0, robot_mass_kg=args.robot_mass_kg)
        out["robustness"] = {
            "robot_mass_kg": args.robot_mass_kg,
            "family_at_design_mass": families,
            "mass_study": [
                {"mass_kg": s.mass_kg, "robot_free_modulus_margin": s.robot_free.modulus_margin,
                 "worst_modulus_margin": None if s.with_robot.worst_modulus_margin is None
                 else s.with_robot.worst_modulus_margin.margins.modulus_margin,
                 "n_unstable": len(s.with_robot.unstable), "modulus_margin_drop": s.modulus_margin_drop,
                 "robot_matters": s.matters}
                for s in study
            ],
            "first_mass_where_robot_matters_kg": first_mass_where_robot_matters(study),
        }
    out["figures"] = [str(p) for p in figures]
    if args.json:
        print_json(out)
        return 0
    for dof, d in out["dof"].items():
        for label in ("implemented", "continuous"):
            m = d[label]["margins"]
            print(f"{dof} ({label}): {'stable' if m.stable else 'UNSTABLE'}  GM {m.gain_margin_db:.2f} dB at "
                  f"{m.phase_crossover_hz:.1f} Hz, PM {m.phase_margin_deg:.1f} deg at {m.gain_crossover_hz:.1f} Hz, "
                  f"MM {m.modulus_margin:.3f} at {m.modulus_margin_hz:.1f} Hz; stable for loop-gain factors "
                  f"{m.gain_reduction_margin:.3g} .. {m.gain_increase_margin:.3g}")
            print("    poles: " + ", ".join(f"{p['f_hz']:.1f} Hz (zeta {p['zeta']:.3f})" for p in d[label]["poles"]))
            if d[label]["noise_rms_gain"] is not None:
                g = d[label]["noise_rms_gain"]
                per_sensor = (2**-0.5) if dof == "tau" else (2**0.5 / config.d_m)
                unit, scale = ("um", 1e6) if dof == "tau" else ("urad", 1e6)
                print(f"    white sensor noise -> error: {g:.3f} x noise RMS on {dof} "
                      f"(10 um per sensor -> {g * per_sensor * 10e-6 * scale:.2f} {unit} RMS)")
        print(f"{dof} Fig. 4 cases (design loop / implemented loop):")
        for c in d["fig4_cases"]:
            print(f"    {c['name']:<18} {'stable' if c['stable_design'] else 'UNSTABLE':>8} / "
                  f"{'stable' if c['stable_implemented'] else 'UNSTABLE':<8}  peak {c['peak_db']:.1f} dB at {c['peak_hz']:.1f} Hz")
    if args.robustness:
        r = out["robustness"]
        for dof, fam in r["family_at_design_mass"].items():
            w, g, ph = fam["worst_modulus_margin"], fam["worst_gain_margin"], fam["worst_phase_margin"]
            if w is None:
                print(f"robustness {dof}: every member of the family is unstable")
                continue
            print(f"robustness {dof} (robot mode 9-21 Hz, zeta_p 0.005-0.02, mass {m0:.3g} kg): worst MM "
                  f"{w.margins.modulus_margin:.3f} at robot {w.robot_f_hz} Hz / zeta_p {w.zeta_p}; worst PM "
                  f"{ph.margins.phase_margin_deg:.1f} deg at {ph.robot_f_hz} Hz / {ph.zeta_p}; worst GM "
                  + ("-" if g is None else f"{g.margins.gain_margin_db:.2f} dB at {g.robot_f_hz} Hz / {g.zeta_p}")
                  + f"; unstable members: {len(fam['unstable'])}")
        for s in r["mass_study"]:
            print(f"    mass {s['mass_kg']:>5} kg: MM free {s['robot_free_modulus_margin']:.3f}, worst with robot "
                  f"{'-' if s['worst_modulus_margin'] is None else format(s['worst_modulus_margin'], '.3f')}, "
                  f"unstable {s['n_unstable']}, robot matters: {s['robot_matters']}")
        print(f"robot interaction matters from {r['first_mass_where_robot_matters_kg']} kg (paper: above ~10 kg)")
    for p in figures:
        print(f"figure: {p}")
    return 0
