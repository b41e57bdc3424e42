"""``Recorder``: UDP datagrams from the real-time target (:mod:`logging_io.packet`) -> an ESU log.

A receiver thread reads the socket into a bounded queue (a full queue counts the datagram as a
queue overflow); the recording loop decodes the datagrams, orders them by their sequence counter
(:class:`~logging_io.sequence.SequenceTracker`: drops, reorders, duplicates, late ones) and
writes the samples through :class:`~logging_io.LogWriter`, flushing them as one chunk every
``flush_interval_s``, so a killed recorder (SIGKILL, power loss) loses about that much. :meth:`Recorder.stop` (the CLI calls it on SIGINT/SIGTERM) drains the queue and
closes the file with its summary. A full disk stops the recording: what reached the disk is a
readable (salvageable) log and :class:`RecorderDiskFullError` says so.

This is the one place in the toolkit that reads the wall clock: host receive times, to estimate
the target's clock offset and drift (:func:`~logging_io.clock.fit_clock`), kept in the metadata.
"""

from __future__ import annotations

import errno
import os
import queue
import socket
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from esu.core.rigconfig import DEFAULT_FS_HZ
from esu.errors import EsuIOError
from logging_io.clock import ClockEnvelope
from logging_io.errors import LogError
from logging_io.modes import Mode
from logging_io.recorder_checks import RECORDER_RECORD
from logging_io.packet import (
    KIND_ROBOT,
    KIND_STABILIZER,
    VERSION,
    PacketError,
    PacketVersionError,
    decode,
    samples_to_frame,
)
from logging_io.rtde_source import RobotClockMap
from logging_io.sequence import SequenceTracker

__all__ = ["RECORDER_RECORD", "Recorder", "RecorderStatus", "RecorderResult", "RecorderDiskFullError"]

_DISK_FULL = {errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", errno.ENOSPC)}
_NAMES = {KIND_STABILIZER: "stabilizer", KIND_ROBOT: "robot"}
#: Wrong-version datagrams accepted before the first valid one, then the recording is refused.
WRONG_VERSION_LIMIT = 10


class RecorderDiskFullError(LogError, EsuIOError):
    """The disk filled up while recording; the file holds what was written before (salvageable)."""


@dataclass(frozen=True)
class RecorderStatus:
    """A live view of the recording (handed to ``on_status`` about every ``status_interval_s``)."""

    elapsed_s: float
    samples: int
    rate_hz: float
    dropped: int
    reordered: int
    duplicates: int
    malformed: int
    queue_depth: int
    queue_overflows: int
    file_bytes: int


@dataclass
class RecorderResult:
    """What a recording did: samples written, counts per stream, how it stopped, the clock fit."""

    path: str
    samples: dict[str, int] = field(default_factory=dict)
    streams: dict[str, dict[str, int]] = field(default_factory=dict)
    malformed: int = 0
    malformed_examples: list[str] = field(default_factory=list)
    wrong_version: int = 0
    queue_overflows: int = 0
    stopped_by: str = ""
    duration_s: float = 0.0
    file_bytes: int = 0
    clocks: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the ``esu.recorder`` record)."""
        return {"schema_version": "1.0", "layout_version": VERSION, **asdict(self)}


class Recorder:
    """Record layout-1 UDP datagrams into an MCAP log.

    Parameters
    ----------
    path : str or Path
        Output log (overwritten).
    host, port : str, int
        Address to listen on; ``port=0`` picks a free port (see ``on_ready``). At the rig, the
        target's network interface (or ``0.0.0.0``); default loopback.
    config : dict, optional
        Run configuration merged into ``esu.config`` (``d_m``, force constants, controller, ...).
    fs_hz : float
        Stabilizer sample rate [Hz] for the config.
    duration_s : float, optional
        Stop after this much wall time.
    idle_timeout_s : float, optional
        Stop when no datagram came for this long after the first one.
    queue_size : int
        Datagrams the receiver may hold before overflowing (8192 = 16 s at 500 datagrams/s).
    flush_interval_s : float
        Wall time [s] between writes: every write hands all samples received so far to
        ``LogWriter`` and flushes them as one chunk of all channels in time order (0.5 s = 2500
        stabilizer samples, ~330 kB before compression). A killed recorder loses at most about
        this much plus any backlog in the queue.
    window : int
        Sequence numbers a gap is held open for a late datagram.
    on_status : callable, optional
        Called with a :class:`RecorderStatus` about every ``status_interval_s``.
    on_ready : callable, optional
        Called with the bound ``(host, port)`` once the socket listens.
    robot_source : RtdeSource, optional
        Robot states over RTDE (:class:`~logging_io.rtde_source.RtdeSource`), mapped onto the
        target's clock (:class:`~logging_io.rtde_source.RobotClockMap`) and written to
        ``/robot/state``; use it instead of kind-2 datagrams, not with them.
    live_view : LiveView, optional
        Also publish what is written, and the status, to Foxglove
        (:class:`~logging_io.live_view.LiveView`); closed when the recording ends.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        host: str = "127.0.0.1",
        port: int = 50_000,
        config: Mapping[str, Any] | None = None,
        fs_hz: float = DEFAULT_FS_HZ,
        duration_s: float | None = None,
        idle_timeout_s: float | None = None,
        queue_size: int = 8192,
        flush_interval_s: float = 0.5,
        window: int = 64,
        status_interval_s: float = 0.5,
        on_status: Callable[[RecorderStatus], None] | None = None,
        on_ready: Callable[[tuple[str, int]], None] | None = None,
        robot_source: Any = None,
        live_view: Any = None,
    ) -> None:
        self.path = Path(path)
        self.host, self.port = host, port
        self.config = dict(config or {})
        self.fs_hz = fs_hz
        self.duration_s, self.idle_timeout_s = duration_s, idle_timeout_s
        self.queue_size, self.flush_interval_s = queue_size, flush_interval_s
        self.window, self.status_interval_s = window, status_interval_s
        self.on_status, self.on_ready = on_status, on_ready
        self.robot_source = robot_source
        self.live_view = live_view
        self._stop = threading.Event()
        self._stopped_by = ""
        self.bound: tuple[str, int] = (host, port)

    def stop(self, reason: str = "stop") -> None:
        """Finish the recording: drain what was received, close the file (safe from a signal handler)."""
        if not self._stop.is_set():
            self._stopped_by = reason
        self._stop.set()

    # ------------------------------------------------------------------ receiving
    def _receive(self, sock: socket.socket, q: queue.Queue, counts: dict[str, int]) -> None:
        buf = bytearray(65536)
        while not self._stop.is_set():
            try:
                n = sock.recv_into(buf)
            except socket.timeout:
                continue
            except OSError:
                break
            t = time.time_ns()
            try:
                q.put_nowait((t, bytes(buf[:n])))
            except queue.Full:
                counts["overflows"] += 1

    # ------------------------------------------------------------------ recording
    def run(self) -> RecorderResult:
        """Record until stopped (``stop()``, ``duration_s``, ``idle_timeout_s``); returns the result.

        Raises
        ------
        PacketVersionError
            The first datagrams are all of another layout version.
        RecorderDiskFullError
            The disk filled up (the file is readable up to its last complete chunk).
        LogFileError
            The output file cannot be created.
        """
        from logging_io.writer import LogWriter

        result = RecorderResult(str(self.path))
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        sock.bind((self.host, self.port))
        sock.settimeout(0.1)
        q: queue.Queue = queue.Queue(maxsize=self.queue_size)
        counts = {"overflows": 0}
        receiver = threading.Thread(target=self._receive, args=(sock, q, counts), name="esu-record-rx", daemon=True)
        receiver.start()
        robot_map = RobotClockMap()
        robot_held: list[tuple[float, list[float], list[float], int]] = []
        robot_clock = ClockEnvelope()
        if self.robot_source is not None:
            self.robot_source.start()
        self.bound = sock.getsockname()[:2]  # the port actually bound (port=0 picks one)
        if self.on_ready:
            self.on_ready(self.bound)
        trackers = {k: SequenceTracker(self.window) for k in _NAMES}
        pending: dict[int, list[np.ndarray]] = {k: [] for k in _NAMES}
        clocks = {k: ClockEnvelope() for k in _NAMES}
        writer: LogWriter | None = None
        written = {k: 0 for k in _NAMES}
        t_start = time.monotonic()
        last_rx = None
        next_block = t_start + self.flush_interval_s
        next_status = t_start + self.status_interval_s
        last_status = (t_start, 0)
        error: Exception | None = None

        def write_block(final: bool = False) -> None:
            nonlocal writer
            if final:
                for k, tr in trackers.items():
                    pending[k].extend(s for _t, s in tr.flush())
            for k in (KIND_STABILIZER, KIND_ROBOT):
                if not pending[k]:
                    continue
                samples = np.concatenate(pending[k])
                pending[k] = []
                if writer is None:
                    # the recorder flushes on its own schedule: LogWriter's log-time trigger is set out of reach
                    writer = LogWriter(self.path, self._config(samples, k), flush_interval_s=10 * 86400.0)
                    writer.open()
                frame = samples_to_frame(k, samples)
                (writer.write_stabilizer if k == KIND_STABILIZER else writer.write_robot_state)(frame)
                if self.live_view is not None:
                    self.live_view.publish(k, frame)
                written[k] += samples.shape[0]
            if self.robot_source is not None:
                robot_held.extend(self.robot_source.drain())
                if robot_held and writer is not None:
                    ctrl = np.rint(np.array([r[0] for r in robot_held]) * 1e9).astype(np.int64)
                    host = np.array([r[3] for r in robot_held], dtype=np.int64)
                    log_ns = robot_map.map(ctrl, host)
                    if log_ns is not None:
                        # states from before the target's first sample are not part of the run (counted)
                        keep = log_ns >= int(writer.config["start_time_ns"])
                        robot_map.before_start += int(np.sum(~keep))
                        if keep.any():
                            frame = {"log_time_ns": log_ns[keep],
                                     "controller_time": np.array([r[0] for r in robot_held])[keep],
                                     "q": np.array([r[1] for r in robot_held], dtype=np.float64)[keep],
                                     "tcp_pose": np.array([r[2] for r in robot_held], dtype=np.float64)[keep]}
                            writer.write_robot_state(frame)
                            if self.live_view is not None:
                                self.live_view.publish(KIND_ROBOT, frame)
                        written[KIND_ROBOT] += int(keep.sum())
                        for c_ns, h_ns in zip(ctrl.tolist(), host.tolist()):
                            robot_clock.add(c_ns, h_ns)
                        robot_held.clear()
            if writer is not None:
                writer.flush()

        try:
            while True:
                items: list[tuple[int, bytes]] = []
                try:
                    items.append(q.get(timeout=0.02))
                    while len(items) < 2048:
                        items.append(q.get_nowait())
                except queue.Empty:
                    pass
                for t_rx, data in items:
                    last_rx = time.monotonic()
                    try:
                        dg = decode(data)
                    except PacketVersionError as exc:
                        result.wrong_version += 1
                        if result.wrong_version >= WRONG_VERSION_LIMIT and not any(written.values()) \
                                and not any(pending.values()) and all(tr.stats.received == 0 for tr in trackers.values()):
                            raise PacketVersionError(
                                f"{result.wrong_version} datagrams of another layout and none of version {VERSION}: "
                                f"{exc}") from None
                        continue
                    except PacketError as exc:
                        result.malformed += 1
                        if len(result.malformed_examples) < 5:
                            result.malformed_examples.append(str(exc))
                        continue
                    clocks[dg.kind].add(int(dg.samples["stamp_ns"][-1]), t_rx)
                    if dg.kind == KIND_STABILIZER:
                        robot_map.see_target(int(dg.samples["stamp_ns"][-1]), t_rx)
                    for _t, samples in trackers[dg.kind].push(dg.sequence, (t_rx, dg.samples)):
                        pending[dg.kind].append(samples)
                now = time.monotonic()
                if now >= next_block:
                    write_block()
                    next_block = now + self.flush_interval_s
                if now >= next_status and (self.on_status or self.live_view is not None):
                    n = sum(written.values())
                    status = self._status(now - t_start, n, (n - last_status[1]) / max(now - last_status[0], 1e-9),
                                          trackers, result, q.qsize(), counts["overflows"], writer)
                    if self.on_status:
                        self.on_status(status)
                    if self.live_view is not None:
                        self.live_view.status(status)
                    last_status = (now, n)
                    next_status = now + self.status_interval_s
                if self._stop.is_set() and q.empty():
                    break
                if self.duration_s is not None and now - t_start >= self.duration_s:
                    self.stop("duration")
                if self.idle_timeout_s is not None and last_rx is not None and now - last_rx >= self.idle_timeout_s:
                    self.stop("idle timeout")
            write_block(final=True)
        except OSError as exc:
            if exc.errno not in _DISK_FULL:
                raise
            error = exc
            self._stop.set()
        finally:
            self._stop.set()
            if self.robot_source is not None:
                self.robot_source.stop()
            if self.live_view is not None:
                self.live_view.close()
            receiver.join(timeout=1.0)
            sock.close()
            result.queue_overflows = counts["overflows"]
            result.stopped_by = "disk full" if error is not None else (self._stopped_by or "error")
            result.duration_s = time.monotonic() - t_start
            result.samples = {_NAMES[k]: v for k, v in written.items()}
            result.streams = {_NAMES[k]: tr.stats.to_dict() for k, tr in trackers.items() if tr.stats.received}
            for k, env in clocks.items():
                fit = env.fit()
                if fit is not None:
                    result.clocks[_NAMES[k]] = {"source": "target clock (stamp_ns) vs host receive time",
                                                **fit.to_dict()}
            fit = robot_clock.fit()
            if fit is not None:
                result.clocks["robot_rtde"] = {
                    "source": "robot controller clock (RTDE timestamp) vs host receive time", **fit.to_dict(),
                    "live_map": {"robot_offset_ns": robot_map.robot_offset, "target_offset_ns": robot_map.target_offset,
                                 "how": "log_time = controller_time + robot_offset - target_offset (minimum "
                                        "host-minus-source differences so far; drift not corrected live)",
                                 "held_back": robot_map.held_back, "before_start": robot_map.before_start}}
            if writer is not None:
                try:
                    if error is None:
                        writer.write_metadata(RECORDER_RECORD, result.to_dict())
                    writer.close()
                except OSError as exc:
                    if exc.errno not in _DISK_FULL:
                        raise
                    error = error or exc
                result.file_bytes = os.path.getsize(self.path) if self.path.exists() else 0
        if error is not None:
            raise RecorderDiskFullError(
                f"the disk is full ({os.strerror(error.errno)}) after {sum(written.values())} samples "
                f"({result.duration_s:.1f} s): recording stopped. {self.path} holds what was written before "
                f"(`esu info {self.path}` reads it, salvaging the last incomplete chunk). Free space and record again"
            )
        return result

    def _config(self, samples: np.ndarray, kind: int) -> dict[str, Any]:
        mode = Mode(int(samples["mode"][0])).name if kind == KIND_STABILIZER and int(samples["mode"][0]) in set(Mode) else None
        cfg: dict[str, Any] = {"fs_hz": float(self.fs_hz), "source": "rig", **self.config,
                               "start_time_ns": int(samples["stamp_ns"][0])}
        if mode is not None:
            cfg.setdefault("mode", mode)
        cfg["recorder"] = {"layout_version": VERSION, "host": self.host, "port": int(self.bound[1]),
                           "flush_interval_s": self.flush_interval_s, "window": self.window,
                           "host_time_at_start_ns": time.time_ns()}
        return cfg

    def _status(self, elapsed: float, n: int, rate: float, trackers: Mapping[int, SequenceTracker],
                result: RecorderResult, depth: int, overflows: int, writer: Any) -> RecorderStatus:
        st = [tr.stats for tr in trackers.values()]
        size = self.path.stat().st_size if writer is not None and self.path.exists() else 0
        return RecorderStatus(elapsed, n, rate, sum(s.dropped for s in st), sum(s.reordered for s in st),
                              sum(s.duplicates for s in st), result.malformed, depth, overflows, size)
