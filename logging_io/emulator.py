"""``Emulator``: stream a run as the real-time target would, over UDP to a recorder on this machine.

The stabilizer samples (and robot states, if the run has them) of a shipped or simulated log go
out in layout-1 datagrams (:mod:`logging_io.packet`) at their own time stamps' rate (``speed``
times real time). For tests and demos, faults can be injected by datagram sequence number: lost,
sent twice, or sent after the next one. Only loopback destinations (127.0.0.0/8, ::1) are
accepted: the emulator is for trying the recorder without a rig, not for sending into a network.
"""

from __future__ import annotations

import heapq
import ipaddress
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator, Mapping

import numpy as np

from esu.errors import EsuValueError
from logging_io.errors import LogError
from logging_io.packet import KIND_ROBOT, KIND_STABILIZER, MAX_SAMPLES, encode, frame_to_samples

__all__ = ["EmulatorError", "Faults", "EmulatorResult", "Emulator", "loopback_address"]


class EmulatorError(LogError, EsuValueError):
    """An emulator setting that cannot be used (a non-loopback address, no samples, ...)."""


def loopback_address(host: str) -> str:
    """``host`` resolved, if it is a loopback address; else :class:`EmulatorError`."""
    try:
        addr = socket.gethostbyname(host)
    except OSError as exc:
        raise EmulatorError(f"cannot resolve emulator destination {host!r} ({exc}); expected 127.0.0.1") from None
    if not ipaddress.ip_address(addr).is_loopback:
        raise EmulatorError(
            f"emulator destination {host!r} ({addr}) is not a loopback address; expected 127.0.0.1 (the emulator "
            "only streams to a recorder on this machine)"
        )
    return addr


@dataclass(frozen=True)
class Faults:
    """Datagram sequence numbers (per kind, stabilizer stream unless noted) to misbehave on.

    ``drop``: never sent; ``duplicate``: sent twice; ``swap``: sent after the following datagram.
    """

    drop: frozenset[int] = frozenset()
    duplicate: frozenset[int] = frozenset()
    swap: frozenset[int] = frozenset()
    malformed_every: int = 0  # after every n-th datagram also send a datagram that is not a packet

    @classmethod
    def random(cls, n_datagrams: int, rng: np.random.Generator, *, drop: float = 0.0, duplicate: float = 0.0,
               swap: float = 0.0) -> "Faults":
        """Disjoint random sets with the given fractions of ``n_datagrams`` (none at the ends)."""
        k = np.arange(1, n_datagrams - 2)
        pick = rng.permutation(k)
        nd, nu, ns = (int(round(f * k.size)) for f in (drop, duplicate, swap))
        d, u, s = pick[:nd], pick[nd:nd + nu], pick[nd + nu:nd + nu + ns]
        # a swapped datagram and its successor must not be dropped or swapped again
        bad = set(d.tolist()) | set(u.tolist())
        s = [x for x in sorted(s.tolist()) if x + 1 not in bad]
        s = [x for i, x in enumerate(s) if i == 0 or x > s[i - 1] + 1]
        return cls(frozenset(d.tolist()), frozenset(u.tolist()), frozenset(s))


@dataclass
class EmulatorResult:
    """What was sent: datagrams and samples per kind, the last sent stabilizer sample index, faults."""

    datagrams: dict[str, int] = field(default_factory=dict)
    samples: dict[str, int] = field(default_factory=dict)
    last_sample: int = -1  # index of the last stabilizer sample sent (for prefix checks)
    malformed: int = 0
    wall_s: float = 0.0
    t0_monotonic: float = 0.0  # time.monotonic() when the first datagram was due


class Emulator:
    """Stream stabilizer frames (and robot frames) as layout-1 datagrams.

    Parameters
    ----------
    stabilizer : mapping of column -> array
        ``log_time_ns``, ``counter``, ``x_l`` ... ``mode`` (a ``read_log`` DataFrame or a dict).
    robot : mapping, optional
        ``log_time_ns``, ``controller_time``, ``q_0..5``, ``tcp_pose_0..5``.
    host, port : str, int
        Destination (loopback only).
    samples_per_datagram : int
        Stabilizer samples per datagram (robot states: one per datagram).
    speed : float
        Multiple of real time (1 = the stamps' own rate); ``0`` sends as fast as possible.
    faults : Faults, optional
        Injected faults on the stabilizer stream.
    """

    def __init__(self, stabilizer: Mapping[str, Any], robot: Mapping[str, Any] | None = None, *,
                 host: str = "127.0.0.1", port: int = 50_000, samples_per_datagram: int = 10, speed: float = 1.0,
                 faults: Faults | None = None, version: int | None = None) -> None:
        self.address = (loopback_address(host), int(port))
        if not 1 <= samples_per_datagram <= MAX_SAMPLES[KIND_STABILIZER]:
            raise EmulatorError(f"samples_per_datagram must be 1..{MAX_SAMPLES[KIND_STABILIZER]}; found {samples_per_datagram}")
        if not speed >= 0:
            raise EmulatorError(f"speed must be >= 0 (0 = as fast as possible); found {speed}")
        self.stab = frame_to_samples(KIND_STABILIZER, {c: np.asarray(stabilizer[c]) for c in stabilizer})
        if self.stab.shape[0] == 0:
            raise EmulatorError("the run has no stabilizer samples to stream; expected at least one")
        self.robot = None if robot is None or len(robot["log_time_ns"]) == 0 else \
            frame_to_samples(KIND_ROBOT, {c: np.asarray(robot[c]) for c in robot})
        self.n = samples_per_datagram
        self.speed = speed
        self.faults = faults or Faults()
        self.version = version
        self._stop = threading.Event()
        #: what has been sent so far (updated while :meth:`run` sends)
        self.result = EmulatorResult()

    @property
    def n_datagrams(self) -> int:
        """Stabilizer datagrams one pass sends (before faults)."""
        return -(-self.stab.shape[0] // self.n)

    def stop(self) -> None:
        """Stop sending (from another thread)."""
        self._stop.set()

    def _schedule(self) -> Iterator[tuple[int, int, int, bytes, int]]:
        """(due stamp [ns], kind, sequence, datagram, last stabilizer index) in send order, made as sent."""
        kw = {} if self.version is None else {"version": self.version}

        def stabilizer() -> Iterator[tuple[int, int, int, bytes, int]]:
            for seq, lo in enumerate(range(0, self.stab.shape[0], self.n)):
                part = self.stab[lo:lo + self.n]
                yield (int(part["stamp_ns"][-1]), KIND_STABILIZER, seq, encode(KIND_STABILIZER, seq, part, **kw),
                       lo + part.shape[0] - 1)

        def robot() -> Iterator[tuple[int, int, int, bytes, int]]:
            for seq in range(0 if self.robot is None else self.robot.shape[0]):
                yield (int(self.robot["stamp_ns"][seq]), KIND_ROBOT, seq,
                       encode(KIND_ROBOT, seq, self.robot[seq:seq + 1], **kw), -1)

        return heapq.merge(stabilizer(), robot(), key=lambda x: x[0])

    def run(self, on_progress: Callable[[EmulatorResult], None] | None = None) -> EmulatorResult:
        """Send everything (or until :meth:`stop`); returns what was sent."""
        f = self.faults
        res = self.result = EmulatorResult({"stabilizer": 0, "robot": 0}, {"stabilizer": 0, "robot": 0})
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)
        first = [int(self.stab["stamp_ns"][min(self.n, self.stab.shape[0]) - 1])]
        if self.robot is not None:
            first.append(int(self.robot["stamp_ns"][0]))
        t0_stamp = min(first)
        t0 = res.t0_monotonic = time.monotonic()
        held: tuple[bytes, int] | None = None
        sent_dg = 0
        try:
            for due, kind, seq, data, last in self._schedule():
                if self._stop.is_set():
                    break
                if self.speed > 0:
                    wait = (due - t0_stamp) * 1e-9 / self.speed - (time.monotonic() - t0)
                    if wait > 0:
                        time.sleep(wait)
                name = "stabilizer" if kind == KIND_STABILIZER else "robot"
                if kind == KIND_STABILIZER:
                    if seq in f.drop:
                        continue
                    if seq in f.swap:
                        held = (data, last)
                        continue
                sock.sendto(data, self.address)
                res.datagrams[name] += 1
                if kind == KIND_STABILIZER:
                    res.last_sample = max(res.last_sample, last)
                    if seq in f.duplicate:
                        sock.sendto(data, self.address)
                        res.datagrams[name] += 1
                    if held is not None:
                        sock.sendto(held[0], self.address)
                        res.datagrams[name] += 1
                        res.last_sample = max(res.last_sample, held[1])
                        held = None
                sent_dg += 1
                if f.malformed_every and sent_dg % f.malformed_every == 0:
                    sock.sendto(b"not an ESU packet", self.address)
                    res.malformed += 1
                if on_progress is not None and sent_dg % 100 == 0:
                    on_progress(res)
        finally:
            sock.close()
            res.wall_s = time.monotonic() - t0
            res.samples["stabilizer"] = res.last_sample + 1
            res.samples["robot"] = res.datagrams["robot"]
        return res


def send_raw(datagrams: Iterable[bytes], host: str = "127.0.0.1", port: int = 50_000) -> int:
    """Send the given datagrams as they are (tests of malformed input); returns how many."""
    address = (loopback_address(host), int(port))
    n = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for d in datagrams:
            sock.sendto(d, address)
            n += 1
    return n
