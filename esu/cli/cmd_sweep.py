"""``esu sweep STUDY.toml -o OUT``: run a design study (docs/sweep.md).

Serial by default; ``--workers N`` starts a Dask LocalCluster of N worker processes,
``--scheduler tcp://host:8786`` uses a running Dask cluster. Finished cases in OUT are not
recomputed. Exit code 0: every case passes; 1: some case fails or is unstable; 2: bad input.
"""

from __future__ import annotations

import argparse

from esu.cli._common import print_json
from esu.cli._options import number, output_dir


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study", help="study file (TOML; see docs/sweep.md)")
    parser.add_argument("-o", "--out", required=True, metavar="DIR", type=output_dir("-o"),
                        help="output directory: parts/ (one Parquet file per case) and results.parquet; reused to resume")
    ex = parser.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=number(int, 1, 1024), metavar="N", help="run on a Dask LocalCluster of N worker processes")
    ex.add_argument("--scheduler", metavar="ADDR", help="run on a running Dask scheduler (tcp://host:8786)")
    parser.add_argument("--memory-limit", default="1GiB", help="per-worker memory limit of --workers (default 1GiB)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    from esu.cli._common import progress
    from esu.workflows.sweep import load_study, run_study
    from esu.workflows.sweep.errors import StudyError

    if args.workers is not None and args.workers < 1:
        raise StudyError(f"--workers must be >= 1; found {args.workers}")
    study = load_study(args.study)
    n = len(study.cases())
    progress(f"study {study.name}: {n} cases")
    res = run_study(study, args.out, workers=args.workers, scheduler=args.scheduler, memory_limit=args.memory_limit,
                    progress=lambda done, total: progress(f"case {done}/{total}"))
    verdicts = res.table["verdict"].value_counts().to_dict() if len(res.table) else {}
    summary = {"study": study.name, "cases": n, "evaluated": res.evaluated, "skipped": res.skipped,
               "table": str(res.path), "verdicts": {str(k): int(v) for k, v in verdicts.items()}}
    if args.json:
        print_json(summary)
    else:
        print(f"{n} cases ({res.evaluated} evaluated, {res.skipped} already done) -> {res.path}")
        print("verdicts: " + ", ".join(f"{k} {v}" for k, v in summary["verdicts"].items()))
    return 0 if set(summary["verdicts"]) <= {"pass"} else 1
