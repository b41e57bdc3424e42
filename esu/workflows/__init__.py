"""Workflows above the libraries: the orchestration of identify -> tune -> replay -> compare.

The libraries (``logging_io``, ``sysid``, ``controller``, ``replay``, ``datasets``) never import this
package; the command line (``esu.cli``) parses options and calls it.
"""

from esu.workflows.validate import (
    NamedLog,
    PipelineResult,
    classify,
    identify_model,
    pair_key,
    read_named_logs,
    run_pipeline,
    tune_with_fallback,
    write_pipeline_report,
)

__all__ = [
    "NamedLog",
    "PipelineResult",
    "classify",
    "identify_model",
    "pair_key",
    "read_named_logs",
    "run_pipeline",
    "tune_with_fallback",
    "write_pipeline_report",
]
