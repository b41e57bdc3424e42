"""The toolkit's one error family (defined in :mod:`esu.core.errors`; this path is kept for callers)."""

from __future__ import annotations

from esu.core.errors import EsuError, EsuIOError, EsuSchemaError, EsuValueError, ModeError, RigConfigError

__all__ = ["EsuError", "EsuValueError", "EsuIOError", "EsuSchemaError", "RigConfigError", "ModeError"]
