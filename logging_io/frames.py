"""Turn a frame (DataFrame or dict of arrays) into CDR message bytes, vectorised."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from logging_io.errors import LogFrameError
from logging_io.modes import Mode
from logging_io.schema import CDR_HEADER, MessageSchema

__all__ = ["frame_to_records", "frame_columns"]

_NS_PER_S = 1_000_000_000
_OP_MESSAGE = 0x05
_PRIMITIVE_DTYPES = {"float64": np.dtype("<f8"), "uint64": np.dtype("<u8"), "uint8": np.dtype("u1"),
                     "int64": np.dtype("<i8"), "uint32": np.dtype("<u4"), "int32": np.dtype("<i4")}
_MAX_NS = (2**31 - 1) * _NS_PER_S  # builtin_interfaces/Time.sec is int32


def frame_columns(frame: Any) -> Mapping[str, Any]:
    """A column mapping of ``frame`` (a pandas DataFrame or a mapping of arrays)."""
    if hasattr(frame, "columns") and hasattr(frame, "__getitem__"):
        return {str(c): frame[c].to_numpy() for c in frame.columns}
    if isinstance(frame, Mapping):
        return frame
    raise LogFrameError(
        f"expected a pandas DataFrame or a dict of equal-length arrays; found {type(frame).__name__}"
    )


def _integer_column(name: str, values: np.ndarray, topic: str) -> np.ndarray:
    if values.dtype.kind not in "iu":
        raise LogFrameError(
            f"{topic}: column {name!r} must hold integers (int64); found dtype {values.dtype}. "
            "Convert float seconds with np.round(t * 1e9).astype(np.int64)."
            if name.endswith("_ns") else
            f"{topic}: column {name!r} must hold integers; found dtype {values.dtype}."
        )
    if values.size and values.min() < 0:
        raise LogFrameError(f"{topic}: column {name!r} must be >= 0; found minimum {values.min()}")
    return values


def frame_to_records(
    schema: MessageSchema, frame: Any, channel_id: int = 0, sequence_start: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``frame`` against ``schema`` and lay every row out as an MCAP Message record.

    Parameters
    ----------
    channel_id : int
        MCAP channel id written into every record.
    sequence_start : int
        Sequence number of the first row (then +1 per row, modulo 2**32).

    Returns
    -------
    log_time : ndarray of int64, shape (n,)
        ``log_time_ns`` [ns].
    records : ndarray of ``schema.record_dtype``, shape (n,)
        Complete Message records (CDR data included).
    """
    cols = dict(frame_columns(frame))
    cols.pop("t", None)
    topic = schema.topic
    # 2-D vector fields ("q" of shape (n, 6)) expand to q_0..q_5
    for f in schema.fields:
        if f.count > 1 and f.name in cols:
            arr = np.asarray(cols.pop(f.name))
            if arr.ndim != 2 or arr.shape[1] != f.count:
                raise LogFrameError(
                    f"{topic}: column {f.name!r} must have shape (n, {f.count}); found {arr.shape}"
                )
            for k, c in enumerate(f.columns):
                cols[c] = arr[:, k]
    if "log_time_ns" not in cols:
        raise LogFrameError(
            f"{topic}: expected a 'log_time_ns' column (int64 acquisition time [ns]); found columns {sorted(cols)}"
        )
    expected = {"log_time_ns", "stamp_ns", *schema.columns}
    missing = [c for c in schema.columns if c not in cols]
    unknown = sorted(set(cols) - expected)
    if missing or unknown:
        raise LogFrameError(
            f"{topic}: expected columns log_time_ns, [stamp_ns], {', '.join(schema.columns)}; "
            f"missing {missing}, unknown {unknown}. Rename or add the columns (unknown columns "
            "would be lost, so they are refused)."
        )
    arrays = {c: np.asarray(v) for c, v in cols.items()}
    lengths = {c: a.shape for c, a in arrays.items() if a.ndim != 1}
    if lengths:
        raise LogFrameError(f"{topic}: expected 1-D columns; found shapes {lengths}")
    n_rows = {a.shape[0] for a in arrays.values()}
    if len(n_rows) != 1:
        raise LogFrameError(
            f"{topic}: expected equal-length columns; found lengths "
            f"{ {c: a.shape[0] for c, a in arrays.items()} }"
        )
    (n,) = n_rows
    log_time = _integer_column("log_time_ns", arrays["log_time_ns"], topic).astype(np.int64)
    stamp = _integer_column("stamp_ns", arrays["stamp_ns"], topic).astype(np.int64) if "stamp_ns" in arrays else log_time
    if n and max(int(log_time.max()), int(stamp.max())) > _MAX_NS:
        raise LogFrameError(f"{topic}: times must be below 2**31 s (int32 seconds of builtin_interfaces/Time)")

    # validate every column before building anything
    values: list[tuple[str, np.ndarray]] = []
    for f in schema.fields:
        base = _PRIMITIVE_DTYPES[f.ros_type]
        for c in f.columns:
            v = arrays[c]
            if f.ros_type != "float64":
                if f.name == "mode" and n:
                    bad = np.setdiff1d(np.unique(v), [m.value for m in Mode])
                    if bad.size:
                        Mode.parse(int(bad[0]), LogFrameError)  # raises with the list of valid modes
                v = _integer_column(c, v, topic)
            values.append((c, v.astype(base, copy=False)))

    # one MCAP Message record per row (opcode .. publish_time, CDR header, payload), laid out
    # as bytes: a constant template row, then runs of same-type fields copied as byte blocks
    # (a 2-D byte copy is several times faster than unaligned structured-field assignment)
    out = np.empty(n, dtype=schema.record_dtype)
    ob = out.view(np.uint8).reshape(n, schema.record_dtype.itemsize)
    ob[:] = _template(schema, channel_id)
    rec = schema.record_dtype
    _put(ob, rec.fields["sequence"][1],
         ((np.arange(n, dtype=np.uint64) + np.uint64(sequence_start)) & np.uint64(0xFFFFFFFF)).astype("<u4")[:, None])
    _put(ob, rec.fields["log_time"][1], np.stack([log_time, log_time], axis=1).astype("<u8"))  # publish == log
    _put(ob, rec.fields["sec"][1], np.stack([stamp // _NS_PER_S, stamp % _NS_PER_S], axis=1).astype("<u4"))
    k = 0
    while k < len(values):  # runs of consecutive columns of one dtype -> one block copy each
        j = k
        dt = values[k][1].dtype
        while j + 1 < len(values) and values[j + 1][1].dtype == dt:
            j += 1
        _put(ob, _column_offset(rec, values[k][0]), np.stack([v for _, v in values[k:j + 1]], axis=1))
        k = j + 1
    return log_time, out


def _column_offset(rec: np.dtype, column: str) -> int:
    """Byte offset of a DataFrame column (``q_3`` is element 3 of field ``q``) in a record."""
    if column in rec.names:
        return rec.fields[column][1]
    name, _, k = column.rpartition("_")
    base, off = rec.fields[name][0], rec.fields[name][1]
    return off + int(k) * base.base.itemsize


def _put(ob: np.ndarray, offset: int, block: np.ndarray) -> None:
    """Copy ``block`` (n, k) into bytes ``[offset, offset + k * itemsize)`` of every record row."""
    b = np.ascontiguousarray(block)
    ob[:, offset:offset + b.shape[1] * b.itemsize] = b.view(np.uint8).reshape(b.shape[0], -1)


def _template(schema: MessageSchema, channel_id: int) -> np.ndarray:
    """One record row with the constant bytes: opcode, length, channel id, CDR header."""
    t = np.zeros(1, dtype=schema.record_dtype)
    t["opcode"] = _OP_MESSAGE
    t["length"] = schema.record_length_field
    t["channel_id"] = channel_id
    t["cdr_header"] = int.from_bytes(CDR_HEADER, "little")
    return t.view(np.uint8)
