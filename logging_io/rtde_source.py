"""Robot state over UR's RTDE interface through ``ur-rtde`` (optional extra ``rtde``)."""

from __future__ import annotations

from typing import Any

from logging_io.errors import LogError
from logging_io.importers.errors import missing_extra

__all__ = ["require_ur_rtde", "RtdeNotWiredError"]


class RtdeNotWiredError(LogError, NotImplementedError):
    """Live RTDE recording is not part of ``esu record`` yet (the message says what to do instead)."""


def require_ur_rtde() -> Any:
    """The ``rtde_receive`` module of ur-rtde, or :class:`~logging_io.importers.MissingExtraError`."""
    try:
        import rtde_receive
    except ImportError:
        raise missing_extra("ur-rtde", "rtde", "recording the robot over RTDE (--rtde)") from None
    return rtde_receive
