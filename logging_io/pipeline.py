"""Chunk pipeline of the reader: chunks read and decompressed ahead in threads, decoded in order.

``read_log(workers=N)`` with N >= 2 hands the reading and decompression of the chunks it will
decode to ``N - 1`` threads (python-zstandard and lz4 release the GIL while they decompress,
the file reads too), while the calling thread decodes the chunks one after another in file
order, exactly as with ``workers=1``: the same code decodes the same bytes in the same order,
so the frames, checks and errors are identical. At most ``2 * (N - 1) + 2`` chunks are
decompressed ahead (each its own buffer), so memory grows by a few chunks, not by the file.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Iterable

import numpy as np

from logging_io.chunks import ChunkRef, decompress
from logging_io.scan import read_chunk_data

__all__ = ["default_workers", "in_flight", "ChunkPrefetcher"]

#: Fewest chunks for which ``read_log`` starts threads (below, the pool costs more than it gains).
MIN_CHUNKS_FOR_THREADS = 4


def in_flight(workers: int) -> int:
    """Most chunk buffers of their own alive at once with ``read_log(workers=...)``: those
    decompressed ahead and the one being decoded (``workers=1`` reuses one buffer: 0)."""
    return 0 if workers < 2 else 2 * (workers - 1) + 3


def default_workers() -> int:
    """Threads ``read_log`` uses by default: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class ChunkPrefetcher:
    """Decompress ``refs`` (in this order) in ``threads`` threads, ahead of the caller.

    Parameters
    ----------
    path : str
        The file (each thread opens its own handle).
    refs : iterable of ChunkRef
        The chunks the caller expects to decode, in decode order.
    max_chunk_bytes, file_size : int
        As :func:`~logging_io.chunks.decompress` and :func:`~logging_io.scan.read_chunk_data` take them.
    threads : int
        Worker threads (>= 1).
    """

    def __init__(self, path: str, refs: Iterable[ChunkRef], max_chunk_bytes: int, file_size: int,
                 threads: int) -> None:
        self._path, self._max, self._size = path, max_chunk_bytes, file_size
        self._pending = deque(refs)
        self._depth = in_flight(threads + 1) - 1
        self._pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="esu-chunk")
        self._local = threading.local()
        self._files: list = []
        self._lock = threading.Lock()
        self._futures: dict[int, Future] = {}
        self._fill()

    def _task(self, ref: ChunkRef) -> np.ndarray:
        f = getattr(self._local, "f", None)
        if f is None:
            f = self._local.f = open(self._path, "rb")
            with self._lock:
                self._files.append(f)
        # a buffer of its own per chunk (empty: decompress allocates the declared size once checked)
        return decompress(ref, read_chunk_data(f, ref, None, self._size), self._max, bytearray())

    def _fill(self) -> None:
        while self._pending and len(self._futures) < self._depth:
            ref = self._pending.popleft()
            self._futures[id(ref)] = self._pool.submit(self._task, ref)

    def get(self, ref: ChunkRef) -> np.ndarray | None:
        """The decompressed records of ``ref`` (re-raising what decompressing raised), or
        ``None`` when ``ref`` was not handed over (the caller decompresses it itself)."""
        fut = self._futures.pop(id(ref), None)
        if fut is None:
            return None
        try:
            return fut.result()
        finally:
            self._fill()

    def discard(self, ref: ChunkRef) -> None:
        """Forget a chunk the caller decided not to decode after all."""
        fut = self._futures.pop(id(ref), None)
        if fut is not None:
            fut.cancel()
            self._fill()

    def close(self) -> None:
        """Stop the threads and close their files."""
        self._pending.clear()
        for fut in self._futures.values():
            fut.cancel()
        self._pool.shutdown(wait=True)
        for f in self._files:
            f.close()
