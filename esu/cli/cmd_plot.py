"""``esu plot LOG [-o file.png]``: tool error (true, with a truth channel), tilt, currents and mode."""

from __future__ import annotations

import argparse
from pathlib import Path

from esu.cli._options import number


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", help="ESU MCAP log (or a shipped dataset name)")
    parser.add_argument("-o", "--output", default=None,
                        help="image file, its suffix gives the format (default: LOG's name with .png, in the current "
                             "directory); a directory: LOG's name with .png in it; no suffix: .png is added")
    parser.add_argument("--dpi", type=number(int, 10, 1200), default=100, help="image resolution (default 100)")


def run(args: argparse.Namespace) -> int:
    from datasets.plot import plot_log
    from esu.cli._common import check_output_file, writing
    from logging_io import read_log

    src = Path(args.log)
    if not src.exists():
        import datasets

        known = {e.name for e in datasets.list()}
        if args.log in known:
            src = datasets.path(args.log)
    out = check_output_file(_image_path(args.output, src), "-o")
    log = read_log(src)
    fig = plot_log(log)
    with writing(out, "image"):
        fig.savefig(out, dpi=args.dpi, format=out.suffix[1:].lower())
    print(f"wrote {out}")
    return 0


def _image_path(output: str | None, src: Path) -> Path:
    """Where the image goes (the path printed is the path written) and a format matplotlib writes."""
    from matplotlib.backend_bases import FigureCanvasBase

    from esu.cli._common import UsageError

    if output is None:
        return Path(Path(src.name).stem + ".png")
    out = Path(output)
    if out.is_dir():
        return out / (Path(src.name).stem + ".png")
    if not out.suffix:
        return out.with_name(out.name + ".png")
    formats = FigureCanvasBase.get_supported_filetypes()
    if out.suffix[1:].lower() not in formats:
        raise UsageError(f"-o: expected an image file name ending in one of {', '.join('.' + f for f in sorted(formats))}; "
                         f"found {out.name}")
    return out
