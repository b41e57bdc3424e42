"""``esu convert IN OUT.mcap``: import CSV / UR RTDE CSV / dSPACE MAT / ASAM MDF4 into an ESU log."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from esu.cli._options import FORCE_CONSTANT_RANGE, FS_HZ, LENGTH_M, START_TIME_NS_RANGE, number, output_file
from esu.core.modes import Mode
from esu.core.rigconfig import DEFAULT_ACTUATOR_ARM_M, DEFAULT_D_M, DEFAULT_FORCE_CONSTANT_N_PER_A

if TYPE_CHECKING:  # the library is imported inside run() only
    from logging_io.importers import ColumnMapping, ConversionRecord

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``esu convert``."""
    parser.add_argument("source", metavar="IN", help="source file (.csv/.txt, RTDE .csv, dSPACE .mat, .mf4, a foreign .mcap / ROS 2 bag)")
    parser.add_argument("output", metavar="OUT.mcap", nargs="?", type=output_file("OUT.mcap"), help="ESU log to write (overwritten)")
    parser.add_argument("--list", action="store_true",
                        help="list IN's signals (unit, time base, the schema field each fills; for MCAP: topics, "
                             "types and fields) and exit")
    parser.add_argument("--format", choices=["csv", "rtde_csv", "dspace_mat", "mdf4", "mcap"],
                        help="source format (default: detected from the file)")
    parser.add_argument("--map", dest="maps", action="append", default=[], metavar="FIELD=COLUMN[:UNIT]",
                        help="map a source column to a schema field, e.g. x_l=sensor_left:mm, for MCAP "
                             "TOPIC.FIELD_PATH: x_l=/sensors/left.data[0]:mm (repeatable; overrides name matches)")
    parser.add_argument("--mapping", metavar="MAP.json",
                        help='JSON mapping {"x_l": {"column": "...", "unit": "mm", "scale": 1}, ...}; --map wins')
    parser.add_argument("--mode", choices=Mode.names(),
                        help="unit mode for a stabilizer record without a mode column")
    parser.add_argument("--d-m", type=LENGTH_M, default=DEFAULT_D_M, help=f"sensor spacing d [m] (default {DEFAULT_D_M})")
    parser.add_argument("--actuator-arm-m", type=LENGTH_M, default=DEFAULT_ACTUATOR_ARM_M,
                        help=f"actuator arm r_a [m] (default {DEFAULT_ACTUATOR_ARM_M})")
    parser.add_argument("--force-constant", type=number(float, *FORCE_CONSTANT_RANGE, lo_open=True, unit="N/A"),
                        nargs="+", default=[DEFAULT_FORCE_CONSTANT_N_PER_A],
                        metavar="N_PER_A", help="force constant(s) [N/A], one for both actuators or left right "
                        f"(default {DEFAULT_FORCE_CONSTANT_N_PER_A:g})")
    parser.add_argument("--start-time-ns", type=number(int, *START_TIME_NS_RANGE, unit="ns"),
                        help="acquisition time of the first sample [ns] "
                        "(default: the file's start time, else 0)")
    parser.add_argument("--fs-hz", type=FS_HZ, help="stabilizer sample rate [Hz] (default: declared or measured)")
    parser.add_argument("--no-fill", action="store_true",
                        help="refuse instead of filling absent optional fields (counter, setpoints, ...)")
    parser.add_argument("--decimal", default=".", help="decimal mark of CSV values (default '.')")
    parser.add_argument("--variable", help="dSPACE MAT: name of the measurement struct if there are several")
    parser.add_argument("--timestamp", choices=["log_time", "publish_time", "header"], default="log_time",
                        help="MCAP: time of each message: its log_time (default), publish_time or header.stamp")
    parser.add_argument("--align", choices=["exact", "nearest", "linear"], default="exact",
                        help="MCAP: a channel mapped from several topics is put on the time stamps of the topic of "
                             "x_l / q_0: exact (identical stamps required, default), nearest sample, or linear "
                             "interpolation (counter/mode: nearest)")
    parser.add_argument("--robot", metavar="ROBOT_FILE",
                        help="robot record from another file (e.g. an RTDE CSV) joined to IN's stabilizer record")
    parser.add_argument("--robot-format", choices=["csv", "rtde_csv", "dspace_mat", "mdf4"],
                        help="format of ROBOT_FILE (default: detected)")
    parser.add_argument("--robot-map", dest="robot_maps", action="append", default=[], metavar="FIELD=COLUMN[:UNIT]",
                        help="mapping for ROBOT_FILE (repeatable)")
    parser.add_argument("--robot-offset-s", type=number(float, -1e6, 1e6, unit="s"),
                        help="time of ROBOT_FILE's first sample after IN's first sample [s] (default: from "
                             "both files' absolute start times)")
    parser.add_argument("--strict", action="store_true",
                        help="write nothing when the log checks find errors (e.g. values implausible in SI: wrong units?)")
    parser.add_argument("--no-isolate", action="store_true",
                        help="read MAT/MDF files in this process (default: a child process, so a reader crashing "
                             "on a damaged file gives an error instead of killing esu)")
    parser.add_argument("--dry-run", action="store_true", help="check and report, write nothing")
    parser.add_argument("--json", action="store_true", help="print the conversion record as JSON")


def run(args: argparse.Namespace) -> int:
    """Import ``args.source`` and write ``args.output``; prints a summary (or JSON)."""
    from esu.cli._common import print_json, progress, writing
    from logging_io.importers import (
        BINARY_FORMATS,
        ColumnMapping,
        ImportError_,
        ImportOptions,
        MappingError,
        detect_format,
        import_file,
        write_imported,
    )

    mapping = ColumnMapping.load(args.mapping) if args.mapping else ColumnMapping()
    mapping = mapping.merged(ColumnMapping.parse(args.maps))
    kf = args.force_constant
    if len(kf) not in (1, 2):
        raise MappingError(f"--force-constant takes one or two values [N/A]; found {len(kf)}")
    options = ImportOptions(
        mode=args.mode, d_m=args.d_m, actuator_arm_m=args.actuator_arm_m,
        force_constant_n_per_a=(kf[0], kf[-1]), start_time_ns=args.start_time_ns,
        fs_hz=args.fs_hz, fill_missing=not args.no_fill,
    )
    reader_options = {}
    if args.decimal != ".":
        reader_options["decimal"] = args.decimal
    if args.variable:
        reader_options["variable"] = args.variable
    source_format = args.format or detect_format(args.source)
    if source_format == "mcap":
        reader_options["timestamp"] = args.timestamp
    isolate = not args.no_isolate and source_format in BINARY_FORMATS
    if args.list:
        return _list(args, mapping if mapping.fields else None, reader_options, isolate)
    if source_format == "mcap":
        reader_options["align"] = args.align
    if args.output is None and not args.dry_run:
        raise MappingError("expected an output file OUT.mcap (or --dry-run / --list); found none")
    progress(f"reading {args.source}")
    imported = import_file(args.source, format=args.format, mapping=mapping if mapping.fields else None,
                           options=options, isolate=isolate, **reader_options)
    if args.robot:
        from logging_io.importers import combine

        progress(f"reading {args.robot}")
        robot_mapping = ColumnMapping.parse(args.robot_maps)
        robot_isolate = not args.no_isolate and (args.robot_format or detect_format(args.robot)) in BINARY_FORMATS
        robot = import_file(args.robot, format=args.robot_format,
                            mapping=robot_mapping if robot_mapping.fields else None, isolate=robot_isolate)
        offset = None if args.robot_offset_s is None else int(round(args.robot_offset_s * 1e9))
        imported = combine(imported, robot, robot_offset_ns=offset)
    checks = imported.checks()
    if args.strict and not checks.ok:
        errors = "; ".join(f.message for f in checks.findings if f.severity == "error")
        raise ImportError_(
            f"the imported data fail the log checks ({errors}); expected plausible SI values. Check the units "
            f"of the mapping, or drop --strict to write anyway"
        )
    if not args.dry_run:
        progress(f"writing {args.output}")
        with writing(args.output, "log"):
            write_imported(imported, args.output)
    if args.json:
        print_json({"output": None if args.dry_run else args.output, "config": imported.config,
                    "checks": checks.to_dict()})
        return 0
    records = [imported.record] + ([robot.record] if args.robot else [])
    sources = " + ".join(f"{r.source_file} ({r.format})" for r in records)
    print(f"{sources} -> {'(dry run)' if args.dry_run else args.output}")
    for channel, frame in imported.channels.items():
        duration = float(frame["t"].iloc[-1] - frame["t"].iloc[0])
        print(f"  {channel}: {len(frame)} samples, {duration:.3f} s from t = {float(frame['t'].iloc[0]):.6f} s")
    print(f"  fs_hz {imported.config['fs_hz']:g}, mode {imported.config['mode']}, "
          f"start_time_ns {imported.config['start_time_ns']}")
    if "clocks" in imported.config:
        clocks = imported.config["clocks"]
        print(f"  robot clock offset {clocks['robot_offset_ns'] / 1e9:.6f} s ({clocks['how']})")
    for record in records:
        _print_record(record)
    print("  checks: ok" if not checks.findings else "  checks:")
    for f in checks.findings:
        print(f"    {f.severity}: {f.topic} {f.message}")
    return 0


def _list(args: argparse.Namespace, mapping: "ColumnMapping | None", reader_options: dict, isolate: bool) -> int:
    """``--list``: the source's signals and the field each would fill."""
    from esu.cli._common import print_json
    from logging_io.importers import list_signals

    listing = list_signals(args.source, format=args.format, mapping=mapping, isolate=isolate, **reader_options)
    if args.json:
        print_json(listing)
        return 0
    if listing["format"] == "mcap":
        return _list_topics(listing)
    print(f"{listing['source_file']} ({listing['format']}): {len(listing['signals'])} signals")
    for sig in listing["signals"]:
        samples = "" if sig["samples"] is None else f" {sig['samples']} samples"
        base = f" on {sig['time_base']}" if sig["time_base"] and sig["time_base"] != sig["name"] else ""
        target = f"  -> {sig['field']}" if sig["field"] else ""
        print(f"  {sig['name']} [{sig['unit'] or '-'}]{base}{samples}{target}")
    if listing["mapping_problem"]:
        print(f"  mapping: {listing['mapping_problem']}")
    return 0


def _list_topics(listing: dict) -> int:
    """``--list`` of a foreign MCAP file: topics, types, message counts and field paths."""
    topics = listing["info"]["topics"]
    fields = {s["name"]: s["field"] for s in listing["signals"] if s["field"]}
    print(f"{listing['source_file']} (mcap): {len(topics)} topics; map fields as TOPIC.FIELD_PATH[:UNIT]")
    for t in topics:
        kind = t["type"] or "schemaless"
        count = "" if t["messages"] is None else f", {t['messages']} messages"
        print(f"  {t['topic']} [{kind}, {t['message_encoding']}{count}]")
        if t["problem"]:
            print(f"    cannot decode: {t['problem']}")
        for f in t["fields"]:
            target = fields.get(f"{t['topic']}.{f['path']}")
            print(f"    {f['path']}: {f['type']}" + (f"  -> {target}" if target else ""))
    if listing["mapping_problem"]:
        print(f"  mapping: {listing['mapping_problem']}")
    return 0


def _print_record(record: "ConversionRecord") -> None:
    """What one import converted, filled and left out."""
    for c in record.conversions:
        factor = "" if c.factor == 1.0 and c.scale == 1.0 else f" x{c.scale * c.factor:g}"
        print(f"  {c.channel}.{c.field} <- {c.source!r} [{c.unit or '-'}]{factor} -> [{c.si_unit or '-'}]")
    for f in record.filled:
        print(f"  {f.channel}.{f.field} filled: {f.how}")
    if record.unused_columns:
        shown = ", ".join(record.unused_columns[:12])
        more = f" (+{len(record.unused_columns) - 12} more)" if len(record.unused_columns) > 12 else ""
        print(f"  not imported from {record.source_file}: {shown}{more}")
    for note in record.notes:
        print(f"  note: {note}")
