"""dSPACE ControlDesk measurement exports in MAT format (v5 via scipy, v7.3 via h5py).

ControlDesk writes one struct variable (named after the measurement) with

* ``X(k)``: the time bases, ``Name``, ``Data`` (1xN) and ``Unit`` (normally ``"s"``);
* ``Y(i)``: the signals, ``Name`` (often a model path ``Model Root/.../x_l``), ``Data`` (1xN),
  ``Unit``, and ``XIndex`` (1-based index into ``X``; 1 when absent);
* ``Capture.SamplingPeriod`` [s] (with ``Downsampling``), also found under ``Description.Capture``.

Signals match schema fields by full name or by the last component of their path; a mapping
can name either. In a v7.3 file only the mapped signals' data are read.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from logging_io.importers.errors import UnknownFormatError
from logging_io.importers.matfile import H5Array, load_mat, read_h5_arrays
from logging_io.importers.source import SourceSignal, SourceTable

__all__ = ["FORMAT", "read_dspace_mat"]

FORMAT = "dspace_mat"


def _as_list(value: Any) -> list[Any]:
    """A struct array as a list of dicts (a 1x1 struct, or a dict of per-element lists, too)."""
    if isinstance(value, Mapping):
        columns = list(value.values())
        if columns and all(isinstance(c, list) for c in columns) and len({len(c) for c in columns}) == 1:
            # a struct array decoded field-wise (fields as cell arrays): transpose it
            return [dict(zip(value, row)) for row in zip(*columns)]
        return [value]
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, np.ndarray) and value.dtype == object:
        return list(value.ravel())
    return []


def _text(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return "".join(str(v) for v in value.ravel()) if value.size else ""
    return "" if value is None else str(value)


def _find_measurement(variables: Mapping[str, Any], path: Path, variable: str | None) -> tuple[str, Mapping[str, Any]]:
    candidates = {
        k: v for k, v in variables.items() if isinstance(v, Mapping) and "X" in v and "Y" in v
    }
    if variable is not None:
        if variable not in candidates:
            raise UnknownFormatError(
                f"{path.name!r} has no dSPACE measurement variable {variable!r}; found {sorted(candidates) or 'none'}"
            )
        return variable, candidates[variable]
    if len(candidates) != 1:
        raise UnknownFormatError(
            f"{path.name!r}: expected exactly one struct with fields X and Y (a ControlDesk MAT export); "
            f"found {sorted(candidates) or 'none'} among variables {sorted(variables)}. "
            + ("Choose one with variable=NAME" if candidates else "Export the measurement from ControlDesk as MAT")
        )
    name = next(iter(candidates))
    return name, candidates[name]


def _sampling(meas: Mapping[str, Any]) -> tuple[float | None, dict[str, Any]]:
    capture = meas.get("Capture")
    if not isinstance(capture, Mapping):
        desc = meas.get("Description")
        capture = desc.get("Capture") if isinstance(desc, Mapping) else None
    if not isinstance(capture, Mapping) or "SamplingPeriod" not in capture:
        return None, {}
    period = float(np.asarray(capture["SamplingPeriod"], dtype=float).reshape(-1)[0])
    down = float(np.asarray(capture.get("Downsampling", 1), dtype=float).reshape(-1)[0]) or 1.0
    info = {"sampling_period_s": period, "downsampling": down}
    if not (math.isfinite(period) and period > 0):
        return None, info
    return 1.0 / (period * down), info


def read_dspace_mat(path: str | Path, variable: str | None = None) -> SourceTable:
    """Read a ControlDesk MAT export into a :class:`SourceTable`.

    Parameters
    ----------
    path
        The ``.mat`` file (v5/v7 or v7.3).
    variable
        Name of the measurement struct when the file holds several.

    Raises
    ------
    UnknownFormatError
        If the file is not a MAT file or has no ``X``/``Y`` measurement struct.
    MissingExtraError
        For a v7.3 file without h5py installed.
    """
    p = Path(path)
    version, variables = load_mat(p, lazy=("Data",))
    lazy: dict[str, str] = {}  # signal -> HDF5 dataset of its data (v7.3: read only when mapped)

    def values_of(signal: str, data: Any) -> np.ndarray | None:
        if isinstance(data, H5Array):
            lazy[signal] = data.name
            return None
        return np.asarray(data).reshape(-1) if data is not None else np.zeros(0)

    name, meas = _find_measurement(variables, p, variable)
    xs, ys = _as_list(meas["X"]), _as_list(meas["Y"])
    if not xs or not ys:
        raise UnknownFormatError(f"{p.name!r}: measurement {name!r} has an empty X or Y; expected time bases and signals")
    signals: dict[str, SourceSignal] = {}
    x_names: list[str] = []
    assumed: list[str] = []
    for k, x in enumerate(xs, start=1):
        x_name = _text(x.get("Name")) or f"X({k})"
        if x_name in x_names:
            x_name = f"{x_name}#X({k})"
        x_names.append(x_name)
        x_unit = _text(x.get("Unit"))
        if not x_unit:  # ControlDesk time bases are in seconds; record that we took it so
            x_unit = "s"
            assumed.append(x_name)
        signals[x_name] = SourceSignal(x_name, values_of(x_name, x.get("Data")), x_unit, x_name)
    for i, y in enumerate(ys, start=1):
        y_name = _text(y.get("Name")) or f"Y({i})"
        if y_name in signals:
            y_name = f"{y_name}#Y({i})"
        x_index = int(np.asarray(y.get("XIndex", 1)).reshape(-1)[0]) if y.get("XIndex") is not None else 1
        if not 1 <= x_index <= len(xs):
            raise UnknownFormatError(
                f"{p.name!r}: signal {y_name!r} has XIndex {x_index}; expected 1..{len(xs)} (the number of time bases)"
            )
        signals[y_name] = SourceSignal(y_name, values_of(y_name, y.get("Data")), _text(y.get("Unit")) or None,
                                       x_names[x_index - 1])
    fs_hint, capture_info = _sampling(meas)
    info = {"mat_version": version, "measurement": name, "time_bases": x_names, **capture_info}
    if assumed:
        info["time_unit_assumed_s"] = assumed
    def load(names: Sequence[str]) -> dict[str, np.ndarray]:
        arrays = read_h5_arrays(p, [lazy[n] for n in names])
        return {n: np.asarray(arrays[lazy[n]]).reshape(-1) for n in names}

    return SourceTable(path=str(p), format=FORMAT, signals=signals, fs_hz_hint=fs_hint, info=info,
                       loader=load if lazy else None)
