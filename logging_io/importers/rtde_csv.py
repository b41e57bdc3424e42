"""UR RTDE CSV recordings, both dialects, onto ``/robot/state``.

* UR's RTDE client ``record.py`` (``csv_writer.CSVWriter``): space-separated, header
  ``timestamp actual_q_0 ... actual_q_5 actual_TCP_pose_0 ...``;
* ``ur_rtde``'s ``RTDEReceiveInterface.startFileRecording``: the same names, comma-separated.

Vector variables are flattened as ``name_0..name_5``. Units follow the RTDE specification:
``timestamp`` [s] (controller time), joint positions [rad], TCP pose ``(x, y, z)`` [m] and
rotation vector ``(rx, ry, rz)`` [rad]. ``actual_*`` fills the schema by default; map
``q_0=target_q_0`` etc. to take the targets instead.
"""

from __future__ import annotations

from pathlib import Path

from logging_io.importers.delimited import header_line, read_table
from logging_io.importers.errors import UnknownFormatError
from logging_io.importers.source import SourceSignal, SourceTable

__all__ = ["FORMAT", "RTDE_UNITS", "looks_like_rtde", "read_rtde_csv"]

FORMAT = "rtde_csv"

#: Units of the RTDE variables the schema can take (RTDE guide; SI throughout).
RTDE_UNITS: dict[str, str] = {
    "timestamp": "s",
    **{f"{p}_q_{k}": "rad" for p in ("actual", "target") for k in range(6)},
    **{f"{p}_TCP_pose_{k}": ("m" if k < 3 else "rad") for p in ("actual", "target") for k in range(6)},
}

_DEFAULTS: dict[str, str] = {
    "t": "timestamp",
    "controller_time": "timestamp",
    **{f"q_{k}": f"actual_q_{k}" for k in range(6)},
    **{f"tcp_pose_{k}": f"actual_TCP_pose_{k}" for k in range(6)},
}


def looks_like_rtde(path: str | Path) -> bool:
    """Whether the file's header is an RTDE recording's (``timestamp`` and ``*_q_0`` columns)."""
    _, header = header_line(path)
    names = set(header.replace(",", " ").split())
    return "timestamp" in names and bool({"actual_q_0", "target_q_0", "actual_TCP_pose_0"} & names)


def read_rtde_csv(path: str | Path) -> SourceTable:
    """Read an RTDE CSV recording (either dialect) into a :class:`SourceTable`.

    Raises
    ------
    UnknownFormatError
        If the header has no ``timestamp`` column.
    """
    headers, columns, info = read_table(path)
    if "timestamp" not in headers:
        raise UnknownFormatError(
            f"{Path(path).name!r} is not an RTDE recording: expected a 'timestamp' column, found "
            f"{headers[:10]}. Import it as generic CSV (--format csv) with a mapping"
        )
    info = {**info, "dialect": "ur_rtde (comma)" if info["delimiter"] == "," else "UR record.py (space)"}
    defaults = {f: c for f, c in _DEFAULTS.items() if c in columns}
    signals = {h: SourceSignal(h, columns[h], RTDE_UNITS.get(h)) for h in headers}
    return SourceTable(path=str(path), format=FORMAT, signals=signals, default_mapping=defaults, info=info)
