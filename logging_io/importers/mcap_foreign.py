"""MCAP files written by other tools (ROS 2 bags from ``ros2 bag record -s mcap``, JSON channels) -> ESU log.

Signals are named ``TOPIC.FIELD_PATH`` (``/sensors/left.data[0]``, ``/joint_states.position[2]``,
``/joint_states.position[elbow_joint]``, see :mod:`~logging_io.importers.field_path`); each topic is
one time base, whose stamps are the messages' ``log_time`` (default), ``publish_time`` or
``header.stamp`` (``timestamp=``). Messages are read with ``mcap``'s reader (only the mapped
topics) and decoded by :mod:`~logging_io.importers.ros_decode` (rosbags for CDR, json).

:func:`import_mcap` maps, aligns the topics of each channel on one time base
(:func:`~logging_io.importers.align.align_topics`) and assembles the log like any other format.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from logging_io.importers.align import ALIGN_METHODS, align_topics
from logging_io.importers.errors import MappingError, MissingChannelError, SourceFileError, UnknownFormatError
from logging_io.importers.field_path import PathMiss, compile_getter, get_number, leaf_paths, parse_path
from logging_io.importers.fields import CHANNELS, REQUIRED, TIME_FIELD, channel_of
from logging_io.importers.source import SourceSignal, SourceTable

__all__ = ["FORMAT", "MAGIC", "TIMESTAMPS", "McapSource", "read_mcap", "import_mcap", "split_column"]

FORMAT = "mcap"
MAGIC = b"\x89MCAP0\r\n"
#: Where a topic's time stamps come from.
TIMESTAMPS = ("log_time", "publish_time", "header")
_INTEGER_FIELDS = frozenset({"counter", "mode"})


@dataclass
class _Topic:
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    messages: int | None
    decode: Callable[[bytes], Any] | None = None
    problem: str | None = None
    first: Any = None
    fields: list[tuple[str, str]] = field(default_factory=list)


def split_column(column: str, topics: Sequence[str]) -> tuple[str, str]:
    """``"/a/b.data[0]"`` -> ``("/a/b", "data[0]")`` with the longest topic of ``topics`` that prefixes it.

    Raises
    ------
    MissingChannelError
        No topic of the file starts the column.
    """
    hits = [t for t in topics if column.startswith(t) and len(column) > len(t) and column[len(t)] in ".["]
    if not hits:
        raise MissingChannelError(
            f"mapped column {column!r} names no topic of the file; expected TOPIC.FIELD_PATH with TOPIC one of "
            f"{sorted(topics)}. Fix the topic (`esu convert --list FILE` shows topics and fields)"
        )
    topic = max(hits, key=len)
    return topic, column[len(topic):].lstrip(".")


class McapSource:
    """The topics of a foreign MCAP file and how to decode them (the file is reopened per read)."""

    def __init__(self, path: str | Path) -> None:
        from mcap.exceptions import McapError
        from mcap.reader import make_reader

        self.path = Path(path)
        if not self.path.is_file():
            raise SourceFileError(f"source file {str(path)!r} does not exist or is not a file; check the path")
        self.topics: dict[str, _Topic] = {}
        self.salvage: list[str] = []
        found: dict[str, tuple[Any, Any, int | None]] = {}
        try:
            with self.path.open("rb") as fh:
                summary = make_reader(fh).get_summary()
                if summary is not None:
                    counts = summary.statistics.channel_message_counts if summary.statistics else {}
                    for cid, ch in summary.channels.items():
                        found[ch.topic] = (ch, summary.schemas.get(ch.schema_id), counts.get(cid))
                else:  # no summary (a crashed writer): walk the file for its channels
                    for schema, ch, _msg in make_reader(fh).iter_messages():
                        found.setdefault(ch.topic, (ch, schema, None))
        except (OSError, ValueError, KeyError, EOFError, struct.error, McapError) as exc:
            raise UnknownFormatError(
                f"{self.path.name!r} is not a readable MCAP file ({type(exc).__name__}: {exc}); expected an "
                "intact MCAP file (salvage a damaged one with `esu info` first)"
            ) from None
        for ch, schema, count in found.values():
            self._add(ch, schema, count)

    def _add(self, ch: Any, schema: Any, count: int | None) -> None:
        from logging_io.importers.ros_decode import make_decoder

        t = _Topic(ch.topic, ch.message_encoding, schema.name if schema else "", schema.encoding if schema else "",
                   bytes(schema.data) if schema else b"", count)
        try:
            t.decode = make_decoder(t.topic, t.message_encoding, t.schema_name, t.schema_encoding, t.schema_data)
        except UnknownFormatError as exc:
            t.problem = str(exc)
        self.topics[ch.topic] = t

    def _iter(self, topics: Sequence[str]):
        from mcap.reader import make_reader

        with self.path.open("rb") as fh:
            for _schema, ch, msg in make_reader(fh).iter_messages(topics=list(topics), log_time_order=False):
                yield ch.topic, msg

    def sample(self) -> None:
        """Decode the first message of every decodable topic (for listings and early path checks)."""
        todo = {t for t, v in self.topics.items() if v.decode is not None and v.first is None}
        binary = sorted(t for t in todo if self.topics[t].message_encoding != "json")
        for end in (1.0, None):  # the first second of the file is enough for most topics
            if not binary:
                break
            log = self._read_raw(binary, end=end)
            for topic in binary:
                frame = log.topics.get(topic)
                if frame is not None and len(frame) and "data" in frame:
                    self._first(topic, frame["data"].iloc[0])
            binary = [t for t in binary if self.topics[t].first is None]
        for topic in sorted(todo - set(binary)):
            if self.topics[topic].first is None:
                for _t, msg in self._iter([topic]):
                    self._first(topic, msg.data)
                    break

    def _first(self, topic: str, data: bytes) -> None:
        info = self.topics[topic]
        info.first = self._decode(info, data, 0)
        info.fields = list(leaf_paths(info.first))

    def _decode(self, info: _Topic, raw: bytes, k: int) -> Any:
        try:
            return info.decode(raw)
        except Exception as exc:  # noqa: BLE001 - decoder libraries raise their own types
            raise UnknownFormatError(
                f"topic {info.topic!r} message {k}: cannot decode it as {info.schema_name or info.message_encoding!r} "
                f"({type(exc).__name__}: {exc}); expected data matching the channel's schema"
            ) from None

    def usable(self, topic: str) -> _Topic:
        """The topic's record; refuses a topic that is absent or cannot be decoded."""
        if topic not in self.topics:
            raise MissingChannelError(f"topic {topic!r} is not in {self.path.name!r}; it has {sorted(self.topics)}")
        info = self.topics[topic]
        if info.decode is None:
            raise UnknownFormatError(info.problem or f"topic {topic!r} cannot be decoded")
        return info

    def load(self, wanted: Mapping[str, Sequence[str]], timestamp: str) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
        """Decode the wanted topics: topic -> (time stamps [ns] int64 (n,), path -> float64 values (n,)).

        ``wanted`` maps topic -> field paths. One pass over the file for all topics.
        """
        if timestamp not in TIMESTAMPS:
            raise MappingError(f"timestamp must be one of {list(TIMESTAMPS)}; found {timestamp!r}")
        steps = {t: {p: parse_path(p) for p in paths} for t, paths in wanted.items()}
        infos = {t: self.usable(t) for t in wanted}
        self.sample()
        getters = {
            t: [(p, st, compile_getter(st, infos[t].first, self._where(infos[t], 0, f"field {p!r}")))
                for p, st in steps[t].items()]
            for t in wanted if infos[t].first is not None
        }
        stamps: dict[str, list[int]] = {t: [] for t in wanted}
        log_times: dict[str, list[int]] = {t: [] for t in wanted}
        values: dict[str, dict[str, list[float]]] = {t: {p: [] for p in paths} for t, paths in wanted.items()}
        header = (parse_path("header.stamp.sec"), parse_path("header.stamp.nanosec"))

        def add(topic: str, data: bytes, log_time: int, publish_time: int) -> None:
            info = infos[topic]
            obj = self._decode(info, data, len(log_times[topic]))
            row = values[topic]
            for p, st, get in getters[topic]:
                try:
                    row[p].append(get(obj))
                except PathMiss:
                    get_number(obj, st, self._where(info, len(log_times[topic]), f"field {p!r}"))
            log_times[topic].append(log_time)
            if timestamp == "header":
                where = self._where(info, len(log_times[topic]) - 1, "(--timestamp header needs header.stamp)")
                stamps[topic].append(int(get_number(obj, header[0], where)) * 1_000_000_000
                                     + int(get_number(obj, header[1], where)))
            elif timestamp == "publish_time":
                stamps[topic].append(publish_time)

        # binary channels: the toolkit's reader hands over every message's bytes (chunk by chunk, no
        # per-record parsing in Python, damaged chunks salvaged); JSON channels: mcap's reader
        walked = [t for t in wanted if infos[t].message_encoding == "json"]
        binary = [t for t in wanted if t not in walked]
        if binary:
            log = self._read_raw(binary)
            for topic in binary:
                frame = log.topics[topic]
                if "data" not in frame:  # a channel in the ESU schema itself: decoded by the reader
                    walked.append(topic)
                    continue
                for data, lt, pt in zip(frame["data"].tolist(), frame["log_time_ns"].tolist(),
                                        frame["publish_time_ns"].tolist()):
                    add(topic, data, lt, pt)
        for topic, msg in self._iter(sorted(walked)) if walked else ():
            add(topic, msg.data, msg.log_time, msg.publish_time)
        out = {}
        for topic in wanted:
            if not log_times[topic]:
                raise MissingChannelError(f"topic {topic!r} of {self.path.name!r} has no messages; expected samples")
            lt = np.array(log_times[topic], dtype=np.int64)
            ns = lt if timestamp == "log_time" else np.array(stamps[topic], dtype=np.int64)
            order = np.argsort(lt, kind="stable")  # messages in log-time order (files are written nearly so)
            out[topic] = (ns[order], {p: np.array(v, dtype=np.float64)[order] for p, v in values[topic].items()})
        return out

    def _read_raw(self, topics: Sequence[str], end: float | None = None) -> Any:
        """``read_log`` of the topics; damaged chunks it skipped are kept in :attr:`salvage`."""
        import warnings

        from logging_io.errors import LogSalvageWarning
        from logging_io.reader import read_log

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LogSalvageWarning)
            log = read_log(self.path, topics=list(topics), end=end)
        if end is None:
            self.salvage = [f.message for f in log.checks.of_kind("salvage")]
        return log

    @staticmethod
    def _where(info: _Topic, k: int, what: str) -> str:
        return f"topic {info.topic!r} ({info.schema_name or info.message_encoding}) message {k} {what}"

    def listing(self) -> list[dict[str, Any]]:
        """Topics with type, encodings, message count and fields (path, type)."""
        self.sample()
        return [
            {"topic": t.topic, "type": t.schema_name, "message_encoding": t.message_encoding,
             "schema_encoding": t.schema_encoding, "messages": t.messages,
             "fields": [{"path": p, "type": k} for p, k in t.fields], "problem": t.problem}
            for t in self.topics.values()
        ]


def _time_name(topic: str, timestamp: str) -> str:
    return f"{topic}@{timestamp}"


def read_mcap(path: Path, *, timestamp: str = "log_time", columns: Sequence[str] = (),
              source: McapSource | None = None) -> SourceTable:
    """The signals of a foreign MCAP file: every numeric leaf of each decodable topic's first message,
    plus ``columns`` (mapped paths that the listing does not show, e.g. long arrays), checked on
    that first message.

    Raises
    ------
    MissingChannelError, NonNumericDataError, UnknownFormatError
        A mapped topic or field that is not there, a non-numeric field, an undecodable topic.
    """
    source = source or McapSource(path)
    source.sample()
    signals: dict[str, SourceSignal] = {}
    for t in source.topics.values():
        if t.decode is None or t.first is None:
            continue
        base = _time_name(t.topic, timestamp)
        signals[base] = SourceSignal(base, None, "s")
        for p, kind in t.fields:
            if kind not in ("string", "null") and not kind.startswith("array["):
                signals[f"{t.topic}.{p}"] = SourceSignal(f"{t.topic}.{p}", None, None, base)
    for col in columns:
        if col in signals:
            continue
        topic, p = split_column(col, list(source.topics))
        info = source.usable(topic)
        if info.first is None:
            raise MissingChannelError(f"topic {topic!r} of {source.path.name!r} has no messages; expected samples")
        get_number(info.first, parse_path(p), f"topic {topic!r} ({info.schema_name}) message 0, field {p!r}")
        signals[col] = SourceSignal(col, None, None, _time_name(topic, timestamp))

    def loader(names: Sequence[str]) -> dict[str, np.ndarray]:
        wanted: dict[str, list[str]] = {}
        for n in names:
            topic = n.rsplit("@", 1)[0] if n.endswith(f"@{timestamp}") else split_column(n, list(source.topics))[0]
            paths = wanted.setdefault(topic, [])
            if not n.endswith(f"@{timestamp}"):
                paths.append(n[len(topic):].lstrip("."))
        data = source.load(wanted, timestamp)
        origin = min(int(ns[0]) for ns, _ in data.values())
        out: dict[str, np.ndarray] = {}
        for topic, (ns, cols) in data.items():
            out[_time_name(topic, timestamp)] = (ns - origin) * 1e-9
            out.update({f"{topic}.{p}" if not p.startswith("[") else f"{topic}{p}": v for p, v in cols.items()})
        return out

    info = {"name_matching": False, "timestamp": timestamp, "topics": source.listing()}
    return SourceTable(str(path), FORMAT, signals, info=info, loader=loader)


def import_mcap(path: str | Path, mapping: Any = None, options: Any = None, *, timestamp: str = "log_time",
                align: str = "exact", align_to: Mapping[str, str] | None = None) -> Any:
    """Import a foreign MCAP file: map ``TOPIC.FIELD_PATH`` columns, align each channel's topics, assemble.

    Parameters
    ----------
    mapping : ColumnMapping or dict
        Schema field -> ``TOPIC.FIELD_PATH`` (with unit); ``t`` cannot be mapped (see ``timestamp``).
    timestamp : {"log_time", "publish_time", "header"}
        Where each topic's time stamps come from (``header`` = ``header.stamp`` of every message).
    align : {"exact", "nearest", "linear"}
        How a channel whose fields come from several topics is put on one time base
        (:func:`~logging_io.importers.align.align_topics`); the reference topic is that of the
        channel's first required field (``x_l``, ``q_0``) unless ``align_to`` names one per channel.

    Returns
    -------
    ImportedLog
        Time stamps are kept to the nanosecond (``start_time_ns`` is the first mapped stamp unless
        ``options.start_time_ns`` says otherwise); what was aligned how is in the record's ``info``.
    """
    from logging_io.importers.assemble import assemble, effective_mapping
    from logging_io.importers.mapping import ColumnMapping

    if mapping is not None and not isinstance(mapping, ColumnMapping):
        mapping = ColumnMapping.from_dict(mapping)
    if align not in ALIGN_METHODS:
        raise MappingError(f"align must be one of {list(ALIGN_METHODS)}; found {align!r}")
    if mapping is not None and TIME_FIELD in mapping.fields:
        raise MappingError(
            f"a foreign MCAP file's time comes from its messages; found a mapping of 't' "
            f"({mapping.fields[TIME_FIELD].column!r}). Drop it and choose --timestamp {{{','.join(TIMESTAMPS)}}}"
        )
    columns = [s.column for s in mapping.fields.values()] if mapping is not None else []
    source = McapSource(path)
    table = read_mcap(Path(path), timestamp=timestamp, columns=columns, source=source)
    eff = effective_mapping(table, mapping)
    topic_names = [t["topic"] for t in table.info["topics"]]
    by_channel: dict[str, dict[str, tuple[str, str]]] = {}
    for fld, src in eff.fields.items():
        by_channel.setdefault(channel_of(fld), {})[fld] = split_column(src.column, topic_names)
    wanted: dict[str, list[str]] = {}
    for fields in by_channel.values():
        for topic, p in fields.values():
            if p not in wanted.setdefault(topic, []):
                wanted[topic].append(p)
    data = source.load(wanted, timestamp) if wanted else {}
    aligned: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
    records = []
    for ch in CHANNELS:
        fields = by_channel.get(ch)
        if not fields:
            continue
        first_required = next((f for f in REQUIRED[ch] if f in fields), next(iter(fields)))
        reference = (align_to or {}).get(ch) or fields[first_required][0]
        involved = {topic for topic, _ in fields.values()} | {reference}
        if reference not in data:
            data.update(source.load({reference: []}, timestamp))
        per_topic = {t: (data[t][0], {f"{t}.{p}": data[t][1][p] for f2, (t2, p) in fields.items() if t2 == t})
                     for t in involved}
        integer_cols = frozenset(f"{t}.{p}" for f2, (t, p) in fields.items() if f2 in _INTEGER_FIELDS)
        ns, cols, rec = align_topics(ch, reference, per_topic, align, integer_cols)
        aligned[ch] = (ns, cols)
        records.append(rec)
    origin = min(int(ns[0]) for ns, _ in aligned.values()) if aligned else 0
    signals: dict[str, SourceSignal] = {}
    for ch, (ns, cols) in aligned.items():
        base = f"{ch}@{timestamp}"
        signals[base] = SourceSignal(base, (ns - origin) * 1e-9, "s")  # t = (ns - origin) 1e-9 [s]
        for name, values in cols.items():
            signals[name] = SourceSignal(name, values, None, base)
    info = {"name_matching": False, "timestamp": timestamp, "alignment": records,
            "topics": [{k: v for k, v in t.items() if k != "fields"} for t in table.info["topics"]],
            "salvage": source.salvage,
            "unmapped_topics": sorted(set(topic_names) - {t for f in by_channel.values() for t, _ in f.values()})}
    final = SourceTable(str(path), FORMAT, signals, start_time_ns=origin, info=info)
    user = ColumnMapping({f: s for f, s in eff.fields.items()})
    return assemble(final, user, options)
