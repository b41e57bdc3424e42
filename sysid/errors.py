"""Errors of the identification package."""

from __future__ import annotations

from esu.core.errors import ModelError
from esu.errors import EsuError

__all__ = ["SysidError", "ModelError", "SysidWarning"]


class SysidError(EsuError, ValueError):
    """Identification cannot proceed or its result cannot be trusted."""


class SysidWarning(UserWarning):
    """Identification went ahead, but something in the data deserves a look (low coherence, partial band...)."""
