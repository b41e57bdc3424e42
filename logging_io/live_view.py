"""Live view of a recording in Foxglove, through foxglove-sdk (optional extra ``foxglove``).

:class:`LiveView` runs foxglove-sdk's WebSocket server (loopback by default) and publishes what
the recorder writes as JSON channels: ``/esu/stabilizer`` decimated (every ``every``-th sample,
500 Hz by default: enough to watch signals up to ~200 Hz, little CPU), ``/robot/state`` with every
state, and ``/esu/recorder`` with the status line's numbers. Foxglove connects with *Open
connection* -> *Foxglove WebSocket* ``ws://127.0.0.1:8765``. The log file itself is unaffected.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from logging_io.importers.errors import missing_extra
from logging_io.packet import KIND_ROBOT, KIND_STABILIZER

__all__ = ["require_foxglove", "LiveView", "STABILIZER_FIELDS"]

STABILIZER_FIELDS = ("counter", "x_l", "x_r", "i_des_l", "i_des_r", "i_meas_l", "i_meas_r", "tau_d", "phi_d",
                     "exc_l", "exc_r", "mode")


def require_foxglove() -> Any:
    """The ``foxglove`` module of foxglove-sdk, or :class:`~logging_io.importers.MissingExtraError`."""
    try:
        import foxglove
    except ImportError:
        raise missing_extra("foxglove-sdk", "foxglove", "the live Foxglove view (--foxglove)") from None
    return foxglove


def _schema(fields: dict[str, str]) -> dict[str, Any]:
    return {"type": "object", "properties": {k: {"type": v} for k, v in fields.items()}}


class LiveView:
    """Publish recorded samples to Foxglove while recording.

    Parameters
    ----------
    host, port : str, int
        Where the WebSocket server listens (``port=0``: a free port, see :attr:`port`).
    every : int
        Publish every ``every``-th stabilizer sample.
    context : foxglove.Context, optional
        The SDK context to log into (default: the SDK's default context).
    serve : bool
        Start the WebSocket server (False: only log into ``context``, e.g. to an MCAP sink in tests).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, every: int = 10, context: Any = None,
                 serve: bool = True) -> None:
        fg = require_foxglove()
        self.every = max(int(every), 1)
        self.server = fg.start_server(host=host, port=port, context=context, name="esu record") if serve else None
        kw = {} if context is None else {"context": context}
        number = {f: ("integer" if f in ("counter", "mode") else "number") for f in STABILIZER_FIELDS}
        self._stab = fg.Channel("/esu/stabilizer", schema=_schema(number), message_encoding="json", **kw)
        self._robot = fg.Channel("/robot/state", schema={"type": "object", "properties": {
            "controller_time": {"type": "number"}, "q": {"type": "array", "items": {"type": "number"}},
            "tcp_pose": {"type": "array", "items": {"type": "number"}}}}, message_encoding="json", **kw)
        self._status = fg.Channel("/esu/recorder", schema=_schema({
            "elapsed_s": "number", "samples": "integer", "rate_hz": "number", "dropped": "integer",
            "reordered": "integer", "duplicates": "integer", "malformed": "integer", "queue_depth": "integer",
            "file_bytes": "integer"}), message_encoding="json", **kw)
        self._phase = 0

    @property
    def port(self) -> int | None:
        """The server's port (``None`` without a server)."""
        return None if self.server is None else int(self.server.port)

    def publish(self, kind: int, frame: dict[str, Any]) -> int:
        """Publish a ``LogWriter`` frame of ``kind`` (decimated for the stabilizer); returns messages sent."""
        ns = np.asarray(frame["log_time_ns"], dtype=np.int64)
        if kind == KIND_STABILIZER:
            idx = np.arange((-self._phase) % self.every, ns.size, self.every)
            self._phase = (self._phase + ns.size) % self.every
            cols = {f: np.asarray(frame[f])[idx].tolist() for f in STABILIZER_FIELDS}
            for j, k in enumerate(idx.tolist()):
                self._stab.log({f: cols[f][j] for f in STABILIZER_FIELDS}, log_time=int(ns[k]))
            return int(idx.size)
        if kind == KIND_ROBOT:
            ct = np.asarray(frame["controller_time"]).tolist()
            q, tcp = np.asarray(frame["q"]).tolist(), np.asarray(frame["tcp_pose"]).tolist()
            for k in range(ns.size):
                self._robot.log({"controller_time": ct[k], "q": q[k], "tcp_pose": tcp[k]}, log_time=int(ns[k]))
            return int(ns.size)
        return 0

    def status(self, st: Any, log_time_ns: int | None = None) -> None:
        """Publish a :class:`~logging_io.recorder.RecorderStatus`."""
        self._status.log({k: getattr(st, k) for k in ("elapsed_s", "samples", "rate_hz", "dropped", "reordered",
                                                      "duplicates", "malformed", "queue_depth", "file_bytes")},
                         log_time=log_time_ns)

    def close(self) -> None:
        """Stop the server."""
        if self.server is not None:
            self.server.stop()
            self.server = None
