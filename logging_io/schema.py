"""The three message schemas of an ESU log: ros2msg text and CDR byte layout.

Every high-rate sample is one fixed-size MCAP message whose data is a CDR (little-endian, ROS 2
"plain CDR") serialisation of a ``ros2msg`` type, so Foxglove, PlotJuggler, rosbags and
@mcap/core can open the files. Because every field has a fixed size, the serialised bytes of a
message are a numpy structured record; the whole MCAP *message record* (opcode, length,
channel id, sequence, log time, publish time, CDR header, payload) is a structured record too,
which is what makes the vectorised reader possible.

CDR layout rule: each primitive is aligned to ``min(size, 8)`` bytes relative to the start of the
payload (the 4-byte encapsulation header does not count); fixed-size arrays have no length
prefix. ``builtin_interfaces/Time`` is ``int32 sec, uint32 nanosec``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

__all__ = [
    "SCHEMA_VERSION",
    "SCHEMA_ENCODING",
    "MESSAGE_ENCODING",
    "PROFILE",
    "CDR_HEADER",
    "MESSAGE_HEADER_SIZE",
    "FieldSpec",
    "MessageSchema",
    "STABILIZER",
    "ROBOT_STATE",
    "TRUTH",
    "SCHEMAS",
    "TOPIC_STABILIZER",
    "TOPIC_ROBOT",
    "TOPIC_TRUTH",
    "schema_for_topic",
    "schema_for_name",
]

#: Version of the log schema ("major.minor"); a reader refuses another major version.
SCHEMA_VERSION = "1.0"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
PROFILE = "ros2"
#: CDR encapsulation header: plain CDR, little endian, no options.
CDR_HEADER = b"\x00\x01\x00\x00"
#: Bytes of an MCAP Message record before its data: opcode u8, length u64, channel_id u16,
#: sequence u32, log_time u64, publish_time u64.
MESSAGE_HEADER_SIZE = 1 + 8 + 2 + 4 + 8 + 8

TOPIC_STABILIZER = "/esu/stabilizer"
TOPIC_ROBOT = "/robot/state"
TOPIC_TRUTH = "/esu/truth"

_TIME_DEFINITION = "int32 sec\nuint32 nanosec\n"
_SEPARATOR = "=" * 80

_PRIMITIVES: Mapping[str, str] = {
    "float64": "<f8",
    "uint64": "<u8",
    "int64": "<i8",
    "uint32": "<u4",
    "int32": "<i4",
    "uint8": "u1",
}


@dataclass(frozen=True)
class FieldSpec:
    """One field of a message: ros2msg type name and fixed array length (1 = scalar).

    Parameters
    ----------
    name : str
        Field name as in the ros2msg definition and the DataFrame (vectors expand to
        ``name_0 .. name_{count-1}``).
    ros_type : str
        A ros2msg primitive (``float64``, ``uint64``, ``uint8``, ...).
    count : int
        1 for a scalar, else the fixed array length.
    unit : str
        SI unit, for documentation and ``esu info``.
    """

    name: str
    ros_type: str
    count: int = 1
    unit: str = ""

    def __post_init__(self) -> None:
        if self.ros_type not in _PRIMITIVES:
            raise ValueError(f"unsupported ros2msg type {self.ros_type!r}; expected one of {sorted(_PRIMITIVES)}")
        if self.count < 1:
            raise ValueError(f"field {self.name!r}: count must be >= 1, found {self.count}")

    @property
    def columns(self) -> tuple[str, ...]:
        """DataFrame column names of this field."""
        if self.count == 1:
            return (self.name,)
        return tuple(f"{self.name}_{k}" for k in range(self.count))


@dataclass(frozen=True)
class MessageSchema:
    """A fixed-size ``ros2msg`` message type of the ESU log and its CDR layout.

    All messages start with ``builtin_interfaces/Time stamp`` (the acquisition time), which the
    DataFrame shows as ``stamp_ns`` (int64). ``log_time == publish_time == stamp`` when written
    by :class:`~logging_io.LogWriter`.
    """

    name: str
    topic: str
    fields: tuple[FieldSpec, ...]
    description: str = ""
    payload_dtype: np.dtype = field(init=False, repr=False, compare=False)
    record_dtype: np.dtype = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # payload: stamp.sec @0, stamp.nanosec @4, then the fields CDR-aligned
        names, formats, offsets = ["sec", "nanosec"], ["<i4", "<u4"], [0, 4]
        pos = 8
        for f in self.fields:
            base = np.dtype(_PRIMITIVES[f.ros_type])
            align = min(base.itemsize, 8)
            pos = (pos + align - 1) // align * align  # CDR: align each primitive to its size
            names.append(f.name)
            formats.append(base if f.count == 1 else np.dtype((base, (f.count,))))
            offsets.append(pos)
            pos += base.itemsize * f.count
        payload = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": pos})
        object.__setattr__(self, "payload_dtype", payload)
        h = MESSAGE_HEADER_SIZE
        rec_names = ["opcode", "length", "channel_id", "sequence", "log_time", "publish_time", "cdr_header"]
        rec_formats = ["u1", "<u8", "<u2", "<u4", "<u8", "<u8", "<u4"]
        rec_offsets = [0, 1, 9, 11, 15, 23, h]
        for n in payload.names:
            fmt, off = payload.fields[n]
            rec_names.append(n)
            rec_formats.append(fmt)
            rec_offsets.append(h + 4 + off)
        rec = np.dtype(
            {"names": rec_names, "formats": rec_formats, "offsets": rec_offsets, "itemsize": h + 4 + pos}
        )
        object.__setattr__(self, "record_dtype", rec)

    @property
    def data_size(self) -> int:
        """Bytes of one message's data (CDR header + payload)."""
        return 4 + self.payload_dtype.itemsize

    @property
    def record_length_field(self) -> int:
        """Value of the MCAP Message record's ``length`` field (bytes after opcode and length)."""
        return MESSAGE_HEADER_SIZE - 9 + self.data_size

    @property
    def columns(self) -> tuple[str, ...]:
        """The field columns of the DataFrame, in order (after ``t``, ``log_time_ns``, ``stamp_ns``)."""
        return tuple(c for f in self.fields for c in f.columns)

    @property
    def ros2msg(self) -> str:
        """The ros2msg schema text as stored in MCAP (main definition, then dependencies)."""
        lines = [f"# {self.name} (ESU log schema {SCHEMA_VERSION}) {self.description}".rstrip(),
                 "builtin_interfaces/Time stamp"]
        for f in self.fields:
            suffix = "" if f.count == 1 else f"[{f.count}]"
            unit = f"  # [{f.unit}]" if f.unit else ""
            lines.append(f"{f.ros_type}{suffix} {f.name}{unit}")
        return "\n".join(lines) + f"\n{_SEPARATOR}\nMSG: builtin_interfaces/Time\n{_TIME_DEFINITION}"


def _floats(unit: str, *names: str) -> tuple[FieldSpec, ...]:
    return tuple(FieldSpec(n, "float64", 1, unit) for n in names)


STABILIZER = MessageSchema(
    name="esu_msgs/msg/StabilizerSample",
    topic=TOPIC_STABILIZER,
    fields=(
        FieldSpec("counter", "uint64", 1, "1"),
        *_floats("m", "x_l", "x_r"),
        *_floats("A", "i_des_l", "i_des_r", "i_meas_l", "i_meas_r"),
        FieldSpec("tau_d", "float64", 1, "m"),
        FieldSpec("phi_d", "float64", 1, "rad"),
        *_floats("A", "exc_l", "exc_r"),
        FieldSpec("mode", "uint8", 1, "logging_io.Mode"),
    ),
    description="one 5 kHz controller sample",
)

ROBOT_STATE = MessageSchema(
    name="esu_msgs/msg/RobotState",
    topic=TOPIC_ROBOT,
    fields=(
        FieldSpec("controller_time", "float64", 1, "s"),
        FieldSpec("q", "float64", 6, "rad"),
        FieldSpec("tcp_pose", "float64", 6, "m, rad (x y z rx ry rz)"),
    ),
    description="UR RTDE robot state",
)

TRUTH = MessageSchema(
    name="esu_msgs/msg/TruthSample",
    topic=TOPIC_TRUTH,
    fields=(
        FieldSpec("e_tau", "float64", 1, "m"),
        FieldSpec("e_phi", "float64", 1, "rad"),
        FieldSpec("flange_tau", "float64", 1, "m"),
        FieldSpec("flange_phi", "float64", 1, "rad"),
    ),
    description="simulator truth (simulated runs only)",
)

#: topic -> schema, in the order channels are registered.
SCHEMAS: Mapping[str, MessageSchema] = {s.topic: s for s in (STABILIZER, ROBOT_STATE, TRUTH)}
_BY_NAME: Mapping[str, MessageSchema] = {s.name: s for s in SCHEMAS.values()}


def schema_for_topic(topic: str) -> MessageSchema | None:
    """The ESU schema of ``topic``, or ``None`` for a topic the toolkit does not define."""
    return SCHEMAS.get(topic)


def schema_for_name(name: str) -> MessageSchema | None:
    """The ESU schema called ``name`` (e.g. ``esu_msgs/msg/StabilizerSample``), or ``None``."""
    return _BY_NAME.get(name)
