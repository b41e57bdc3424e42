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
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from logging_io.importers.columns import Column, convert_column, integer_valued, signal_names, unwrap_counter
from logging_io.importers.errors import MappingError, MissingChannelError
from logging_io.importers.fields import CHANNELS, QUANTITY, REQUIRED, ROBOT, STABILIZER, TIME_FIELD, channel_of
from logging_io.importers.fill import fill_stabilizer
from logging_io.importers.mapping import ColumnMapping, FieldSource
from logging_io.importers.options import ImportOptions
from logging_io.importers.record import COLUMNS, ConversionRecord, FieldConversion, FilledField, ImportedLog
from logging_io.importers.source import SourceTable
from logging_io.importers.timing import channel_time, config_rate_hz, measured_rate_hz
from logging_io.importers.units import normalize_unit
from logging_io.modes import Mode

__all__ = ["assemble", "effective_mapping"]

CONFIG_SCHEMA_VERSION = "1.0"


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
    # formats whose signal names are other devices' paths (foreign MCAP topics) map only explicitly
    for name in table.signals if table.info.get("name_matching", True) else ():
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
            f"{signal_names(table)}. Fix the mapping"
        )
    return mapping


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
            f"(x_l, x_r, ... or q_0..q_5, tcp_pose_0..5) or a mapping; the file has {signal_names(table)}. "
            f"Map them, e.g. `--map x_l=COLUMN:mm --map x_r=COLUMN:mm`"
        )
    for ch, fields in wanted.items():
        absent = [f for f in REQUIRED[ch] if f not in fields]
        if absent:
            raise MissingChannelError(
                f"the {ch} channel needs {list(REQUIRED[ch])}; {absent} are missing in "
                f"{Path(table.path).name!r} (it has {signal_names(table)}). Map them with --map FIELD=COLUMN[:UNIT]"
            )
    # formats that read lazily (MDF4) read only the mapped signals and their time bases now
    table = table.loaded([s.column for s in eff.fields.values()] + list(table.time_candidates))

    conversions: list[FieldConversion] = []
    converted: dict[str, dict[str, Column]] = {}
    times: dict[str, np.ndarray] = {}
    absolute_ns: dict[str, int] = {}
    for ch, fields in wanted.items():
        converted[ch] = {f: convert_column(table, f, s, ch) for f, s in fields.items()}
        time = channel_time(table, eff, converted[ch], ch)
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
    notes: list[str] = [
        f"{c.channel}.{c.field}: the mapping's unit {c.unit!r} overrides the file's {file_unit!r} for {c.source!r}"
        for c in conversions
        if (file_unit := table.signals[c.source].unit) and normalize_unit(file_unit) != normalize_unit(c.unit)
        and not c.unit.startswith("ISO 8601")
    ]
    frames: dict[str, pd.DataFrame] = {}
    for ch, cols in converted.items():
        t = times[ch]
        # log_time_ns = start_ns + round((t - t0) * 1e9)
        log_ns = np.int64(start_ns) + np.rint((t - t0) * 1e9).astype(np.int64)
        data: dict[str, np.ndarray] = {f: c.values for f, c in cols.items()}
        if ch == STABILIZER:
            if "counter" in cols:
                counter, bits = unwrap_counter(integer_valued(cols["counter"], "counter", 0, 2.0**63))
                if bits is not None:
                    notes.append(f"counter {cols['counter'].conversion.source!r} wrapped as a {bits}-bit counter; unwrapped")
                data["counter"] = counter.astype(np.uint64)
            if "mode" in cols:
                data["mode"] = integer_valued(cols["mode"], "mode", min(Mode), max(Mode)).astype(np.uint8)
            fill_stabilizer(data, t.size, options, filled)
        elif "controller_time" not in data:
            data["controller_time"] = t.copy()
            filled.append(FilledField("controller_time", ROBOT, "the channel's source time [s]"))
        frame = pd.DataFrame({"t": (log_ns - start_ns) / 1e9, "log_time_ns": log_ns})
        for fld in COLUMNS[ch][2:]:
            frame[fld] = data[fld]
        frames[ch] = frame

    used = {s.column for s in eff.fields.values()} | {c.source for c in conversions}
    unused = tuple(n for n in table.signals if n not in used)
    fs_hz = config_rate_hz(table, options, times, notes)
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
    if STABILIZER in frames:
        # which excitation fields came from the source and carry a signal (identification finds the
        # period on them; without them it uses the input currents)
        mapped = {c.field for c in conversions if c.channel == STABILIZER}
        config["excitation_channels"] = [f for f in ("exc_l", "exc_r") if f in mapped
                                         and bool(np.any(frames[STABILIZER][f].to_numpy() != 0))]
    if ROBOT in frames:
        config["robot_rate_hz"] = measured_rate_hz(times[ROBOT])
    return ImportedLog(frames.get(STABILIZER), frames.get(ROBOT), config, record)
