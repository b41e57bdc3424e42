"""Identification of the ESU plant: excitation, FRFs, parametric fits, uncertainty, validation.

Works on numpy arrays and pandas DataFrames handed over by its caller; never reads files.
"""

from sysid.api import identify
from sysid.bootstrap import BootstrapResult, bootstrap_periods
from sysid.closed_loop import frf_indirect, frf_indirect_periodic, frf_two_stage
from sysid.coordinates import currents_to_dof_forces, dof_forces_to_currents, sensors_to_dof
from sysid.errors import ModelError, SysidError, SysidWarning
from sysid.excitation import Excitation, log_chirp, multisine, prbs, scale_to_limits
from sysid.family import FamilyModel, Structure
from sysid.frf import Frf, frf_periodic, frf_welch, frf_welch_matrix, transient_periods
from sysid.identify import DofIdentifier
from sysid.lpm import frf_lpm
from sysid.ml import MlFit, ml_fit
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
from sysid.plant_id import PlantIdentifier, coupling_warning, dof_signals, identify_log, summary
from sysid.rational import RationalFit, sk_fit
from sysid.siso import SisoResult, identify_siso
from sysid.stabilization import StabilizationDiagram, stabilization_diagram
from sysid.validation import Validation, simulate_dof, validate
from sysid.windows import WindowResult, identify_windows, track_table

__all__ = [
    "SCHEMA_VERSION",
    "BootstrapResult",
    "DofIdentifier",
    "DofModel",
    "Excitation",
    "FamilyModel",
    "Frf",
    "MlFit",
    "ModelError",
    "PlantIdentifier",
    "PlantModel",
    "PlatformMode",
    "Provenance",
    "RationalFit",
    "RobotPair",
    "SisoResult",
    "StabilizationDiagram",
    "StateSpaceArrays",
    "Structure",
    "SysidError",
    "SysidWarning",
    "Validation",
    "WindowResult",
    "bootstrap_periods",
    "coupling_warning",
    "currents_to_dof_forces",
    "dof_forces_to_currents",
    "dof_signals",
    "frf_indirect",
    "frf_indirect_periodic",
    "frf_lpm",
    "frf_periodic",
    "frf_two_stage",
    "frf_welch",
    "frf_welch_matrix",
    "identify",
    "identify_siso",
    "identify_log",
    "identify_windows",
    "log_chirp",
    "ml_fit",
    "multisine",
    "prbs",
    "scale_to_limits",
    "sensors_to_dof",
    "simulate_dof",
    "sk_fit",
    "stabilization_diagram",
    "summary",
    "track_table",
    "transient_periods",
    "two_mass_dof",
    "validate",
]
