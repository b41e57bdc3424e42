"""The toolkit's one error family.

Every error the toolkit raises on purpose derives from :class:`EsuError`. Package-specific
subclasses also inherit the matching builtin (``ValueError``, ``OSError``, ...) so callers that
catch builtins keep working. Messages say what was expected, what was found and what to do.
"""

from __future__ import annotations

__all__ = ["EsuError", "EsuValueError", "EsuIOError", "EsuSchemaError", "RigConfigError", "ModeError", "ModelError",
           "LtiError", "EsuDependencyError"]


class EsuError(Exception):
    """Base class of every error the ESU toolkit raises on purpose."""


class EsuValueError(EsuError, ValueError):
    """An argument or a data value is outside what the toolkit accepts."""


class EsuIOError(EsuError, OSError):
    """A file could not be read or written."""


class EsuSchemaError(EsuValueError):
    """A JSON document does not match its schema (kind, version, keys, types, ranges)."""


class RigConfigError(EsuSchemaError):
    """A log's run configuration (``esu.config``) has a missing or invalid field."""


class ModeError(EsuValueError):
    """A value names no unit mode (:class:`esu.core.modes.Mode`)."""


class ModelError(EsuValueError):
    """A plant model is invalid (non-positive frequency, negative damping, bad JSON...); also ``sysid.ModelError``."""


class LtiError(EsuValueError):
    """A linear system cannot be sampled or converted as asked (wrong shape, discrete where continuous expected)."""


class EsuDependencyError(EsuError, ImportError):
    """An optional package a function needs is not installed; the message names it and how to install it."""
