"""Reading the toolkit's JSON files and texts with clear errors (shared by every package).

Each package passes its own error class, so callers still catch ``ControllerFileError``,
``ModelError``, ... as before; the wording of the messages lives here once.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

__all__ = ["read_text_file", "loads_object", "check_major_version"]


def read_text_file(path: str | Path, what: str, error: type[Exception]) -> str:
    """Text of ``path``; raises ``error`` saying which file was expected when it cannot be read."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(
            f"cannot read the {what} file {p}: {exc.strerror or exc}; expected a JSON file written by the toolkit"
        ) from exc


def loads_object(text: str, what: str, error: type[Exception], hint: str = "") -> dict[str, Any]:
    """Parse ``text`` as one JSON object; raises ``error`` for invalid JSON or another JSON type."""
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{what} file is not valid JSON: {exc}") from exc
    if not isinstance(d, dict):
        raise error(f"{what} JSON must be an object{f' ({hint})' if hint else ''}; found {type(d).__name__}")
    return d


def check_major_version(d: Mapping[str, Any], expected: str, what: str, error: type[Exception],
                        hint: str = "") -> None:
    """Refuse ``d`` unless its ``schema_version`` has the major version of ``expected`` ("major.minor")."""
    found = str(d.get("schema_version", ""))
    major = expected.split(".")[0]
    if found.split(".")[0] != major:
        raise error(f"{what} schema_version {major}.x expected; found {found or 'none'}"
                    + (f". {hint}" if hint else ""))
