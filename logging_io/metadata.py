"""The run's metadata records: ``esu.config`` (run configuration) and ``esu.truth`` (simulated runs).

Each record is an MCAP Metadata record ``{"json": <JSON text>}``. Non-finite floats become JSON
``null`` (strict JSON, readable by any tool); numpy scalars and arrays become numbers and lists.
"""

from __future__ import annotations

import json
import math
from typing import Any, Mapping

import numpy as np

from esu.core.jsonio import loads_strict
from esu.core.rigconfig import (
    DEFAULT_ACTUATOR_ARM_M,
    DEFAULT_D_M,
    DEFAULT_FORCE_CONSTANT_N_PER_A,
    SOURCES,
    RigConfig,
)
from logging_io.errors import LogFrameError, LogSchemaError
from logging_io.schema import SCHEMA_VERSION

__all__ = [
    "CONFIG_RECORD",
    "TRUTH_RECORD",
    "SOURCES",
    "CONFIG_DEFAULTS",
    "to_json_value",
    "normalise_config",
    "parse_config",
    "encode_record",
    "decode_record",
    "check_schema_version",
]

CONFIG_RECORD = "esu.config"
TRUTH_RECORD = "esu.truth"
#: Values filled in when a config leaves them out (docs/interfaces.md defaults; :mod:`esu.core.rigconfig`).
CONFIG_DEFAULTS: Mapping[str, Any] = {
    "schema_version": SCHEMA_VERSION,
    "d_m": DEFAULT_D_M,
    "actuator_arm_m": DEFAULT_ACTUATOR_ARM_M,
    "force_constant_n_per_a": [DEFAULT_FORCE_CONSTANT_N_PER_A, DEFAULT_FORCE_CONSTANT_N_PER_A],
}


def to_json_value(obj: Any) -> Any:
    """Convert numpy values, tuples and non-finite floats (-> ``None``) to plain JSON values."""
    if isinstance(obj, Mapping):
        return {str(k): to_json_value(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_json_value(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_json_value(obj.tolist())
    if isinstance(obj, np.generic):
        return to_json_value(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, (str, bool, int, float)):
        return obj
    raise LogFrameError(
        f"expected metadata made of JSON values (dict, list, str, number, bool, None, numpy); "
        f"found {type(obj).__name__}: {obj!r}. Convert it (e.g. with .to_dict()) before writing."
    )


def check_schema_version(version: Any, what: str) -> str:
    """Return ``version`` if its major number is this toolkit's; raise :class:`LogSchemaError` else."""
    if not isinstance(version, str) or not version.split(".")[0].isdigit():
        raise LogSchemaError(
            f"{what}: expected a schema_version like '{SCHEMA_VERSION}'; found {version!r}. "
            "The file was not written by the ESU toolkit or its metadata is damaged."
        )
    if version.split(".")[0] != SCHEMA_VERSION.split(".")[0]:
        raise LogSchemaError(
            f"{what}: schema version {version} is not readable by this toolkit (reads {SCHEMA_VERSION.split('.')[0]}.x). "
            "Update the ESU toolkit, or convert the file with the toolkit version that wrote it."
        )
    return version


def parse_config(config: Any, what: str = "run config", error: type[Exception] = LogFrameError, *,
                 fill_version: bool = True) -> RigConfig:
    """The typed :class:`~esu.core.RigConfig` of a run configuration, its schema version checked first.

    Parameters
    ----------
    config : mapping
        The configuration (a writer's dict, or a read ``esu.config`` record).
    what : str
        Names it in messages.
    error : type of Exception
        Raised for an invalid field (one message naming the field, what was expected and found).
    fill_version : bool
        Fill a missing ``schema_version`` with this toolkit's (a writer's dict); ``False`` refuses it
        (a record read from a file).

    Raises
    ------
    LogSchemaError
        For a missing (with ``fill_version=False``) or other major schema version.
    """
    if not isinstance(config, Mapping):
        raise error(f"{what}: expected a JSON object (key -> value); found {type(config).__name__}")
    cfg = to_json_value(dict(config)) if fill_version else dict(config)
    if fill_version:
        cfg.setdefault("schema_version", SCHEMA_VERSION)
    check_schema_version(cfg.get("schema_version"), what)
    return RigConfig.from_config({**CONFIG_DEFAULTS, **cfg}, what=what, error=error)


def normalise_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a run configuration and fill the documented defaults (:func:`parse_config`).

    Required: ``fs_hz`` and ``source`` (one of :data:`SOURCES`). Checked when present:
    ``schema_version``, ``mode`` (a :class:`~logging_io.Mode` name or number), ``start_time_ns``
    (integer in [0, 2^63)), ``d_m``, ``actuator_arm_m`` (> 0), ``force_constant_n_per_a`` (a
    number or two numbers > 0); ranges in :mod:`esu.core.limits`.
    """
    if isinstance(config, Mapping):
        missing = [k for k in ("fs_hz", "source") if k not in config]
        if missing:
            raise LogFrameError(
                f"run config lacks {missing}; expected at least fs_hz [Hz] and source "
                f"({', '.join(SOURCES)}). Add them to the config dict."
            )
    return parse_config(config).to_config()


def encode_record(value: Mapping[str, Any]) -> dict[str, str]:
    """The MCAP metadata map of a record: ``{"json": <strict JSON text>}``."""
    return {"json": json.dumps(to_json_value(value), allow_nan=False, sort_keys=False)}


def decode_record(name: str, data: Mapping[str, str]) -> Any:
    """Parse an ``esu.*`` metadata record's ``json`` entry; raise :class:`LogSchemaError` if broken."""
    if not isinstance(data, Mapping) or not isinstance(data.get("json"), str):
        raise LogSchemaError(
            f"metadata record {name!r}: expected a 'json' entry with JSON text; found "
            f"{sorted(data) if isinstance(data, Mapping) else type(data).__name__}. "
            "The file's metadata is damaged or foreign."
        )
    return loads_strict(data["json"], f"metadata record {name!r}", LogSchemaError)
