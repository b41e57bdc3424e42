"""ASAM MDF4 (``.mf4``, e.g. dSPACE ControlDesk or Vector CANape recordings) via ``asammdf``.

Every channel group is one time base (its master channel, normally ``time`` [s]); each
non-master channel becomes a signal with its physical values (the file's conversion rules
applied) and its unit. A channel name used in several groups is keyed ``name@group``.
The header's absolute start time becomes the log's ``start_time_ns`` unless overridden.

Reading is lazy: :func:`read_mdf4` reads the channel list; only the signals the mapping uses
are read (:meth:`SourceTable.loaded`, one ``select`` per import), so a recording with thousands
of channels costs only what is imported.
"""

from __future__ import annotations

import gc
import sys
from collections import Counter
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from logging_io.importers.errors import SourceFileError, UnknownFormatError, missing_extra
from logging_io.importers.source import SourceSignal, SourceTable

__all__ = ["FORMAT", "read_mdf4"]

FORMAT = "mdf4"


def _open(p: Path) -> Any:
    """``asammdf.MDF(p)``; a file asammdf cannot open is an :class:`UnknownFormatError`.

    When asammdf's constructor fails it leaves a half-built object whose ``__del__`` raises.
    That object is released here, with its (harmless) ``__del__`` error silenced, rather than at
    an arbitrary later moment: run from inside another function that is compiling code, such a
    late ``__del__`` error was seen to upset CPython 3.11's parser state.
    """
    try:
        from asammdf import MDF
    except ImportError as exc:  # pragma: no cover - exercised where asammdf is absent
        raise missing_extra("asammdf", "mdf", "reading an ASAM MDF4 file") from exc
    previous_hook = sys.unraisablehook

    def hook(unraisable: Any) -> None:
        if getattr(unraisable.object, "__qualname__", "").startswith("MDF"):
            return  # the half-built MDF object's __del__
        previous_hook(unraisable)

    sys.unraisablehook = hook
    try:
        try:
            return MDF(str(p))
        except Exception as exc:  # noqa: BLE001 - asammdf raises many types on foreign or broken files
            message = f"asammdf cannot read {p.name!r} as MDF: {type(exc).__name__}: {exc}"
        gc.collect()
    finally:
        sys.unraisablehook = previous_hook
    raise UnknownFormatError(f"{message}. Check the file is a complete MDF 4 recording")


def _unit(channel: Any) -> str | None:
    # asammdf's rule: the conversion's unit if it has one, else the channel's
    conversion = getattr(channel, "conversion", None)
    return (getattr(conversion, "unit", "") if conversion is not None else "") or channel.unit or None


def _loader(p: Path, where: Mapping[str, tuple[int, int | None]]) -> Any:
    """``load(names) -> {name: values}``; ``where[name] = (group, index)``, index ``None`` = the master."""

    def load(names: Sequence[str]) -> dict[str, np.ndarray]:
        mdf = _open(p)
        try:
            data = [n for n in names if where[n][1] is not None]
            selected = mdf.select([(None, *where[n]) for n in data], raw=False) if data else []
            out = {n: np.asarray(sig.samples) for n, sig in zip(data, selected)}
            stamps = {where[n][0]: sig.timestamps for n, sig in zip(data, selected)}
            for n in names:
                if where[n][1] is None:
                    g = where[n][0]
                    t = stamps[g] if g in stamps else mdf.get_master(g)
                    out[n] = np.asarray(t, dtype=np.float64)
            return out
        finally:
            mdf.close()

    return load


#: MDF4 channel types without bytes in the record (virtual master / virtual data channel).
_VIRTUAL_CHANNEL_TYPES = (3, 6)


def _check_layout(p: Path, g: int, grp: Any) -> None:
    """Refuse a channel group whose declared layout is impossible (a damaged file).

    asammdf trusts these numbers; a channel outside its record, or fewer data bytes than
    ``cycles * record size``, made its compiled reader crash the process on damaged files.
    """
    cg = grp.channel_group
    record = int(cg.samples_byte_nr)
    for ch in grp.channels:
        if int(ch.channel_type) in _VIRTUAL_CHANNEL_TYPES:
            continue
        end = int(ch.byte_offset) + (int(ch.bit_offset) + int(ch.bit_count) + 7) // 8
        if end > record:
            raise UnknownFormatError(
                f"{p.name!r} is damaged: channel {ch.name!r} of group {g} ends at byte {end} of a {record}-byte "
                f"record; expected every channel inside its record. Export or copy the file again"
            )
    need = int(cg.cycles_nr) * (record + int(cg.invalidation_bytes_nr))
    have = sum(int(b.original_size) for b in grp.data_blocks)
    if need > have:
        raise UnknownFormatError(
            f"{p.name!r} is damaged or truncated: group {g} declares {int(cg.cycles_nr)} records ({need} bytes) "
            f"but its data blocks hold {have} bytes. Export or copy the file again"
        )


def read_mdf4(path: str | Path) -> SourceTable:
    """Read an MDF4 file's channel list into a lazy :class:`SourceTable`.

    Raises
    ------
    MissingExtraError
        If ``asammdf`` is not installed (extra ``mdf``).
    UnknownFormatError
        If asammdf cannot read the file, it is not MDF 4.x, or it holds no data channels.
    """
    p = Path(path)
    if not p.is_file():
        raise SourceFileError(f"source file {str(path)!r} does not exist or is not a file; check the path")
    mdf = _open(p)
    try:
        if not str(mdf.version).startswith("4"):
            raise UnknownFormatError(f"{p.name!r} is MDF version {mdf.version}; expected MDF 4.x (convert it with asammdf)")
        uses = Counter(ch.name for grp in mdf.groups for ch in grp.channels)
        signals: dict[str, SourceSignal] = {}
        where: dict[str, tuple[int, int | None]] = {}
        groups: list[dict[str, object]] = []
        for g, grp in enumerate(mdf.groups):
            _check_layout(p, g, grp)
            master = mdf.masters_db.get(g)
            members = [i for i in range(len(grp.channels)) if i != master]
            if not members:
                continue
            time_key = f"t@{g}"
            master_unit = _unit(grp.channels[master]) if master is not None else None
            signals[time_key] = SourceSignal(time_key, None, master_unit or "s", time_key)
            where[time_key] = (g, None)
            keys = []
            for i in members:
                name = grp.channels[i].name
                key = name if uses[name] == 1 else f"{name}@{g}"
                signals[key] = SourceSignal(key, None, _unit(grp.channels[i]), time_key)
                where[key] = (g, i)
                keys.append(key)
            comment = getattr(grp.channel_group, "comment", "") or ""
            groups.append({"group": g, "time_base": time_key, "channels": keys, "comment": str(comment)})
        start_ns = int(mdf.header.abs_time) if getattr(mdf.header, "abs_time", None) is not None else None
        info = {"mdf_version": str(mdf.version), "groups": groups}
    finally:
        mdf.close()
    if not groups:
        raise UnknownFormatError(f"{p.name!r} holds no data channels; expected at least one channel group with signals")
    return SourceTable(path=str(p), format=FORMAT, signals=signals, start_time_ns=start_ns, info=info,
                       loader=_loader(p, where))
