"""``LogWriter``: write an ESU run as an MCAP file (zstd chunks, full indexes, ros2msg/CDR)."""

from __future__ import annotations

import contextlib
import os
import stat
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from logging_io.errors import LogArgumentError, LogFileError, LogFrameError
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

__all__ = ["LogWriter", "DEFAULT_ZSTD_LEVEL", "MIN_CHUNK_SIZE"]

_LIBRARY = f"esu-toolkit logging_io (log schema {SCHEMA_VERSION})"

#: zstd level of the chunks LogWriter writes (see ``LogWriter``'s ``zstd_level``).
DEFAULT_ZSTD_LEVEL = -2


#: Smallest ``chunk_size`` accepted [bytes]: every chunk costs the reader ~0.2-0.4 ms of fixed
#: work, so 1 KiB chunks made a 10 s log read 60x slower than 1 MiB ones (1.32 s vs 0.021 s),
#: 64 KiB ones 2.7x (0.056 s).
MIN_CHUNK_SIZE = 64 * 1024


def _open_exclusive(path: Path) -> Any:
    """Open ``path`` for writing with an exclusive lock, then truncate it.

    The lock (``flock``, held until the file is closed) is taken *before* truncating, so a
    second writer on the same path (another ``LogWriter`` in this or another process, a
    recorder) is refused without touching the first one's data.
    """
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o666)
    except OSError as exc:
        raise LogFileError(
            f"cannot create log file {path}: {exc.strerror}. Check the directory exists and is writable."
        ) from None
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        fcntl = None
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise LogFileError(
                f"log file {path} is being written by another LogWriter or recorder (it holds the file's lock); "
                "expected a path nobody writes to. Close the other writer first or write to another file."
            ) from None
    if stat.S_ISREG(os.fstat(fd).st_mode):  # not a device such as /dev/stdout (cannot be truncated)
        os.ftruncate(fd, 0)
    return os.fdopen(fd, "wb")


class LogWriter:
    """Write one run to an MCAP file in the ESU log schema.

    A context manager: ``finish()`` (summary, indexes, footer) always runs on exit, also when
    the block raises. Chunks are zstd-compressed, about ``chunk_size`` bytes, with all indexes
    (``IndexType.ALL``); messages are written in time order across channels, with
    ``log_time == publish_time``; when data comes in blocks (a recorder), the file is flushed
    whenever pending data spans ``flush_interval_s`` of log time, so a crash loses about that
    much. Timestamps come only from the frames; nothing reads the wall clock.

    Parameters
    ----------
    path : str or Path
        Output file (overwritten). It is locked (``flock``) while written: a second writer on
        the same path is refused with :class:`LogFileError`.
    config : dict
        Run configuration (``esu.config`` record), see :func:`logging_io.metadata.normalise_config`.
    truth : dict, optional
        Simulator truth (``esu.truth`` record): ``params``, ``plant``, ``plant_model``.
    chunk_size : int
        Target uncompressed chunk size [bytes], default 1 MiB, at least :data:`MIN_CHUNK_SIZE`
        (64 KiB).
    flush_interval_s : float
        Log time [s] of data held before it is written and flushed, default 1 s. Writes that
        each carry more than this (bulk writes of a whole run, channel after channel) are
        held until ``close()`` so the channels still interleave in time order.
    max_pending_bytes : int
        Most record bytes held in memory before writing anyway (default 512 MiB).
    zstd_level : int
        zstd level of the chunks, default :data:`DEFAULT_ZSTD_LEVEL` (-2). Negative levels
        (zstd's "fast" strategy with acceleration) store literals raw instead of Huffman-coding
        them and emit fewer matches, which is what decompression time depends on: on the
        benchmark's realistic 5 kHz log, -2 decompresses about 1.5x faster than level 3 (random
        float data about 3x) for chunks of 27.5 % instead of 23.6 % of the raw records (the
        shipped simulator datasets: 27.4 % instead of 26.3 %). Any level from -100 to 22 gives
        a valid file.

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
        max_pending_bytes: int = 512 * 2**20,
        zstd_level: int = DEFAULT_ZSTD_LEVEL,
    ) -> None:
        self.path = path
        self.config = config
        self.truth = truth
        self.chunk_size = chunk_size
        self.flush_interval_s = flush_interval_s
        self.max_pending_bytes = max_pending_bytes
        self.zstd_level = zstd_level
        self._writer: Any = None
        self._file: Any = None
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._last_key: dict[str, int] = {}
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []  # (order key, records) per write call
        self._finished = False
        self._failed = False  # a write failed: close() then only closes the file
        self._bulk = False
        self._pending_bytes = 0

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> "LogWriter":
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> "LogWriter":
        """Create the file, write the header and the metadata records."""
        from logging_io.mcap_file import McapFileWriter

        if self._writer is not None:
            return self
        cfg = normalise_config(self.config)
        if isinstance(self.chunk_size, bool) or not isinstance(self.chunk_size, int) or self.chunk_size < MIN_CHUNK_SIZE:
            raise LogArgumentError(
                f"chunk_size: expected an integer >= {MIN_CHUNK_SIZE} bytes (64 KiB; smaller chunks make the log "
                f"slow to read); found {self.chunk_size!r}"
            )
        if not (self.flush_interval_s > 0):
            raise LogArgumentError(f"flush_interval_s: expected a number > 0 [s]; found {self.flush_interval_s!r}")
        if isinstance(self.zstd_level, bool) or not isinstance(self.zstd_level, int) or not -100 <= self.zstd_level <= 22:
            raise LogArgumentError(f"zstd_level: expected an integer from -100 to 22; found {self.zstd_level!r}")
        if self.truth is not None and not isinstance(self.truth, Mapping):
            raise LogFrameError(f"truth: expected a dict or None; found {type(self.truth).__name__}")
        config_record = encode_record(cfg)
        truth_record = None if self.truth is None else encode_record(self.truth)
        self._file = _open_exclusive(Path(self.path))
        with self._write_errors():
            self._writer = McapFileWriter(self._file, profile=PROFILE, library=_LIBRARY, zstd_level=self.zstd_level)
            self._writer.add_metadata(CONFIG_RECORD, config_record)
            if truth_record is not None:
                self._writer.add_metadata(TRUTH_RECORD, truth_record)
            self._file.flush()
        return self

    def close(self) -> None:
        """Write everything pending, the summary and the footer, and close the file.

        A failed write (disk full, ...) raises one :class:`LogFileError`; after one, ``close()``
        only closes the file (it does not raise again and hide the first error). What reached
        the disk reads back with ``read_log(path)`` (salvage), minus the data not written.
        """
        if self._writer is None or self._finished:
            return
        self._finished = True
        if self._failed:
            self._close_file()
            return
        try:
            with self._write_errors():
                self._flush(everything=True)
                self._writer.finish()
                self._file.close()
        finally:  # whatever failed: release the file and its lock
            if not self._file.closed:
                self._close_file()

    @contextlib.contextmanager
    def _write_errors(self) -> Iterator[None]:
        """An ``OSError`` while writing becomes a :class:`LogFileError` and leaves the writer closed."""
        try:
            yield
        except LogFileError:
            raise
        except OSError as exc:
            self._failed = self._finished = True
            self._close_file()
            error = LogFileError(
                f"cannot write log file {self.path}: {exc.strerror or exc}. Free space or choose another disk; "
                "the part already written can be read with read_log (salvage)."
            )
            error.errno = exc.errno  # callers tell a full disk (ENOSPC, EFBIG) by it; the message stays as is
            raise error from None

    def _close_file(self) -> None:
        """Close the file, ignoring a second error of the buffered flush (the first was raised)."""
        try:
            self._file.close()
        except OSError:
            pass

    def flush(self) -> None:
        """Write everything pending now, in time order, as chunks, and flush the file.

        For a writer that keeps its own schedule (``esu record`` flushes every 0.5 s of wall time,
        one chunk of all channels each time, with a ``flush_interval_s`` too long to trigger).
        """
        if self._writer is None or self._finished:
            raise LogFileError(f"LogWriter for {self.path} is not open; call open() first.")
        with self._write_errors():
            self._flush(everything=True)
            self._file.flush()

    def write_metadata(self, name: str, record: Mapping[str, Any]) -> None:
        """Write a metadata record ``{"json": ...}`` now (e.g. a recorder's statistics before ``close()``).

        ``name`` must not be ``esu.config`` or ``esu.truth`` (written at ``open()``).
        """
        if self._writer is None or self._finished:
            raise LogFileError(f"LogWriter for {self.path} is not open; call open() first.")
        if name in (CONFIG_RECORD, TRUTH_RECORD):
            raise LogArgumentError(f"metadata name {name!r} is written by open(); expected another name")
        with self._write_errors():
            self._writer.add_metadata(name, encode_record(record))
            self._file.flush()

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
            sid = self._writer.add_schema(schema.name, SCHEMA_ENCODING, schema.ros2msg.encode())
            cid = self._writer.add_channel(schema.topic, MESSAGE_ENCODING, sid, {"schema_version": SCHEMA_VERSION})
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
        # validate and lay out before registering, so a refused frame leaves no trace in the file
        cid = self._channels.get(schema.topic, len(self._channels) + 1)  # ids are handed out 1, 2, ...
        seq0 = self._sequence.get(schema.topic, 0)
        log_time, recs = frame_to_records(schema, frame, channel_id=cid, sequence_start=seq0)
        n = log_time.shape[0]
        if n == 0:
            return
        if self._channel(schema) != cid:  # pragma: no cover - guards the id prediction above
            raise AssertionError("channel id mismatch")
        self._sequence[schema.topic] = seq0 + n
        # order key: running maximum of log time, so a channel's own order is kept while
        # channels interleave by time (non-monotonic stamps stay visible to the checks)
        key = np.maximum.accumulate(np.maximum(log_time, self._last_key[schema.topic]))
        self._last_key[schema.topic] = int(key[-1])
        self._pending.append((key, recs))
        interval_ns = self.flush_interval_s * 1e9
        # a call carrying more than one flush interval is a bulk write (a simulator handing over
        # a whole run): hold everything so the channels still interleave in time order, up to
        # max_pending_bytes; a recorder's small blocks are flushed about once per interval
        self._bulk = self._bulk or int(key[-1]) - int(key[0]) > interval_ns
        self._pending_bytes += recs.nbytes
        newest = max(int(k[-1]) for k, _ in self._pending)
        oldest = min(int(k[0]) for k, _ in self._pending)
        if (not self._bulk and newest - oldest >= interval_ns) or self._pending_bytes > self.max_pending_bytes:
            with self._write_errors():
                self._flush(everything=False)

    def _flush(self, everything: bool) -> None:
        """Write pending messages in time order as chunks (all, or those older than newest - interval)."""
        if not self._pending:
            return
        keys = np.concatenate([k for k, _ in self._pending])
        part = np.concatenate([np.full(k.shape[0], j, np.int64) for j, (k, _) in enumerate(self._pending)])
        row = np.concatenate([np.arange(k.shape[0], dtype=np.int64) for k, _ in self._pending])
        size = np.array([r.dtype.itemsize for _, r in self._pending], np.int64)[part]
        order = np.argsort(keys, kind="stable")
        if not everything:
            cutoff = int(keys.max()) - int(self.flush_interval_s * 1e9)
            order = order[keys[order] <= cutoff]
        if order.size:
            # chunk boundaries: a new chunk whenever the running size passes chunk_size
            end = np.cumsum(size[order])
            chunk_of = (end - 1) // self.chunk_size  # non-decreasing: split where it steps
            for sel in np.split(order, np.flatnonzero(np.diff(chunk_of)) + 1):
                self._write_chunk(sel, part, row, size)
        written = np.zeros(keys.shape[0], dtype=bool)
        written[order] = True
        keep, start = [], 0
        for key, recs in self._pending:
            n = key.shape[0]
            left = np.flatnonzero(~written[start:start + n])
            start += n
            if left.size:  # keys are non-decreasing within a part, so what is left is a suffix
                keep.append((key[left[0]:], recs[left[0]:]))
        self._pending = keep
        self._pending_bytes = sum(r.nbytes for _, r in keep)

    def _write_chunk(self, sel: np.ndarray, part: np.ndarray, row: np.ndarray, size: np.ndarray) -> None:
        """Lay the selected messages (in file order) out in one buffer and write it as a chunk."""
        offsets = np.r_[0, np.cumsum(size[sel])[:-1]].astype(np.uint64)
        total = int(offsets[-1] + size[sel[-1]])
        buf = np.zeros(total, np.uint8)
        index: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        for j in np.unique(part[sel]).tolist():
            mine = part[sel] == j
            pending = self._pending[j][1]
            # opaque (void) records make gather and scatter a plain memcpy per row
            void = np.dtype(f"V{pending.dtype.itemsize}")
            recs = pending.view(void)[row[sel][mine]].view(pending.dtype)
            off = offsets[mine]
            # overlapping one-byte-stride view: element i is a record starting at byte i
            view = np.ndarray(shape=(total - void.itemsize + 1,), dtype=void, buffer=buf, strides=(1,))
            view[off.astype(np.intp)] = recs.view(void)
            index.setdefault(int(recs["channel_id"][0]), []).append((recs["log_time"], off))
        merged = {}
        for cid, pieces in index.items():
            t = np.concatenate([p[0] for p in pieces])
            o = np.concatenate([p[1] for p in pieces])
            k = np.argsort(o, kind="stable")
            merged[cid] = (t[k], o[k])
        self._writer.write_chunk(buf.tobytes(), merged)
