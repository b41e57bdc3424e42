"""Argument types shared by the subcommands: numbers checked at parse time, output paths.

Every numeric option of ``esu`` gets its type from :func:`number`, so a bad value (``nan``,
``-1``, ``1e9`` seconds, ``2**70`` ns) is refused while the command line is parsed, before any
file is read or anything is computed, with the allowed range in the message::

    esu plot: error: argument --dpi: expected an integer from 10 to 1200; found '0'
"""

from __future__ import annotations

import argparse
import math
from typing import Callable

from esu.core.limits import (
    F_HZ_RANGE,
    FORCE_CONSTANT_RANGE,
    FS_HZ_RANGE,
    LENGTH_M_RANGE,
    MAX_DELAY_SAMPLES,
    MAX_ROBOT_PAIRS,
    START_TIME_NS_RANGE,
    ZETA_RANGE,
)

__all__ = [
    "number", "output_file", "output_dir", "SEED", "PORT", "DURATION_S", "FS_HZ", "F_HZ", "LENGTH_M", "DELAY_SAMPLES", "ROBOT_PAIRS",
    "MAX_DURATION_S", "FORCE_CONSTANT_RANGE", "START_TIME_NS_RANGE", "ZETA_RANGE",
]

#: Longest run [s] a command simulates, windows or drops as transient (an hour at 5 kHz is 18 M samples).
MAX_DURATION_S = 3600.0


def _fmt(v: float) -> str:
    return format(v, "d") if isinstance(v, int) else format(v, "g")


def _describe(kind: type, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool, unit: str) -> str:
    what = "an integer" if kind is int else "a finite number"
    if lo is not None and hi is not None and not lo_open and not hi_open:
        rng = f" from {_fmt(lo)} to {_fmt(hi)}"
    else:
        parts = []
        if lo is not None:
            parts.append(f"{'>' if lo_open else '>='} {_fmt(lo)}")
        if hi is not None:
            parts.append(f"{'<' if hi_open else '<='} {_fmt(hi)}")
        rng = (" " + " and ".join(parts)) if parts else ""
    return what + rng + (f" [{unit}]" if unit else "")


def number(
    kind: type = float,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
    also: tuple[str, ...] = (),
) -> Callable[[str], float | int | str]:
    """An argparse ``type`` accepting a number of ``kind`` in ``[lo, hi]`` (or the words in ``also``).

    Parameters
    ----------
    kind : int or float
        ``int`` accepts decimal integers only (``1e9`` is refused); ``float`` accepts finite
        numbers only (``nan`` and ``inf`` are refused).
    lo, hi : number, optional
        Bounds; ``None`` leaves that side open-ended.
    lo_open, hi_open : bool
        Exclude the bound itself (``> lo`` instead of ``>= lo``).
    unit : str
        Unit shown in the message (``s``, ``Hz``, ...).
    also : tuple of str
        Words accepted verbatim instead of a number (e.g. ``("auto",)``).

    Returns
    -------
    callable
        ``str -> int | float | str``; raises :class:`argparse.ArgumentTypeError` with
        "expected <kind and range>; found <text>".
    """
    expected = _describe(kind, lo, hi, lo_open, hi_open, unit)
    if also:
        expected += " or " + " or ".join(repr(w) for w in also)

    def parse(text: str) -> float | int | str:
        if text in also:
            return text
        try:
            value: float | int = int(text, 10) if kind is int else float(text)
        except ValueError:
            value = math.nan
        ok = kind is int and isinstance(value, int) or kind is float and math.isfinite(value)
        if ok and lo is not None:
            ok = value > lo if lo_open else value >= lo
        if ok and hi is not None:
            ok = value < hi if hi_open else value <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"expected {expected}; found {text!r}")
        return value

    parse.__name__ = "int" if kind is int else "number"
    return parse


#: ``--seed``: numpy's seeds are non-negative; 32 bits is plenty and what every tool accepts.
SEED = number(int, 0, 2**32 - 1)
#: a duration [s] > 0 (simulated run, identification window)
DURATION_S = number(float, 0, MAX_DURATION_S, lo_open=True, unit="s")
#: a sample rate [Hz], the bounds of :data:`esu.core.limits.FS_HZ_RANGE`
FS_HZ = number(float, *FS_HZ_RANGE, unit="Hz")
#: a frequency [Hz] > 0 (fit band, tuning targets)
F_HZ = number(float, *F_HZ_RANGE, lo_open=True, unit="Hz")
#: a length of the unit's geometry [m] > 0
LENGTH_M = number(float, *LENGTH_M_RANGE, lo_open=True, unit="m")
#: a delay in whole samples
DELAY_SAMPLES = number(int, 0, MAX_DELAY_SAMPLES)
#: a number of robot pole-zero pairs per DOF
ROBOT_PAIRS = number(int, 0, MAX_ROBOT_PAIRS)

#: a UDP/TCP port (0: any free port)
PORT = number(int, 0, 65535)

def output_file(option: str) -> Callable[[str], str]:
    """An argparse ``type`` for an output file: refused while parsing when it is a directory or its
    folder cannot be written (see :func:`esu.cli._common.check_output_file`)."""
    return _output(option, "file")


def output_dir(option: str) -> Callable[[str], str]:
    """An argparse ``type`` for an output directory (``''`` passes: no output); see
    :func:`esu.cli._common.check_output_dir`."""
    return _output(option, "dir")


def _output(option: str, kind: str) -> Callable[[str], str]:
    def parse(text: str) -> str:
        from esu.cli._common import OutputError, check_output_dir, check_output_file

        if text == "" and kind == "dir":
            return text
        try:
            (check_output_dir if kind == "dir" else check_output_file)(text, option)
        except OutputError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix(f"{option}: ")) from None
        return text

    parse.__name__ = f"output {kind}"
    return parse
