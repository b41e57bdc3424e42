"""Exact zero-order-hold sampling with a fractional delay (defined in :mod:`esu.core.lti`; kept for callers)."""

from __future__ import annotations

from esu.core.lti import zoh_with_delay

__all__ = ["zoh_with_delay"]
