"""What an import produced: the channel tables, the run config and the record of every conversion."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np
import pandas as pd

from logging_io.importers.errors import ImportError_
from logging_io.metadata import to_json_value
from logging_io.importers.fields import ROBOT, ROBOT_FIELDS, STABILIZER, STABILIZER_FIELDS, TIME_FIELD

if TYPE_CHECKING:
    from logging_io.checks import CheckReport

__all__ = ["RECORD_SCHEMA_VERSION", "START_TIME_SOURCES", "FieldConversion", "FilledField", "ConversionRecord", "ImportedLog"]

#: Schema version of :class:`ConversionRecord` JSON ("major.minor").
RECORD_SCHEMA_VERSION = "1.0"

#: Where ``start_time_ns`` came from: the options, the file itself, or the default 0.
START_TIME_SOURCES = ("option", "file", "default")

#: DataFrame columns per channel, as ``read_log`` returns them (docs/interfaces.md).
COLUMNS: Mapping[str, tuple[str, ...]] = {
    STABILIZER: (TIME_FIELD, "log_time_ns") + STABILIZER_FIELDS,
    ROBOT: (TIME_FIELD, "log_time_ns") + ROBOT_FIELDS,
}


@dataclass(frozen=True)
class FieldConversion:
    """One source column written into one schema field: ``value_si = scale * factor * value``."""

    field: str
    channel: str
    source: str
    unit: str
    si_unit: str
    factor: float
    scale: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.factor) and self.factor > 0):
            raise ImportError_(f"conversion factor of {self.field!r} must be finite and > 0; found {self.factor}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "field": self.field, "channel": self.channel, "source": self.source, "unit": self.unit,
            "si_unit": self.si_unit, "factor": self.factor, "scale": self.scale,
        }


@dataclass(frozen=True)
class FilledField:
    """A schema field the source did not have, and how it was filled."""

    field: str
    channel: str
    how: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"field": self.field, "channel": self.channel, "how": self.how}


@dataclass(frozen=True)
class ConversionRecord:
    """Everything the import did, stored in the log's ``esu.config`` under ``"import"``.

    Attributes
    ----------
    source_file
        File name of the source (without its directory).
    format
        Format key (``csv``, ``rtde_csv``, ``dspace_mat``, ``mdf4``).
    mapping
        The effective mapping ``{field: {"column", "unit", "scale"}}`` (defaults included).
    conversions, filled
        Per-field unit conversions and filled fields.
    unused_columns
        Source signals that went nowhere (nothing is dropped without a record).
    time_origin_s
        Source time [s] that became ``start_time_ns``.
    samples
        Channel -> number of samples written.
    info
        Format-specific facts (dialect, MAT version, declared sample period, ...).
    notes
        Plain-language remarks (e.g. a declared rate that disagrees with the time column).
    start_time_from
        Where ``start_time_ns`` came from (:data:`START_TIME_SOURCES`): only ``"option"`` and
        ``"file"`` are absolute clock times; ``"default"`` is 0 = the first sample.
    """

    source_file: str
    format: str
    mapping: Mapping[str, Mapping[str, Any]]
    conversions: tuple[FieldConversion, ...]
    filled: tuple[FilledField, ...]
    unused_columns: tuple[str, ...]
    time_origin_s: float
    samples: Mapping[str, int]
    info: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    start_time_from: str = "default"
    schema_version: str = RECORD_SCHEMA_VERSION

    def __post_init__(self) -> None:
        if self.start_time_from not in START_TIME_SOURCES:
            raise ImportError_(
                f"start_time_from must be one of {START_TIME_SOURCES}; found {self.start_time_from!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with ``schema_version``."""
        return {
            "schema_version": self.schema_version,
            "source": "import",
            "source_file": self.source_file,
            "format": self.format,
            "mapping": {k: dict(v) for k, v in self.mapping.items()},
            "unit_conversions": [c.to_dict() for c in self.conversions],
            "filled": [f.to_dict() for f in self.filled],
            "unused_columns": list(self.unused_columns),
            "time_origin_s": self.time_origin_s,
            "samples": dict(self.samples),
            "info": to_json_value(self.info),
            "notes": list(self.notes),
            "start_time_from": self.start_time_from,
        }

    def to_json(self) -> str:
        """Strict JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), allow_nan=False)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ConversionRecord":
        """Inverse of :meth:`to_dict`; refuses another major schema version."""
        version = data.get("schema_version")
        if not isinstance(version, str) or version.split(".")[0] != RECORD_SCHEMA_VERSION.split(".")[0]:
            raise ImportError_(
                f"import record schema version {RECORD_SCHEMA_VERSION.split('.')[0]}.x expected; found "
                f"{version!r}. Use a toolkit version that wrote this log"
            )
        return cls(
            source_file=data["source_file"],
            format=data["format"],
            mapping=data["mapping"],
            conversions=tuple(FieldConversion(**c) for c in data["unit_conversions"]),
            filled=tuple(FilledField(**f) for f in data["filled"]),
            unused_columns=tuple(data["unused_columns"]),
            time_origin_s=float(data["time_origin_s"]),
            samples=dict(data["samples"]),
            info=dict(data.get("info", {})),
            notes=tuple(data.get("notes", ())),
            start_time_from=data.get("start_time_from", "default"),
            schema_version=version,
        )


@dataclass(frozen=True)
class ImportedLog:
    """An imported recording in the log schema, ready for :class:`logging_io.LogWriter`.

    Attributes
    ----------
    stabilizer, robot
        DataFrames with the columns ``read_log`` returns (``t`` [s since start], ``log_time_ns``
        int64, then the fields), or ``None`` where the source has no such channel.
    config
        The run configuration for ``esu.config`` (``source: "import"``, ``"import"`` = the record).
    record
        The conversion record.
    """

    stabilizer: pd.DataFrame | None
    robot: pd.DataFrame | None
    config: Mapping[str, Any]
    record: ConversionRecord

    def __post_init__(self) -> None:
        if self.stabilizer is None and self.robot is None:
            raise ImportError_("an imported log needs at least one channel (stabilizer or robot); found none")
        for channel, frame in self.channels.items():
            if tuple(frame.columns) != COLUMNS[channel]:
                raise ImportError_(
                    f"{channel} table must have the columns {list(COLUMNS[channel])}; found {list(frame.columns)}"
                )
            ns = frame["log_time_ns"].to_numpy()
            if ns.dtype != np.int64 or (ns.size > 1 and np.any(np.diff(ns) <= 0)):
                raise ImportError_(f"{channel} log_time_ns must be strictly increasing int64")

    def checks(self) -> "CheckReport":
        """The log checks (:func:`logging_io.run_checks`: drops, time order, NaN, plausible ranges,
        jitter) on the imported tables, as ``read_log`` would report them for the written file."""
        from logging_io.checks import run_checks
        from logging_io.schema import TOPIC_ROBOT, TOPIC_STABILIZER

        topics = {TOPIC_STABILIZER: self.stabilizer, TOPIC_ROBOT: self.robot}
        return run_checks({k: v for k, v in topics.items() if v is not None}, self.config)

    @property
    def channels(self) -> dict[str, pd.DataFrame]:
        """Channel key -> DataFrame for the channels present."""
        return {k: v for k, v in ((STABILIZER, self.stabilizer), (ROBOT, self.robot)) if v is not None}
