"""The shipped example datasets: names, files, manifest, loader.

``datasets/data/manifest.json`` lists every shipped log with its scenario, seeds, duration and
truth; it is written by :mod:`datasets.build` (never by hand).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from datasets.errors import DatasetError, UnknownDatasetError

__all__ = ["DATA_DIR", "MANIFEST", "DatasetInfo", "list_datasets", "path", "load", "info", "read_manifest"]

DATA_DIR = Path(__file__).resolve().parent / "data"
MANIFEST = DATA_DIR / "manifest.json"
MANIFEST_SCHEMA_VERSION = "1.0"


@dataclass(frozen=True)
class DatasetInfo:
    """One shipped dataset as listed in the manifest.

    Attributes
    ----------
    name : str
        Dataset name (also the file stem).
    file : str
        File name in ``datasets/data/``.
    scenario : str
        Scenario it was simulated from.
    seed, truth_seed : int
        ``esu simulate SCENARIO --seed seed --truth-seed truth_seed`` regenerates it.
    duration_s : float
    mode : str
    description : str
    size_bytes : int
    sha256 : str
    truth : dict
        Drawn parameters, the plant per DOF and the error summary.
    command : str
        The ``esu simulate`` command line that regenerates the file bit for bit.
    """

    name: str
    file: str
    scenario: str
    seed: int
    truth_seed: int | None
    duration_s: float
    mode: str
    description: str
    size_bytes: int
    sha256: str
    truth: dict = field(default_factory=dict, compare=False)
    command: str = ""

    @property
    def path(self) -> Path:
        return DATA_DIR / self.file

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("name", "file", "scenario", "seed", "truth_seed", "duration_s", "mode",
                                               "description", "size_bytes", "sha256", "truth", "command")}


def read_manifest(manifest: Path = MANIFEST) -> list[DatasetInfo]:
    """All entries of the manifest (raises :class:`DatasetError` if it is missing or malformed)."""
    try:
        d = json.loads(Path(manifest).read_text())
    except FileNotFoundError:
        raise DatasetError(f"dataset manifest {manifest} not found; build the datasets with "
                           "`python -m datasets.build`") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"dataset manifest {manifest} is not valid JSON ({exc}); rebuild it with "
                           "`python -m datasets.build`") from None
    version = str(d.get("schema_version", ""))
    if version.split(".")[0] != MANIFEST_SCHEMA_VERSION.split(".")[0]:
        raise DatasetError(f"dataset manifest schema_version {MANIFEST_SCHEMA_VERSION} expected; found {version or 'none'}")
    try:
        return [DatasetInfo(**e) for e in d["datasets"]]
    except (KeyError, TypeError) as exc:
        raise DatasetError(f"dataset manifest {manifest} has a malformed entry ({exc}); rebuild it") from None


def list_datasets() -> list[DatasetInfo]:
    """The shipped datasets, in manifest order."""
    return read_manifest()


def info(name: str) -> DatasetInfo:
    """The manifest entry of dataset ``name``."""
    entries = read_manifest()
    for e in entries:
        if e.name == name:
            return e
    raise UnknownDatasetError(f"unknown dataset {name!r}; shipped: {', '.join(e.name for e in entries)}")


def path(name: str) -> Path:
    """Path of the shipped file of dataset ``name`` (checked to exist)."""
    e = info(name)
    if not e.path.is_file():
        raise DatasetError(f"dataset {name!r} is listed but its file {e.path} is missing; rebuild it with "
                           f"`python -m datasets.build --only {name}`")
    return e.path


def load(name: str, **read_kwargs: Any):
    """Read dataset ``name`` with :func:`logging_io.read_log` (truth in ``Log.truth``)."""
    from logging_io import read_log

    return read_log(path(name), **read_kwargs)
