"""The unit's operating mode, stored as the ``mode`` field (uint8) of every stabilizer sample.

Defined once in :mod:`esu.core.modes`; this path is kept for callers.
"""

from __future__ import annotations

from esu.core.modes import IDENT_MODES, Mode

__all__ = ["Mode", "IDENT_MODES"]
