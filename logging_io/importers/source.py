"""The raw content of a source file, before mapping: named signals with their units and time bases.

Each format reader (``csv_generic``, ``rtde_csv``, ``dspace_mat``, ``mdf4``) returns a
:class:`SourceTable`; :func:`logging_io.importers.assemble.assemble` maps it onto the schema.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

__all__ = ["SourceSignal", "SourceTable"]


@dataclass(frozen=True)
class SourceSignal:
    """One signal of a source file.

    Attributes
    ----------
    name
        The signal's name in the file (column header, dSPACE ``Y(i).Name``, MDF channel name).
    values
        Shape ``(n,)``; numeric, or ``object`` when the file holds text there. ``None`` while not
        loaded (formats that read only the mapped signals, see :meth:`SourceTable.loaded`).
    unit
        The unit the file gives, ``None`` if it gives none.
    timebase
        Name of the time signal this one is sampled on, ``None`` for a table row (CSV), where the
        time is another column of the same table.
    """

    name: str
    values: np.ndarray | None
    unit: str | None = None
    timebase: str | None = None

    def __post_init__(self) -> None:
        if self.values is not None and np.ndim(self.values) != 1:
            raise ValueError(
                f"signal {self.name!r} must be one-dimensional (n_samples,); found shape "
                f"{np.shape(self.values)}"
            )


@dataclass(frozen=True)
class SourceTable:
    """All signals of one source file.

    Attributes
    ----------
    path
        The file's name as given.
    format
        Format key (``"csv"``, ``"rtde_csv"``, ``"dspace_mat"``, ``"mdf4"``).
    signals
        Name -> signal, in file order; time signals of a time base are signals too.
    default_mapping
        Schema field -> signal name that the format itself defines (e.g. RTDE's
        ``actual_q_0 -> q_0``); a user mapping overrides it.
    time_candidates
        Names tried, in order, for the time of row-based tables (CSV) when no mapping gives ``t``.
    start_time_ns
        Absolute start of the recording if the file states it (MDF header, ...), else ``None``.
    fs_hz_hint
        Sample rate the file declares (dSPACE ``Capture.SamplingPeriod``), else ``None``.
    info
        Format-specific facts recorded in the conversion metadata (dialect, MAT version, ...).
    loader
        For formats that read lazily: ``loader(names) -> {name: values}`` reads the values of
        the named signals (time bases included); ``None`` when every signal is loaded.
    """

    path: str
    format: str
    signals: Mapping[str, SourceSignal]
    default_mapping: Mapping[str, str] = field(default_factory=dict)
    time_candidates: tuple[str, ...] = ()
    start_time_ns: int | None = None
    fs_hz_hint: float | None = None
    info: Mapping[str, Any] = field(default_factory=dict)
    loader: Callable[[Sequence[str]], Mapping[str, np.ndarray]] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        dangling = {n: s.timebase for n, s in self.signals.items() if s.timebase is not None and s.timebase not in self.signals}
        if dangling:
            raise ValueError(f"signals refer to time bases that are not in the table: {dangling}")
        unknown = {f: c for f, c in self.default_mapping.items() if c not in self.signals}
        if unknown:
            raise ValueError(f"default mapping names columns that are not in the table: {unknown}")

    def loaded(self, names: Iterable[str]) -> "SourceTable":
        """This table with the values of ``names`` and of their time bases read (a no-op when loaded)."""
        wanted = {n for n in names if n in self.signals}
        wanted |= {self.signals[n].timebase for n in wanted if self.signals[n].timebase is not None}
        missing = sorted(n for n in wanted if self.signals[n].values is None)
        if not missing:
            return self
        if self.loader is None:
            raise ValueError(f"signals {missing} have no values and the table has no loader")
        values = self.loader(missing)
        signals = {
            n: (dataclasses.replace(sig, values=np.asarray(values[n]).reshape(-1)) if n in values else sig)
            for n, sig in self.signals.items()
        }
        return dataclasses.replace(self, signals=signals)
