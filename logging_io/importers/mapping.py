"""Column mapping: which source signal fills which schema field, and in which unit.

A mapping is given as a dict ``{"x_l": {"column": "sensor_left", "unit": "mm"}, ...}`` (also in
a JSON file), or as command-line strings ``FIELD=COLUMN[:UNIT]``. ``scale`` (default 1) is an
extra factor applied before the unit conversion, e.g. ``-1`` for a sensor mounted reversed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from esu.core.jsonio import loads_object, read_text_file
from logging_io.importers.errors import MappingError, SourceFileError
from logging_io.importers.fields import QUANTITY

__all__ = ["FieldSource", "ColumnMapping"]


@dataclass(frozen=True)
class FieldSource:
    """Where one schema field comes from.

    Attributes
    ----------
    column
        Source signal name (CSV header without its ``[unit]``, dSPACE ``Y(i).Name`` or its last
        path component, MDF channel name).
    unit
        Unit of the source values; ``None`` takes the unit the file states.
    scale
        Dimensionless factor applied before the unit conversion (``x_si = scale * factor * x``).
    """

    column: str
    unit: str | None = None
    scale: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.column, str) or not self.column:
            raise MappingError(f"a mapping column must be a non-empty string; found {self.column!r}")
        if self.unit is not None and not isinstance(self.unit, str):
            raise MappingError(f"a mapping unit must be a string; found {self.unit!r}")
        if not (isinstance(self.scale, (int, float)) and math.isfinite(self.scale) and self.scale != 0):
            raise MappingError(f"a mapping scale must be a finite non-zero number; found {self.scale!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict ``{"column", "unit", "scale"}``."""
        return {"column": self.column, "unit": self.unit, "scale": float(self.scale)}


@dataclass(frozen=True)
class ColumnMapping:
    """Schema field -> :class:`FieldSource`. Fields are ``t`` and the channel fields of the schema."""

    fields: Mapping[str, FieldSource] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = sorted(set(self.fields) - set(QUANTITY))
        if unknown:
            raise MappingError(
                f"unknown schema field(s) {unknown} in the column mapping; expected any of "
                f"{sorted(QUANTITY)}. Fix the field names on the left of `=`"
            )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ColumnMapping":
        """Build from ``{field: "column"}``, ``{field: {"column", "unit", "scale"}}`` or ``{field: FieldSource}``."""
        if not isinstance(data, Mapping):
            raise MappingError(f"a column mapping must be a JSON object field -> column; found {type(data).__name__}")
        out: dict[str, FieldSource] = {}
        for name, spec in data.items():
            if isinstance(spec, FieldSource):
                out[name] = spec
            elif isinstance(spec, str):
                out[name] = FieldSource(spec)
            elif isinstance(spec, Mapping):
                extra = set(spec) - {"column", "unit", "scale"}
                if "column" not in spec or extra:
                    raise MappingError(
                        f"mapping of {name!r} must have 'column' and optionally 'unit', 'scale'; "
                        f"found keys {sorted(spec)}"
                    )
                out[name] = FieldSource(spec["column"], spec.get("unit"), spec.get("scale", 1.0))
            else:
                raise MappingError(f"mapping of {name!r} must be a column name or an object; found {spec!r}")
        return cls(out)

    @classmethod
    def parse(cls, specs: Iterable[str]) -> "ColumnMapping":
        """Build from command-line strings ``FIELD=COLUMN[:UNIT]`` (the last ``:`` starts the unit)."""
        out: dict[str, FieldSource] = {}
        for spec in specs:
            name, sep, rest = spec.partition("=")
            if not sep or not name.strip() or not rest.strip():
                raise MappingError(f"a mapping must look like FIELD=COLUMN or FIELD=COLUMN:UNIT; found {spec!r}")
            column, colon, unit = rest.rpartition(":")
            if not colon:
                column, unit = rest, None
            out[name.strip()] = FieldSource(column.strip(), unit.strip() if unit is not None else None)
        return cls(out)

    @classmethod
    def load(cls, path: str | Path) -> "ColumnMapping":
        """Read a JSON mapping file (see :meth:`from_dict`): UTF-8, strict JSON, one object."""
        text = read_text_file(path, "mapping", SourceFileError)
        return cls.from_dict(loads_object(text, f"the mapping {str(path)!r}", MappingError,
                                          hint="field -> column or {column, unit, scale}"))

    def merged(self, other: "ColumnMapping") -> "ColumnMapping":
        """This mapping with ``other``'s entries taking precedence."""
        return ColumnMapping({**self.fields, **other.fields})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """JSON-ready ``{field: {"column", "unit", "scale"}}``."""
        return {name: src.to_dict() for name, src in self.fields.items()}
