"""Pick the reader for a source file and run the whole import: read -> map -> write."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping

from logging_io.importers.assemble import assemble
from logging_io.importers.csv_generic import read_csv
from logging_io.importers.delimited import table_suffix
from logging_io.importers.dspace_mat import read_dspace_mat
from logging_io.importers.errors import SourceFileError, UnknownFormatError
from logging_io.importers.isolation import run_isolated
from logging_io.importers.mapping import ColumnMapping
from logging_io.importers.mcap_foreign import MAGIC as _MCAP_MAGIC
from logging_io.importers.mcap_foreign import import_mcap, read_mcap
from logging_io.importers.mdf4 import read_mdf4
from logging_io.importers.options import ImportOptions
from logging_io.importers.record import ImportedLog
from logging_io.importers.rtde_csv import looks_like_rtde, read_rtde_csv
from logging_io.importers.source import SourceTable

__all__ = ["FORMATS", "BINARY_FORMATS", "detect_format", "read_source", "import_file"]

#: Format key -> reader ``(path) -> SourceTable``.
FORMATS: Mapping[str, Callable[[Path], SourceTable]] = {
    "csv": read_csv,
    "rtde_csv": read_rtde_csv,
    "dspace_mat": read_dspace_mat,
    "mdf4": read_mdf4,
    "mcap": read_mcap,
}

#: Formats read by compiled libraries that were seen to crash on damaged files (isolate them).
BINARY_FORMATS = ("dspace_mat", "mdf4")

_TEXT_SUFFIXES = {".csv", ".txt", ".tsv", ".dat"}
_MDF_MAGIC = b"MDF     "


def detect_format(path: str | Path) -> str:
    """The format key of ``path`` from its content (and suffix for text tables).

    MAT files by their header, MDF by its ``MDF`` identification block, text tables by suffix;
    a text table whose header has ``timestamp`` and ``actual_q_0``-style columns is RTDE.

    Raises
    ------
    SourceFileError
        If the file does not exist.
    UnknownFormatError
        If nothing matches.
    """
    p = Path(path)
    if not p.is_file():
        raise SourceFileError(f"source file {str(path)!r} does not exist or is not a file; check the path")
    with p.open("rb") as fh:
        head = fh.read(128)
    if head.startswith(_MDF_MAGIC):
        return "mdf4"
    if head.startswith(_MCAP_MAGIC):
        return "mcap"
    if head.startswith(b"MATLAB") or p.suffix.lower() == ".mat":
        return "dspace_mat"
    if table_suffix(p) in _TEXT_SUFFIXES:
        return "rtde_csv" if looks_like_rtde(p) else "csv"
    raise UnknownFormatError(
        f"cannot tell the format of {p.name!r} (suffix {p.suffix!r}, header {head[:16]!r}); expected a "
        f"CSV/text table, an RTDE CSV, a dSPACE MAT, an MDF4 or an MCAP file. Name it with --format {{{','.join(FORMATS)}}}"
    )


def read_source(path: str | Path, format: str | None = None, **reader_options: Any) -> SourceTable:
    """Read ``path`` with the reader of ``format`` (detected when ``None``).

    ``reader_options`` go to the reader (``decimal`` for CSV, ``variable`` for dSPACE MAT,
    ``timestamp`` and ``columns`` for MCAP).
    """
    key = format or detect_format(path)
    if key not in FORMATS:
        raise UnknownFormatError(f"unknown import format {key!r}; expected one of {list(FORMATS)}")
    return FORMATS[key](Path(path), **reader_options)


def import_file(
    path: str | Path,
    *,
    format: str | None = None,
    mapping: ColumnMapping | Mapping[str, Any] | None = None,
    options: ImportOptions | None = None,
    isolate: bool = False,
    **reader_options: Any,
) -> ImportedLog:
    """Read a source file and map it onto the log schema (SI units), without writing anything.

    Parameters
    ----------
    path
        Source file.
    format
        ``"csv"``, ``"rtde_csv"``, ``"dspace_mat"``, ``"mdf4"``, ``"mcap"`` (a foreign MCAP file / ROS 2
        bag: columns are ``TOPIC.FIELD_PATH``, reader options ``timestamp``, ``align``, ``align_to``,
        see :func:`~logging_io.importers.mcap_foreign.import_mcap`); detected when ``None``.
    mapping
        Schema field -> source column (see :class:`ColumnMapping`); overrides name matches.
    options
        Mode, geometry and start time the source cannot tell (:class:`ImportOptions`).
    isolate
        Run the import in a child process (:func:`~logging_io.importers.isolation.run_isolated`):
        a reader library crashing on a damaged file becomes an :class:`UnknownFormatError`.
    """
    if isolate:
        return run_isolated(import_file, path, format=format, mapping=mapping, options=options, **reader_options)
    if mapping is not None and not isinstance(mapping, ColumnMapping):
        mapping = ColumnMapping.from_dict(mapping)
    if (format or detect_format(path)) == "mcap":
        return import_mcap(path, mapping, options, **reader_options)
    return assemble(read_source(path, format, **reader_options), mapping, options)
