"""Reading the toolkit's JSON files (defined in :mod:`esu.core.jsonio`; this path is kept for callers)."""

from __future__ import annotations

from esu.core.jsonio import (
    Field,
    Schema,
    check_document,
    check_major_version,
    loads_object,
    loads_strict,
    read_document,
    read_text_file,
)

__all__ = ["read_text_file", "loads_object", "loads_strict", "check_major_version", "Field", "Schema",
           "check_document", "read_document"]
