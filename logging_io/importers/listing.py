"""What a source file holds, for building a mapping: signals, units, time bases, the field each fills."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from logging_io.importers.assemble import effective_mapping
from logging_io.importers.dispatch import read_source
from logging_io.importers.errors import MappingError, MissingChannelError
from logging_io.importers.isolation import run_isolated
from logging_io.importers.mapping import ColumnMapping

__all__ = ["list_signals"]


def list_signals(
    path: str | Path, *, format: str | None = None, mapping: ColumnMapping | None = None, isolate: bool = False,
    **reader_options: Any,
) -> dict[str, Any]:
    """The signals of a source file and the schema field each would fill.

    Returns
    -------
    dict
        ``{"source_file", "format", "info", "signals": [{"name", "unit", "time_base", "samples",
        "field"}], "mapping_problem"}``; ``samples`` is ``None`` where the format reads lazily,
        ``field`` ``None`` for a signal that would not be imported, ``mapping_problem`` the
        message of a mapping that does not work yet (else ``None``). ``isolate`` runs it in a child
        process (see :func:`~logging_io.importers.import_file`).
    """
    if isolate:
        return run_isolated(list_signals, path, format=format, mapping=mapping, **reader_options)
    table = read_source(path, format, **reader_options)
    problem = None
    try:
        fields = {src.column: f for f, src in effective_mapping(table, mapping).fields.items()}
    except (MappingError, MissingChannelError) as exc:
        fields, problem = {}, str(exc)
    signals = [
        {
            "name": name,
            "unit": sig.unit,
            "time_base": sig.timebase,
            "samples": None if sig.values is None else int(sig.values.shape[0]),
            "field": fields.get(name),
        }
        for name, sig in table.signals.items()
    ]
    return {"source_file": Path(path).name, "format": table.format, "info": dict(table.info),
            "signals": signals, "mapping_problem": problem}
