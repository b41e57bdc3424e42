"""The unit's operating mode, stored as the ``mode`` field (uint8) of every stabilizer sample."""

from __future__ import annotations

import enum

__all__ = ["Mode"]


class Mode(enum.IntEnum):
    """Operating mode of the ESU (``docs/interfaces.md``, "Unit modes")."""

    #: unit off, no current
    off = 0
    #: PI + PPF controller running
    stabilizing = 1
    #: open-loop identification: excitation current, controller off
    ident_open = 2
    #: closed-loop identification: excitation added to the running controller's current
    ident_closed = 3
    #: springs blocked: reference run (the sensors see the robot's motion)
    blocked = 4

    @classmethod
    def parse(cls, value: "Mode | int | str") -> "Mode":
        """Return the mode for a name (``"stabilizing"``), a number (``1``) or a :class:`Mode`.

        Raises
        ------
        LogFrameError
            If ``value`` names no mode.
        """
        from logging_io.errors import LogFrameError

        try:
            if isinstance(value, str):
                return cls[value]
            return cls(int(value))
        except (KeyError, ValueError, TypeError):
            names = ", ".join(f"{m.value} {m.name}" for m in cls)
            raise LogFrameError(
                f"expected a unit mode ({names}); found {value!r}. Use one of these names or numbers."
            ) from None
