"""Robot state over UR's RTDE interface through ``ur-rtde`` (optional extra ``rtde``), for ``esu record``.

:class:`RtdeSource` polls ``rtde_receive.RTDEReceiveInterface`` (which receives in its own thread
at the requested frequency) from a thread of its own: every new controller timestamp gives one
state (``controller_time`` [s], ``actual_q`` [rad], ``actual_TCP_pose`` [m, rad]) with the host
time it was seen. The getters each return the newest state, so the timestamp is read again after
them and the state is read anew until both timestamps agree (no state mixes two packets). The recorder maps the states onto the target's clock
(:class:`RobotClockMap`) and fits both clocks against the host's at the end
(:func:`~logging_io.clock.fit_clock`), so the robot's offset and drift are recorded.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from logging_io.importers.errors import missing_extra

__all__ = ["require_ur_rtde", "RtdeSource", "RobotClockMap"]


def require_ur_rtde() -> Any:
    """The ``rtde_receive`` module of ur-rtde, or :class:`~logging_io.importers.MissingExtraError`."""
    try:
        import rtde_receive
    except ImportError:
        raise missing_extra("ur-rtde", "rtde", "recording the robot over RTDE (--rtde)") from None
    return rtde_receive


class RtdeSource:
    """Robot states from a UR controller.

    Parameters
    ----------
    host : str
        The robot controller's address.
    frequency_hz : float
        RTDE output rate (500 Hz e-Series, 125 Hz CB3).
    interface : object, optional
        Anything with ``getTimestamp()`` [s], ``getActualQ()`` and ``getActualTCPPose()`` (6 values
        each); default ``rtde_receive.RTDEReceiveInterface(host, frequency_hz)`` (needs ur-rtde).
    """

    def __init__(self, host: str, frequency_hz: float = 500.0, interface: Any = None) -> None:
        self.host, self.frequency_hz, self.interface = host, frequency_hz, interface
        self._states: list[tuple[float, list[float], list[float], int]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.torn = 0  # states skipped because the getters never agreed on one timestamp

    def start(self) -> None:
        """Connect (if no interface was given) and start polling."""
        if self.interface is None:
            self.interface = require_ur_rtde().RTDEReceiveInterface(self.host, self.frequency_hz)
        self._thread = threading.Thread(target=self._poll, name="esu-record-rtde", daemon=True)
        self._thread.start()

    def _poll(self) -> None:
        last = None
        period = 0.5 / self.frequency_hz  # twice the output rate: no state is missed
        iface = self.interface
        while not self._stop.is_set():
            ts = float(iface.getTimestamp())
            if ts != last:
                host_ns = time.time_ns()
                for _ in range(3):  # the getters each return the newest state: read until they agree
                    q, tcp = list(iface.getActualQ()), list(iface.getActualTCPPose())
                    again = float(iface.getTimestamp())
                    if again == ts:
                        break
                    ts, host_ns = again, time.time_ns()
                else:
                    self.torn += 1  # a new state kept arriving between the getters: this one is skipped
                    continue
                with self._lock:
                    self._states.append((ts, q, tcp, host_ns))
                last = ts
            time.sleep(period)

    def drain(self) -> list[tuple[float, list[float], list[float], int]]:
        """The states seen since the last call: ``(controller_time [s], q, tcp_pose, host_ns)``."""
        with self._lock:
            out, self._states = self._states, []
        return out

    def stop(self) -> None:
        """Stop polling (the interface is disconnected if it can be)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        disconnect = getattr(self.interface, "disconnect", None)
        if callable(disconnect):
            disconnect()


class RobotClockMap:
    """Robot controller time -> target clock, live: ``t = c + (h - c)_min - (h - s)_min``.

    ``(h - c)_min`` and ``(h - s)_min`` are the smallest host-minus-source differences seen so
    far for the robot and the target (the lowest-latency estimates of each clock's offset to the
    host); drift is not corrected live (it is fitted and recorded at the end). Mapped times are
    kept increasing (a later, smaller offset estimate never moves a state back before one written).
    """

    def __init__(self) -> None:
        self.robot_offset: int | None = None
        self.target_offset: int | None = None
        self.last_ns: int | None = None
        self.held_back = 0
        self.before_start = 0  # states mapped before the target's first sample (not written)

    def see_target(self, stamp_ns: int, host_ns: int) -> None:
        """A target datagram: newest sample stamp [ns] and its receive time [ns]."""
        d = host_ns - stamp_ns
        self.target_offset = d if self.target_offset is None else min(self.target_offset, d)

    def map(self, controller_ns: np.ndarray, host_ns: np.ndarray) -> np.ndarray | None:
        """Log times [ns] on the target clock, or ``None`` while no target datagram was seen."""
        d = int(np.min(host_ns - controller_ns))
        self.robot_offset = d if self.robot_offset is None else min(self.robot_offset, d)
        if self.target_offset is None:
            return None
        out = controller_ns + (self.robot_offset - self.target_offset)
        floor = -(2**63) if self.last_ns is None else self.last_ns + 1
        fixed = np.maximum.accumulate(np.maximum(out, floor))
        self.held_back += int(np.sum(fixed != out))
        self.last_ns = int(fixed[-1])
        return fixed
