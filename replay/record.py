"""What a replay result records about its inputs: the toolkit version and a hash of each input file."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Mapping

from replay.seeding import file_hash

__all__ = ["toolkit_version", "input_record"]


def toolkit_version() -> str:
    """The installed toolkit's version (``esu-toolkit`` distribution), or ``"unknown"``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("esu-toolkit")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
        return "unknown"


def input_record(files: Mapping[str, str | Path | None] | Iterable[tuple[str, str | Path | None]]) -> dict:
    """``{"toolkit_version": ..., "inputs": [{"role", "path", "sha256"}, ...]}`` for the given files
    (role -> path; ``None`` paths are left out)."""
    items = files.items() if isinstance(files, Mapping) else files
    inputs = [{"role": role, "path": str(path), "sha256": file_hash(str(path))} for role, path in items if path]
    return {"toolkit_version": toolkit_version(), "inputs": inputs}
