"""A plain-dict summary of a :class:`~logging_io.Log` (what ``esu info`` shows)."""

from __future__ import annotations

from typing import Any

import numpy as np

from logging_io.log import Log
from logging_io.modes import Mode
from logging_io.schema import TOPIC_STABILIZER

__all__ = ["mode_segments", "summarize"]

SUMMARY_SCHEMA_VERSION = "1.0"


def mode_segments(t: np.ndarray, mode: np.ndarray) -> list[dict[str, Any]]:
    """Runs of constant ``mode``: ``[{"mode", "start_s", "end_s", "samples"}]`` in time order.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    mode : ndarray of uint8, shape (n,)
        The ``mode`` column.
    """
    if mode.shape[0] == 0:
        return []
    edges = np.flatnonzero(np.diff(mode.astype(np.int16)) != 0) + 1
    starts = np.r_[0, edges]
    ends = np.r_[edges, mode.shape[0]]
    out = []
    for a, b in zip(starts.tolist(), ends.tolist()):
        m = int(mode[a])
        name = Mode(m).name if m in Mode._value2member_map_ else f"unknown({m})"
        out.append({"mode": name, "start_s": float(t[a]), "end_s": float(t[b - 1]), "samples": b - a})
    return out


def summarize(log: Log, *, file_size: int | None = None) -> dict[str, Any]:
    """Channels, duration, rates, modes, metadata (incl. truth) and checks of a log, as a dict."""
    stats = {c.topic: c for c in log.checks.channels}
    channels = []
    for topic, info in log.channels.items():
        s = stats.get(topic)
        channels.append({
            "topic": topic,
            "schema": info.schema_name,
            "encoding": info.message_encoding,
            "messages": info.message_count,
            "decoded": info.decoded,
            "rate_hz": s.rate_hz if s else None,
            "duration_s": s.duration_s if s else None,
            "dt_std_s": s.dt_std_s if s else None,
            "columns": [c for c in log.topics[topic].columns if c not in ("t",)],
        })
    modes = []
    if TOPIC_STABILIZER in log.topics and "mode" in log.topics[TOPIC_STABILIZER]:
        df = log.topics[TOPIC_STABILIZER]
        modes = mode_segments(df["t"].to_numpy(), df["mode"].to_numpy())
    truth = None
    if log.truth is not None:
        truth = {k: log.truth[k] for k in ("params", "plant") if k in log.truth}
        truth["has_plant_model"] = "plant_model" in log.truth
    return {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "path": log.path,
        "file_size_bytes": file_size,
        "start_time_ns": log.start_time_ns,
        "duration_s": log.duration_s,
        "channels": channels,
        "modes": modes,
        "config": dict(log.config),
        "truth": truth,
        "metadata_records": sorted(log.metadata),
        "checks": log.checks.to_dict(),
    }
