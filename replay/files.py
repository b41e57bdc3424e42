"""Reading the JSON inputs of a replay (model, controller, spec) with clear errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, TypeVar

from replay.errors import ReplayFileError
from esu.jsonio import read_text_file

__all__ = ["read_json_file", "load_model", "load_controller", "load_spec", "load_sensor"]

T = TypeVar("T")


def read_json_file(path: str | Path, parse: Callable[[str], T], what: str) -> T:
    """Read ``path`` and parse it with ``parse`` (a ``from_json``); says what was expected if absent."""
    return parse(read_text_file(path, what, ReplayFileError))


def load_model(path: str | Path) -> Any:
    """A :class:`sysid.PlantModel` from JSON (``esu identify -o``); :func:`controller.files.load_plant`."""
    from controller.files import load_plant

    return load_plant(path)


def load_controller(path: str | Path) -> Any:
    """A :class:`controller.ControllerConfig` from JSON (``esu tune -o``); :func:`controller.files.load_controller`."""
    from controller.files import load_controller as _load

    return _load(path)


def load_spec(path: str | Path) -> Any:
    """A :class:`replay.Spec` from JSON."""
    from replay.metrics import Spec

    return read_json_file(path, Spec.from_json, "replay spec")


def load_sensor(path: str | Path) -> Any:
    """A :class:`replay.SensorModel` from JSON (``sensor_model.json`` of ``esu replay --report``)."""
    from replay.sensor import SensorModel

    return read_json_file(path, SensorModel.from_json, "sensor model")
