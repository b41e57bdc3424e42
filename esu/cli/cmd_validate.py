"""``esu validate``: identify -> tune -> replay -> compare for a set of logs, one report.

Exit code 0: every replayed run passes; 1: a run fails (a limit exceeded with more than
``--max-risk`` probability over the draws); 2: bad input.
"""

from __future__ import annotations

import argparse
from typing import Any, Sequence

from esu.cli._common import print_json, progress
from esu.cli._options import SEED, number, output_dir


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("logs", nargs="+", help="identification, reference (blocked) and stabilized runs (MCAP)")
    add_common_arguments(parser, default_report="validation_report")


def add_common_arguments(parser: argparse.ArgumentParser, default_report: str) -> None:
    """Options shared with ``esu demo``."""
    parser.add_argument("--report", metavar="DIR", default=default_report, type=output_dir("--report"),
                        help=f"directory for report.html and the PNGs (default: {default_report}); '' for none")
    add_verdict_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object per replayed run")


def add_verdict_arguments(parser: argparse.ArgumentParser) -> None:
    """The spec, the limit, the risk level, the draws and the seed (shared by replay, validate, demo)."""
    parser.add_argument("--spec", help="spec JSON (replay.Spec); default: max true |e_tau| <= 20 µm, RMS force <= 20 N")
    parser.add_argument("--max-e-tau-um", type=number(float, 0, 1e6, lo_open=True, unit="µm"), help="limit on max true |e_tau| [µm] (overrides the spec's)")
    parser.add_argument("--max-risk", type=number(float, 0, 1, hi_open=True), default=0.05,
                        help="fail when more than this fraction of the draws exceeds a limit (default 0.05)")
    parser.add_argument("--draws", help="Monte Carlo draws: a count (default 50: 10 sensor-noise x 5 plant draws, or 50 "
                        "noise draws when the model has no uncertainty) or NOISExPLANT, e.g. 20x5")
    parser.add_argument("--seed", type=SEED, default=0,
                        help="user seed; each run's draws derive from it and the run's content (default 0)")


def spec_from_args(args: argparse.Namespace) -> Any:
    """The :class:`replay.Spec` of ``--spec`` and ``--max-e-tau-um`` (5 -> 5e-06 m exactly as written)."""
    import dataclasses
    import math

    from replay.errors import ReplayInputError
    from replay.files import load_spec
    from replay.metrics import Spec

    spec = load_spec(args.spec) if args.spec else Spec()
    if args.max_e_tau_um is not None:
        if not (math.isfinite(args.max_e_tau_um) and args.max_e_tau_um > 0):
            raise ReplayInputError(f"--max-e-tau-um must be a positive number of µm; found {args.max_e_tau_um!r}")
        spec = dataclasses.replace(spec, max_abs_e_tau_m=args.max_e_tau_um / 1e6)
    if not (math.isfinite(args.max_risk) and 0.0 <= args.max_risk < 1.0):
        raise ReplayInputError(f"--max-risk must be a probability in [0, 1); found {args.max_risk!r}")
    return spec


def report_verdict(command: str, runs: Sequence[Any]) -> int:
    """Exit code of the verdict (0 pass, 1 fail); a fail is said on stderr, one line per failed check."""
    failed = [(r.name, c) for r in runs for c in r.prediction.verdict.failed]
    if not failed:
        return 0
    import sys

    n_runs = len({n for n, _ in failed})
    # a result, not progress: said on stderr also when it is not a terminal
    print(f"esu {command}: verdict FAIL ({n_runs} of {len(runs)} run(s)):", file=sys.stderr)
    for name, line in failed:
        print(f"  {name}: {line}", file=sys.stderr)
    return 1

def timed_progress():
    """``progress`` with the elapsed time in front (long steps show how long they took)."""
    import time

    t0 = time.perf_counter()
    return lambda message: progress(f"[{time.perf_counter() - t0:6.1f} s] {message}")


def finish(result: Any, args: argparse.Namespace, title: str, say=progress, record: dict | None = None) -> int:
    """Write the report, print the verdict table (or the JSON list, with ``record``: toolkit version and
    input hashes) and return the verdict's exit code."""
    from esu.cli._common import writing
    from esu.workflows import write_pipeline_report
    from replay.report import verdict_text

    if args.report:
        with writing(args.report, "report"):
            path = write_pipeline_report(args.report, result, title=title, progress=say)
        say(f"report: {path}")
    if args.json:
        rec = record or {}
        print_json([{**r.summary(), "model": result.model_label, **rec} for r in result.runs])
    else:
        print(f"model: {result.model_label}")
        print(verdict_text(result.runs))
    return report_verdict(args.command, result.runs)


def pipeline_options(args: argparse.Namespace) -> dict[str, Any]:
    """``run_pipeline`` keywords from the verdict arguments."""
    from replay.montecarlo import DEFAULT_DRAWS, Draws

    draws = Draws.parse(args.draws) if args.draws else DEFAULT_DRAWS
    return {"spec": spec_from_args(args), "seed": args.seed, "draws": draws, "max_risk": args.max_risk}


def run(args: argparse.Namespace) -> int:
    from esu.workflows import read_named_logs, run_pipeline
    from replay.record import input_record

    say = timed_progress()
    opts = pipeline_options(args)
    result = run_pipeline(read_named_logs(args.logs, say), progress=say, **opts)
    return finish(result, args, "ESU validation report", say, input_record([("log", p) for p in args.logs]))
