"""The recorder's own counts (``esu.recorder`` metadata) as log check findings, for ``read_log``."""

from __future__ import annotations

from typing import Any, Mapping

from logging_io.checks import Finding

__all__ = ["RECORDER_RECORD", "recorder_findings"]

RECORDER_RECORD = "esu.recorder"


def recorder_findings(metadata: Mapping[str, Any]) -> tuple[Finding, ...]:
    """Findings from the ``esu.recorder`` record, if the log has one (a file ``esu record`` closed).

    Dropped or late datagrams and queue overflows are errors (samples lost), malformed and
    wrong-version datagrams warnings, reordered and duplicated ones (put right) info.
    """
    if RECORDER_RECORD not in metadata:
        return ()
    from logging_io.metadata import decode_record

    try:
        rec = decode_record(RECORDER_RECORD, metadata[RECORDER_RECORD])
        streams = dict(rec.get("streams", {}))
    except Exception:  # noqa: BLE001 - a damaged record: the reader reports damaged metadata itself
        return ()
    topics = {"stabilizer": "/esu/stabilizer", "robot": "/robot/state"}
    out: list[Finding] = []
    for name, st in streams.items():
        topic = topics.get(name, "")
        if st.get("dropped"):
            late = f", {st['late']} of them late (after the reorder window)" if st.get("late") else ""
            out.append(Finding("recorder", topic, "error",
                               f"recorder: {st['dropped']} of {st['dropped'] + st.get('accepted', 0)} datagrams never "
                               f"arrived or came too late{late}", int(st["dropped"])))
        if st.get("reordered"):
            out.append(Finding("recorder", topic, "info",
                               f"recorder: {st['reordered']} datagrams arrived out of order (written in order)",
                               int(st["reordered"])))
        if st.get("duplicates"):
            out.append(Finding("recorder", topic, "info",
                               f"recorder: {st['duplicates']} duplicated datagrams (written once)", int(st["duplicates"])))
    if rec.get("queue_overflows"):
        out.append(Finding("recorder", "", "error",
                           f"recorder: {rec['queue_overflows']} datagrams lost in the recorder (its queue was full)",
                           int(rec["queue_overflows"])))
    for key, what in (("malformed", "malformed datagrams (not layout-1 packets)"),
                      ("wrong_version", "datagrams of another packet layout version")):
        if rec.get(key):
            out.append(Finding("recorder", "", "warning", f"recorder: {rec[key]} {what} ignored", int(rec[key])))
    return tuple(out)
