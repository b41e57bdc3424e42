"""Truth simulator of UR10 + stabilization unit and the shipped example logs with their truth.

* :func:`simulate` runs a named scenario (or a :class:`Scenario`) with truth parameters drawn
  from a seed and returns the log frames, config and truth (:class:`SimResult`, ``.write(path)``).
* :func:`list`, :func:`load`, :func:`path` give the shipped datasets in ``datasets/data/``.
* :func:`linear_model_at`, :func:`modes_at_pose`, :func:`truth_plant` give the exact linearization
  at any pose (eigenfrequencies and damping, and the plant per DOF as a ``sysid.PlantModel``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from datasets.errors import DatasetError, SimulationError, UnknownDatasetError
from datasets.kinematics import WORKSPACE, Workspace
from datasets.params import PARAM_RANGES, RigConfig, TruthParams
from datasets.registry import DatasetInfo, info, load, path
from datasets.registry import list_datasets as list  # noqa: A001 - the contract name datasets.list()
from datasets.scenarios import SCENARIOS, Scenario, get_scenario
from datasets.trajectory import Move, Trajectory

if TYPE_CHECKING:
    from datasets.physics import LinearModel, Modes, linear_model_at, modes_at_pose
    from datasets.simulator import SimResult, nominal_controller, simulate, truth_plant

#: names whose modules load numba, scipy and the controller: imported on first use, so that
#: listing, locating and loading the shipped datasets stays light
_LAZY = {
    "LinearModel": "datasets.physics",
    "Modes": "datasets.physics",
    "linear_model_at": "datasets.physics",
    "modes_at_pose": "datasets.physics",
    "SimResult": "datasets.simulator",
    "nominal_controller": "datasets.simulator",
    "simulate": "datasets.simulator",
    "truth_plant": "datasets.simulator",
}


def __getattr__(name: str) -> Any:
    """Import the simulator's names on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'datasets' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value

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
