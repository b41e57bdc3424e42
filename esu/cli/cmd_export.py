"""``esu export controller.json --c-header [-o file.h]``: discrete coefficients for a real-time target."""

from __future__ import annotations

import argparse

from esu.cli._options import output_file

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``esu export``."""
    parser.add_argument("controller", metavar="controller.json", help="controller (esu tune -o controller.json)")
    parser.add_argument("--c-header", action="store_true",
                        help="write a C99 header: static const arrays, sample time, limits, a step function")
    parser.add_argument("-o", "--output", metavar="FILE", type=output_file("-o"), help="write here instead of stdout")
    parser.add_argument("--json", action="store_true",
                        help="without --c-header: the discrete matrices as JSON; with it: a JSON summary")


def run(args: argparse.Namespace) -> int:
    """Export the design."""
    import json

    from controller.export import c_header, matrices_to_dict
    from controller.files import load_controller, write_text
    from controller.matrices import stabilizer_matrices
    from esu.cli._common import print_json, progress

    config = load_controller(args.controller)
    if args.c_header:
        text = c_header(config)
    else:
        text = json.dumps(matrices_to_dict(stabilizer_matrices(config)), indent=2) + "\n"
    if args.output:
        p = write_text(args.output, text)
        progress(f"export: wrote {p} ({len(text.encode())} bytes)")
        if args.json:
            print_json({"output": str(p), "bytes": len(text.encode()),
                        "format": "c-header" if args.c_header else "json"})
    elif args.json and args.c_header:
        print_json({"format": "c-header", "text": text})
    else:
        print(text, end="")
    return 0
