"""Accumulate decoded messages per channel into columns (preallocated when the count is known)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from logging_io.schema import MessageSchema

__all__ = ["SchemaCollector", "RawCollector"]

_NS_PER_S = 1_000_000_000


class SchemaCollector:
    """Columns of one ESU channel, filled chunk by chunk from structured records.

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
        self._cols = self._allocate(capacity)
        self._capacity = capacity
        self._extra: list[dict[str, np.ndarray]] = []

    def _allocate(self, n: int) -> dict[str, np.ndarray]:
        cols = {} if self.t0 is None else {"t": np.empty(n, np.float64)}
        cols.update(log_time_ns=np.empty(n, np.int64), stamp_ns=np.empty(n, np.int64))
        for f in self.schema.fields:
            dt = self.schema.payload_dtype.fields[f.name][0].base
            for c in f.columns:
                cols[c] = np.empty(n, dt)
        return cols

    def add(self, recs: np.ndarray) -> None:
        """Append records of ``schema.record_dtype`` (or its payload fields plus ``log_time``)."""
        k = recs.shape[0]
        if k == 0:
            return
        if self.n + k <= self._capacity and not self._extra:
            dst, i0 = self._cols, self.n
        else:  # more rows than the indexes promised: keep them, in order, after the others
            dst, i0 = self._allocate(k), 0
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
            # join column by column, dropping each old column as soon as it is copied, so the
            # peak overhead is one column plus the extra rows, not a second copy of everything
            cols = {}
            for c in list(self._cols):
                main = self._cols.pop(c)
                cols[c] = np.concatenate([main[: self.n], *[e.pop(c) for e in self._extra]])
                del main
            self._extra = []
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
