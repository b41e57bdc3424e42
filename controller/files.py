"""Reading and writing the JSON files the controller commands use (plant model, controller config)."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, TypeVar

from controller.config import ControllerConfig
from controller.errors import ControllerFileError
from esu.core.plant import PlantModel
from esu.jsonio import read_text_file

__all__ = ["load_plant", "load_controller", "write_text"]

T = TypeVar("T")


def _read(path: str | Path, parse: Callable[[str], T], what: str) -> T:
    return parse(read_text_file(path, what, ControllerFileError))


def load_plant(path: str | Path) -> PlantModel:
    """A :class:`sysid.PlantModel` from ``esu identify -o model.json`` (or ``PlantModel.to_json``)."""
    return _read(path, PlantModel.from_json, "plant model (esu identify -o model.json)")


def load_controller(path: str | Path) -> ControllerConfig:
    """A :class:`ControllerConfig` from ``esu tune -o controller.json``."""
    return _read(path, ControllerConfig.from_json, "controller (esu tune -o controller.json)")


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` (creating parent folders); clear error when that fails."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ControllerFileError(f"cannot write {p}: {exc.strerror or exc}; choose a writable path") from exc
    return p
