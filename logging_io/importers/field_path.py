"""Field paths into decoded messages: ``data[0]``, ``header.stamp.sec``, ``position[elbow_joint]``.

A path is a field name followed by ``.name`` (a sub-field), ``[k]`` (element ``k`` of an array or
sequence) or ``[name]`` (the element whose entry in the message's ``name`` list is ``name``, as
in ``sensor_msgs/msg/JointState``). Messages are what the decoders return: ``rosbags`` message
objects (fields as attributes, numeric arrays as numpy arrays) or JSON objects (dicts and lists).
"""

from __future__ import annotations

import dataclasses
import numbers
import re
from typing import Any, Callable, Iterator

import numpy as np

from logging_io.importers.errors import MappingError, MissingChannelError, NonNumericDataError

__all__ = ["parse_path", "get_number", "compile_getter", "PathMiss", "leaf_paths", "fields_of", "PathStep"]

PathStep = tuple[str, Any]  # ("field", name) | ("index", int) | ("name", str)
_TOKEN = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[\s*(-?\d+|[^\[\]]+?)\s*\]")
_LIST_LIMIT = 16
_NUMBER = (float, int, np.number, np.bool_)


class PathMiss(Exception):
    """Internal: a compiled getter did not find a number (see :func:`compile_getter`)."""


def parse_path(path: str) -> tuple[PathStep, ...]:
    """``"data[0]"`` -> ``(("field", "data"), ("index", 0))``; refuses malformed paths."""
    steps: list[PathStep] = []
    pos = 0
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        if m is None or (pos == 0 and m.group(1) is None) or (pos > 0 and m.group(1) and path[pos] != "."):
            raise MappingError(
                f"field path {path!r} is malformed at character {pos}; expected FIELD(.FIELD|[INDEX]|[NAME])*, "
                "e.g. data[0], header.stamp.sec or position[elbow_joint]"
            )
        if m.group(1) is not None:
            steps.append(("field", m.group(1)))
        elif re.fullmatch(r"-?\d+", m.group(2)):
            steps.append(("index", int(m.group(2))))
        else:
            steps.append(("name", m.group(2)))
        pos = m.end()
    if not steps:
        raise MappingError("a field path is empty; expected e.g. data[0]")
    return tuple(steps)


def fields_of(obj: Any) -> list[str] | None:
    """Field names of a message object or JSON object, ``None`` for anything else."""
    if isinstance(obj, dict):
        return [str(k) for k in obj]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return [f.name for f in dataclasses.fields(obj) if not f.name.startswith("__")]
    return None


def _is_sequence(obj: Any) -> bool:
    return isinstance(obj, (list, tuple, np.ndarray))


def _describe(obj: Any) -> str:
    names = fields_of(obj)
    if names is not None:
        return f"a message with fields {names}"
    if _is_sequence(obj):
        kind = getattr(obj, "dtype", None)
        return f"an array of {len(obj)} {kind if kind is not None else 'elements'}"
    if isinstance(obj, str):
        return f"a string ({obj!r})"
    return f"a {type(obj).__name__} ({obj!r})"


def get_number(msg: Any, steps: tuple[PathStep, ...], where: str) -> float:
    """The number at ``steps`` in ``msg``.

    Raises
    ------
    MissingChannelError
        A field, index or name that is not there (``where`` names the topic, path and message).
    NonNumericDataError
        The path ends at a string, a message or an array.
    """
    obj, parent = msg, None
    done: list[str] = []
    for kind, key in steps:
        if kind == "field":
            names = fields_of(obj)
            if names is None or key not in names:
                raise MissingChannelError(
                    f"{where}: no field {key!r} after {'.'.join(done) or 'the message root'}; found "
                    f"{_describe(obj)}. Fix the field path (`esu convert --list` shows the fields)"
                )
            parent, obj = obj, (obj[key] if isinstance(obj, dict) else getattr(obj, key))
            done.append(key)
            continue
        if not _is_sequence(obj):
            raise MissingChannelError(
                f"{where}: {'.'.join(done)} is {_describe(obj)}, not an array; expected no [{key}] there"
            )
        if kind == "name":
            labels = None if parent is None else (parent.get("name") if isinstance(parent, dict) else getattr(parent, "name", None))
            if not _is_sequence(labels) or key not in list(labels):
                raise MissingChannelError(
                    f"{where}: no entry named {key!r} in the message's 'name' list; found "
                    f"{list(labels) if _is_sequence(labels) else 'no name list'}. Use a name from it or an index"
                )
            key = list(labels).index(key)
        if not -len(obj) <= key < len(obj):
            raise MissingChannelError(
                f"{where}: index [{key}] is out of range: {'.'.join(done)} has {len(obj)} elements in this message"
            )
        parent, obj = None, obj[key]
        done.append(f"[{key}]")
    if isinstance(obj, (bool, np.bool_)):
        return float(obj)
    if isinstance(obj, numbers.Real):
        return float(obj)
    raise NonNumericDataError(
        f"{where}: the path ends at {_describe(obj)}; expected a number. Map a numeric field"
        + (" with an index, e.g. [0]" if _is_sequence(obj) else "")
    )


def compile_getter(steps: tuple[PathStep, ...], sample: Any, where: str) -> Callable[[Any], float]:
    """A fast ``msg -> number`` for messages shaped like ``sample`` (checked on it with :func:`get_number`).

    Attribute or key lookups and indexing, no checks; on a message where that fails (a missing
    field, an index out of range, another type) it raises :class:`PathMiss`: call
    :func:`get_number` on that message for the error that says what was expected and found.
    """
    get_number(sample, steps, where)
    ops: list[Callable[[Any, Any], Any]] = []
    obj, parent = sample, None
    for kind, key in steps:
        if kind == "field":
            ops.append((lambda o, p, k=key: o[k]) if isinstance(obj, dict) else (lambda o, p, k=key: getattr(o, k)))
            parent, obj = obj, (obj[key] if isinstance(obj, dict) else getattr(obj, key))
        elif kind == "index":
            ops.append(lambda o, p, k=key: o[k])
            parent, obj = None, obj[key]
        else:
            named = isinstance(parent, dict)
            ops.append(lambda o, p, k=key, d=named: o[list(p["name"] if d else p.name).index(k)])
            parent, obj = None, None

    def get(msg: Any) -> float:
        try:
            o, p = msg, None
            for op in ops:
                o, p = op(o, p), o
            if not isinstance(o, _NUMBER):
                raise TypeError
            return float(o)
        except (AttributeError, KeyError, IndexError, TypeError, ValueError):
            raise PathMiss from None

    return get


def leaf_paths(obj: Any, prefix: str = "") -> Iterator[tuple[str, str]]:
    """``(path, kind)`` of every leaf of a decoded message, for listings: kind is the number's type,
    ``string``, or ``array[n]`` for long arrays shown as one line."""
    names = fields_of(obj)
    if names is not None:
        for name in names:
            value = obj[name] if isinstance(obj, dict) else getattr(obj, name)
            yield from leaf_paths(value, f"{prefix}.{name}" if prefix else name)
        return
    if _is_sequence(obj):
        if len(obj) > _LIST_LIMIT and not any(fields_of(v) is not None for v in obj[:1]):
            kind = str(getattr(obj, "dtype", type(obj[0]).__name__ if len(obj) else "?"))
            yield f"{prefix}[0..{len(obj) - 1}]", f"array[{len(obj)}] of {kind}"
            return
        for k, value in enumerate(obj[:_LIST_LIMIT]):
            yield from leaf_paths(value, f"{prefix}[{k}]")
        return
    if isinstance(obj, str):
        yield prefix, "string"
    elif isinstance(obj, (bool, np.bool_)):
        yield prefix, "bool"
    elif isinstance(obj, numbers.Real):
        yield prefix, type(obj).__name__ if not isinstance(obj, np.generic) else str(obj.dtype)
    elif obj is None:
        yield prefix, "null"
    else:
        yield prefix, type(obj).__name__
