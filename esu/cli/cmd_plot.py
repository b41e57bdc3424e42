"""``esu plot LOG [-o file.png]``: tool error (true, with a truth channel), tilt, currents and mode."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", help="ESU MCAP log (or a shipped dataset name)")
    parser.add_argument("-o", "--output", default=None, help="image file (default: LOG with .png)")
    parser.add_argument("--dpi", type=int, default=100)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from datasets.plot import plot_log
    from logging_io import read_log

    src = Path(args.log)
    if not src.exists():
        import datasets

        known = {e.name for e in datasets.list()}
        if args.log in known:
            src = datasets.path(args.log)
    log = read_log(src)
    fig = plot_log(log)
    out = Path(args.output) if args.output else Path(src.name).with_suffix(".png")
    fig.savefig(out, dpi=args.dpi)
    print(f"wrote {out}")
    return 0
