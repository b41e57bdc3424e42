"""The Foxglove live view (foxglove-sdk): what it publishes, decimated, and its server on loopback."""

from __future__ import annotations

import socket
import threading

import numpy as np
import pytest

from logging_io import read_log
from logging_io.packet import KIND_STABILIZER, frame_to_samples, samples_to_frame
from logging_io.synthetic import synthetic_frames

foxglove = pytest.importorskip("foxglove")


def _frame(n: int):
    stab = synthetic_frames(n / 5000.0, np.random.default_rng(2), truth=False)["/esu/stabilizer"]
    return samples_to_frame(KIND_STABILIZER, frame_to_samples(KIND_STABILIZER, stab))


def test_published_samples_are_every_tenth_with_their_log_time(tmp_path):
    from logging_io.live_view import LiveView

    ctx = foxglove.Context()
    sink = foxglove.open_mcap(str(tmp_path / "live.mcap"), context=ctx)
    view = LiveView(every=10, context=ctx, serve=False)
    fr = _frame(1000)
    sent = view.publish(KIND_STABILIZER, {c: v[:333] for c, v in fr.items()})  # decimation runs on across calls
    sent += view.publish(KIND_STABILIZER, {c: v[333:] for c, v in fr.items()})
    sink.close()
    assert sent == 100
    got = read_log(tmp_path / "live.mcap").topics["/esu/stabilizer"]
    np.testing.assert_array_equal(got["log_time_ns"].to_numpy(), fr["log_time_ns"][::10])
    for f in ("x_l", "x_r", "i_meas_r", "exc_l"):
        np.testing.assert_array_equal(got[f].to_numpy(), fr[f][::10])
    np.testing.assert_array_equal(got["counter"].to_numpy(), fr["counter"][::10])


def test_recorder_feeds_the_live_view_and_its_server_listens_on_loopback(tmp_path):
    from logging_io.emulator import Emulator
    from logging_io.live_view import LiveView
    from logging_io.recorder import Recorder

    ctx = foxglove.Context()
    sink = foxglove.open_mcap(str(tmp_path / "live.mcap"), context=ctx)
    view = LiveView(host="127.0.0.1", port=0, every=5, context=ctx)
    with socket.create_connection(("127.0.0.1", view.port), timeout=5):
        pass  # the WebSocket server accepts connections
    stab = synthetic_frames(1.0, np.random.default_rng(3), truth=False)["/esu/stabilizer"]
    ready, out = threading.Event(), {}
    rec = Recorder(tmp_path / "run.mcap", port=0, idle_timeout_s=0.5, live_view=view, status_interval_s=0.2,
                   on_ready=lambda a: (out.update(port=a[1]), ready.set()))
    th = threading.Thread(target=lambda: out.update(result=rec.run()))
    th.start()
    assert ready.wait(30)
    Emulator(stab, None, port=out["port"]).run()
    th.join(60)
    sink.close()
    assert view.server is None  # closed with the recording
    live = read_log(tmp_path / "live.mcap")
    np.testing.assert_array_equal(live.topics["/esu/stabilizer"]["x_l"].to_numpy(), np.asarray(stab["x_l"])[::5])
    status = live.topics["/esu/recorder"]
    assert len(status) >= 2 and status["dropped"].max() == 0
