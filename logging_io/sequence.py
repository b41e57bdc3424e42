"""Datagram sequence bookkeeping of the recorder: drops, reorders and duplicates from the counter.

Each packet kind has a 32-bit datagram counter (+1 per datagram). :class:`SequenceTracker` unwraps
it, hands datagrams on in sequence order, holds datagrams that arrive after a gap for up to
``window`` sequence numbers (so a datagram that arrives late but within the window is put back
in its place: a *reorder*), counts a number seen twice as a *duplicate* (dropped) and a number
never seen once the window has passed it as a *drop*; one that arrives after that is *late*
(counted, not written, since the file is written in order).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

__all__ = ["SequenceStats", "SequenceTracker"]


@dataclass
class SequenceStats:
    """Counts of one datagram stream."""

    received: int = 0  # datagrams taken (duplicates and late ones included)
    accepted: int = 0
    dropped: int = 0  # sequence numbers never written (late ones included)
    reordered: int = 0
    duplicates: int = 0
    late: int = 0

    def to_dict(self) -> dict[str, int]:
        """JSON-ready dict."""
        return asdict(self)


class SequenceTracker:
    """Order one kind's datagrams by their sequence counter.

    Parameters
    ----------
    window : int
        Sequence numbers a gap is held open for a late datagram (64 = 128 ms at 500 datagrams/s).
    """

    def __init__(self, window: int = 64) -> None:
        self.window = window
        self.stats = SequenceStats()
        self._next: int | None = None  # next sequence number to hand on (unwrapped)
        self._high: int | None = None  # highest sequence number seen (unwrapped)
        self._held: dict[int, Any] = {}
        self._recent: set[int] = set()  # numbers handed on lately, to tell duplicates from late ones

    def _unwrap(self, seq32: int) -> int:
        if self._high is None:
            return seq32
        d = (seq32 - self._high) % 2**32
        return self._high + (d - 2**32 if d >= 2**31 else d)

    def push(self, seq32: int, item: Any) -> list[Any]:
        """Take one datagram; returns the items that can be written now, in sequence order."""
        s = self.stats
        s.received += 1
        seq = self._unwrap(seq32)
        if self._next is None:
            self._next = self._high = seq
        if seq < self._next:
            # already handed on (duplicate) or given up on (late); a number below the first is late too
            if seq in self._recent:
                s.duplicates += 1
            else:
                s.late += 1  # already counted in dropped: it was given up on
            return []
        if seq in self._held:
            s.duplicates += 1
            return []
        if seq < self._high:
            s.reordered += 1
        self._high = max(self._high, seq)
        self._held[seq] = item
        return self._release(final=False)

    def _release(self, final: bool) -> list[Any]:
        out = []
        s = self.stats
        while self._held and (self._next in self._held or final or self._high - self._next >= self.window):
            if self._next in self._held:
                out.append(self._held.pop(self._next))
                s.accepted += 1
                self._recent.add(self._next)
                if len(self._recent) > 4 * self.window:
                    self._recent.discard(self._next - 4 * self.window)
            else:
                s.dropped += 1
            self._next += 1
        return out

    def flush(self) -> list[Any]:
        """At the end of a recording: hand on everything held; gaps before it count as drops."""
        return self._release(final=True)
