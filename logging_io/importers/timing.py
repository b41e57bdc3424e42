"""The time of a channel: which column, its checks, date-time columns, and the sample rate."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from logging_io.importers.columns import Column, convert_column, signal_names, where
from logging_io.importers.errors import MissingChannelError, NonFiniteDataError, TimeOrderError
from logging_io.importers.fields import ROBOT, STABILIZER, TIME_FIELD
from logging_io.importers.mapping import ColumnMapping, FieldSource
from logging_io.importers.options import ImportOptions
from logging_io.importers.record import FieldConversion
from logging_io.importers.source import SourceTable

__all__ = ["datetime_time", "channel_time", "measured_rate_hz", "config_rate_hz"]


def datetime_time(table: SourceTable, src: FieldSource, channel: str) -> Column | None:
    """A time column of ISO 8601 date-times as seconds since its first value, or ``None``.

    The first value's absolute time [ns] is kept as the conversion's ``start_ns``; date-times
    without a zone are taken as UTC (recorded in the conversion's unit).
    """
    raw = table.signals[src.column].values
    if raw.dtype.kind not in "OUS" or raw.size == 0 or not isinstance(raw[0], str) or "-" not in raw[0]:
        return None
    try:
        stamps = pd.to_datetime(pd.Series(raw), format="ISO8601", utc=True)
    except (ValueError, TypeError):
        return None
    if stamps.isna().any():
        k = int(np.argmax(stamps.isna().to_numpy()))
        raise NonFiniteDataError(
            f"time column {src.column!r} holds date-times with {int(stamps.isna().sum())} empty values, the first "
            f"at {where(table, k)}; expected a time for every sample. Cut or repair the record"
        )
    ns = stamps.to_numpy(dtype="datetime64[ns]").astype(np.int64)
    zone = "converted to UTC" if pd.Timestamp(raw[0]).tzinfo is not None else "no zone given, taken as UTC"
    # t = (ns - ns_0) * 1e-9 [s]; rint(t * 1e9) gives ns back exactly for records up to ~10 days
    values = (ns - ns[0]).astype(np.float64) * 1e-9
    conv = FieldConversion(TIME_FIELD, channel, src.column, f"ISO 8601 date-time, {zone}", "s", 1.0, 1.0)
    return Column(values, conv, None, int(ns[0]))


def channel_time(table: SourceTable, mapping: ColumnMapping, cols: Mapping[str, Column], channel: str) -> Column:
    """The time [s] of a channel whose fields are ``cols``: mapped ``t``, else their common time base,
    else the first of ``table.time_candidates``; strictly increasing, as long as every field.

    Raises
    ------
    TimeOrderError
        Fields on different time bases, unequal lengths, or time not strictly increasing.
    MissingChannelError
        No time column, or fewer than 2 samples.
    """
    bases = {c.timebase for c in cols.values()}
    if len(bases) > 1:
        detail = {f: c.timebase for f, c in cols.items()}
        raise TimeOrderError(
            f"the {channel} fields must share one time base; found {detail}. Map signals of one "
            f"raster/group, or resample them in the source tool"
        )
    base = bases.pop()
    if TIME_FIELD in mapping.fields:
        src = mapping.fields[TIME_FIELD]
    elif base is not None:
        src = FieldSource(base)
    else:
        names = [n for n in table.time_candidates if n in table.signals]
        if not names:
            raise MissingChannelError(
                f"no time column found in {Path(table.path).name!r}; expected one named "
                f"{list(table.time_candidates)}, the file has {signal_names(table)}. Map it, e.g. `--map t=COLUMN:s`"
            )
        src = FieldSource(names[0])
    time = datetime_time(table, src, channel) or convert_column(table, TIME_FIELD, src, channel)
    n = time.values.size
    for fld, col in cols.items():
        if col.values.size != n:
            raise TimeOrderError(
                f"field {fld!r} ({col.conversion.source!r}) has {col.values.size} samples but the {channel} "
                f"time {src.column!r} has {n}; expected equal lengths. Map signals of one time base"
            )
    dt = np.diff(time.values)
    if (dt <= 0).any():
        k = int(np.argmax(dt <= 0))
        raise TimeOrderError(
            f"the {channel} time {src.column!r} must be strictly increasing; found {time.values[k]!r} s "
            f"then {time.values[k + 1]!r} s at {where(table, k + 1)} ({int((dt <= 0).sum())} steps not "
            f"increasing). Sort or cut the record, or map the right time column"
        )
    if n < 2:
        raise MissingChannelError(f"the {channel} channel needs at least 2 samples; found {n}")
    return time


def measured_rate_hz(t: np.ndarray) -> float:
    """``1 / median(diff(t))`` [Hz], to 9 significant digits (a time column is no more precise)."""
    return float(f"{1.0 / float(np.median(np.diff(t))):.9g}")


def config_rate_hz(
    table: SourceTable, options: ImportOptions, times: Mapping[str, np.ndarray], notes: list[str]
) -> float:
    """The config's ``fs_hz``: the option, else the declared rate, else the measured one; a declared
    rate more than 1 % off the measured one adds a note."""
    channel = STABILIZER if STABILIZER in times else ROBOT
    measured = measured_rate_hz(times[channel])
    if options.fs_hz is not None:
        fs = options.fs_hz
    elif table.fs_hz_hint is not None and channel == STABILIZER:
        fs = table.fs_hz_hint
    else:
        return measured
    if abs(fs - measured) > 0.01 * measured:
        notes.append(f"declared rate {fs:g} Hz differs from the {channel} time column's median rate {measured:g} Hz")
    return fs
