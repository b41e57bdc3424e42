"""Reproducible random streams: each run's draws come from the run's own identity.

A replay's random numbers (sensor-noise draws, plant draws) are derived from

* the **content hash** of the run (:func:`content_hash` of its sensor readings, actuator input and
  mode, computed when the disturbance is extracted), and
* a **user seed** (``--seed``),

through :class:`numpy.random.SeedSequence`, never from the order in which runs are processed. The
same run gives the same numbers in ``esu replay``, ``esu validate`` and ``esu demo``, alone or together
with any other files, in any order.

Stream ``k`` of kind ``kind`` (``"noise"`` or ``"plant"``) of a run is

    SeedSequence(entropy=[user_seed, h_0, ..., h_7], spawn_key=(KIND[kind], k))

with ``h_i`` the eight 32-bit words of the run's SHA-256.
"""

from __future__ import annotations

import hashlib
from typing import Iterable

import numpy as np

from replay.errors import ReplayInputError

__all__ = ["STREAMS", "content_hash", "file_hash", "seed_sequence", "stream_rng"]

#: kinds of random stream and their spawn-key prefix (fixed: changing them changes every draw)
STREAMS: dict[str, int] = {"noise": 0, "plant": 1, "reconstruction": 2}


def content_hash(*arrays: np.ndarray | None, tag: str = "") -> str:
    """SHA-256 (hex) of the arrays' dtype, shape and bytes, in order (``None`` counts as absent).

    Parameters
    ----------
    *arrays : ndarray or None
        The data that identify a run (e.g. its sensor readings ``(N, 2)`` and actuator input).
    tag : str
        Extra text hashed first (e.g. ``"blocked"``).
    """
    h = hashlib.sha256(tag.encode("utf-8"))
    for a in arrays:
        if a is None:
            h.update(b"\x00none")
            continue
        arr = np.ascontiguousarray(np.asarray(a))
        h.update(f"{arr.dtype.str}{arr.shape}".encode("ascii"))
        h.update(arr.tobytes())
    return h.hexdigest()


def file_hash(path: str, chunk: int = 1 << 20) -> str:
    """SHA-256 (hex) of a file's bytes (what the replay JSON records for each input file)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def _words(identity: str) -> list[int]:
    try:
        raw = bytes.fromhex(identity)
    except ValueError:
        raw = b""
    if len(raw) != 32:
        raise ReplayInputError(f"a run identity is a SHA-256 hex digest (64 hex digits); found {identity!r}")
    return [int.from_bytes(raw[i : i + 4], "little") for i in range(0, 32, 4)]


def seed_sequence(identity: str, seed: int, kind: str, index: int) -> np.random.SeedSequence:
    """The :class:`numpy.random.SeedSequence` of draw ``index`` of stream ``kind`` of the run ``identity``.

    Parameters
    ----------
    identity : str
        The run's content hash (:func:`content_hash`).
    seed : int
        User seed (>= 0).
    kind : {"noise", "plant", "reconstruction"}
    index : int
        Draw number (>= 0).
    """
    if kind not in STREAMS:
        raise ReplayInputError(f"random stream kind must be one of {sorted(STREAMS)}; found {kind!r}")
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise ReplayInputError(f"the seed must be an integer >= 0; found {seed!r}")
    if not (isinstance(index, (int, np.integer)) and index >= 0):
        raise ReplayInputError(f"the draw index must be an integer >= 0; found {index!r}")
    return np.random.SeedSequence(entropy=[int(seed), *_words(identity)], spawn_key=(STREAMS[kind], int(index)))


def stream_rng(identity: str, seed: int, kind: str, index: int) -> np.random.Generator:
    """``numpy.random.default_rng`` of :func:`seed_sequence` (PCG64)."""
    return np.random.default_rng(seed_sequence(identity, seed, kind, index))


def stream_rngs(identity: str, seed: int, kind: str, indices: Iterable[int]) -> list[np.random.Generator]:
    """:func:`stream_rng` for each index."""
    return [stream_rng(identity, seed, kind, int(i)) for i in indices]
