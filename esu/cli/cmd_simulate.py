"""``esu simulate SCENARIO -o run.mcap --seed N``: run the truth simulator and write its log."""

from __future__ import annotations

import argparse

from esu.cli._options import DURATION_S, SEED, output_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", help="scenario name (see --list)")
    parser.add_argument("-o", "--output", type=output_file("-o"), help="output MCAP file")
    parser.add_argument("--seed", type=SEED, default=0, help="seed of the truth draw and all noise (default 0)")
    parser.add_argument("--truth-seed", type=SEED, default=None,
                        help="draw the truth parameters from this seed instead (the shipped datasets use 2026)")
    parser.add_argument("--nominal", action="store_true", help="use the nominal truth parameters (no draw)")
    parser.add_argument("--duration", type=DURATION_S, default=None, help="override the logged duration [s]")
    parser.add_argument("--controller", default=None, metavar="FILE",
                        help="stabilizer to run: a ControllerConfig JSON file, or an ESU log whose config has one "
                             "(default: controller.tune on the nominal plant)")
    parser.add_argument("--list", action="store_true", help="list the scenarios and exit")
    parser.add_argument("--json", action="store_true", help="print the run's truth summary as JSON")


def _controller(source: str | None):
    """A ControllerConfig from a JSON file or from the ``controller`` entry of a log's config."""
    if source is None:
        return None
    from pathlib import Path

    from controller import ControllerConfig
    from datasets.errors import DatasetError

    p = Path(source)
    if not p.is_file():
        raise DatasetError(f"--controller: expected a ControllerConfig JSON file or an ESU log; {source} does not exist")
    if p.suffix == ".mcap":
        from logging_io import read_log

        cfg = read_log(p, topics=[]).config.get("controller")
        if not cfg:
            raise DatasetError(f"--controller: the log {source} has no controller in its config; pass a JSON file")
        return ControllerConfig.from_dict(cfg)
    from controller.files import load_controller

    return load_controller(p)


def run(args: argparse.Namespace) -> int:
    from datasets import SCENARIOS, TruthParams, simulate
    from datasets.errors import DatasetError
    from esu.cli._common import print_json, progress, writing

    if args.list:
        rows = [{"scenario": s.name, "mode": s.mode, "duration_s": s.duration_s, "description": s.description}
                for s in SCENARIOS.values()]
        if args.json:
            print_json(rows)
        else:
            for r in rows:
                print(f"{r['scenario']:<30} {r['mode']:<13} {r['duration_s']:>7.3f} s  {r['description']}")
        return 0
    if not args.scenario or not args.output:
        raise DatasetError("esu simulate needs a SCENARIO and -o OUTPUT.mcap; see `esu simulate --list`")
    last = [-1]

    def report(frac: float) -> None:
        pct = int(frac * 10) * 10
        if pct != last[0]:
            last[0] = pct
            progress(f"simulating {args.scenario}: {pct} %")

    res = simulate(args.scenario, args.seed, truth=TruthParams.nominal() if args.nominal else None,
                   truth_seed=args.truth_seed, duration_s=args.duration, progress=report,
                   controller_config=_controller(args.controller))
    with writing(args.output, "log"):
        path = res.write(args.output)
    s = res.truth["summary"]
    if args.json:
        print_json({"output": str(path), "scenario": args.scenario, "seed": args.seed, "truth_seed": args.truth_seed,
                    "summary": s, "plant": res.truth["plant"], "params": res.truth["params"]})
    else:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB): {args.scenario}, seed {args.seed}, "
              f"max |e_tau| = {s['e_tau_max_abs_m'] * 1e6:.1f} um, max |e_phi| = {s['e_phi_max_abs_rad'] * 1e6:.1f} urad")
    return 0
