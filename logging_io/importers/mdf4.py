"""ASAM MDF4 (``.mf4``, e.g. dSPACE ControlDesk or Vector CANape recordings) via ``asammdf``.

Every channel group is one time base (its master channel, normally ``time`` [s]); each
non-master channel becomes a signal with its physical values (the file's conversion rules
applied) and its unit. A channel name used in several groups is keyed ``name@group``.
The header's absolute start time becomes the log's ``start_time_ns`` unless overridden.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from logging_io.importers.errors import SourceFileError, UnknownFormatError, missing_extra
from logging_io.importers.source import SourceSignal, SourceTable

__all__ = ["FORMAT", "read_mdf4"]

FORMAT = "mdf4"


def read_mdf4(path: str | Path) -> SourceTable:
    """Read an MDF4 file into a :class:`SourceTable`.

    Raises
    ------
    MissingExtraError
        If ``asammdf`` is not installed (extra ``mdf``).
    UnknownFormatError
        If asammdf cannot read the file.
    """
    p = Path(path)
    if not p.is_file():
        raise SourceFileError(f"source file {str(path)!r} does not exist or is not a file; check the path")
    try:
        from asammdf import MDF
    except ImportError as exc:  # pragma: no cover - exercised where asammdf is absent
        raise missing_extra("asammdf", "mdf", "reading an ASAM MDF4 file") from exc
    try:
        mdf = MDF(str(p))
    except Exception as exc:  # noqa: BLE001 - asammdf raises many types on foreign or broken files
        raise UnknownFormatError(f"asammdf cannot read {p.name!r} as MDF: {type(exc).__name__}: {exc}") from exc
    try:
        if not str(mdf.version).startswith("4"):
            raise UnknownFormatError(f"{p.name!r} is MDF version {mdf.version}; expected MDF 4.x (convert it with asammdf)")
        names = [ch.name for grp in mdf.groups for ch in grp.channels]
        signals: dict[str, SourceSignal] = {}
        groups: list[dict[str, object]] = []
        for g, grp in enumerate(mdf.groups):
            master = mdf.masters_db.get(g)
            time_key = f"t@{g}"
            members = []
            timestamps = None
            for i, ch in enumerate(grp.channels):
                if i == master:
                    continue
                sig = mdf.get(group=g, index=i, raw=False)
                key = ch.name if names.count(ch.name) == 1 else f"{ch.name}@{g}"
                signals[key] = SourceSignal(key, np.asarray(sig.samples).reshape(-1), sig.unit or None, time_key)
                timestamps = sig.timestamps
                members.append(key)
            if timestamps is None:
                continue
            master_unit = grp.channels[master].unit if master is not None else "s"
            signals[time_key] = SourceSignal(time_key, np.asarray(timestamps, dtype=float), master_unit or "s", time_key)
            comment = getattr(grp.channel_group, "comment", "") or ""
            groups.append({"group": g, "time_base": time_key, "channels": members, "comment": str(comment)})
        start_ns = int(mdf.header.abs_time) if getattr(mdf.header, "abs_time", None) is not None else None
        info = {"mdf_version": str(mdf.version), "groups": groups}
    finally:
        mdf.close()
    if not signals:
        raise UnknownFormatError(f"{p.name!r} holds no data channels; expected at least one channel group with signals")
    return SourceTable(path=str(p), format=FORMAT, signals=signals, start_time_ns=start_ns, info=info)
