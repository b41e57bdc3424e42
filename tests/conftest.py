"""Shared test fixtures and paths."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
CONFORMANCE = SHARED / "mcap-conformance"


@pytest.fixture
def conformance_dir() -> Path:
    """The MCAP conformance corpus in the shared reference data next to the repository; skips when absent."""
    if not CONFORMANCE.is_dir():
        pytest.skip(f"MCAP conformance corpus not found at {CONFORMANCE} (the shared reference data next to the repository is absent)")
    return CONFORMANCE
