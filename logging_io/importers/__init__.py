"""Importers: generic CSV, UR RTDE CSV, dSPACE ControlDesk MAT (v5/v7.3) and ASAM MDF4 -> ESU log.

All formats land in the log schema (``docs/interfaces.md``) in SI units; every conversion, fill
and unused column is recorded in the ``esu.config`` metadata under ``"import"``.
"""

from logging_io.importers.assemble import assemble, effective_mapping
from logging_io.importers.combine import combine
from logging_io.importers.convert import convert, write_imported
from logging_io.importers.csv_generic import read_csv
from logging_io.importers.dispatch import BINARY_FORMATS, FORMATS, detect_format, import_file, read_source
from logging_io.importers.dspace_mat import read_dspace_mat
from logging_io.importers.errors import (
    ImportError_,
    MappingError,
    MissingChannelError,
    MissingExtraError,
    NonFiniteDataError,
    NonNumericDataError,
    SourceFileError,
    TimeOrderError,
    UnknownFormatError,
    UnknownUnitError,
)
from logging_io.importers.isolation import run_isolated
from logging_io.importers.listing import list_signals
from logging_io.importers.mapping import ColumnMapping, FieldSource
from logging_io.importers.mdf4 import read_mdf4
from logging_io.importers.options import MODE_NAMES, ImportOptions
from logging_io.importers.record import ConversionRecord, FieldConversion, FilledField, ImportedLog
from logging_io.importers.rtde_csv import read_rtde_csv
from logging_io.importers.source import SourceSignal, SourceTable
from logging_io.importers.units import SI_UNIT, UNITS, si_factor

__all__ = [
    "convert",
    "import_file",
    "write_imported",
    "combine",
    "list_signals",
    "read_source",
    "detect_format",
    "FORMATS",
    "BINARY_FORMATS",
    "run_isolated",
    "assemble",
    "effective_mapping",
    "read_csv",
    "read_rtde_csv",
    "read_dspace_mat",
    "read_mdf4",
    "ColumnMapping",
    "FieldSource",
    "ImportOptions",
    "MODE_NAMES",
    "ImportedLog",
    "ConversionRecord",
    "FieldConversion",
    "FilledField",
    "SourceSignal",
    "SourceTable",
    "SI_UNIT",
    "UNITS",
    "si_factor",
    "ImportError_",
    "UnknownFormatError",
    "MappingError",
    "MissingChannelError",
    "UnknownUnitError",
    "NonNumericDataError",
    "NonFiniteDataError",
    "TimeOrderError",
    "SourceFileError",
    "MissingExtraError",
]
