"""Decoders for the messages of foreign MCAP channels, built from the file's own schemas.

CDR messages with a ``ros2msg`` or ``ros2idl`` schema, and ROS 1 messages with a ``ros1msg``
schema (``mcap`` files converted from ROS 1 bags), are decoded by ``rosbags`` (its type system
parses the schema text, dependencies included, and its generated deserializers decode); types a
schema refers to without defining them are taken from rosbags' bundled ROS 2 (ROS 1) store.
JSON channels are decoded with :func:`json.loads`. No codec is written here.
"""

from __future__ import annotations

import json
from typing import Any, Callable

from logging_io.importers.errors import UnknownFormatError, missing_extra

__all__ = ["DECODABLE", "make_decoder"]

#: (message encoding, schema encoding) pairs that can be decoded.
DECODABLE = (("cdr", "ros2msg"), ("cdr", "ros2idl"), ("ros1", "ros1msg"), ("json", "jsonschema"), ("json", ""))
_SEP = "=" * 80 + "\n"
_KNOWN = [f"{m}/{s or 'schemaless'}" for m, s in DECODABLE]


def _types_from_schema(name: str, encoding: str, text: str) -> dict[str, Any]:
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    if encoding in ("ros2msg", "ros1msg"):
        return dict(get_types_from_msg(text, name))
    types: dict[str, Any] = {}
    if text.startswith(_SEP + "IDL: ") or (_SEP + "IDL: ") in text:
        for part in text.split(_SEP):
            if part.strip():
                types.update(get_types_from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
    else:
        types.update(get_types_from_idl(text))
    return types


def _referenced(types: dict[str, Any]) -> set[str]:
    """Type names the field definitions refer to (nested, sequences and arrays included)."""
    out: set[str] = set()

    def walk(desc: Any) -> None:
        kind, rest = desc
        if getattr(kind, "name", "") == "NAME":
            out.add(rest)
        elif getattr(kind, "name", "") in ("ARRAY", "SEQUENCE"):
            walk(rest[0])

    for _consts, fields in types.values():
        for _fname, desc in fields:
            walk(desc)
    return out


def make_decoder(topic: str, message_encoding: str, schema_name: str, schema_encoding: str,
                 schema_data: bytes) -> Callable[[bytes], Any]:
    """A function ``raw bytes -> decoded message`` for one channel.

    Raises
    ------
    UnknownFormatError
        An encoding that cannot be decoded, or a schema the type system cannot parse.
    MissingExtraError
        ``rosbags`` is not installed.
    """
    if message_encoding == "json":
        return json.loads
    ros1 = (message_encoding, schema_encoding) == ("ros1", "ros1msg")
    if not ros1 and (message_encoding != "cdr" or schema_encoding not in ("ros2msg", "ros2idl")):
        raise UnknownFormatError(
            f"topic {topic!r} has message encoding {message_encoding!r} with schema encoding {schema_encoding!r}; "
            f"expected one of {_KNOWN}. Convert it with the tool that "
            "wrote it, or map other topics"
        )
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - rosbags is a dependency
        raise missing_extra("rosbags", "ros", f"decoding the CDR topic {topic!r}") from None
    try:
        text = schema_data.decode("utf-8")
        types = _types_from_schema(schema_name, schema_encoding, text)
        bundled = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST).fielddefs
        missing = _referenced(types) - set(types)
        while missing:  # dependencies the schema leaves out (e.g. std_msgs/msg/Header): rosbags' own
            name = missing.pop()
            if name in bundled and name not in types:
                types[name] = bundled[name]
                missing |= _referenced({name: bundled[name]}) - set(types)
        store = get_typestore(Stores.EMPTY)
        store.register(types)
    except Exception as exc:  # noqa: BLE001 - rosbags raises its own parse errors
        raise UnknownFormatError(
            f"topic {topic!r}: cannot parse its {schema_encoding} schema {schema_name!r} ({type(exc).__name__}: {exc}); "
            "expected a valid ROS 2 message definition"
        ) from None
    if ros1 and "/msg/" not in schema_name and schema_name.count("/") == 1:  # ROS 1 names: pkg/Type
        schema_name = schema_name.replace("/", "/msg/")
    if schema_name not in store.types:
        raise UnknownFormatError(
            f"topic {topic!r}: its {schema_encoding} schema does not define {schema_name!r} (it defines "
            f"{sorted(types)}); expected the channel's own type among them"
        )

    def decode(raw: bytes) -> Any:
        return store.deserialize_ros1(raw, schema_name) if ros1 else store.deserialize_cdr(raw, schema_name)

    return decode
