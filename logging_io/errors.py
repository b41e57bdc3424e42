"""Errors and warnings of :mod:`logging_io`.

Every error derives from :class:`esu.errors.EsuError` and from the matching builtin, so callers
that catch ``ValueError``, ``KeyError`` or ``OSError`` keep working. Messages say what was
expected, what was found and what to do.
"""

from __future__ import annotations

from esu.errors import EsuError, EsuIOError, EsuValueError

__all__ = [
    "LogError",
    "LogFileError",
    "LogFormatError",
    "LogDamagedError",
    "LogSizeError",
    "LogSchemaError",
    "LogChannelError",
    "LogFrameError",
    "LogArgumentError",
    "LogDependencyError",
    "LogSalvageWarning",
]


class LogError(EsuError):
    """Base class of every error :mod:`logging_io` raises."""


class LogFileError(LogError, EsuIOError):
    """The log file cannot be opened or written (missing, a directory, no permission)."""


class LogFormatError(LogError, EsuValueError):
    """The file is not a readable MCAP file (bad magic, broken record structure)."""


class LogDamagedError(LogFormatError):
    """The file is truncated or has damaged chunks and ``salvage=False`` was asked for."""


class LogSizeError(LogFormatError):
    """A record declares a size that is absurd for an ESU log; refused before allocating."""


class LogSchemaError(LogError, EsuValueError):
    """A channel or metadata record has a schema (version) this toolkit cannot read."""


class LogChannelError(LogError, LookupError):
    """A requested channel is not in the log; the message names the channels that are."""


class LogFrameError(LogError, EsuValueError):
    """A frame handed to :class:`~logging_io.LogWriter` lacks columns or has bad values."""


class LogArgumentError(LogError, EsuValueError):
    """An argument of :func:`~logging_io.read_log` or :class:`~logging_io.LogWriter` is invalid."""


class LogDependencyError(LogError, ImportError):
    """A package the file needs (e.g. ``lz4`` for lz4-compressed chunks) is not installed."""


class LogSalvageWarning(UserWarning):
    """Data was lost while reading a damaged log; the message says how much and where.

    The same loss is recorded in :attr:`logging_io.Log.checks` (kind ``"salvage"``).
    """
