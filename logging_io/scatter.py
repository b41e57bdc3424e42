"""One-pass compiled decode of a chunk's ESU Message records straight into output columns.

For every message offset of one channel the kernel checks the record header (opcode, length
field, channel id, CDR encapsulation header), keeps the message when its log time lies in the
window, and copies every field into its column, all while the decompressed chunk is still in
the CPU cache: one pass over the records instead of one numpy pass per field and check.

Fields are copied as raw bits (8-, 4- and 1-byte words), so floats keep their exact bit
patterns (NaN payloads included). Derived columns::

    t        = float64(log_time - t0) * 1e-9                 [s]
    stamp_ns = int64(sec) * 1_000_000_000 + nanosec          [ns]   (sec: int32, nanosec: uint32)

The numba kernel is compiled on first use and cached on disk (``cache=True``), so only the
first call after an install pays the compile time; :mod:`numba` is imported only then too. Even
from the cache, the first compiled call in a process costs 0.5-0.8 s (numba's start-up), more
than the compiled pass saves on a short log, so reads of fewer than :data:`COMPILED_MIN_ROWS`
messages (and checks of shorter columns) keep to the numpy path.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from logging_io.schema import CDR_HEADER, MessageSchema

__all__ = ["COMPILED_MIN_ROWS", "OK", "NOT_IN_ORDER", "OUT_OF_RANGE", "BAD_HEADER", "FieldLayout", "field_layout", "scatter_records"]

#: Fewest messages in a read (and rows in a checked column) for the compiled paths: 20 M = 67 min
#: at 5 kHz. Measured on a 10-minute log (3 M rows, 2-core machine, load ~1): warm, the compiled
#: pass saves 0.05-0.2 s per read (0.86-0.90 s vs 0.95-1.06 s), but the first compiled read in a
#: new process costs 0.7 s more (2.29-2.38 s vs 1.58-1.77 s with imports), so a one-shot read
#: (every CLI call) gains only from about 10-40 M rows on.
COMPILED_MIN_ROWS = 20_000_000

#: Kernel status codes (first element of its result).
OK, NOT_IN_ORDER, OUT_OF_RANGE, BAD_HEADER = 0, 1, 2, 3

_CDR_LE = int.from_bytes(CDR_HEADER, "little")


class FieldLayout:
    """Where each column of a schema sits in its Message record, grouped by word size.

    Attributes
    ----------
    names8, names4, names1 : tuple of str
        Column names of 8-, 4- and 1-byte fields, in schema order.
    offs8, offs4, offs1 : ndarray of int64
        Their byte offsets in the record.
    dtypes : dict of str -> numpy.dtype
        Each column's dtype.
    at_sec, at_nanosec : int
        Offsets of ``stamp.sec`` and ``stamp.nanosec``.
    record_size : int
        Bytes of one Message record.
    length_field : int
        The record's expected ``length`` field.
    """

    def __init__(self, schema: MessageSchema) -> None:
        rec = schema.record_dtype
        groups: dict[int, list[tuple[str, int]]] = {8: [], 4: [], 1: []}
        self.dtypes: dict[str, np.dtype] = {}
        for f in schema.fields:
            dt, off = rec.fields[f.name][:2]
            base = dt.base
            if base.itemsize not in groups:  # pragma: no cover - schema.py only has 1-, 4- and 8-byte primitives
                raise ValueError(f"field {f.name!r}: unsupported item size {base.itemsize}")
            for j, c in enumerate(f.columns):
                groups[base.itemsize].append((c, off + j * base.itemsize))
                self.dtypes[c] = base
        self.names8 = tuple(c for c, _ in groups[8])
        self.names4 = tuple(c for c, _ in groups[4])
        self.names1 = tuple(c for c, _ in groups[1])
        self.offs8 = np.array([o for _, o in groups[8]], np.int64)
        self.offs4 = np.array([o for _, o in groups[4]], np.int64)
        self.offs1 = np.array([o for _, o in groups[1]], np.int64)
        self.at_sec = int(rec.fields["sec"][1])
        self.at_nanosec = int(rec.fields["nanosec"][1])
        self.record_size = rec.itemsize
        self.length_field = schema.record_length_field


@lru_cache(maxsize=None)
def field_layout(schema: MessageSchema) -> FieldLayout:
    """The (cached) :class:`FieldLayout` of ``schema``."""
    return FieldLayout(schema)


def _kernel() -> Any:
    from logging_io._scatter_kernel import scatter

    return scatter


def scatter_records(
    buf: np.ndarray, offsets: np.ndarray, layout: FieldLayout, channel_id: int, lo: int, hi: int, t0: int,
    t_out: np.ndarray, lt_out: np.ndarray, st_out: np.ndarray,
    out8: np.ndarray, out4: np.ndarray, out1: np.ndarray, i0: int,
) -> tuple[int, int]:
    """Check and decode one channel's messages of a chunk into columns starting at row ``i0``.

    Parameters
    ----------
    buf : ndarray of uint8, shape (n_bytes,)
        Uncompressed chunk records.
    offsets : ndarray of uint64, shape (n,)
        Start of each message record in ``buf`` (message index order; must be file order).
    layout : FieldLayout
        The channel schema's layout.
    lo, hi : int
        Window of log times [ns] kept: ``lo <= log_time < hi`` (``hi`` up to ``2**64``).
    t0 : int
        Time origin of ``t`` [ns].
    t_out, lt_out, st_out : ndarray, shape (capacity,)
        ``t`` (float64), ``log_time_ns`` and ``stamp_ns`` (int64) columns.
    out8, out4, out1 : ndarray of uint64 / uint32 / uint8, shape (n_fields, capacity)
        Field columns by word size (rows in ``layout.names8`` ... order), as raw bits.
    i0 : int
        First row to write; rows ``i0 .. i0 + n - 1`` must exist.

    Returns
    -------
    (status, value) : tuple of int
        ``(OK, rows written)``; or ``(NOT_IN_ORDER | OUT_OF_RANGE | BAD_HEADER, message number)``
        for the first offending message (rows may have been written past ``i0`` then: they are
        not valid and must not be counted).
    """
    if offsets.shape[0] == 0:
        return OK, 0
    if buf.shape[0] < layout.record_size:
        return OUT_OF_RANGE, 0
    # the kernel keeps lo_u <= log_time <= hi_u (uint64); an empty window keeps nothing
    lo_c, hi_c = max(lo, 0), min(hi, 2**64) - 1
    lo_u, hi_u = (np.uint64(lo_c), np.uint64(hi_c)) if lo_c <= hi_c else (np.uint64(1), np.uint64(0))
    status, value = _kernel()(
        buf, offsets, np.int64(layout.record_size), np.uint64(layout.length_field), np.uint32(channel_id),
        np.uint32(_CDR_LE), lo_u, hi_u, np.int64(t0), np.int64(layout.at_sec), np.int64(layout.at_nanosec),
        layout.offs8, layout.offs4, layout.offs1, t_out, lt_out, st_out, out8, out4, out1, np.int64(i0),
    )
    return int(status), int(value)
