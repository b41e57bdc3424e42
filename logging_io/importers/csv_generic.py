"""Generic CSV: any delimited table with a time column; units from ``name [unit]`` headers or the mapping."""

from __future__ import annotations

from pathlib import Path

from logging_io.importers.delimited import read_table
from logging_io.importers.errors import UnknownFormatError
from logging_io.importers.source import SourceSignal, SourceTable
from logging_io.importers.units import split_header_unit

__all__ = ["FORMAT", "TIME_CANDIDATES", "read_csv"]

FORMAT = "csv"

#: Column names taken as the time when no mapping gives ``t`` (first match wins).
TIME_CANDIDATES: tuple[str, ...] = ("t", "time", "timestamp", "Time", "Timestamp", "TIME")


def read_csv(path: str | Path, decimal: str = ".") -> SourceTable:
    """Read a generic CSV into a :class:`SourceTable`.

    Headers like ``x_l [mm]`` or ``x_l (mm)`` give the signal ``x_l`` with unit ``mm``; a header
    without a bracket gives a signal without unit (the mapping must then state it).

    Parameters
    ----------
    path
        The file.
    decimal
        Decimal mark (``","`` for files written with a German locale, delimiter ``;``).
    """
    headers, columns, info = read_table(path, decimal=decimal)
    signals: dict[str, SourceSignal] = {}
    for header in headers:
        name, unit = split_header_unit(header)
        if name in signals:
            raise UnknownFormatError(
                f"{Path(path).name!r} has two columns named {name!r} (after removing units); expected unique names"
            )
        signals[name] = SourceSignal(name, columns[header], unit)
    return SourceTable(
        path=str(path), format=FORMAT, signals=signals, time_candidates=TIME_CANDIDATES, info=info,
    )
