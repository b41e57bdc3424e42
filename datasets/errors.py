"""Errors of the ``datasets`` package (truth simulator and shipped logs)."""

from __future__ import annotations

from esu.errors import EsuError

__all__ = ["DatasetError", "UnknownDatasetError", "SimulationError"]


class DatasetError(EsuError, ValueError):
    """A simulator parameter, scenario setting or dataset file is invalid."""


class UnknownDatasetError(EsuError, LookupError):
    """A dataset or scenario name is not known."""

    def __str__(self) -> str:  # LookupError would otherwise quote the message like a key
        return str(self.args[0]) if self.args else ""


class SimulationError(EsuError, RuntimeError):
    """The simulation left its valid range (e.g. diverged or the pose is unreachable)."""
