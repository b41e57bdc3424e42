"""``esu validate``: identify -> tune -> replay -> compare for a set of logs, one report."""

from __future__ import annotations

import argparse
from typing import Any, Sequence

from esu.cli._common import print_json, progress


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("logs", nargs="+", help="identification, reference (blocked) and stabilized runs (MCAP)")
    add_common_arguments(parser, default_report="validation_report")


def add_common_arguments(parser: argparse.ArgumentParser, default_report: str) -> None:
    """Options shared with ``esu demo``."""
    parser.add_argument("--report", metavar="DIR", default=default_report,
                        help=f"directory for report.html and the PNGs (default: {default_report}); '' for none")
    parser.add_argument("--spec", help="spec JSON (replay.Spec); default: max true |e_tau| <= 20 µm, RMS force <= 20 N")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor-noise draws (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object per replayed run")


def timed_progress():
    """``progress`` with the elapsed time in front (long steps show how long they took)."""
    import time

    t0 = time.perf_counter()
    return lambda message: progress(f"[{time.perf_counter() - t0:6.1f} s] {message}")


def finish(result: Any, args: argparse.Namespace, title: str, say=progress) -> int:
    """Write the report and print the verdict table (or the JSON list)."""
    from replay.report import verdict_text, write_report

    if args.report:
        notes = [*result.notes, *(f"tuning: {s}" for s in result.tuning_steps)]
        path = write_report(args.report, result.runs, result.model, result.config, title=title,
                            model_label=result.model_label, notes=notes, progress=say)
        say(f"report: {path}")
    if args.json:
        print_json([{**r.summary(), "model": result.model_label} for r in result.runs])
        return 0
    print(f"model: {result.model_label}")
    print(verdict_text(result.runs))
    for r in result.runs:
        for line in r.prediction.verdict.failed:
            print(f"  {r.name}: {line}")
    return 0


def read_named(paths: Sequence[str], say=progress) -> list[Any]:
    from logging_io import read_log
    from replay.pipeline import NamedLog

    out = []
    for p in paths:
        say(f"reading {p}")
        out.append(NamedLog(str(p), read_log(p)))
    return out


def run(args: argparse.Namespace) -> int:
    from replay.files import load_spec
    from replay.pipeline import run_pipeline

    spec = load_spec(args.spec) if args.spec else None
    say = timed_progress()
    result = run_pipeline(read_named(args.logs, say), spec=spec, seed=args.seed, progress=say)
    return finish(result, args, "ESU validation report", say)
