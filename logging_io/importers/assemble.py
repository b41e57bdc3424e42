"""Map a :class:`SourceTable` onto the log schema: pick columns, convert units, fill, check.

The steps, in order:

1. the effective mapping: signals named like a schema field (also the last component of a
   ``Model Root/.../x_l`` path), then the format's own defaults, then the user's mapping;
2. a channel is produced when at least one of its data fields is mapped; its required fields
   must all be there;
3. each mapped column must be numeric and finite; ``x_si = scale * factor(unit) * x``;
4. the channel's time must be strictly increasing; ``log_time_ns = start_ns + round((t - t0) 1e9)``
   with ``t0`` the earliest source time of all channels, so channels keep their relative timing;
5. absent optional fields are filled (and recorded) or, with ``fill_missing=False``, refused.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from logging_io.importers.errors import (
    MappingError,
    MissingChannelError,
    NonFiniteDataError,
    NonNumericDataError,
    TimeOrderError,
)
from logging_io.importers.fields import (
    CHANNELS,
    QUANTITY,
    REQUIRED,
    ROBOT,
    ROBOT_FIELDS,
    STABILIZER,
    STABILIZER_FIELDS,
    TIME_FIELD,
    channel_of,
)
from logging_io.importers.mapping import ColumnMapping, FieldSource
from logging_io.importers.options import MODE_NAMES, ImportOptions
from logging_io.importers.record import COLUMNS, ConversionRecord, FieldConversion, FilledField, ImportedLog
from logging_io.importers.source import SourceSignal, SourceTable
from logging_io.importers.units import SI_UNIT, si_factor
from logging_io.modes import Mode

__all__ = ["assemble", "effective_mapping"]

CONFIG_SCHEMA_VERSION = "1.0"

# Optional stabilizer fields and their fill: (value, reason); currents first try their twin.
_ZERO_FILL: Mapping[str, str] = {
    "tau_d": "0.0 m (setpoint on target, the normal setpoint)",
    "phi_d": "0.0 rad (setpoint on target, the normal setpoint)",
    "exc_l": "0.0 A (no excitation recorded)",
    "exc_r": "0.0 A (no excitation recorded)",
}
_TWIN: Mapping[str, str] = {
    "i_des_l": "i_meas_l", "i_des_r": "i_meas_r", "i_meas_l": "i_des_l", "i_meas_r": "i_des_r",
}


@dataclass(frozen=True)
class _Column:
    """A mapped, converted column."""

    values: np.ndarray
    conversion: FieldConversion
    timebase: str | None
    start_ns: int | None = None  # absolute time of the first sample, for date-time columns


def _last_component(name: str) -> str:
    for sep in ("/", "\\", "."):
        name = name.rsplit(sep, 1)[-1]
    return name.strip()


def effective_mapping(table: SourceTable, user: ColumnMapping | None = None) -> ColumnMapping:
    """The mapping used for ``table``: name matches, then format defaults, then ``user``.

    Raises
    ------
    MappingError
        If several signals match one field by name and no mapping decides, or a mapped column
        is not in the file.
    """
    by_name: dict[str, list[str]] = {}
    for name in table.signals:
        for key in {name.strip().lower(), _last_component(name).lower()}:
            by_name.setdefault(key, []).append(name)
    auto: dict[str, FieldSource] = {}
    ambiguous: dict[str, list[str]] = {}
    for fld in QUANTITY:
        hits = sorted(set(by_name.get(fld.lower(), [])))
        if len(hits) == 1:
            auto[fld] = FieldSource(hits[0])
        elif len(hits) > 1:
            ambiguous[fld] = hits
    defaults = {fld: FieldSource(col) for fld, col in table.default_mapping.items()}
    mapping = ColumnMapping(auto).merged(ColumnMapping(defaults))
    if user is not None:
        mapping = mapping.merged(user)
    undecided = {f: hits for f, hits in ambiguous.items() if f not in defaults and (user is None or f not in user.fields)}
    if undecided:
        raise MappingError(
            f"several source signals match schema field(s) by name: {undecided}; expected one per "
            f"field. Say which with a mapping, e.g. `--map {next(iter(undecided))}=COLUMN`"
        )
    missing = {f: s.column for f, s in mapping.fields.items() if s.column not in table.signals}
    if missing:
        raise MissingChannelError(
            f"mapped column(s) {missing} are not in {Path(table.path).name!r}; the file has "
            f"{_names(table)}. Fix the mapping"
        )
    return mapping


def _names(table: SourceTable, limit: int = 40) -> str:
    names = list(table.signals)
    shown = ", ".join(repr(n) for n in names[:limit])
    return f"[{shown}{', ...' if len(names) > limit else ''}] ({len(names)} signals)"


def _where(table: SourceTable, index: int) -> str:
    first_line = table.info.get("first_data_line")
    return f"sample {index}" + (f" (file line {first_line + index})" if first_line is not None else "")


def _numeric(table: SourceTable, signal: SourceSignal, fld: str) -> np.ndarray:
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
                f"{_where(table, k)} ({int(text.sum())} non-numeric values). Fix the file or map another column"
            )
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.argmax(bad))
        raise NonFiniteDataError(
            f"column {signal.name!r} (-> {fld!r}) must be finite; found {values[k]} at {_where(table, k)} "
            f"({int(bad.sum())} of {values.size} samples NaN/inf). The log schema has no missing values: "
            f"cut or repair the record before importing"
        )
    return values


def _mode_names(table: SourceTable, signal: SourceSignal) -> np.ndarray | None:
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
            f"{[m.name for m in Mode]} or numbers 0..{max(Mode)}, found {raw[k]!r} at {_where(table, k)}"
        )
    return codes.to_numpy(dtype=np.float64)


def _convert(table: SourceTable, fld: str, src: FieldSource, channel: str) -> _Column:
    signal = table.signals[src.column]
    quantity = QUANTITY[fld]
    unit = src.unit if src.unit is not None else signal.unit
    factor = si_factor(unit, quantity, field=fld, source=src.column)
    values = _mode_names(table, signal) if fld == "mode" else None
    values = _numeric(table, signal, fld) if values is None else values
    # x_si = scale * factor * x
    values = src.scale * factor * values if (src.scale != 1.0 or factor != 1.0) else values
    conv = FieldConversion(fld, channel, src.column, unit or "", SI_UNIT[quantity], factor, float(src.scale))
    return _Column(values, conv, signal.timebase)


def _integer_valued(col: _Column, fld: str, low: int, high: float) -> np.ndarray:
    v = col.values
    bad = (v != np.round(v)) | (v < low) | (v > high)
    if bad.any():
        k = int(np.argmax(bad))
        raise NonNumericDataError(
            f"field {fld!r} (from {col.conversion.source!r}) must be whole numbers in [{low}, {high:g}]; "
            f"found {v[k]} at sample {k}. Map the right column or drop the mapping to fill it"
        )
    return v


def _datetime_time(table: SourceTable, src: FieldSource, channel: str) -> _Column | None:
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
    ns = stamps.to_numpy(dtype="datetime64[ns]").astype(np.int64)
    zone = "converted to UTC" if pd.Timestamp(raw[0]).tzinfo is not None else "no zone given, taken as UTC"
    # t = (ns - ns_0) * 1e-9 [s]: exact to the ns for records shorter than ~100 days
    values = (ns - ns[0]).astype(np.float64) * 1e-9
    conv = FieldConversion(TIME_FIELD, channel, src.column, f"ISO 8601 date-time, {zone}", "s", 1.0, 1.0)
    return _Column(values, conv, None, int(ns[0]))


def _channel_time(table: SourceTable, mapping: ColumnMapping, cols: Mapping[str, _Column], channel: str) -> _Column:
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
                f"{list(table.time_candidates)}, the file has {_names(table)}. Map it, e.g. `--map t=COLUMN:s`"
            )
        src = FieldSource(names[0])
    time = _datetime_time(table, src, channel) or _convert(table, TIME_FIELD, src, channel)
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
            f"then {time.values[k + 1]!r} s at {_where(table, k + 1)} ({int((dt <= 0).sum())} steps not "
            f"increasing). Sort or cut the record, or map the right time column"
        )
    if n < 2:
        raise MissingChannelError(f"the {channel} channel needs at least 2 samples; found {n}")
    return time


def _fill_stabilizer(
    cols: dict[str, np.ndarray], n: int, options: ImportOptions, filled: list[FilledField]
) -> None:
    def fill(fld: str, values: np.ndarray, how: str) -> None:
        if not options.fill_missing:
            raise MissingChannelError(
                f"stabilizer field {fld!r} is not in the source and fill_missing is off; map it, or allow "
                f"filling (it would be {how})"
            )
        cols[fld] = values
        filled.append(FilledField(fld, STABILIZER, how))

    if "counter" not in cols:
        fill("counter", np.arange(n, dtype=np.uint64), "sample index 0..n-1 (no drops can be detected)")
    if "mode" not in cols:
        if options.mode is None:
            raise MissingChannelError(
                f"the source has no mode column; expected one mapped to 'mode' or the mode given as an "
                f"option. Pass --mode NAME (one of {list(MODE_NAMES)})"
            )
        cols["mode"] = np.full(n, int(Mode[options.mode]), dtype=np.uint8)
        filled.append(FilledField("mode", STABILIZER, f"{options.mode!r} for every sample (from the options)"))
    for fld, twin in _TWIN.items():
        if fld not in cols:
            if twin in cols:
                fill(fld, cols[twin].copy(), f"copy of {twin} (the source has only one of the two)")
            else:
                fill(fld, np.zeros(n), "0.0 A (no current recorded)")
    for fld, how in _ZERO_FILL.items():
        if fld not in cols:
            fill(fld, np.zeros(n), how)


def _measured_rate_hz(t: np.ndarray) -> float:
    """``1 / median(diff(t))`` [Hz], to 9 significant digits (a time column is no more precise)."""
    return float(f"{1.0 / float(np.median(np.diff(t))):.9g}")


def _fs_hz(
    table: SourceTable, options: ImportOptions, times: Mapping[str, np.ndarray], notes: list[str]
) -> float:
    channel = STABILIZER if STABILIZER in times else ROBOT
    measured = _measured_rate_hz(times[channel])
    if options.fs_hz is not None:
        fs = options.fs_hz
    elif table.fs_hz_hint is not None and channel == STABILIZER:
        fs = table.fs_hz_hint
    else:
        return measured
    if abs(fs - measured) > 0.01 * measured:
        notes.append(f"declared rate {fs:g} Hz differs from the {channel} time column's median rate {measured:g} Hz")
    return fs


def assemble(table: SourceTable, mapping: ColumnMapping | None = None, options: ImportOptions | None = None) -> ImportedLog:
    """Turn a source table into an :class:`ImportedLog` in the log schema (SI units).

    Parameters
    ----------
    table
        What a format reader returned.
    mapping
        User mapping; overrides name matches and the format's defaults.
    options
        What the source cannot tell (mode, geometry, start time); defaults to :class:`ImportOptions`.

    Raises
    ------
    MissingChannelError, UnknownUnitError, NonNumericDataError, NonFiniteDataError, TimeOrderError, MappingError
        For bad input, each saying what was expected, what was found and what to do.
    """
    options = options or ImportOptions()
    eff = effective_mapping(table, mapping)
    wanted = {ch: {f: s for f, s in eff.fields.items() if f != TIME_FIELD and channel_of(f) == ch} for ch in CHANNELS}
    wanted = {ch: fields for ch, fields in wanted.items() if fields}
    if not wanted:
        raise MissingChannelError(
            f"no schema field found in {Path(table.path).name!r}: expected signals named like the schema "
            f"(x_l, x_r, ... or q_0..q_5, tcp_pose_0..5) or a mapping; the file has {_names(table)}. "
            f"Map them, e.g. `--map x_l=COLUMN:mm --map x_r=COLUMN:mm`"
        )
    for ch, fields in wanted.items():
        absent = [f for f in REQUIRED[ch] if f not in fields]
        if absent:
            raise MissingChannelError(
                f"the {ch} channel needs {list(REQUIRED[ch])}; {absent} are missing in "
                f"{Path(table.path).name!r} (it has {_names(table)}). Map them with --map FIELD=COLUMN[:UNIT]"
            )

    conversions: list[FieldConversion] = []
    converted: dict[str, dict[str, _Column]] = {}
    times: dict[str, np.ndarray] = {}
    absolute_ns: dict[str, int] = {}
    for ch, fields in wanted.items():
        converted[ch] = {f: _convert(table, f, s, ch) for f, s in fields.items()}
        time = _channel_time(table, eff, converted[ch], ch)
        times[ch] = time.values
        if time.start_ns is not None:
            absolute_ns[ch] = time.start_ns
        conversions.append(time.conversion)
        conversions.extend(c.conversion for c in converted[ch].values())

    t0 = min(float(t[0]) for t in times.values())
    # a date-time column states the start itself (all channels of a table share that column)
    file_start = min(absolute_ns.values()) if absolute_ns else table.start_time_ns
    start_ns = options.start_time_ns if options.start_time_ns is not None else (file_start or 0)
    start_from = "option" if options.start_time_ns is not None else ("file" if file_start is not None else "default")
    filled: list[FilledField] = []
    notes: list[str] = []
    frames: dict[str, pd.DataFrame] = {}
    for ch, cols in converted.items():
        t = times[ch]
        # log_time_ns = start_ns + round((t - t0) * 1e9)
        log_ns = np.int64(start_ns) + np.rint((t - t0) * 1e9).astype(np.int64)
        data: dict[str, np.ndarray] = {f: c.values for f, c in cols.items()}
        if ch == STABILIZER:
            if "counter" in cols:
                data["counter"] = _integer_valued(cols["counter"], "counter", 0, 2.0**63).astype(np.uint64)
            if "mode" in cols:
                data["mode"] = _integer_valued(cols["mode"], "mode", min(Mode), max(Mode)).astype(np.uint8)
            _fill_stabilizer(data, t.size, options, filled)
        elif "controller_time" not in data:
            data["controller_time"] = t.copy()
            filled.append(FilledField("controller_time", ROBOT, "the channel's source time [s]"))
        frame = pd.DataFrame({"t": (log_ns - start_ns) / 1e9, "log_time_ns": log_ns})
        for fld in COLUMNS[ch][2:]:
            frame[fld] = data[fld]
        frames[ch] = frame

    used = {s.column for s in eff.fields.values()} | {c.source for c in conversions}
    unused = tuple(n for n in table.signals if n not in used)
    fs_hz = _fs_hz(table, options, times, notes)
    if STABILIZER in frames:
        counts = Counter(frames[STABILIZER]["mode"].tolist())
        mode_name = Mode(counts.most_common(1)[0][0]).name
        if len(counts) > 1:
            notes.append(f"several modes in the record: { {Mode(k).name: v for k, v in sorted(counts.items())} }")
    else:
        mode_name = options.mode or "off"
    record = ConversionRecord(
        source_file=Path(table.path).name,
        format=table.format,
        mapping=eff.to_dict(),
        conversions=tuple(conversions),
        filled=tuple(filled),
        unused_columns=unused,
        time_origin_s=t0,
        samples={ch: int(f.shape[0]) for ch, f in frames.items()},
        info=dict(table.info),
        notes=tuple(notes),
        start_time_from=start_from,
    )
    config: dict[str, Any] = {
        "schema_version": CONFIG_SCHEMA_VERSION,
        "fs_hz": float(fs_hz),
        "d_m": float(options.d_m),
        "actuator_arm_m": float(options.actuator_arm_m),
        "force_constant_n_per_a": [float(k) for k in options.force_constant_n_per_a],
        "mode": mode_name,
        "source": "import",
        "start_time_ns": int(start_ns),
        "import": record.to_dict(),
    }
    if ROBOT in frames:
        config["robot_rate_hz"] = _measured_rate_hz(times[ROBOT])
    return ImportedLog(frames.get(STABILIZER), frames.get(ROBOT), config, record)
