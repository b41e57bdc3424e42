"""``esu demo``: ``esu validate`` on the shipped example datasets (what ``make demo`` runs)."""

from __future__ import annotations

import argparse

from esu.cli.cmd_validate import add_common_arguments, finish, timed_progress


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser, default_report="demo-report")


def run(args: argparse.Namespace) -> int:
    import datasets
    from replay.errors import ReplayDataError
    from esu.workflows import NamedLog, run_pipeline
    from replay.record import input_record

    from esu.cli.cmd_validate import pipeline_options

    say = timed_progress()
    infos = datasets.list()
    if not infos:
        raise ReplayDataError("no shipped datasets found (datasets/data/manifest.json); build them with "
                              "python -m datasets.build")
    logs = []
    for info in infos:
        say(f"loading dataset {info.name}")
        logs.append(NamedLog(info.name, datasets.load(info.name)))
    opts = pipeline_options(args)
    # the plant of the middle pose (b) of the path; esu validate would identify every run and keep the best fit
    result = run_pipeline(logs, progress=say, ident_names=["ident_open_pose_b"], **opts)
    record = input_record([("log", info.path) for info in infos])
    return finish(result, args, "ESU demo: shipped datasets", say, record)
