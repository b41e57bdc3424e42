"""The UDP packet layout the real-time target streams to ``esu record`` (layout version 1).

Every datagram is little-endian, with natural alignment and no padding, so a Simulink/dSPACE
``Byte Packing`` block (or the C struct of ``esu export --c-header``) produces it directly::

    offset  type     header (16 bytes)
    0       uint32   magic        0x50555345 ("ESUP" in memory order)
    4       uint16   version      1
    6       uint16   kind         1 = stabilizer samples, 2 = robot states
    8       uint32   sequence     datagram counter per kind: +1 per datagram, wraps at 2^32
    12      uint16   n_samples    samples in this datagram (1 .. MAX_SAMPLES[kind])
    14      uint16   sample_bytes 104 (kind 1) or 112 (kind 2): a check of the layout

    kind 1, per sample (104 bytes)            kind 2, per sample (112 bytes)
    0   uint64   stamp_ns  (target clock)     0   uint64   stamp_ns (robot controller clock)
    8   uint64   counter   (sample counter)   8   float64  controller_time [s]
    16  float64  x_l, x_r [m]                 16  float64  q[6] [rad]
    32  float64  i_des_l, i_des_r [A]         64  float64  tcp_pose[6] [m, rad]
    48  float64  i_meas_l, i_meas_r [A]
    64  float64  tau_d [m], phi_d [rad]
    80  float64  exc_l, exc_r [A]
    96  uint32   mode (logging_io.Mode)
    100 uint32   reserved (0)

Samples follow the header back to back. At 5 kHz, 10 samples per datagram (1056 bytes, below a
1500-byte Ethernet MTU) are 500 datagrams/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from esu.errors import EsuValueError
from logging_io.errors import LogError

__all__ = [
    "MAGIC",
    "VERSION",
    "KIND_STABILIZER",
    "KIND_ROBOT",
    "HEADER",
    "SAMPLE",
    "MAX_SAMPLES",
    "PacketError",
    "PacketVersionError",
    "Datagram",
    "encode",
    "decode",
    "samples_to_frame",
]

MAGIC = 0x50555345
VERSION = 1
KIND_STABILIZER = 1
KIND_ROBOT = 2

HEADER = np.dtype([("magic", "<u4"), ("version", "<u2"), ("kind", "<u2"), ("sequence", "<u4"),
                   ("n_samples", "<u2"), ("sample_bytes", "<u2")])
_STAB_FIELDS = ("x_l", "x_r", "i_des_l", "i_des_r", "i_meas_l", "i_meas_r", "tau_d", "phi_d", "exc_l", "exc_r")
SAMPLE: Mapping[int, np.dtype] = {
    KIND_STABILIZER: np.dtype([("stamp_ns", "<u8"), ("counter", "<u8")] + [(f, "<f8") for f in _STAB_FIELDS]
                              + [("mode", "<u4"), ("reserved", "<u4")]),
    KIND_ROBOT: np.dtype([("stamp_ns", "<u8"), ("controller_time", "<f8"), ("q", "<f8", (6,)),
                          ("tcp_pose", "<f8", (6,))]),
}
#: Most samples one datagram can hold (65507-byte UDP payload limit).
MAX_SAMPLES = {k: (65507 - HEADER.itemsize) // d.itemsize for k, d in SAMPLE.items()}


class PacketError(LogError, EsuValueError):
    """A datagram that is not a layout-1 ESU packet (short, bad magic, sizes that do not add up)."""


class PacketVersionError(PacketError):
    """A datagram of another packet layout version than this toolkit reads."""


@dataclass(frozen=True)
class Datagram:
    """One decoded datagram: ``kind``, ``sequence`` and its samples (a structured array of ``SAMPLE[kind]``)."""

    kind: int
    sequence: int
    samples: np.ndarray


def encode(kind: int, sequence: int, samples: np.ndarray, *, version: int = VERSION) -> bytes:
    """One datagram of ``samples`` (a structured array of ``SAMPLE[kind]``, 1..MAX_SAMPLES rows)."""
    if kind not in SAMPLE:
        raise PacketError(f"packet kind must be one of {sorted(SAMPLE)}; found {kind!r}")
    samples = np.asarray(samples, dtype=SAMPLE[kind])
    if not 1 <= samples.shape[0] <= MAX_SAMPLES[kind]:
        raise PacketError(f"a datagram holds 1..{MAX_SAMPLES[kind]} samples of kind {kind}; found {samples.shape[0]}")
    head = np.array([(MAGIC, version, kind, sequence % 2**32, samples.shape[0], SAMPLE[kind].itemsize)], HEADER)
    return head.tobytes() + samples.tobytes()


def decode(data: bytes) -> Datagram:
    """Check and decode one datagram.

    Raises
    ------
    PacketVersionError
        The magic is right but the layout version is not :data:`VERSION`.
    PacketError
        Anything else that does not fit the layout (what was expected and found is in the message).
    """
    if len(data) < HEADER.itemsize:
        raise PacketError(f"datagram of {len(data)} bytes; expected at least the {HEADER.itemsize}-byte header")
    head = np.frombuffer(data, HEADER, count=1)[0]
    if int(head["magic"]) != MAGIC:
        raise PacketError(f"datagram magic 0x{int(head['magic']):08x}; expected 0x{MAGIC:08x} ('ESUP')")
    if int(head["version"]) != VERSION:
        raise PacketVersionError(
            f"packet layout version {int(head['version'])}; this toolkit reads version {VERSION}. Make the "
            "target send layout version 1 (esu export --c-header has its struct) or update the toolkit"
        )
    kind, n, size = int(head["kind"]), int(head["n_samples"]), int(head["sample_bytes"])
    if kind not in SAMPLE:
        raise PacketError(f"packet kind {kind}; expected one of {sorted(SAMPLE)}")
    if size != SAMPLE[kind].itemsize:
        raise PacketError(f"sample_bytes {size} for kind {kind}; expected {SAMPLE[kind].itemsize}")
    if n < 1 or len(data) != HEADER.itemsize + n * size:
        raise PacketError(
            f"datagram of {len(data)} bytes with n_samples {n}; expected {HEADER.itemsize} + {n} x {size} = "
            f"{HEADER.itemsize + n * size} bytes"
        )
    return Datagram(kind, int(head["sequence"]), np.frombuffer(data, SAMPLE[kind], count=n, offset=HEADER.itemsize))


def samples_to_frame(kind: int, samples: np.ndarray) -> dict[str, Any]:
    """The samples as a ``LogWriter`` frame (``log_time_ns`` = ``stamp_ns``, the acquisition time)."""
    stamp = samples["stamp_ns"].astype(np.int64)
    if kind == KIND_STABILIZER:
        frame: dict[str, Any] = {"log_time_ns": stamp, "counter": samples["counter"].copy()}
        frame.update({f: samples[f].copy() for f in _STAB_FIELDS})
        frame["mode"] = samples["mode"].astype(np.uint8)
        return frame
    return {"log_time_ns": stamp, "controller_time": samples["controller_time"].copy(),
            "q": samples["q"].copy(), "tcp_pose": samples["tcp_pose"].copy()}


def frame_to_samples(kind: int, frame: Mapping[str, Any]) -> np.ndarray:
    """The inverse of :func:`samples_to_frame` (for the emulator): a structured array of ``SAMPLE[kind]``."""
    n = len(frame["log_time_ns"])
    out = np.zeros(n, SAMPLE[kind])
    out["stamp_ns"] = np.asarray(frame["log_time_ns"], dtype=np.int64)
    if kind == KIND_STABILIZER:
        out["counter"] = frame["counter"]
        for f in _STAB_FIELDS:
            out[f] = frame[f]
        out["mode"] = frame["mode"]
    else:
        out["controller_time"] = frame["controller_time"]
        out["q"] = np.column_stack([frame[f"q_{k}"] for k in range(6)]) if "q" not in frame else frame["q"]
        out["tcp_pose"] = (np.column_stack([frame[f"tcp_pose_{k}"] for k in range(6)]) if "tcp_pose" not in frame
                           else frame["tcp_pose"])
    return out


def c_struct() -> str:
    """C99 declarations of layout version 1 (header, both sample kinds), with size checks."""
    return r"""
/* UDP packet layout for `esu record` (logging_io.packet, layout version 1): little-endian, natural
   alignment, no padding. One datagram = esu_packet_header + n_samples samples of its kind. */
#include <stdint.h>
#define ESU_PACKET_MAGIC 0x50555345u        /* "ESUP" in memory order */
#define ESU_PACKET_VERSION 1
#define ESU_PACKET_KIND_STABILIZER 1
#define ESU_PACKET_KIND_ROBOT 2
typedef struct {
    uint32_t magic;         /* ESU_PACKET_MAGIC */
    uint16_t version;       /* ESU_PACKET_VERSION */
    uint16_t kind;          /* ESU_PACKET_KIND_* */
    uint32_t sequence;      /* datagram counter per kind, +1 per datagram, wraps */
    uint16_t n_samples;     /* samples following the header */
    uint16_t sample_bytes;  /* sizeof the sample struct of this kind */
} esu_packet_header;
typedef struct {
    uint64_t stamp_ns;      /* acquisition time, target clock [ns] */
    uint64_t counter;       /* sample counter (+1 per 5 kHz sample) */
    double x_l, x_r;        /* sensors [m] */
    double i_des_l, i_des_r, i_meas_l, i_meas_r;  /* currents [A] */
    double tau_d;           /* setpoint [m] */
    double phi_d;           /* setpoint [rad] */
    double exc_l, exc_r;    /* injected excitation [A] */
    uint32_t mode;          /* 0 off, 1 stabilizing, 2 ident_open, 3 ident_closed, 4 blocked */
    uint32_t reserved;      /* 0 */
} esu_packet_stabilizer_sample;
typedef struct {
    uint64_t stamp_ns;      /* robot controller clock [ns] */
    double controller_time; /* [s] */
    double q[6];            /* joint positions [rad] */
    double tcp_pose[6];     /* TCP pose [m, rad] */
} esu_packet_robot_sample;
typedef char esu_packet_header_size_check[(sizeof(esu_packet_header) == 16) ? 1 : -1];
typedef char esu_packet_stabilizer_size_check[(sizeof(esu_packet_stabilizer_sample) == 104) ? 1 : -1];
typedef char esu_packet_robot_size_check[(sizeof(esu_packet_robot_sample) == 112) ? 1 : -1];
"""
