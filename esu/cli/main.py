"""Entry point of the ``esu`` command.

Each subcommand lives in its own module ``esu.cli.cmd_<name>`` with two functions::

    def add_arguments(parser: argparse.ArgumentParser) -> None: ...
    def run(args: argparse.Namespace) -> int: ...

Modules import the library inside ``run`` so that ``esu --help`` stays fast. Exit codes and
what goes to stderr (docs/cli.md): a bad command line or bad input (:class:`esu.EsuError`) is
one line ``esu COMMAND: error: ...`` and exit code 2; anything else is an internal error, one
line and exit code 3 (``--debug`` shows the traceback); 130 on Ctrl-C. Progress lines go to
stderr only when it is a terminal or with ``--progress``; warnings are one line each;
everything printed passes through :func:`esu.cli._common.printable`.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
import warnings
from typing import Any, NoReturn, Sequence

from esu.cli._common import EscapingStream, progress_enabled, set_progress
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


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


def _one_line(text: str) -> str:
    return " ".join(str(text).split()) or "(no message)"


def build_parser() -> argparse.ArgumentParser:
    """Build the full argument parser with one sub-parser per available command."""
    parser = _Parser(
        prog="esu",
        description="ESU toolkit: logs, identification, controller design and replay for an "
        "external stabilization unit on an industrial robot.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    parser.add_argument("--progress", action="store_true", default=None,
                        help="show progress lines on stderr also when it is not a terminal")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in _available().items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.add_argument("--progress", action="store_true", default=argparse.SUPPRESS,
                       help="show progress lines on stderr also when it is not a terminal")
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``esu`` command line; returns the process exit code (see the module docstring)."""
    stdout, stderr = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = EscapingStream(stdout), EscapingStream(stderr, keep_cr=True)  # type: ignore[assignment]
    _held.clear()
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            code = _main(argv)
        for text in _held:  # the command succeeded: the warnings it held back, one line each
            print(f"esu: warning: {text}", file=sys.stderr)
        return code
    finally:
        _held.clear()
        sys.stdout, sys.stderr = stdout, stderr
        set_progress(None)


#: warnings of the running command not shown yet (see :func:`_show_warning`)
_held: list[str] = []


def _show_warning(message: Any, category: type, filename: str, lineno: int, file: Any = None,
                  line: Any = None) -> None:
    """A warning is one line, ``esu: warning: <category>: <message>``: shown at once while progress
    is shown, else held back and printed when the command ends, or made part of its error line."""
    text = f"{category.__name__}: {_one_line(message)}"
    if progress_enabled():
        print(f"esu: warning: {text}", file=sys.stderr)
    else:
        _held.append(text)


def _error_line(command: str, kind: str, message: str) -> str:
    """The one line of an error, with the warnings that came before it (shortened) at its end."""
    line = f"esu {command}: {kind}: {_one_line(message)}"
    if _held:
        shown = "; ".join(w if len(w) <= 300 else w[:297] + "..." for w in _held[:3])
        more = f" (+{len(_held) - 3} more)" if len(_held) > 3 else ""
        line += f" [warnings before the error: {shown}{more}]"
        _held.clear()
    return line


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a bad command line (2, one line already printed)
        return exc.code if isinstance(exc.code, int) else 2
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    set_progress(args.progress)
    try:
        return int(args._run(args) or 0)
    except EsuError as exc:
        print(_error_line(args.command, "error", str(exc)), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"esu {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI boundary: no deep traceback for users
        if args.debug:
            raise
        print(_error_line(args.command, "internal error", f"{type(exc).__name__}: {exc} -- this is a bug in the "
                          "toolkit; rerun with `esu --debug ...` for the traceback and report it"), file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
