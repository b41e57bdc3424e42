"""Units a source file may carry and their factor to SI.

The table is deliberately small: the quantities of the ESU schema (length, angle, current,
time, and the dimensionless counter and mode) in the units test rigs and export tools write.
A value in unit ``u`` becomes SI as ``x_si = factor(u) * x`` (all conversions here are pure
scale factors; none has an offset).
"""

from __future__ import annotations

import math
import re
from typing import Mapping

from logging_io.importers.errors import UnknownUnitError

__all__ = ["SI_UNIT", "UNITS", "normalize_unit", "si_factor", "split_header_unit"]

#: SI unit of each quantity (what the log stores).
SI_UNIT: Mapping[str, str] = {
    "length": "m",
    "angle": "rad",
    "current": "A",
    "time": "s",
    "count": "",
    "mode": "",
}

#: quantity -> {unit: factor to SI}. Keys are normalised spellings (see :func:`normalize_unit`).
UNITS: Mapping[str, Mapping[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "micron": 1e-6, "nm": 1e-9},
    "angle": {"rad": 1.0, "mrad": 1e-3, "urad": 1e-6, "deg": math.pi / 180.0},
    "current": {"A": 1.0, "mA": 1e-3, "uA": 1e-6},
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9},
    "count": {"": 1.0},
    "mode": {"": 1.0},
}

_ALIASES: Mapping[str, str] = {
    "µm": "um", "μm": "um", "microns": "um", "micrometer": "um", "micrometre": "um",
    "meter": "m", "metre": "m", "millimeter": "mm", "millimetre": "mm",
    "µrad": "urad", "μrad": "urad", "°": "deg", "degree": "deg", "degrees": "deg",
    "radian": "rad", "radians": "rad",
    "a": "A", "amp": "A", "ampere": "A", "ma": "mA", "µA": "uA", "μA": "uA",
    "sec": "s", "second": "s", "seconds": "s", "msec": "ms", "µs": "us", "μs": "us",
    "-": "", "1": "", "counts": "", "count": "", "samples": "",
}

_HEADER_UNIT = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")


def normalize_unit(unit: str) -> str:
    """Canonical spelling of a unit string (whitespace stripped, aliases resolved)."""
    u = unit.strip()
    return _ALIASES.get(u, _ALIASES.get(u.lower(), u))


def si_factor(unit: str | None, quantity: str, *, field: str, source: str) -> float:
    """Factor that converts values of ``unit`` to the SI unit of ``quantity``.

    Parameters
    ----------
    unit
        The unit as written in the file or mapping; ``None`` if the source gives none.
    quantity
        One of :data:`SI_UNIT`'s keys.
    field, source
        The target schema field and the source column, named in the error message.

    Raises
    ------
    UnknownUnitError
        If the unit is missing for a physical quantity, unknown, or of another quantity.
    """
    table = UNITS[quantity]
    if unit is None or not unit.strip():
        if "" in table:
            return 1.0
        raise UnknownUnitError(
            f"field {field!r} (from {source!r}) needs a unit of {quantity}, e.g. "
            f"{', '.join(repr(u) for u in table)}; the source gives none. Give it in the mapping "
            f"(`{field}={source}:{next(iter(table))}`) or, for CSV, in the header (`{source} [unit]`)"
        )
    norm = normalize_unit(unit)
    if norm in table:
        return table[norm]
    other = [q for q, units in UNITS.items() if norm in units]
    found = f"{unit!r} (a unit of {other[0]})" if other else f"the unknown unit {unit!r}"
    raise UnknownUnitError(
        f"field {field!r} (from {source!r}) expects a unit of {quantity} "
        f"({', '.join(repr(u) for u in table)}); found {found}. Fix the mapping or the file's unit"
    )


def split_header_unit(header: str) -> tuple[str, str | None]:
    """Split a column header ``"x_l [mm]"`` or ``"x_l (mm)"`` into ``("x_l", "mm")``.

    A header without a bracketed unit gives ``(header, None)``.
    """
    m = _HEADER_UNIT.match(header)
    if m is None:
        return header.strip(), None
    return m.group("name").strip(), m.group("unit").strip()
