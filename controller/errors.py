"""Errors of the controller package."""

from __future__ import annotations

from esu.errors import EsuError

__all__ = ["ControllerError", "ConfigError", "TuningError", "AnalysisError", "ControllerFileError"]


class ControllerError(EsuError, ValueError):
    """Base class of the controller package's errors."""


class ConfigError(ControllerError):
    """A controller configuration or its JSON is invalid (non-finite gain, zeta_c <= 0, ...)."""


class TuningError(ControllerError):
    """No design meets the requested constraints; the message says which constraint failed."""


class AnalysisError(ControllerError):
    """A loop cannot be analysed as asked (wrong model type, unknown DOF, bad frequency grid...)."""


class ControllerFileError(EsuError, OSError):
    """A controller or plant file could not be read or written."""
