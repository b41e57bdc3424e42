"""Errors of the sweep workflow (each also inherits the matching builtin)."""

from __future__ import annotations

from esu.errors import EsuError

__all__ = ["StudyError", "StudyFileError"]


class StudyError(EsuError, RuntimeError):
    """A study cannot be run (executor, output directory, a case that cannot be evaluated)."""


class StudyFileError(EsuError, ValueError):
    """A study file is malformed: unknown key or axis, empty range, a log that is not a reference run.

    The message names the file, the line (when it can be found) and the key.
    """
