"""Accumulate decoded messages per channel into columns (preallocated when the count is known)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from logging_io.chunks import ChunkDamage, not_a_record
from logging_io.scatter import BAD_HEADER, NOT_IN_ORDER, OUT_OF_RANGE, field_layout, scatter_records
from logging_io.schema import MessageSchema

__all__ = ["SchemaCollector", "RawCollector"]

_NS_PER_S = 1_000_000_000


class _Storage:
    """Columns for ``n`` rows of one schema: ``t``, ``log_time_ns``, ``stamp_ns`` and the fields.

    The fields live in one 2-D block per word size (8, 4, 1 bytes; a row per column, so every
    column is contiguous), which is what the compiled scatter writes; ``cols`` holds the typed
    1-D views, in DataFrame order.
    """

    def __init__(self, schema: MessageSchema, n: int, with_t: bool) -> None:
        lay = field_layout(schema)
        self.t = np.empty(n, np.float64)
        self.lt = np.empty(n, np.int64)
        self.st = np.empty(n, np.int64)
        self.b8 = np.empty((len(lay.names8), n), np.uint64)
        self.b4 = np.empty((len(lay.names4), n), np.uint32)
        self.b1 = np.empty((len(lay.names1), n), np.uint8)
        rows = {c: b[i] for b, names in ((self.b8, lay.names8), (self.b4, lay.names4), (self.b1, lay.names1))
                for i, c in enumerate(names)}
        self.cols: dict[str, np.ndarray] = {"t": self.t} if with_t else {}
        self.cols.update(log_time_ns=self.lt, stamp_ns=self.st)
        self.cols.update({c: rows[c].view(lay.dtypes[c]) for c in schema.columns})


class SchemaCollector:
    """Columns of one ESU channel, filled chunk by chunk.

    Parameters
    ----------
    schema : MessageSchema
    capacity : int
        Expected number of rows (from the message indexes); rows beyond it are kept too.
    t0 : int, optional
        Time origin [ns]: when given, ``t`` is computed chunk by chunk while the chunk's times
        are still in the CPU cache (instead of a second pass over all rows in :meth:`frame`).
    """

    def __init__(self, schema: MessageSchema, capacity: int = 0, t0: int | None = None) -> None:
        self.schema = schema
        self.n = 0
        self.t0 = t0
        self._layout = field_layout(schema)
        self._main = _Storage(schema, capacity, t0 is not None)
        self._cols = self._main.cols
        self._capacity = capacity
        self._extra: list[dict[str, np.ndarray]] = []

    def stage(self, buf: np.ndarray, offsets: np.ndarray, channel_id: int, lo: int, hi: int) -> int | None:
        """Check and decode a chunk's messages of this channel in one compiled pass (rows not counted yet).

        The rows go after the :attr:`n` rows collected so far; :meth:`commit` counts them, so
        rows staged for a chunk that turns out damaged elsewhere are simply overwritten later.

        Parameters
        ----------
        buf : ndarray of uint8, shape (n_bytes,)
            Uncompressed chunk records.
        offsets : ndarray of uint64, shape (k,)
            The channel's message offsets in ``buf`` (its message index, any order).
        lo, hi : int
            Keep messages with ``lo <= log_time < hi`` [ns].

        Returns
        -------
        int or None
            Rows staged; ``None`` when this path cannot take the chunk (no ``t0``, or more rows
            than the capacity left): use :meth:`add` with gathered records instead.

        Raises
        ------
        ChunkDamage
            An offset does not point at a complete Message record of this channel and schema, or
            two offsets overlap.
        """
        k = offsets.shape[0]
        if self.t0 is None or self._extra or self.n + k > self._capacity:
            return None
        m = self._main
        args = (self._layout, channel_id, lo, hi, self.t0, m.t, m.lt, m.st, m.b8, m.b4, m.b1, self.n)
        status, value = scatter_records(buf, offsets, *args)
        if status == NOT_IN_ORDER:  # message indexes are usually in file order; sort once if not
            status, value = scatter_records(buf, np.sort(offsets), *args)
            if status == NOT_IN_ORDER:
                raise ChunkDamage(f"message index of channel {channel_id} lists overlapping or repeated offsets")
        if status == OUT_OF_RANGE:
            raise ChunkDamage("message index points past the end of the chunk")
        if status == BAD_HEADER:
            raise not_a_record(buf, int(np.sort(offsets)[value]), value, self.schema, channel_id)
        return value

    def commit(self, k: int) -> None:
        """Count ``k`` rows staged by :meth:`stage`."""
        self.n += k

    def add(self, recs: np.ndarray) -> None:
        """Append records of ``schema.record_dtype`` (or its payload fields plus ``log_time``)."""
        k = recs.shape[0]
        if k == 0:
            return
        if self.n + k <= self._capacity and not self._extra:
            dst, i0 = self._cols, self.n
        else:  # more rows than the indexes promised: keep them, in order, after the others
            dst, i0 = _Storage(self.schema, k, self.t0 is not None).cols, 0
            self._extra.append(dst)
        sl = slice(i0, i0 + k)
        lt = dst["log_time_ns"][sl]
        lt[:] = recs["log_time"]
        if self.t0 is not None:
            np.multiply(lt - self.t0, 1e-9, out=dst["t"][sl])  # t = (log_time - start) [s]
        st = dst["stamp_ns"][sl]
        np.multiply(recs["sec"], _NS_PER_S, out=st, dtype=np.int64)  # stamp = sec * 1e9 + nanosec
        st += recs["nanosec"]
        for f in self.schema.fields:
            if f.count == 1:
                dst[f.name][sl] = recs[f.name]
            else:
                v = recs[f.name]
                for j, c in enumerate(f.columns):
                    dst[c][sl] = v[:, j]
        if dst is self._cols:
            self.n += k

    def frame(self, t0: int) -> pd.DataFrame:
        """The DataFrame (columns share memory with the collected arrays where possible; call once)."""
        if self._extra:
            # join column by column, dropping each old column as soon as it is copied (its
            # block goes once all its columns are copied), so the peak overhead stays below
            # one more copy of everything
            cols = {}
            for c in list(self._cols):
                main = self._cols.pop(c)
                cols[c] = np.concatenate([main[: self.n], *[e.pop(c) for e in self._extra]])
                del main
            self._extra = []
            self._main = None
        else:
            cols = {c: a[: self.n] for c, a in self._cols.items()}
        t = cols.pop("t", None)
        if t is None or t0 != self.t0:
            lt = cols["log_time_ns"]
            t = np.empty(lt.shape[0], np.float64)
            np.multiply(lt - t0, 1e-9, out=t)  # t = (log_time - start) [s]
        return pd.DataFrame({"t": t, **cols}, copy=False)


class RawCollector:
    """Messages of a foreign channel: times, sequence and the raw data bytes (or JSON fields)."""

    def __init__(self, message_encoding: str) -> None:
        self.message_encoding = message_encoding
        self.log_time: list[int] = []
        self.publish_time: list[int] = []
        self.sequence: list[int] = []
        self.data: list[bytes] = []

    @property
    def n(self) -> int:
        return len(self.log_time)

    def add(self, log_time: int, publish_time: int, sequence: int, data: bytes) -> None:
        self.log_time.append(log_time)
        self.publish_time.append(publish_time)
        self.sequence.append(sequence)
        self.data.append(bytes(data))

    def frame(self, t0: int) -> tuple[pd.DataFrame, bool]:
        """The DataFrame and whether the payload was decoded into columns (JSON)."""
        lt = np.array(self.log_time, dtype=np.uint64).astype(np.int64)
        df = pd.DataFrame({
            "t": (lt - t0) * 1e-9,
            "log_time_ns": lt,
            "publish_time_ns": np.array(self.publish_time, dtype=np.uint64).astype(np.int64),
            "sequence": np.array(self.sequence, dtype=np.uint32),
            "data": pd.Series(self.data, dtype=object),
        })
        if self.message_encoding == "json" and self.data:
            try:
                rows = [json.loads(d) for d in self.data]
                fields = pd.json_normalize(rows)
            except (ValueError, TypeError, AttributeError, NotImplementedError):
                return df, False  # not valid JSON objects: keep the raw bytes
            fields.index = df.index
            fields = fields.rename(columns={c: f"msg.{c}" for c in fields.columns if c in df.columns})
            return pd.concat([df.drop(columns="data"), fields], axis=1), True
        return df, False
