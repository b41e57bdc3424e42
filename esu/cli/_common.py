"""Helpers shared by the subcommands: JSON output, progress, safe printing and output paths."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Iterator, TextIO

import numpy as np

from esu.errors import EsuIOError, EsuValueError

__all__ = [
    "to_jsonable",
    "print_json",
    "progress",
    "set_progress",
    "progress_enabled",
    "printable",
    "EscapingStream",
    "OutputError",
    "UsageError",
    "check_output_file",
    "check_output_dir",
    "writing",
]


class OutputError(EsuIOError):
    """An output file or directory of a command cannot be written."""


class UsageError(EsuValueError):
    """Options of a command that do not fit together (each one alone is checked while parsing)."""


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, dataclasses, paths and non-finite floats to JSON values.

    NaN and inf become ``None`` so the output is strict JSON.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(dataclasses.asdict(obj))
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented strict JSON on stdout."""
    print(json.dumps(to_jsonable(obj), indent=2, sort_keys=False, allow_nan=False, ensure_ascii=False))


# ---------------------------------------------------------------------------- progress
_progress: list[bool | None] = [None]  # None: only when stderr is a terminal


def set_progress(enabled: bool | None) -> None:
    """Show progress lines always (True), never (False) or only on a terminal (None, the default)."""
    _progress[0] = enabled


def progress_enabled() -> bool:
    """Whether progress is shown: ``--progress`` given, or stderr is a terminal."""
    enabled = _progress[0]
    return sys.stderr.isatty() if enabled is None else enabled


def progress(message: str) -> None:
    """Show a progress line on stderr when stderr is a terminal or ``--progress`` was given.

    Kept off stdout so ``--json`` output stays clean, and off a redirected stderr so an error
    stays the one line there.
    """
    if progress_enabled():
        print(message, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------- safe printing
def _escape_table() -> dict[int, str]:
    """Code points a terminal could act on, and the text shown instead (a JSON-valid escape)."""
    codes = [c for c in range(0x20) if c not in (0x09, 0x0A)] + [0x7F, *range(0x80, 0xA0)]
    codes += [0x200E, 0x200F, *range(0x202A, 0x202F), *range(0x2066, 0x206A)]  # bidirectional overrides
    codes += list(range(0xD800, 0xE000))  # surrogates: bytes of a file name that were not UTF-8
    return {c: f"\\u{c:04x}" for c in codes}


_ESCAPES = _escape_table()


def printable(text: str) -> str:
    """``text`` with control characters (C0 but tab and newline, DEL, C1, bidi overrides) and
    undecodable bytes shown as ``\\uXXXX``, so a topic name or a file name cannot move the cursor,
    clear the screen or set the terminal title. The escapes are valid inside JSON strings."""
    return text.translate(_ESCAPES)


class EscapingStream:
    """A text stream that passes everything written through :func:`printable`.

    ``keep_cr`` lets carriage returns through (stderr: a live status line rewrites itself; error
    and warning lines are single lines with all whitespace folded, so no name can use it there).
    """

    def __init__(self, inner: TextIO, keep_cr: bool = False) -> None:
        self._inner = inner
        self._table = {k: v for k, v in _ESCAPES.items() if not (keep_cr and k == 0x0D)}

    def write(self, text: str) -> int:
        self._inner.write(text.translate(self._table))
        return len(text)

    def __getattr__(self, name: str) -> Any:  # flush, isatty, fileno, encoding, ...
        return getattr(self._inner, name)


# ---------------------------------------------------------------------------- output paths
def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_writable(directory: Path, option: str, target: Path) -> None:
    """Create and remove a scratch file in ``directory`` (permission bits do not tell for root)."""
    if not directory.is_dir():
        raise OutputError(f"{option}: cannot write {target}: {directory} is not a directory; choose another path")
    try:
        fd, name = tempfile.mkstemp(prefix=".esu-write-check-", dir=directory)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise OutputError(f"{option}: cannot write into {directory}: {exc.strerror or exc}; "
                          "choose a writable directory") from None


def check_output_file(path: str | os.PathLike, option: str) -> Path:
    """Refuse an output file that cannot be written, before the command computes anything.

    ``path`` must not be a directory, and the folder it goes into (or the nearest existing
    ancestor, which the command creates the rest of) must accept a new file.
    """
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{option}: expected a file name; found the directory {p}. "
                          f"Give a file inside it, e.g. {p / 'out'}")
    if p.exists():
        return p  # overwritten later (a device such as /dev/stdout included)
    _probe_writable(_nearest_existing(p.parent), option, p)
    return p


def check_output_dir(path: str | os.PathLike, option: str) -> Path:
    """Refuse an output directory that exists as a file or cannot be created or written."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{option}: expected a directory; found the file {p}. Choose a directory name")
    _probe_writable(_nearest_existing(p), option, p)
    return p


@contextlib.contextmanager
def writing(path: str | os.PathLike, what: str) -> Iterator[None]:
    """Turn an ``OSError`` of the block (disk full, no permission, ...) into one clear :class:`OutputError`."""
    from esu.errors import EsuError

    try:
        yield
    except EsuError:
        raise
    except OSError as exc:
        where = exc.filename if exc.filename is not None else path
        raise OutputError(f"cannot write the {what} {where}: {exc.strerror or exc}; "
                          "check the free space and the permissions, or choose another path") from None
