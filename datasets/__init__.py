"""Truth simulator of UR10 + stabilization unit and the shipped example logs with their truth.

* :func:`simulate` runs a named scenario (or a :class:`Scenario`) with truth parameters drawn
  from a seed and returns the log frames, config and truth (:class:`SimResult`, ``.write(path)``).
* :func:`list`, :func:`load`, :func:`path` give the shipped datasets in ``datasets/data/``.
* :func:`linear_model_at`, :func:`modes_at_pose`, :func:`truth_plant` give the exact linearization
  at any pose (eigenfrequencies and damping, and the plant per DOF as a ``sysid.PlantModel``).
"""

from datasets.errors import DatasetError, SimulationError, UnknownDatasetError
from datasets.kinematics import WORKSPACE, Workspace
from datasets.physics import LinearModel, Modes, linear_model_at, modes_at_pose
from datasets.params import PARAM_RANGES, RigConfig, TruthParams
from datasets.registry import DatasetInfo, info, load, path
from datasets.registry import list_datasets as list  # noqa: A001 - the contract name datasets.list()
from datasets.scenarios import SCENARIOS, Scenario, get_scenario
from datasets.simulator import SimResult, nominal_controller, simulate, truth_plant
from datasets.trajectory import Move, Trajectory

__all__ = [
    "DatasetError",
    "DatasetInfo",
    "LinearModel",
    "Modes",
    "Move",
    "PARAM_RANGES",
    "RigConfig",
    "SCENARIOS",
    "Scenario",
    "SimResult",
    "SimulationError",
    "Trajectory",
    "TruthParams",
    "UnknownDatasetError",
    "WORKSPACE",
    "Workspace",
    "get_scenario",
    "info",
    "linear_model_at",
    "list",
    "load",
    "modes_at_pose",
    "nominal_controller",
    "path",
    "simulate",
    "truth_plant",
]
