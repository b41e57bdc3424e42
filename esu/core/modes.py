"""The unit's operating mode, stored as the ``mode`` field (uint8) of every stabilizer sample."""

from __future__ import annotations

import enum

from esu.core.errors import ModeError

__all__ = ["Mode", "IDENT_MODES"]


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
    def parse(cls, value: "Mode | int | float | str", error: type[Exception] = ModeError) -> "Mode":
        """Return the mode for a name (``"stabilizing"``), a number (``1``) or a :class:`Mode`.

        Parameters
        ----------
        value : Mode, int, float (integral) or str
        error : type of Exception
            Raised (with the list of valid modes) when ``value`` names no mode.
        """
        try:
            if isinstance(value, str):
                return cls[value]
            if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                raise TypeError
            return cls(int(value))
        except (KeyError, ValueError, TypeError, OverflowError):
            raise error(
                f"expected a unit mode ({cls.describe()}); found {value!r}. Use one of these names or numbers."
            ) from None

    @classmethod
    def describe(cls) -> str:
        """``"0 off, 1 stabilizing, ..."``: the valid modes for messages."""
        return ", ".join(f"{m.value} {m.name}" for m in cls)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The mode names by value."""
        return tuple(m.name for m in sorted(cls))


#: The identification modes (open and closed loop).
IDENT_MODES: tuple[Mode, Mode] = (Mode.ident_open, Mode.ident_closed)
