"""The schema fields an importer can fill, the channel each belongs to and its physical quantity.

Field names and order follow ``docs/interfaces.md`` (DataFrame columns of ``/esu/stabilizer``
and ``/robot/state``). The quantity decides which units a source column may carry and the SI
unit it is converted to.
"""

from __future__ import annotations

from typing import Mapping

from logging_io.schema import ROBOT_STATE as _ROBOT_SCHEMA
from logging_io.schema import STABILIZER as _STABILIZER_SCHEMA

__all__ = [
    "STABILIZER",
    "ROBOT",
    "CHANNELS",
    "TIME_FIELD",
    "STABILIZER_FIELDS",
    "ROBOT_FIELDS",
    "QUANTITY",
    "channel_of",
    "REQUIRED",
]

#: Channel keys (topics ``/esu/stabilizer`` and ``/robot/state``).
STABILIZER = "stabilizer"
ROBOT = "robot"
CHANNELS = (STABILIZER, ROBOT)

#: The time field every channel needs [s]; becomes ``log_time_ns``.
TIME_FIELD = "t"

#: Data fields of ``/esu/stabilizer`` in schema order (from :mod:`logging_io.schema`).
STABILIZER_FIELDS: tuple[str, ...] = _STABILIZER_SCHEMA.columns

#: Data fields of ``/robot/state`` in schema order (vectors flattened ``q_0..q_5``).
ROBOT_FIELDS: tuple[str, ...] = _ROBOT_SCHEMA.columns

#: Physical quantity of each field (the key into :data:`logging_io.importers.units.SI_UNIT`).
#: The TCP pose is ``(x, y, z, rx, ry, rz)``: position [m] and rotation vector [rad].
QUANTITY: Mapping[str, str] = {
    TIME_FIELD: "time",
    "counter": "count",
    "x_l": "length", "x_r": "length",
    "i_des_l": "current", "i_des_r": "current",
    "i_meas_l": "current", "i_meas_r": "current",
    "tau_d": "length", "phi_d": "angle",
    "exc_l": "current", "exc_r": "current",
    "mode": "mode",
    "controller_time": "time",
    **{f"q_{k}": "angle" for k in range(6)},
    **{f"tcp_pose_{k}": "length" for k in range(3)},
    **{f"tcp_pose_{k}": "angle" for k in range(3, 6)},
}

#: Fields a channel cannot be written without (everything else is filled and recorded).
REQUIRED: Mapping[str, tuple[str, ...]] = {
    STABILIZER: ("x_l", "x_r"),
    ROBOT: tuple(f"q_{k}" for k in range(6)) + tuple(f"tcp_pose_{k}" for k in range(6)),
}


def channel_of(field: str) -> str:
    """The channel (``"stabilizer"`` or ``"robot"``) a data field belongs to.

    Raises
    ------
    KeyError
        For ``"t"`` (in every channel) or an unknown name.
    """
    if field in STABILIZER_FIELDS:
        return STABILIZER
    if field in ROBOT_FIELDS:
        return ROBOT
    raise KeyError(field)
