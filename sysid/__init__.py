"""Identification of the ESU plant: excitation, FRFs, parametric fits, uncertainty, validation.

Works on numpy arrays and pandas DataFrames handed over by its caller; never reads files.
"""

from sysid.errors import ModelError, SysidError
from sysid.model import (
    SCHEMA_VERSION,
    DofModel,
    PlantModel,
    PlatformMode,
    Provenance,
    RobotPair,
    StateSpaceArrays,
    two_mass_dof,
)

__all__ = [
    "SCHEMA_VERSION",
    "DofModel",
    "ModelError",
    "PlantModel",
    "PlatformMode",
    "Provenance",
    "RobotPair",
    "StateSpaceArrays",
    "SysidError",
    "two_mass_dof",
]
