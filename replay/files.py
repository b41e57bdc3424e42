"""Reading the JSON inputs of a replay (model, controller, spec) with clear errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, TypeVar

from esu.core.jsonio import read_text_file
from replay.errors import ReplayFileError

__all__ = ["read_json_file", "load_model", "load_controller", "load_spec", "load_sensor"]

T = TypeVar("T")


def read_json_file(path: str | Path, parse: Callable[[str], T], what: str) -> T:
    """Read ``path`` and parse it with ``parse`` (a ``from_json``); says what was expected if absent."""
    return parse(read_text_file(path, what, ReplayFileError))


def load_model(path: str | Path) -> Any:
    """A :class:`esu.core.plant.PlantModel` from JSON (``esu identify -o``); a file that cannot be read
    raises :class:`ReplayFileError`, a bad document :class:`esu.core.errors.ModelError`."""
    from esu.core.plant import PlantModel

    return read_json_file(path, PlantModel.from_json, "plant model (esu identify -o model.json)")


def load_controller(path: str | Path) -> Any:
    """A :class:`controller.ControllerConfig` from JSON (``esu tune -o``); a file that cannot be read
    raises :class:`ReplayFileError`, a bad document :class:`controller.ConfigError`."""
    from controller.config import ControllerConfig

    return read_json_file(path, ControllerConfig.from_json, "controller (esu tune -o controller.json)")


def load_spec(path: str | Path) -> Any:
    """A :class:`replay.Spec` from JSON."""
    from replay.metrics import Spec

    return read_json_file(path, Spec.from_json, "replay spec")


def load_sensor(path: str | Path) -> Any:
    """A :class:`replay.SensorModel` from JSON (``sensor_model.json`` of ``esu replay --report``)."""
    from replay.sensor import SensorModel

    return read_json_file(path, SensorModel.from_json, "sensor model")
