"""Put the fields of one channel that come from several topics on one time base.

``exact`` requires the topics to carry identical time stamps (one acquisition published on
several topics); ``nearest`` takes, for every sample of the reference topic, the other topic's
sample closest in time; ``linear`` interpolates the other topics linearly at the reference
times (integer fields such as ``counter`` and ``mode`` always take the nearest sample). Reference
samples outside the time span of another topic are cut, and the cut is recorded.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from logging_io.importers.errors import MappingError, TimeOrderError

__all__ = ["ALIGN_METHODS", "align_topics"]

ALIGN_METHODS = ("exact", "nearest", "linear")


def _nearest(src_ns: np.ndarray, at_ns: np.ndarray) -> np.ndarray:
    """Index into ``src_ns`` (sorted) of the sample nearest to each of ``at_ns`` (ties: earlier)."""
    hi = np.clip(np.searchsorted(src_ns, at_ns), 1, src_ns.size - 1)
    lo = hi - 1
    return np.where(at_ns - src_ns[lo] <= src_ns[hi] - at_ns, lo, hi)


def align_topics(
    channel: str,
    reference: str,
    topics: Mapping[str, tuple[np.ndarray, Mapping[str, np.ndarray]]],
    method: str,
    integer_columns: frozenset[str] = frozenset(),
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, Any]]:
    """Align ``topics`` (topic -> (time [ns] int64 (n,), column -> values (n,))) on ``reference``'s times.

    Returns
    -------
    ns : ndarray of int64, shape (m,)
        The common time stamps (the reference's, possibly cut at both ends).
    columns : dict
        Column -> values, shape (m,).
    record : dict
        What was done (method, reference, samples cut, largest time offset or gap) for the metadata.

    Raises
    ------
    TimeOrderError
        ``exact`` on topics whose time stamps differ, time not increasing, or topics that do not overlap.
    """
    if method not in ALIGN_METHODS:
        raise MappingError(f"align method must be one of {list(ALIGN_METHODS)}; found {method!r}")
    ref_ns, ref_cols = topics[reference]
    record: dict[str, Any] = {"channel": channel, "method": method, "reference": reference,
                              "topics": sorted(topics), "cut_samples": 0, "max_offset_s": 0.0}
    others = {t: v for t, v in topics.items() if t != reference}
    if not others:
        return ref_ns, dict(ref_cols), record
    for topic, (ns, _cols) in topics.items():
        if ns.size < 2 or np.any(np.diff(ns) <= 0):
            raise TimeOrderError(
                f"topic {topic!r} ({channel}): its time stamps must be strictly increasing to align it; found "
                f"{int(np.sum(np.diff(ns) <= 0)) if ns.size > 1 else 'fewer than 2'} non-increasing step(s)"
            )
    if method == "exact":
        for topic, (ns, _cols) in others.items():
            if ns.shape != ref_ns.shape or np.any(ns != ref_ns):
                k = int(np.argmax(ns[: ref_ns.size] != ref_ns[: ns.size])) if min(ns.size, ref_ns.size) else 0
                raise TimeOrderError(
                    f"the {channel} fields come from topics with different time stamps: {reference!r} has "
                    f"{ref_ns.size} messages, {topic!r} {ns.size} (first difference at message {k}); expected "
                    f"identical stamps for --align exact. Use --align nearest or --align linear to resample "
                    f"onto {reference!r}"
                )
        out = dict(ref_cols)
        for _ns, cols in others.values():
            out.update(cols)
        return ref_ns, out, record
    lo = max(int(ns[0]) for ns, _ in others.values())
    hi = min(int(ns[-1]) for ns, _ in others.values())
    keep = (ref_ns >= lo) & (ref_ns <= hi)
    if keep.sum() < 2:
        raise TimeOrderError(
            f"the {channel} topics {sorted(topics)} overlap in fewer than 2 samples of {reference!r}; "
            "expected topics recorded at the same time"
        )
    at = ref_ns[keep]
    out = {c: v[keep] for c, v in ref_cols.items()}
    offset = 0
    for _topic, (ns, cols) in others.items():
        idx = _nearest(ns, at)
        offset = max(offset, int(np.max(np.abs(ns[idx] - at))))
        rel = (ns - ns[0]).astype(np.float64)
        for c, v in cols.items():
            if method == "nearest" or c in integer_columns:
                out[c] = v[idx]
            else:  # x(t) = x_k + (x_{k+1} - x_k) (t - t_k) / (t_{k+1} - t_k)
                out[c] = np.interp((at - ns[0]).astype(np.float64), rel, v)
    record["cut_samples"] = int(ref_ns.size - at.size)
    record["max_offset_s"] = offset * 1e-9
    if integer_columns & {c for _, cols in others.values() for c in cols} and method == "linear":
        record["nearest_for"] = sorted(integer_columns & {c for _, cols in others.values() for c in cols})
    return at, out, record
