"""``convert(IN, OUT.mcap)``: import a source file and write it as an ESU log through ``LogWriter``."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from logging_io.importers.dispatch import import_file
from logging_io.importers.mapping import ColumnMapping
from logging_io.importers.options import ImportOptions
from logging_io.importers.record import ImportedLog

__all__ = ["write_imported", "convert"]


def write_imported(imported: ImportedLog, path: str | Path) -> Path:
    """Write an :class:`ImportedLog` to an MCAP log (config as ``esu.config``, one topic per channel)."""
    from logging_io.writer import LogWriter

    out = Path(path)
    with LogWriter(out, dict(imported.config)) as writer:
        if imported.stabilizer is not None:
            writer.write_stabilizer(imported.stabilizer)
        if imported.robot is not None:
            writer.write_robot_state(imported.robot)
    return out


def convert(
    source: str | Path,
    destination: str | Path,
    *,
    format: str | None = None,
    mapping: ColumnMapping | Mapping[str, Any] | None = None,
    options: ImportOptions | None = None,
    **reader_options: Any,
) -> ImportedLog:
    """Import ``source`` (CSV, RTDE CSV, dSPACE MAT, MDF4) and write it to ``destination``.

    Everything is checked before the output file is created, so a refused import leaves no
    partial log behind. Returns the imported tables and the conversion record.
    See :func:`logging_io.importers.import_file` for the parameters.
    """
    imported = import_file(source, format=format, mapping=mapping, options=options, **reader_options)
    write_imported(imported, destination)
    return imported
