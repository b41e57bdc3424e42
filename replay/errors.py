"""Errors of the replay package (each also inherits the matching builtin)."""

from __future__ import annotations

from esu.errors import EsuError

__all__ = ["ReplayError", "ReplayInputError", "ReplayDataError", "ReplayFileError"]


class ReplayError(EsuError, RuntimeError):
    """A replay, validation or report step cannot proceed."""


class ReplayInputError(EsuError, ValueError):
    """An argument (array shape, parameter, spec) is outside what the replay accepts."""


class ReplayDataError(EsuError, ValueError):
    """A log lacks what the replay needs (channel, mode, columns) or holds unusable values."""


class ReplayFileError(EsuError, OSError):
    """A model, controller or spec file cannot be read, or a report cannot be written."""
