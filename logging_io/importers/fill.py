"""Filling the stabilizer fields a source does not have (each fill is recorded)."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from logging_io.importers.errors import MissingChannelError
from logging_io.importers.fields import STABILIZER
from logging_io.importers.options import MODE_NAMES, ImportOptions
from logging_io.importers.record import FilledField
from logging_io.modes import Mode

__all__ = ["fill_stabilizer"]

# Optional stabilizer fields filled with zero, and why; currents first try their twin.
_ZERO_FILL: Mapping[str, str] = {
    "tau_d": "0.0 m (setpoint on target, the normal setpoint)",
    "phi_d": "0.0 rad (setpoint on target, the normal setpoint)",
    "exc_l": "0.0 A (no excitation recorded)",
    "exc_r": "0.0 A (no excitation recorded)",
}
_TWIN: Mapping[str, str] = {
    "i_des_l": "i_meas_l", "i_des_r": "i_meas_r", "i_meas_l": "i_des_l", "i_meas_r": "i_des_r",
}


def fill_stabilizer(
    cols: dict[str, np.ndarray], n: int, options: ImportOptions, filled: list[FilledField]
) -> None:
    """Add the absent stabilizer fields to ``cols`` (arrays of length ``n``), appending to ``filled``.

    ``counter`` = sample index, ``mode`` = ``options.mode`` (required then), a missing current =
    a copy of its desired/measured twin, else 0 A; setpoints and excitation 0.

    Raises
    ------
    MissingChannelError
        With ``options.fill_missing`` off, or without a mode anywhere.
    """

    def fill(fld: str, values: np.ndarray, how: str) -> None:
        if not options.fill_missing:
            raise MissingChannelError(
                f"stabilizer field {fld!r} is not in the source and fill_missing is off; map it, or allow "
                f"filling (it would be {how})"
            )
        cols[fld] = values
        filled.append(FilledField(fld, STABILIZER, how))

    if "counter" not in cols:
        fill("counter", np.arange(n, dtype=np.uint64), "sample index 0..n-1 (no drops can be detected)")
    if "mode" not in cols:
        if options.mode is None:
            raise MissingChannelError(
                f"the source has no mode column; expected one mapped to 'mode' or the mode given as an "
                f"option. Pass --mode NAME (one of {list(MODE_NAMES)})"
            )
        cols["mode"] = np.full(n, int(Mode[options.mode]), dtype=np.uint8)
        filled.append(FilledField("mode", STABILIZER, f"{options.mode!r} for every sample (from the options)"))
    for fld, twin in _TWIN.items():
        if fld not in cols:
            if twin in cols:
                fill(fld, cols[twin].copy(), f"copy of {twin} (the source has only one of the two)")
            else:
                fill(fld, np.zeros(n), "0.0 A (no current recorded)")
    for fld, how in _ZERO_FILL.items():
        if fld not in cols:
            fill(fld, np.zeros(n), how)
