"""The run's metadata records: ``esu.config`` (run configuration) and ``esu.truth`` (simulated runs).

Each record is an MCAP Metadata record ``{"json": <JSON text>}``. Non-finite floats become JSON
``null`` (strict JSON, readable by any tool); numpy scalars and arrays become numbers and lists.
"""

from __future__ import annotations

import json
import math
from typing import Any, Mapping

import numpy as np

from logging_io.errors import LogFrameError, LogSchemaError
from logging_io.modes import Mode
from logging_io.schema import SCHEMA_VERSION

__all__ = [
    "CONFIG_RECORD",
    "TRUTH_RECORD",
    "SOURCES",
    "CONFIG_DEFAULTS",
    "to_json_value",
    "normalise_config",
    "encode_record",
    "decode_record",
    "check_schema_version",
]

CONFIG_RECORD = "esu.config"
TRUTH_RECORD = "esu.truth"
SOURCES = ("simulator", "rig", "import")
#: Values filled in when a config leaves them out (docs/interfaces.md defaults).
CONFIG_DEFAULTS: Mapping[str, Any] = {
    "schema_version": SCHEMA_VERSION,
    "d_m": 0.06,
    "actuator_arm_m": 0.03,
    "force_constant_n_per_a": [10.0, 10.0],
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


def normalise_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a run configuration and fill the documented defaults.

    Required: ``fs_hz`` (> 0) and ``source`` (one of :data:`SOURCES`). Checked when present:
    ``schema_version``, ``mode`` (a :class:`~logging_io.Mode` name), ``start_time_ns`` (int >= 0),
    ``d_m``, ``actuator_arm_m`` (> 0), ``force_constant_n_per_a`` (a number or two numbers > 0).
    """
    if not isinstance(config, Mapping):
        raise LogFrameError(f"expected the run config as a dict; found {type(config).__name__}")
    cfg = {**CONFIG_DEFAULTS, **to_json_value(dict(config))}
    check_schema_version(cfg["schema_version"], "run config")
    missing = [k for k in ("fs_hz", "source") if k not in cfg]
    if missing:
        raise LogFrameError(
            f"run config lacks {missing}; expected at least fs_hz [Hz] and source "
            f"({', '.join(SOURCES)}). Add them to the config dict."
        )
    for key in ("fs_hz", "d_m", "actuator_arm_m"):
        v = cfg[key]
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
            raise LogFrameError(f"run config {key}: expected a finite number > 0; found {v!r}")
    kf = cfg["force_constant_n_per_a"]
    kf = [kf, kf] if isinstance(kf, (int, float)) and not isinstance(kf, bool) else kf
    if not (isinstance(kf, list) and len(kf) == 2 and all(isinstance(k, (int, float)) and k and k > 0 for k in kf)):
        raise LogFrameError(
            f"run config force_constant_n_per_a: expected two numbers > 0 [N/A] (left, right); found {kf!r}"
        )
    cfg["force_constant_n_per_a"] = [float(k) for k in kf]
    if cfg["source"] not in SOURCES:
        raise LogFrameError(f"run config source: expected one of {SOURCES}; found {cfg['source']!r}")
    if "mode" in cfg:
        cfg["mode"] = Mode.parse(cfg["mode"]).name
    if "start_time_ns" in cfg:
        s = cfg["start_time_ns"]
        if not isinstance(s, int) or isinstance(s, bool) or s < 0:
            raise LogFrameError(f"run config start_time_ns: expected an integer >= 0 [ns]; found {s!r}")
    return cfg


def encode_record(value: Mapping[str, Any]) -> dict[str, str]:
    """The MCAP metadata map of a record: ``{"json": <strict JSON text>}``."""
    return {"json": json.dumps(to_json_value(value), allow_nan=False, sort_keys=False)}


def decode_record(name: str, data: Mapping[str, str]) -> Any:
    """Parse an ``esu.*`` metadata record's ``json`` entry; raise :class:`LogSchemaError` if broken."""
    try:
        return json.loads(data["json"])
    except (KeyError, TypeError, ValueError) as exc:
        raise LogSchemaError(
            f"metadata record {name!r}: expected a 'json' entry with JSON text; found keys "
            f"{sorted(data)} ({exc}). The file's metadata is damaged or foreign."
        ) from None
