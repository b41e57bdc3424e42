"""``esu tune MODEL.json -o controller.json``: tune the PPF + PI stabilizer.

``--strategy rejection`` (default) searches the paper's free choices for the best rejection of robot
motion under the margin constraints; ``--strategy paper`` follows the paper's fixed procedure
(``--target-hz``, ``--zeta-c``, ``--damping``, ``--integral-hz`` apply to it only).
"""

from __future__ import annotations

import argparse

from esu.core.dofs import DOFS
from esu.cli._options import DELAY_SAMPLES, F_HZ, FS_HZ, ZETA_RANGE, number, output_file

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``esu tune``."""
    parser.add_argument("model", metavar="MODEL.json", help="plant model (esu identify -o model.json)")
    parser.add_argument("-o", "--output", metavar="controller.json", type=output_file("-o"), help="write the controller configuration here")
    parser.add_argument("--base", metavar="controller.json",
                        help="keep geometry, limits, rate and delay of this configuration (gains are replaced)")
    parser.add_argument("--strategy", choices=("rejection", "paper"), default="rejection",
                        help="rejection: search resonance, PPF and I corner for the least robot-motion -> tool-error "
                        "transmissibility under the margins (default); paper: the paper's fixed procedure")
    parser.add_argument("--target-hz", type=F_HZ, default=120.0,
                        help="paper strategy: closed-loop resonance of the P gain [Hz]")
    parser.add_argument("--zeta-c", type=number(float, *ZETA_RANGE, lo_open=True), default=0.5, help="paper strategy: PPF filter damping ratio")
    parser.add_argument("--damping", type=number(float, 0, 1, lo_open=True), default=0.05, help="paper strategy: target damping of the closed-loop resonance")
    parser.add_argument("--integral-hz", type=number(float, 0, 1e4, unit="Hz"), default=5.0, help="paper strategy: largest integral corner kp*2*pi*f_i [Hz]")
    parser.add_argument("--min-gm-db", type=number(float, 0, 60, unit="dB"), default=2.0, help="required gain margin [dB]")
    parser.add_argument("--min-pm-deg", type=number(float, 0, 180, unit="deg"), default=10.0, help="required phase margin [deg]")
    parser.add_argument("--min-mm", type=number(float, 0, 1), default=0.15, help="required modulus margin min|1+L|")
    parser.add_argument("--fs-hz", type=FS_HZ, help="controller sample rate [Hz] (default 5000 or --base)")
    parser.add_argument("--delay-samples", type=DELAY_SAMPLES, help="computation delay [samples] (default 1 or --base)")
    parser.add_argument("--discretization", choices=("tustin", "zoh"), help="PPF discretization")
    parser.add_argument("--json", action="store_true", help="print the tuning result as JSON")


def run(args: argparse.Namespace) -> int:
    """Tune both DOF, write the configuration, report what was done."""
    from controller.files import load_controller, load_plant, write_text
    from controller.tuning import TuningOptions, tune
    from esu.cli._common import print_json, progress

    plant = load_plant(args.model)
    base = load_controller(args.base) if args.base else None
    options = TuningOptions(
        target_resonance_hz=args.target_hz, zeta_c=args.zeta_c, target_damping=args.damping,
        integral_corner_hz=args.integral_hz, min_gain_margin_db=args.min_gm_db,
        min_phase_margin_deg=args.min_pm_deg, min_modulus_margin=args.min_mm, strategy=args.strategy,
    )
    fields = {k: v for k, v in (("fs_hz", args.fs_hz), ("delay_samples", args.delay_samples),
                                ("discretization", args.discretization)) if v is not None}
    if args.strategy == "paper":
        progress(f"tune: {args.model} (paper strategy: target {args.target_hz} Hz, damping {args.damping})")
    else:
        progress(f"tune: {args.model} (rejection strategy)")
    result = tune(plant, options, base=base, progress=lambda msg: progress(f"tune: {msg}"), **fields)
    if args.output:
        write_text(args.output, result.config.to_json() + "\n")
        progress(f"tune: wrote {args.output}")
    if args.json:
        print_json({**result.to_dict(), "output": args.output})
        return 0
    for s in result.steps:
        print(s)
    for dof in DOFS:
        t = getattr(result, dof)
        p, m = t.params, t.margins
        print(f"{dof}: kp={p.kp:.6g} ki={p.ki:.6g} g={p.g:.6g} f_c={p.f_c_hz:.2f} Hz zeta_c={p.zeta_c}  "
              f"resonance {t.resonance_hz:.1f} Hz damping {t.resonance_damping:.3f}  "
              f"GM {m.gain_margin_db:.2f} dB PM {m.phase_margin_deg:.1f} deg MM {m.modulus_margin:.3f}")
    if not args.output:
        print("(no -o given: the configuration was not written)")
    return 0
