"""``Log``: what :func:`~logging_io.read_log` returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import pandas as pd

from esu.core.rigconfig import RigConfig
from logging_io.checks import CheckReport
from logging_io.errors import LogChannelError
from logging_io.schema import TOPIC_ROBOT, TOPIC_STABILIZER, TOPIC_TRUTH

__all__ = ["ChannelInfo", "Log"]


@dataclass(frozen=True)
class ChannelInfo:
    """One channel of the file: topic, schema name and encodings, messages read."""

    topic: str
    schema_name: str
    schema_encoding: str
    message_encoding: str
    message_count: int
    decoded: bool  # True: fields as columns (ESU schema or JSON); False: raw ``data`` bytes


@dataclass(frozen=True, eq=False)  # holds DataFrames: compared by identity, not by value
class Log:
    """A read log: one DataFrame per topic, the metadata and the checks.

    Attributes
    ----------
    path : str
        The file read.
    topics : dict of str -> pandas.DataFrame
        One frame per topic; columns ``t`` [s since the run's start], ``log_time_ns`` (int64),
        then ``stamp_ns`` and the fields (ESU schemas), or ``publish_time_ns``, ``sequence``,
        ``data`` (foreign channels; JSON channels get their fields as columns too).
    config : dict
        The ``esu.config`` record ({} when the file has none).
    truth : dict or None
        The ``esu.truth`` record of simulated runs.
    metadata : dict of str -> dict
        Every metadata record as stored (name -> string map).
    checks : CheckReport
        Findings of the checks and of salvage.
    channels : dict of str -> ChannelInfo
    start_time_ns : int
        The time origin of ``t`` (config ``start_time_ns``, else the first message).
    rig : esu.core.RigConfig or None
        The run configuration, typed and validated once (``None`` when the file has no ``esu.config``).
    damaged_metadata : tuple of str
        Names of ``esu.*`` metadata records whose bytes were damaged (not JSON; salvage: left
        out of ``config``/``truth``/``rig``, reported in ``checks``); their raw text stays in ``metadata``.
    """

    path: str
    topics: Mapping[str, pd.DataFrame]
    config: Mapping[str, Any]
    truth: Mapping[str, Any] | None
    metadata: Mapping[str, Mapping[str, str]]
    checks: CheckReport
    channels: Mapping[str, ChannelInfo] = field(default_factory=dict)
    start_time_ns: int = 0
    rig: RigConfig | None = None
    damaged_metadata: tuple[str, ...] = ()

    def topic(self, name: str) -> pd.DataFrame:
        """The DataFrame of topic ``name``; :class:`LogChannelError` naming the available ones if absent."""
        try:
            return self.topics[name]
        except KeyError:
            raise LogChannelError(
                f"{self.path}: expected a channel {name!r}; the log has {sorted(self.topics) or 'no channels'}. "
                "Record or simulate that channel, or read another topic."
            ) from None

    @property
    def stabilizer(self) -> pd.DataFrame:
        """The 5 kHz stabilizer samples (``/esu/stabilizer``)."""
        return self.topic(TOPIC_STABILIZER)

    @property
    def robot(self) -> pd.DataFrame:
        """The robot states (``/robot/state``)."""
        return self.topic(TOPIC_ROBOT)

    @property
    def truth_samples(self) -> pd.DataFrame:
        """The simulator's truth samples (``/esu/truth``)."""
        return self.topic(TOPIC_TRUTH)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last message read [s] (0 for an empty log)."""
        ts = [df["t"].to_numpy() for df in self.topics.values() if len(df)]
        if not ts:
            return 0.0
        return float(max(t.max() for t in ts) - min(t.min() for t in ts))
