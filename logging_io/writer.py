"""``LogWriter``: write an ESU run as an MCAP file (zstd chunks, full indexes, ros2msg/CDR)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from logging_io.errors import LogFileError, LogFrameError
from logging_io.frames import frame_to_records
from logging_io.metadata import CONFIG_RECORD, TRUTH_RECORD, encode_record, normalise_config
from logging_io.schema import (
    MESSAGE_ENCODING,
    PROFILE,
    ROBOT_STATE,
    SCHEMA_ENCODING,
    SCHEMA_VERSION,
    STABILIZER,
    TRUTH,
    MessageSchema,
)

__all__ = ["LogWriter"]

_LIBRARY = f"esu-toolkit logging_io (log schema {SCHEMA_VERSION})"


class LogWriter:
    """Write one run to an MCAP file in the ESU log schema.

    A context manager: ``finish()`` (summary, indexes, footer) always runs on exit, also when
    the block raises. Chunks are zstd-compressed, about ``chunk_size`` bytes, with all indexes
    (``IndexType.ALL``); messages are written in time order across channels, with
    ``log_time == publish_time``; the file is flushed whenever pending data spans
    ``flush_interval_s`` of log time, so a crash loses about that much. Timestamps come only
    from the frames; nothing reads the wall clock.

    Parameters
    ----------
    path : str or Path
        Output file (overwritten).
    config : dict
        Run configuration (``esu.config`` record), see :func:`logging_io.metadata.normalise_config`.
    truth : dict, optional
        Simulator truth (``esu.truth`` record): ``params``, ``plant``, ``plant_model``.
    chunk_size : int
        Target uncompressed chunk size [bytes], default 1 MiB.
    flush_interval_s : float
        Log time [s] of data held before it is written and flushed, default 1 s.

    Examples
    --------
    >>> with LogWriter("run.mcap", {"fs_hz": 5000.0, "source": "simulator"}) as w:  # doctest: +SKIP
    ...     w.write_stabilizer(frame)
    """

    def __init__(
        self,
        path: str | Path,
        config: Mapping[str, Any],
        truth: Mapping[str, Any] | None = None,
        *,
        chunk_size: int = 1 << 20,
        flush_interval_s: float = 1.0,
    ) -> None:
        self.path = path
        self.config = config
        self.truth = truth
        self.chunk_size = chunk_size
        self.flush_interval_s = flush_interval_s
        self._writer: Any = None
        self._file: Any = None
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._last_key: dict[str, int] = {}
        self._pending: list[tuple[np.ndarray, np.ndarray, int, bytes, int]] = []
        self._finished = False

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> "LogWriter":
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> "LogWriter":
        """Create the file, write the header, schemas, channels and metadata records."""
        from mcap.writer import CompressionType, IndexType, Writer

        if self._writer is not None:
            return self
        cfg = normalise_config(self.config)
        if not isinstance(self.chunk_size, int) or self.chunk_size < 1024:
            raise LogFrameError(f"chunk_size: expected an integer >= 1024 bytes; found {self.chunk_size!r}")
        if not (self.flush_interval_s > 0):
            raise LogFrameError(f"flush_interval_s: expected a number > 0 [s]; found {self.flush_interval_s!r}")
        try:
            self._file = open(Path(self.path), "wb")
        except OSError as exc:
            raise LogFileError(f"cannot create log file {self.path}: {exc.strerror}. Check the directory exists and is writable.") from None
        self._writer = Writer(
            self._file,
            chunk_size=self.chunk_size,
            compression=CompressionType.ZSTD,
            index_types=IndexType.ALL,
        )
        self._writer.start(profile=PROFILE, library=_LIBRARY)
        self._writer.add_metadata(CONFIG_RECORD, encode_record(cfg))
        if self.truth is not None:
            if not isinstance(self.truth, Mapping):
                raise LogFrameError(f"truth: expected a dict or None; found {type(self.truth).__name__}")
            self._writer.add_metadata(TRUTH_RECORD, encode_record(self.truth))
        self._file.flush()
        return self

    def close(self) -> None:
        """Write everything pending, the summary and the footer, and close the file."""
        if self._writer is None or self._finished:
            return
        self._finished = True
        try:
            self._flush(everything=True)
        finally:
            self._writer.finish()
            self._file.close()

    # ------------------------------------------------------------------ writing
    def write_stabilizer(self, frame: Any) -> None:
        """Append 5 kHz stabilizer samples (``/esu/stabilizer``).

        Parameters
        ----------
        frame : pandas.DataFrame or dict of equal-length arrays
            ``log_time_ns`` (int64, ns), optional ``stamp_ns`` (defaults to ``log_time_ns``),
            ``counter``, ``x_l``, ``x_r`` [m], ``i_des_l``, ``i_des_r``, ``i_meas_l``, ``i_meas_r`` [A],
            ``tau_d`` [m], ``phi_d`` [rad], ``exc_l``, ``exc_r`` [A], ``mode`` (:class:`~logging_io.Mode`).
            A ``t`` column is ignored.
        """
        self._write(STABILIZER, frame)

    def write_robot_state(self, frame: Any) -> None:
        """Append robot states (``/robot/state``): ``log_time_ns``, ``controller_time`` [s],
        ``q_0..q_5`` [rad], ``tcp_pose_0..tcp_pose_5`` (or 2-D ``q``/``tcp_pose`` of shape (n, 6))."""
        self._write(ROBOT_STATE, frame)

    def write_truth(self, frame: Any) -> None:
        """Append truth samples (``/esu/truth``): ``log_time_ns``, ``e_tau`` [m], ``e_phi`` [rad],
        ``flange_tau`` [m], ``flange_phi`` [rad]."""
        self._write(TRUTH, frame)

    def _channel(self, schema: MessageSchema) -> int:
        if schema.topic not in self._channels:
            sid = self._writer.register_schema(schema.name, SCHEMA_ENCODING, schema.ros2msg.encode())
            cid = self._writer.register_channel(
                schema.topic, MESSAGE_ENCODING, sid, {"schema_version": SCHEMA_VERSION}
            )
            self._channels[schema.topic] = cid
            self._sequence[schema.topic] = 0
            self._last_key[schema.topic] = 0
        return self._channels[schema.topic]

    def _write(self, schema: MessageSchema, frame: Any) -> None:
        if self._writer is None or self._finished:
            raise LogFileError(
                f"LogWriter for {self.path} is not open; use it as a context manager "
                "(`with LogWriter(...) as w:`) or call open() first."
            )
        log_time, data = frame_to_records(schema, frame)
        n = log_time.shape[0]
        if n == 0:
            return
        cid = self._channel(schema)
        # order key: running maximum of log time, so a channel's own order is kept while
        # channels interleave by time (non-monotonic stamps stay visible to the checks)
        key = np.maximum.accumulate(np.maximum(log_time, self._last_key[schema.topic]))
        self._last_key[schema.topic] = int(key[-1])
        seq0 = self._sequence[schema.topic]
        self._sequence[schema.topic] = seq0 + n
        self._pending.append((key, log_time, cid, data, seq0))
        newest = max(int(p[0][-1]) for p in self._pending)
        oldest = min(int(p[0][0]) for p in self._pending)
        if newest - oldest >= self.flush_interval_s * 1e9:
            self._flush(everything=False)

    def _flush(self, everything: bool) -> None:
        """Write pending messages in time order (all, or those older than the newest - interval)."""
        if not self._pending:
            return
        keys = np.concatenate([p[0] for p in self._pending])
        times = np.concatenate([p[1] for p in self._pending])
        cids = np.concatenate([np.full(p[0].shape[0], p[2], dtype=np.int64) for p in self._pending])
        seqs = np.concatenate([np.arange(p[4], p[4] + p[0].shape[0], dtype=np.int64) for p in self._pending])
        # where each message's bytes sit: (pending index, row) -> blob slice
        part = np.concatenate([np.full(p[0].shape[0], k, dtype=np.int64) for k, p in enumerate(self._pending)])
        row = np.concatenate([np.arange(p[0].shape[0], dtype=np.int64) for p in self._pending])
        order = np.argsort(keys, kind="stable")
        if not everything:
            cutoff = int(keys.max()) - int(self.flush_interval_s * 1e9)
            order = order[keys[order] <= cutoff]
        sizes = [len(p[3]) // p[0].shape[0] for p in self._pending]
        blobs = [p[3] for p in self._pending]
        add = self._writer.add_message
        for i in order.tolist():
            k, r = int(part[i]), int(row[i])
            s = sizes[k]
            t = int(times[i])
            add(int(cids[i]), t, blobs[k][r * s:(r + 1) * s], t, int(seqs[i]) & 0xFFFFFFFF)
        self._file.flush()
        written = np.zeros(keys.shape[0], dtype=bool)
        written[order] = True
        keep = []
        start = 0
        for key, log_time, cid, blob, seq0 in self._pending:
            n = key.shape[0]
            left = np.flatnonzero(~written[start:start + n])
            start += n
            if left.size:  # keys are non-decreasing within a part, so what is left is a suffix
                j = int(left[0])
                s = len(blob) // n
                keep.append((key[j:], log_time[j:], cid, blob[j * s:], seq0 + j))
        self._pending = keep
