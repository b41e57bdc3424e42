"""The ESU log: schema, MCAP writing and fast reading, salvage, checks and importers.

The only package that imports ``mcap``. Write a run with :class:`LogWriter`, read it with
:func:`read_log` (vectorised; salvages truncated or damaged files), see the checks in
:attr:`Log.checks`.
"""

from logging_io.checks import PLAUSIBLE_RANGES, ChannelStats, CheckReport, Finding, run_checks
from logging_io.errors import (
    LogArgumentError,
    LogChannelError,
    LogDependencyError,
    LogDamagedError,
    LogError,
    LogFileError,
    LogFormatError,
    LogFrameError,
    LogSalvageWarning,
    LogSchemaError,
    LogSizeError,
)
from logging_io.log import ChannelInfo, Log
from logging_io.metadata import CONFIG_RECORD, TRUTH_RECORD
from logging_io.modes import Mode
from logging_io.reader import read_log
from logging_io.summary import mode_segments, summarize
from logging_io.synthetic import synthetic_frames
from logging_io.schema import (
    ROBOT_STATE,
    SCHEMA_VERSION,
    SCHEMAS,
    STABILIZER,
    TOPIC_ROBOT,
    TOPIC_STABILIZER,
    TOPIC_TRUTH,
    TRUTH,
    FieldSpec,
    MessageSchema,
)
from logging_io.writer import LogWriter

# importers last: they build on the writer and schema above
from logging_io.importers import (  # noqa: E402
    ColumnMapping,
    ConversionRecord,
    ImportedLog,
    ImportError_,
    ImportOptions,
    combine,
    convert,
    import_file,
    list_signals,
)

__all__ = [
    "LogWriter",
    "read_log",
    "Log",
    "ChannelInfo",
    "Mode",
    "MessageSchema",
    "FieldSpec",
    "STABILIZER",
    "ROBOT_STATE",
    "TRUTH",
    "SCHEMAS",
    "SCHEMA_VERSION",
    "TOPIC_STABILIZER",
    "TOPIC_ROBOT",
    "TOPIC_TRUTH",
    "CONFIG_RECORD",
    "TRUTH_RECORD",
    "CheckReport",
    "Finding",
    "ChannelStats",
    "PLAUSIBLE_RANGES",
    "run_checks",
    "summarize",
    "mode_segments",
    "synthetic_frames",
    "LogError",
    "LogFileError",
    "LogFormatError",
    "LogDamagedError",
    "LogSizeError",
    "LogSchemaError",
    "LogChannelError",
    "LogFrameError",
    "LogArgumentError",
    "LogDependencyError",
    "LogSalvageWarning",
    "convert",
    "import_file",
    "combine",
    "list_signals",
    "ImportOptions",
    "ColumnMapping",
    "ImportedLog",
    "ConversionRecord",
    "ImportError_",
]
