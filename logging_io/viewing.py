"""Viewing logs in other tools: the Foxglove layout shipped for the ESU topics."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["FOXGLOVE_LAYOUT", "foxglove_layout"]

#: A Foxglove layout (Layout menu -> Import from file) for /esu/stabilizer, /robot/state, /esu/truth.
FOXGLOVE_LAYOUT = Path(__file__).resolve().parent / "data" / "foxglove_layout.json"


def foxglove_layout() -> dict[str, Any]:
    """The shipped Foxglove layout as a dict."""
    return json.loads(FOXGLOVE_LAYOUT.read_text(encoding="utf-8"))
