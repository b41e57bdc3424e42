"""The shipped Foxglove layout plots only fields the log schema has."""

from __future__ import annotations

import re

from logging_io import SCHEMAS
from logging_io.viewing import foxglove_layout


def _panels(node):
    if isinstance(node, str):
        yield node
    else:
        yield from _panels(node["first"])
        yield from _panels(node["second"])


def test_foxglove_layout_paths_exist_in_the_schema():
    layout = foxglove_layout()
    panels = list(_panels(layout["layout"]))
    assert sorted(panels) == sorted(layout["configById"])  # every panel placed, none dangling
    fields = {topic: {f.name: f for f in schema.fields} for topic, schema in SCHEMAS.items()}
    seen = set()
    for panel, cfg in layout["configById"].items():
        for p in cfg["paths"]:
            m = re.fullmatch(r"(/[a-z_/]+)\.([a-z_]+)(?:\[(\d+)\])?", p["value"])
            assert m, p["value"]
            topic, name, index = m.groups()
            assert name in fields[topic], p["value"]
            count = fields[topic][name].count
            assert (index is None) == (count == 1) and (index is None or int(index) < count), p["value"]
            assert p["timestampMethod"] == "receiveTime"  # log_time: the messages have no header.stamp
            seen.add(topic)
    assert seen == set(SCHEMAS)
