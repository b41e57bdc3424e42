"""One mapped source column: checked numeric, converted to SI, with its conversion record."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from logging_io.importers.errors import NonFiniteDataError, NonNumericDataError
from logging_io.importers.fields import QUANTITY
from logging_io.importers.mapping import FieldSource
from logging_io.importers.record import FieldConversion
from logging_io.importers.source import SourceSignal, SourceTable
from logging_io.importers.units import SI_UNIT, si_factor
from logging_io.modes import Mode

__all__ = [
    "Column", "signal_names", "where", "numeric", "mode_names", "convert_column", "integer_valued", "unwrap_counter",
]


@dataclass(frozen=True)
class Column:
    """A mapped column in SI units (``values`` shape ``(n,)``), its conversion and time base."""

    values: np.ndarray
    conversion: FieldConversion
    timebase: str | None
    start_ns: int | None = None  # absolute time of the first sample, for date-time columns


def signal_names(table: SourceTable, limit: int = 40) -> str:
    """The table's signal names for an error message (at most ``limit`` shown)."""
    names = list(table.signals)
    shown = ", ".join(repr(n) for n in names[:limit])
    return f"[{shown}{', ...' if len(names) > limit else ''}] ({len(names)} signals)"


def where(table: SourceTable, index: int) -> str:
    """``"sample k"``, with the file line for text tables, for an error message."""
    first_line = table.info.get("first_data_line")
    return f"sample {index}" + (f" (file line {first_line + index})" if first_line is not None else "")


def numeric(table: SourceTable, signal: SourceSignal, fld: str) -> np.ndarray:
    """``signal.values`` as float64, refusing text and NaN/inf with the first offending sample."""
    raw = signal.values
    if raw.dtype.kind in "biuf":
        values = raw.astype(np.float64)
    else:
        values = pd.to_numeric(pd.Series(raw), errors="coerce").to_numpy(dtype=np.float64)
        text = np.isnan(values) & pd.notna(pd.Series(raw)).to_numpy()
        if text.any():
            k = int(np.argmax(text))
            raise NonNumericDataError(
                f"column {signal.name!r} (-> {fld!r}) must hold numbers; found {raw[k]!r} at "
                f"{where(table, k)} ({int(text.sum())} non-numeric values). Fix the file or map another column"
            )
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.argmax(bad))
        raise NonFiniteDataError(
            f"column {signal.name!r} (-> {fld!r}) must be finite; found {values[k]} at {where(table, k)} "
            f"({int(bad.sum())} of {values.size} samples NaN/inf). The log schema has no missing values: "
            f"cut or repair the record before importing"
        )
    return values


def mode_names(table: SourceTable, signal: SourceSignal) -> np.ndarray | None:
    """A text mode column of :class:`~logging_io.Mode` names as numbers, or ``None`` if it has no names."""
    raw = signal.values
    if raw.dtype.kind not in "OUS":
        return None
    names = pd.Series(raw).astype(str).str.strip()
    codes = names.map({m.name: float(m.value) for m in Mode})
    if codes.isna().all():
        return None
    if codes.isna().any():
        k = int(np.argmax(codes.isna().to_numpy()))
        raise NonNumericDataError(
            f"column {signal.name!r} (-> 'mode') holds mode names; expected one of "
            f"{[m.name for m in Mode]} or numbers 0..{max(Mode)}, found {raw[k]!r} at {where(table, k)}"
        )
    return codes.to_numpy(dtype=np.float64)


def convert_column(table: SourceTable, fld: str, src: FieldSource, channel: str) -> Column:
    """Column ``src`` of ``table`` as schema field ``fld`` in SI: ``x_si = scale * factor(unit) * x``."""
    signal = table.signals[src.column]
    quantity = QUANTITY[fld]
    unit = src.unit if src.unit is not None else signal.unit
    factor = si_factor(unit, quantity, field=fld, source=src.column)
    values = mode_names(table, signal) if fld == "mode" else None
    values = numeric(table, signal, fld) if values is None else values
    # x_si = scale * factor * x
    values = src.scale * factor * values if (src.scale != 1.0 or factor != 1.0) else values
    conv = FieldConversion(fld, channel, src.column, unit or "", SI_UNIT[quantity], factor, float(src.scale))
    return Column(values, conv, signal.timebase)


def integer_valued(col: Column, fld: str, low: int, high: float) -> np.ndarray:
    """``col.values`` if they are whole numbers in ``[low, high]``; else :class:`NonNumericDataError`."""
    v = col.values
    bad = (v != np.round(v)) | (v < low) | (v > high)
    if bad.any():
        k = int(np.argmax(bad))
        raise NonNumericDataError(
            f"field {fld!r} (from {col.conversion.source!r}) must be whole numbers in [{low}, {high:g}]; "
            f"found {v[k]} at sample {k}. Map the right column or drop the mapping to fill it"
        )
    return v


def unwrap_counter(counter: np.ndarray) -> tuple[np.ndarray, int | None]:
    """Undo the wrap-around of an 8/16/32-bit sample counter.

    A counter of ``b`` bits whose every backward step goes from the top tenth of its range to
    the bottom tenth has wrapped: ``c_unwrapped = c + 2**b * (number of wraps so far)``. Any other
    backward step (a reset, a glitch) is left alone, and the log checks report it.

    Returns
    -------
    values, bits
        The counter (unwrapped if it wrapped) and the bit width found, or ``None``.
    """
    steps = np.diff(counter)
    back = steps < 0
    if not back.any() or counter.max() >= 2.0**32:
        return counter, None
    bits = next(b for b in (8, 16, 32) if counter.max() < 2.0**b)
    period = 2.0**bits
    before, after = counter[:-1][back], counter[1:][back]
    if not (np.all(before >= 0.9 * period) and np.all(after < 0.1 * period)):
        return counter, None
    wraps = np.concatenate(([0.0], np.cumsum(back)))
    return counter + period * wraps, bits
