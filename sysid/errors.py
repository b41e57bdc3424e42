"""Errors of the identification package."""

from __future__ import annotations

from esu.errors import EsuError

__all__ = ["SysidError", "ModelError", "SysidWarning"]


class SysidError(EsuError, ValueError):
    """Identification cannot proceed or its result cannot be trusted."""


class ModelError(EsuError, ValueError):
    """A plant model is invalid (non-positive frequency, negative damping, bad JSON...)."""


class SysidWarning(UserWarning):
    """Identification went ahead, but something in the data deserves a look (low coherence, partial band...)."""
