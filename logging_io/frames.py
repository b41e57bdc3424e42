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


def frame_to_records(schema: MessageSchema, frame: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``frame`` against ``schema`` and lay every row out as an MCAP Message record.

    Returns
    -------
    log_time : ndarray of int64, shape (n,)
        ``log_time_ns`` [ns].
    records : ndarray of ``schema.record_dtype``, shape (n,)
        Complete Message records (CDR data included); ``channel_id`` and ``sequence`` are 0,
        the writer sets them.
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

    # one MCAP Message record per row (opcode .. publish_time, CDR header, payload)
    out = np.zeros(n, dtype=schema.record_dtype)
    out["opcode"] = _OP_MESSAGE
    out["length"] = schema.record_length_field
    out["log_time"] = log_time
    out["publish_time"] = log_time  # publish_time == log_time (DESIGN.md section 3)
    out["cdr_header"] = int.from_bytes(CDR_HEADER, "little")
    out["sec"] = stamp // _NS_PER_S
    out["nanosec"] = stamp % _NS_PER_S
    for f in schema.fields:
        if f.count == 1:
            v = arrays[f.name]
            if f.ros_type == "float64":
                out[f.name] = v.astype(np.float64, copy=False)
            else:
                if f.name == "mode" and n:
                    bad = np.setdiff1d(np.unique(v), [m.value for m in Mode])
                    if bad.size:
                        Mode.parse(int(bad[0]))  # raises with the list of valid modes
                out[f.name] = _integer_column(f.name, v, topic)
        else:
            out[f.name] = np.stack([arrays[c].astype(np.float64, copy=False) for c in f.columns], axis=1)
    return log_time, out
