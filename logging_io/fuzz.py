"""Fuzzing :func:`~logging_io.read_log`: mutated logs and the properties every read must keep.

Used by the suite's fuzz test (``tests/test_logging_fuzz.py``) and the standing campaign
(``benchmarks/fuzz_campaign.py``), so both check the same properties on the same mutations.

Mutations (:data:`MUTATIONS`) of a valid log: bit flips (half of them within a few bytes of a
record start: opcodes, length fields, chunk headers), truncation, inserted and deleted byte
ranges, zeroed ranges, a duplicated chunk (with its message indexes), a huge value in a length
or size field, a damaged byte in the ``esu.config`` JSON. Properties (:func:`check_read`):

* the read succeeds or raises an :class:`~esu.errors.EsuError` (nothing else);
* the rows of every ESU channel are an exact subsequence of the original rows (every field
  bit-identical, in order), or the whole original;
* a channel that comes back with fewer rows (or not at all) has a salvage finding of
  severity ``"error"`` saying data was lost (with ``salvage=False``: the read raised);
* the read ends (no hang: the caller's timeout) and its traced allocations stay below a bound.
"""

from __future__ import annotations

import struct
import tracemalloc
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from esu.errors import EsuError

__all__ = ["MUTATIONS", "Original", "make_original", "mutate", "check_read", "compiled_path", "PropertyViolation"]

MUTATIONS = ("bitflip", "header_flip", "truncate", "insert", "delete", "zero", "duplicate_chunk", "huge_length",
             "bad_json")


class PropertyViolation(AssertionError):
    """A read broke one of the fuzz properties (the message says which and how)."""


@dataclass(frozen=True)
class Original:
    """A valid log: its bytes, its frames (as written), its top-level records and config span."""

    data: bytes
    frames: Mapping[str, Mapping[str, np.ndarray]]
    records: tuple[tuple[int, int, int], ...]  # (start, opcode, length) of every top-level record
    config_span: tuple[int, int]  # byte range of the esu.config JSON text

    @property
    def decoded_bytes(self) -> int:
        return sum(np.asarray(v).nbytes for fr in self.frames.values() for v in fr.values())


def _records(data: bytes) -> tuple[tuple[int, int, int], ...]:
    out, pos = [], 8
    while pos + 9 <= len(data) - 8:
        op, n = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, n))
        if op == 0x02:
            break
        pos += 9 + n
    return tuple(out)


def make_original(path: str | Path, duration_s: float = 0.4, seed: int = 0, *, crashed: bool = False) -> Original:
    """Write a 3-channel toolkit log (64 KiB chunks, written in 0.1 s blocks as a recorder).

    ``crashed``: keep only what a killed writer leaves (no summary, footer or magic).
    """
    from logging_io.synthetic import synthetic_frames
    from logging_io.writer import LogWriter

    frames = synthetic_frames(duration_s, np.random.default_rng(seed), truth=True)
    p = Path(path)
    with LogWriter(p, {"fs_hz": 5000.0, "source": "rig", "start_time_ns": 0}, truth={"params": {"f_hz": 22.0}},
                   chunk_size=64 * 1024) as w:
        t_end = max(int(fr["log_time_ns"][-1]) for fr in frames.values())
        for lo in range(0, t_end + 1, 100_000_000):
            for topic, write in (("/esu/stabilizer", w.write_stabilizer), ("/esu/truth", w.write_truth),
                                 ("/robot/state", w.write_robot_state)):
                fr = frames[topic]
                sel = (fr["log_time_ns"] >= lo) & (fr["log_time_ns"] < lo + 100_000_000)
                if sel.any():
                    write({c: v[sel] for c, v in fr.items()})
    data = p.read_bytes()
    recs = _records(data)
    if crashed:
        last = max(s + 9 + n for s, op, n in recs if op in (0x06, 0x07))
        data = data[:last]
        p.write_bytes(data)
        recs = tuple(r for r in recs if r[0] + 9 + r[2] <= last)
    key = b'"fs_hz": 5000.0'
    at = data.index(key)
    return Original(data=data, frames=frames, records=recs, config_span=(at - 20, at + 60))


def mutate(orig: Original, kind: str, rng: np.random.Generator) -> bytes:
    """One mutation of ``orig.data`` (see :data:`MUTATIONS`), drawn from ``rng``."""
    data = bytearray(orig.data)
    n = len(data)
    starts = [s for s, _, _ in orig.records]
    if kind == "bitflip":
        i = int(rng.integers(0, n))
        data[i] ^= 1 << int(rng.integers(0, 8))
    elif kind == "header_flip":  # within the first 48 bytes of a record: opcode, length, chunk header
        i = min(n - 1, starts[int(rng.integers(0, len(starts)))] + int(rng.integers(0, 48)))
        data[i] ^= 1 << int(rng.integers(0, 8))
    elif kind == "truncate":
        del data[int(rng.integers(0, n)):]
    elif kind == "insert":
        i = int(rng.integers(0, n))
        data[i:i] = rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8).tobytes()
    elif kind == "delete":
        i = int(rng.integers(0, n))
        del data[i:i + int(rng.integers(1, 64))]
    elif kind == "zero":
        i = int(rng.integers(0, n))
        j = min(n, i + int(rng.integers(1, 4096)))
        data[i:j] = bytes(j - i)
    elif kind == "duplicate_chunk":
        chunks = [(s, op, m) for s, op, m in orig.records if op == 0x06]
        s, _, m = chunks[int(rng.integers(0, len(chunks)))]
        end = s + 9 + m
        for s2, op2, m2 in orig.records:  # take its message indexes along
            if s2 == end and op2 == 0x07:
                end = s2 + 9 + m2
        piece = bytes(data[s:end])
        at = starts[int(rng.integers(0, len(starts)))]
        data[at:at] = piece
    elif kind == "huge_length":
        s, op, m = orig.records[int(rng.integers(0, len(orig.records)))]
        # the record length, or (chunks) the sizes in its header, or a message index's byte count
        fields = [s + 1] + ([s + 9 + 16, s + 9 + 36 + 4] if op == 0x06 else []) + ([s + 9 + 2] if op == 0x07 else [])
        at = fields[int(rng.integers(0, len(fields)))]
        value = int(rng.choice([2**31, 2**32 - 1, 2**40, 2**63, 2**64 - 1, m * 1000 + 7]))
        width = 4 if (op == 0x07 and at == s + 11) else 8
        data[at:at + width] = (value % 2 ** (8 * width)).to_bytes(width, "little")
    elif kind == "bad_json":
        a, b = orig.config_span
        i = int(rng.integers(a, b))
        data[i] = int(rng.choice([ord("{"), ord("]"), ord(":"), ord(","), ord('"'), 0x00, 0xFF,
                                  data[i] ^ (1 << int(rng.integers(0, 8)))]))
    else:
        raise ValueError(f"unknown mutation {kind!r}; expected one of {MUTATIONS}")
    return bytes(data)


def _check_rows(topic: str, got: Any, ref: Mapping[str, np.ndarray]) -> None:
    lt = got["log_time_ns"].to_numpy()
    ref_lt = np.asarray(ref["log_time_ns"])
    pos = np.searchsorted(ref_lt, lt)
    if lt.shape[0] and (pos.max() >= ref_lt.shape[0] or not np.array_equal(ref_lt[pos], lt)):
        raise PropertyViolation(f"{topic}: rows with log times the original does not have")
    if lt.shape[0] > 1 and not (np.diff(pos) > 0).all():
        raise PropertyViolation(f"{topic}: rows repeated or out of order (not a subsequence of the original)")
    for c, v in ref.items():
        if c in ("t",) or c not in got:
            continue
        a, b = got[c].to_numpy(), np.asarray(v)[pos]
        if a.shape != b.shape or a.tobytes() != b.astype(a.dtype).tobytes():
            raise PropertyViolation(f"{topic}: column {c} differs from the original rows")


def check_read(path: str | Path, orig: Original, salvage: bool, *, max_traced_bytes: int | None = None,
               trace: bool = True) -> str:
    """Read ``path`` and check the fuzz properties; returns ``"ok"`` or ``"error"`` (a clean EsuError).

    Raises
    ------
    PropertyViolation
        A property does not hold (rows not a subsequence, an unreported loss, memory beyond
        ``max_traced_bytes``, default 64 MiB plus 16x the decoded original; ``trace=False``
        skips this check and its cost, for callers that watch the process's RSS instead).
    Exception
        Anything else the reader raised that is not an :class:`EsuError` (unhandled).
    """
    from logging_io.reader import read_log

    limit = max_traced_bytes if max_traced_bytes is not None else 64 * 2**20 + 16 * orig.decoded_bytes
    started = trace and not tracemalloc.is_tracing()
    if started:
        tracemalloc.start()
    if trace:
        tracemalloc.reset_peak()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                log = read_log(path, salvage=salvage)
            except EsuError:
                return "error"
    finally:
        peak = tracemalloc.get_traced_memory()[1] if trace else 0
        if started:
            tracemalloc.stop()
    if peak > limit:
        raise PropertyViolation(f"the read allocated {peak} bytes (bound {limit})")
    errors = [f for f in log.checks.of_kind("salvage") if f.severity == "error"]
    for topic, ref in orig.frames.items():
        got = log.topics.get(topic)
        n = 0 if got is None else len(got)
        if got is not None:
            _check_rows(topic, got, ref)
        if n < len(ref["log_time_ns"]) and not errors:
            raise PropertyViolation(f"{topic}: {len(ref['log_time_ns']) - n} of {len(ref['log_time_ns'])} rows "
                                    "lost with no salvage error" + ("" if salvage else " (salvage=False returned)"))
    if not salvage and log.checks.of_kind("salvage") and any(f.severity != "info" for f in log.checks.of_kind("salvage")):
        raise PropertyViolation("salvage=False returned a log with salvage findings instead of raising")
    return "ok"


class compiled_path:
    """Context manager: read with the compiled (numba) decode and checks whatever the size
    (their row threshold lowered to 0), as reads of >= 20 M messages do."""

    def __enter__(self) -> "compiled_path":
        import logging_io.checks
        import logging_io.reader

        self._saved = (logging_io.reader.COMPILED_MIN_ROWS, logging_io.checks.COMPILED_MIN_ROWS)
        logging_io.reader.COMPILED_MIN_ROWS = logging_io.checks.COMPILED_MIN_ROWS = 0
        return self

    def __exit__(self, *exc: object) -> None:
        import logging_io.checks
        import logging_io.reader

        logging_io.reader.COMPILED_MIN_ROWS, logging_io.checks.COMPILED_MIN_ROWS = self._saved
