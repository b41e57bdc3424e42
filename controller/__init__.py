"""The PPF + PI stabilizer: sensor transform, control law, discretization, tuning, loop analysis, export.

Never reads logs. See README section "Controller" and docs/interfaces.md for the contract.
"""

from controller.config import SCHEMA_VERSION, ControllerConfig, DofControllerParams
from controller.discretize import discretize_dof, dof_controller_ss, ppf_state_space, tustin_prewarp_dt
from controller.errors import AnalysisError, ConfigError, ControllerError, ControllerFileError, TuningError
from controller.export import c_header, matrices_to_dict
from controller.fig4 import Fig4Case, fig4_cases, loop_summary
from controller.files import load_controller, load_plant
from controller.loop import (
    ClosedLoopPoles,
    LoopResponse,
    LoopSpec,
    Margins,
    closed_loop_poles,
    loop_response,
    loop_spec,
    margins,
    noise_rms_gain,
)
from controller.matrices import DOFS, StabilizerMatrices, stabilizer_matrices
from controller.robustness import (
    FamilyMember,
    MassInteraction,
    RobustnessReport,
    evaluate_family,
    first_mass_where_robot_matters,
    mass_interaction_study,
    plant_family,
)
from controller.sampling import zoh_with_delay
from controller.stabilizer import Stabilizer, StabilizerState, StepOutput, initial_state, stabilizer_step
from controller.transform import (
    allocation_matrix,
    allocation_matrix_inverse,
    dof_from_forces,
    dof_to_sensors,
    forces_from_dof,
    sensor_matrix,
    sensor_matrix_inverse,
    sensors_to_dof,
)
from controller.rejection import LoopSearch, robot_attenuation, robot_band_hz, with_extra_delay
from controller.tuning import STRATEGIES, DofTuning, TuningOptions, TuningResult, tune, tune_dof

__all__ = [
    "SCHEMA_VERSION",
    "STRATEGIES",
    "LoopSearch",
    "robot_attenuation",
    "robot_band_hz",
    "with_extra_delay",
    "AnalysisError",
    "ClosedLoopPoles",
    "ConfigError",
    "ControllerConfig",
    "ControllerError",
    "ControllerFileError",
    "Fig4Case",
    "c_header",
    "fig4_cases",
    "load_controller",
    "load_plant",
    "loop_summary",
    "matrices_to_dict",
    "zoh_with_delay",
    "DOFS",
    "DofControllerParams",
    "DofTuning",
    "FamilyMember",
    "MassInteraction",
    "RobustnessReport",
    "evaluate_family",
    "first_mass_where_robot_matters",
    "mass_interaction_study",
    "plant_family",
    "LoopResponse",
    "LoopSpec",
    "Margins",
    "Stabilizer",
    "StabilizerMatrices",
    "StabilizerState",
    "StepOutput",
    "TuningError",
    "TuningOptions",
    "TuningResult",
    "allocation_matrix",
    "allocation_matrix_inverse",
    "closed_loop_poles",
    "discretize_dof",
    "dof_controller_ss",
    "dof_from_forces",
    "dof_to_sensors",
    "forces_from_dof",
    "initial_state",
    "loop_response",
    "loop_spec",
    "margins",
    "noise_rms_gain",
    "ppf_state_space",
    "sensor_matrix",
    "sensor_matrix_inverse",
    "sensors_to_dof",
    "stabilizer_matrices",
    "stabilizer_step",
    "tune",
    "tune_dof",
    "tustin_prewarp_dt",
]
