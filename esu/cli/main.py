"""Entry point of the ``esu`` command.

Each subcommand lives in its own module ``esu.cli.cmd_<name>`` with two functions::

    def add_arguments(parser: argparse.ArgumentParser) -> None: ...
    def run(args: argparse.Namespace) -> int: ...

Modules import the library inside ``run`` so that ``esu --help`` stays fast. Library errors
(:class:`esu.EsuError`) become one clear line on stderr and exit code 2; anything else is
reported as an internal error (``--debug`` shows the traceback).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from typing import Sequence

from esu.errors import EsuError

__all__ = ["main", "COMMANDS"]

#: name -> (module, one-line help). Order is the order of ``esu --help``.
COMMANDS: dict[str, tuple[str, str]] = {
    "info": ("esu.cli.cmd_info", "summarise a log: channels, rates, modes, checks, metadata"),
    "convert": ("esu.cli.cmd_convert", "import CSV / UR RTDE / dSPACE MAT / MDF4 / foreign MCAP (ROS 2 bags) into an ESU MCAP log"),
    "record": ("esu.cli.cmd_record", "record the real-time target's UDP stream into an ESU log"),
    "emulate": ("esu.cli.cmd_emulate", "stream a shipped or simulated run over UDP (loopback) like the target"),
    "simulate": ("esu.cli.cmd_simulate", "run the truth simulator for a scenario and write its log"),
    "plot": ("esu.cli.cmd_plot", "plot the tool error and signals of a log"),
    "identify": ("esu.cli.cmd_identify", "identify platform modes and robot pole-zero pairs from logs"),
    "tune": ("esu.cli.cmd_tune", "tune the PPF + PI stabilizer for an identified plant"),
    "loop": ("esu.cli.cmd_loop", "analyse a controller on a plant: margins, poles, Fig. 4 plots"),
    "export": ("esu.cli.cmd_export", "export a controller design (C header for a real-time target)"),
    "replay": ("esu.cli.cmd_replay", "predict the tool's tracking error by replaying logged robot motion"),
    "validate": ("esu.cli.cmd_validate", "identify -> tune -> replay -> compare for a set of logs"),
    "sweep": ("esu.cli.cmd_sweep", "run a design study (TOML): replays over controller, log and plant axes, Parquet table"),
    "demo": ("esu.cli.cmd_demo", "run the full pipeline on the shipped example datasets"),
}


def _available() -> dict[str, tuple[str, str]]:
    """The commands whose module exists in this installation."""
    return {
        name: spec
        for name, spec in COMMANDS.items()
        if importlib.util.find_spec(spec[0]) is not None
    }


def build_parser() -> argparse.ArgumentParser:
    """Build the full argument parser with one sub-parser per available command."""
    parser = argparse.ArgumentParser(
        prog="esu",
        description="ESU toolkit: logs, identification, controller design and replay for an "
        "external stabilization unit on an industrial robot.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in _available().items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``esu`` command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except EsuError as exc:
        print(f"esu {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"esu {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI boundary: no deep traceback for users
        if args.debug:
            raise
        print(
            f"esu {args.command}: internal error: {type(exc).__name__}: {exc}\n"
            "This is a bug in the toolkit; rerun with `esu --debug ...` for the traceback and report it.",
            file=sys.stderr,
        )
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
