"""The identified-plant type (defined in :mod:`esu.core.plant`; this path is kept for callers)."""

from __future__ import annotations

from esu.core.plant import (
    PLANT_MODEL_SCHEMA,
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
    "PLANT_MODEL_SCHEMA",
    "PlatformMode",
    "RobotPair",
    "DofModel",
    "Provenance",
    "PlantModel",
    "StateSpaceArrays",
    "two_mass_dof",
]
