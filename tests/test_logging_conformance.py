"""The MCAP conformance corpus: the general reader path returns exactly the expected messages.

Every ``.mcap`` in the corpus (``mcap-conformance/data`` in the shared reference data next to the
repository) comes with a ``.json`` listing the records a
conforming reader must produce. For each file, ``read_log`` must not fail and must return, per
topic and in file order, exactly the expected messages (log/publish time, sequence, data bytes).
"""

from __future__ import annotations

import json
import warnings


from logging_io import LogSalvageWarning, read_log


def _expected(path):
    records = json.loads(path.with_suffix(".json").read_text())["records"]
    topics = {}
    messages: dict[str, list] = {}
    for rec in records:
        fields = dict((k, v) for k, v in rec["fields"])
        if rec["type"] == "Channel":
            topics[int(fields["id"])] = fields["topic"]
    for rec in records:
        fields = dict((k, v) for k, v in rec["fields"])
        if rec["type"] == "Message":
            topic = topics[int(fields["channel_id"])]
            messages.setdefault(topic, []).append(
                (int(fields["log_time"]), int(fields["publish_time"]), int(fields["sequence"]),
                 bytes(int(b) for b in fields["data"]))
            )
    return messages


def test_conformance_corpus(conformance_dir):
    files = sorted((conformance_dir / "data").rglob("*.mcap"))
    assert len(files) == 416
    n_with_messages = 0
    failures = []
    for path in files:
        expected = _expected(path)
        for use_index in (True, False):  # through the summary where usable, and record by record
            with warnings.catch_warnings():
                warnings.simplefilter("error", LogSalvageWarning)  # an intact file must not need salvage
                log = read_log(path, use_index=use_index)
            _compare(path, log, expected, failures)
        n_with_messages += bool(expected)
    assert failures == []
    assert n_with_messages == 154 + 74 + 154


def _compare(path, log, expected, failures):
    got = {}
    for topic, df in log.topics.items():
        if len(df):
            got[topic] = list(zip(df["log_time_ns"].tolist(), df["publish_time_ns"].tolist(),
                                  df["sequence"].tolist(), df["data"].tolist()))
    if got != expected:
        failures.append((path.name, "messages"))
    if log.checks.of_kind("salvage"):
        failures.append((path.name, "salvage"))
    # TenMessages has out-of-order log times [0,2,1,3,3,...]: the checks must say so
    if "TenMessages" in path.name and not (log.checks.of_kind("time_order") and log.checks.of_kind("duplicate_time")):
        failures.append((path.name, "time checks"))
