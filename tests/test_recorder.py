"""esu record / esu emulate over loopback: layout, exact values, counted faults, kills, SIGTERM, a full disk."""

from __future__ import annotations

import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from esu.errors import EsuError
from logging_io import read_log
from logging_io.clock import fit_clock
from logging_io.emulator import Emulator, EmulatorError, Faults, send_raw
from logging_io.packet import (
    KIND_STABILIZER, SAMPLE, PacketError, PacketVersionError, c_struct, decode, encode, frame_to_samples,
)
from logging_io.recorder import RECORDER_RECORD, Recorder
from logging_io.synthetic import synthetic_frames

ROOT = Path(__file__).resolve().parents[1]
STAB_COLS = ("log_time_ns", "counter", "x_l", "x_r", "i_des_l", "i_des_r", "i_meas_l", "i_meas_r", "tau_d", "phi_d",
             "exc_l", "exc_r", "mode")


def _frames(duration_s: float, seed: int = 0):
    fr = synthetic_frames(duration_s, np.random.default_rng(seed), truth=False)
    return fr["/esu/stabilizer"], fr["/robot/state"]


class _InProcess:
    """A Recorder on a free loopback port in a thread."""

    def __init__(self, path, **kw):
        self.ready = threading.Event()
        self.rec = Recorder(path, port=0, on_ready=self._ready, **kw)
        self.out: dict = {}
        self.thread = threading.Thread(target=self._run)
        self.thread.start()
        assert self.ready.wait(30)

    def _ready(self, addr):
        self.port = addr[1]
        self.ready.set()

    def _run(self):
        try:
            self.out["result"] = self.rec.run()
        except Exception as exc:  # noqa: BLE001 - handed to the test
            self.out["error"] = exc

    def join(self):
        self.thread.join(60)
        return self.out


def _assert_prefix(stab_read, stab_sent, n=None):
    n = len(stab_read) if n is None else n
    for c in STAB_COLS:
        np.testing.assert_array_equal(stab_read[c].to_numpy()[:n], np.asarray(stab_sent[c])[:n], err_msg=c)


# ---------------------------------------------------------------------------- layout
def test_packet_layout_is_the_c_struct(tmp_path):
    """A C program filling the shipped structs writes the bytes encode() produces."""
    cc = next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)
    if cc is None:
        pytest.skip("no C compiler on this machine")
    (tmp_path / "packet.h").write_text(c_struct())
    (tmp_path / "main.c").write_text(r"""
#include <stdio.h>
#include "packet.h"
int main(void) {
    esu_packet_header h = {ESU_PACKET_MAGIC, ESU_PACKET_VERSION, ESU_PACKET_KIND_STABILIZER, 4000000007u, 2,
                           sizeof(esu_packet_stabilizer_sample)};
    esu_packet_stabilizer_sample s[2];
    int k;
    for (k = 0; k < 2; ++k) {
        s[k].stamp_ns = 1700000000000000000ull + 200000ull * k; s[k].counter = 41 + k;
        s[k].x_l = 1.5e-5 * (k + 1); s[k].x_r = -2.25e-5; s[k].i_des_l = 0.125; s[k].i_des_r = -0.5;
        s[k].i_meas_l = 0.1; s[k].i_meas_r = -0.3; s[k].tau_d = 1e-6; s[k].phi_d = -2e-5;
        s[k].exc_l = 0.01 * k; s[k].exc_r = -0.01; s[k].mode = 3; s[k].reserved = 0;
    }
    fwrite(&h, sizeof h, 1, stdout); fwrite(s, sizeof s[0], 2, stdout);
    return 0;
}
""")
    exe = tmp_path / "pack"
    subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "main.c")], check=True,
                   capture_output=True)
    c_bytes = subprocess.run([str(exe)], capture_output=True, check=True).stdout
    s = np.zeros(2, SAMPLE[KIND_STABILIZER])
    s["stamp_ns"] = [1700000000000000000, 1700000000000200000]
    s["counter"] = [41, 42]
    s["x_l"] = [1.5e-5, 1.5e-5 * 2]
    for f, v in (("x_r", -2.25e-5), ("i_des_l", 0.125), ("i_des_r", -0.5), ("i_meas_l", 0.1), ("i_meas_r", -0.3),
                 ("tau_d", 1e-6), ("phi_d", -2e-5), ("exc_r", -0.01), ("mode", 3)):
        s[f] = v
    s["exc_l"] = [0.0, 0.01]
    assert c_bytes == encode(KIND_STABILIZER, 4000000007, s)
    dg = decode(c_bytes)
    assert dg.sequence == 4000000007 and dg.samples.tobytes() == s.tobytes()


def test_the_c_header_export_ships_the_packet_structs():
    from controller import ControllerConfig, DofControllerParams
    from controller.export import c_header

    p = DofControllerParams(kp=1.127e5, ki=3.54e6, g=4.73e10, omega_c=754.0, zeta_c=0.5)
    assert c_struct() in c_header(ControllerConfig(tau=p, phi=p))


@pytest.mark.parametrize("data, error, message", [
    (b"\x00" * 10, PacketError, "expected at least the 16-byte header"),
    (b"XXXX" + b"\x00" * 12, PacketError, "expected 0x50555345"),
    (None, PacketVersionError, "layout version 2; this toolkit reads version 1"),
    ("short", PacketError, r"expected 16 \+ 2 x 104 = 224 bytes"),
    ("kind", PacketError, "packet kind 9"),
])
def test_malformed_datagrams_are_refused(data, error, message):
    s = frame_to_samples(KIND_STABILIZER, {c: np.asarray(v)[:2] for c, v in _frames(0.01)[0].items()})
    good = encode(KIND_STABILIZER, 1, s)
    if data is None:
        data = encode(KIND_STABILIZER, 1, s, version=2)
    elif data == "short":
        data = good[:-1]
    elif data == "kind":
        data = good[:6] + b"\x09\x00" + good[8:]
    with pytest.raises(error, match=message) as exc:
        decode(data)
    assert isinstance(exc.value, EsuError) and isinstance(exc.value, ValueError)


def test_clock_fit_recovers_offset_and_drift():
    """h = s + o + r (s - s0) + latency (>= 0): the lower envelope gives o and r."""
    rng = np.random.default_rng(5)
    s = 10**9 * 3 + np.arange(0, 60_000_000_000, 2_000_000, dtype=np.int64)  # 60 s, one pair per 2 ms
    o, r = 1.7e18, 25e-6
    h = s + np.rint(o + r * (s - s[0]) + 50_000 + rng.exponential(300_000, s.size)).astype(np.int64)
    fit = fit_clock(s, h)
    assert fit.windows == 60 and fit.source0_ns == s[0]
    assert abs(fit.drift - r) < 1e-7  # 0.1 ppm of 25 ppm
    assert abs(fit.offset_ns - (o + 50_000)) < 5_000  # the minimum latency (50 us) is part of the offset


# ---------------------------------------------------------------------------- in-process, loopback
def test_recorded_run_is_bit_exact_with_no_drops(tmp_path):
    """10 s at 5 kHz (1000 datagrams of 10 samples) + 500 Hz robot states, real rate."""
    stab, robot = _frames(10.0, seed=1)
    rec = _InProcess(tmp_path / "run.mcap", idle_timeout_s=1.0)
    sent = Emulator(stab, robot, port=rec.port).run()
    out = rec.join()
    assert "error" not in out, out.get("error")
    res = out["result"]
    assert res.streams["stabilizer"] == {"received": 5000, "accepted": 5000, "dropped": 0, "reordered": 0,
                                         "duplicates": 0, "late": 0}
    assert res.samples == {"stabilizer": 50_000, "robot": 5000} and sent.samples["stabilizer"] == 50_000
    log = read_log(tmp_path / "run.mcap", salvage=False)
    assert len(log.stabilizer) == 50_000
    _assert_prefix(log.stabilizer, stab)
    for c in ("log_time_ns", "controller_time", *(f"q_{k}" for k in range(6)), *(f"tcp_pose_{k}" for k in range(6))):
        np.testing.assert_array_equal(log.robot[c].to_numpy(), np.asarray(robot[c]), err_msg=c)
    assert not [f for f in log.checks.findings if f.kind in ("dropped_samples", "salvage")]
    meta = log.metadata[RECORDER_RECORD]
    assert '"dropped": 0' in meta["json"] and log.config["recorder"]["layout_version"] == 1
    assert log.config["recorder"]["port"] == rec.port  # the port bound, not the 0 asked for


def test_injected_loss_reorder_duplication_and_garbage_are_counted_exactly(tmp_path):
    stab, _ = _frames(4.0, seed=2)
    n_dg = 2000
    faults = Faults.random(n_dg, np.random.default_rng(3), drop=0.02, duplicate=0.02, swap=0.02)
    faults = Faults(faults.drop, faults.duplicate, faults.swap, malformed_every=97)
    rec = _InProcess(tmp_path / "faults.mcap", idle_timeout_s=1.0)
    sent = Emulator(stab, None, port=rec.port, speed=4.0, faults=faults).run()
    out = rec.join()
    res = out["result"]
    st = res.streams["stabilizer"]
    assert (st["dropped"], st["duplicates"], st["reordered"], st["late"]) == (
        len(faults.drop), len(faults.duplicate), len(faults.swap), 0)
    assert res.malformed == sent.malformed > 0 and "ESUP" in res.malformed_examples[0]
    log = read_log(tmp_path / "faults.mcap", salvage=False)
    keep = np.ones(stab["counter"].shape[0], bool)
    for d in faults.drop:
        keep[d * 10:(d + 1) * 10] = False
    expect = {c: np.asarray(v)[keep] for c, v in stab.items()}
    _assert_prefix(log.stabilizer, expect, n=int(keep.sum()))
    assert len(log.stabilizer) == keep.sum()
    drops = [f for f in log.checks.findings if "dropped" in f.message]
    assert drops and f"{10 * len(faults.drop)} samples dropped" in drops[0].message
    rec_f = {(f.severity, f.count) for f in log.checks.of_kind("recorder")}  # the recorder's counts, in the checks
    assert rec_f == {("error", len(faults.drop)), ("info", len(faults.swap)), ("info", len(faults.duplicate)),
                     ("warning", sent.malformed)}


def test_a_wrong_layout_version_is_an_error(tmp_path):
    stab, _ = _frames(0.2)
    rec = _InProcess(tmp_path / "v2.mcap", idle_timeout_s=0.5)
    Emulator(stab, None, port=rec.port, speed=0, version=2).run()
    out = rec.join()
    assert isinstance(out.get("error"), PacketVersionError)
    assert "layout version 2; this toolkit reads version 1" in str(out["error"])
    assert not (tmp_path / "v2.mcap").exists()


def test_malformed_only_input_is_counted_and_writes_nothing(tmp_path):
    rec = _InProcess(tmp_path / "junk.mcap", idle_timeout_s=0.3)
    send_raw([b"", b"hello", b"ESUP\x01\x00\x01\x00" + bytes(8), b"ESUP\x07\x00" + bytes(10)], port=rec.port)
    res = rec.join()["result"]
    assert (res.malformed, res.wrong_version) == (3, 1) and res.samples == {"stabilizer": 0, "robot": 0}
    assert "sample_bytes 0 for kind 1; expected 104" in res.malformed_examples[2]


def test_emulator_streams_to_loopback_only():
    stab, _ = _frames(0.01)
    with pytest.raises(EmulatorError, match="not a loopback address; expected 127.0.0.1"):
        Emulator(stab, None, host="192.0.2.1")


# ---------------------------------------------------------------------------- the CLI recorder as a process
def _start_recorder(path: Path, *extra: str, preexec=None) -> tuple[subprocess.Popen, int]:
    code = "import sys; from esu.cli.main import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, "record", str(path), "--port", "0", "--quiet", *extra],
                            cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, preexec_fn=preexec)
    seen = []
    for _ in range(20):
        seen.append(proc.stderr.readline())
        m = re.search(r"listening on 127\.0\.0\.1:(\d+)", seen[-1])
        if m:
            return proc, int(m.group(1))
        if not seen[-1]:
            break
    proc.kill()
    raise AssertionError("the recorder did not start: " + "".join(seen))


def test_sigkill_loses_at_most_1_1_s_and_keeps_an_exact_prefix(tmp_path):
    """10 kills at random moments: the salvaged file is an exact prefix of what was sent, short by <= 1.1 s."""
    stab, _ = _frames(3.0, seed=4)
    rng = np.random.default_rng(11)
    losses = []
    for trial in range(10):
        path = tmp_path / f"kill{trial}.mcap"
        proc, port = _start_recorder(path)
        em = Emulator(stab, None, port=port)
        th = threading.Thread(target=em.run)
        th.start()
        time.sleep(rng.uniform(0.3, 1.6))
        last_sent = em.result.last_sample
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        em.stop()
        th.join()
        n = 0  # killed before the first chunk: the file may hold no samples (or not exist) yet
        if path.exists() and path.stat().st_size > 0:
            with _quiet():
                log = read_log(path)
            if "/esu/stabilizer" in log.topics:
                n = len(log.stabilizer)
                _assert_prefix(log.stabilizer, stab, n)
        losses.append((last_sent + 1 - n) / 5000.0)
    print("SIGKILL losses [s]:", [round(x, 3) for x in losses])
    assert max(losses) <= 1.1, losses


class _quiet:
    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore")

    def __exit__(self, *exc):
        self._w.__exit__(*exc)


def test_sigterm_gives_a_complete_file(tmp_path):
    stab, robot = _frames(1.5, seed=6)
    path = tmp_path / "term.mcap"
    proc, port = _start_recorder(path)
    sent = Emulator(stab, robot, port=port).run()
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "stopped by SIGTERM" in out
    log = read_log(path, salvage=False)  # summary, indexes, footer: a complete file
    assert len(log.stabilizer) == sent.samples["stabilizer"] == 7500 and len(log.robot) == 750
    _assert_prefix(log.stabilizer, stab)
    assert '"stopped_by": "SIGTERM"' in log.metadata[RECORDER_RECORD]["json"]


def test_a_full_disk_stops_with_a_clear_message_and_a_readable_file(tmp_path):
    """The file may grow to 400 kB (RLIMIT_FSIZE: writes beyond fail with EFBIG, as on a full disk)."""
    stab, _ = _frames(4.0, seed=7)
    path = tmp_path / "full.mcap"
    limit = 400_000

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc, port = _start_recorder(path, preexec=cap)
    em = Emulator(stab, None, port=port)
    th = threading.Thread(target=em.run)
    th.start()
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        em.stop()
        th.join()
    assert proc.returncode == 2, (out, err)
    assert "the disk is full (File too large)" in err and "holds what was written before" in err
    assert os.path.getsize(path) <= limit
    with _quiet():
        log = read_log(path)
    assert len(log.stabilizer) > 1000
    _assert_prefix(log.stabilizer, stab)


def test_esu_emulate_cli_streams_a_shipped_dataset_with_faults(tmp_path, capsys):
    import json

    from esu.cli.main import main

    rec = _InProcess(tmp_path / "cli.mcap", idle_timeout_s=0.7)
    assert main(["emulate", "ident_open_pose_a", "--port", str(rec.port), "--duration-s", "1", "--speed", "4",
                 "--drop", "0.05", "--duplicate", "0.05", "--seed", "3", "--json"]) == 0
    sent = json.loads(capsys.readouterr().out)
    st = rec.join()["result"].streams["stabilizer"]
    assert (st["dropped"], st["duplicates"]) == (sent["faults"]["dropped"], sent["faults"]["duplicated"])
    assert sent["faults"]["dropped"] == 25 and sent["samples"]["stabilizer"] == 5000
    assert main(["emulate", "--synthetic", "1", "--host", "192.0.2.7"]) == 2
    assert "not a loopback address" in capsys.readouterr().err


class _FakeRtde:
    """ur-rtde's receive interface stand-in: a 500 Hz controller clock c = (h - h1) (1 + r) on the host clock h,
    joint values that are functions of c (so the test knows what each state must hold)."""

    def __init__(self, drift: float):
        self.h1, self.r = time.time_ns() - 7_000_000_000, drift

    def getTimestamp(self):  # noqa: N802 - ur-rtde's name
        c = (time.time_ns() - self.h1) * (1 + self.r) * 1e-9
        return np.floor(c / 0.002) * 0.002  # a new state every 2 ms

    def getActualQ(self):  # noqa: N802
        c = self.getTimestamp()
        return [np.sin(c + k) for k in range(6)]

    def getActualTCPPose(self):  # noqa: N802
        c = self.getTimestamp()
        return [0.1 * k + 1e-3 * c for k in range(6)]


def test_rtde_states_are_recorded_on_the_target_clock(tmp_path):
    """Robot states from an RTDE interface: values kept, mapped onto the target clock, the drift fitted."""
    from logging_io.rtde_source import RtdeSource

    stab, _ = _frames(3.5, seed=9)
    fake = _FakeRtde(drift=500e-6)
    rec = _InProcess(tmp_path / "rtde.mcap", idle_timeout_s=0.5, robot_source=RtdeSource("robot", interface=fake))
    wall_minus_mono = time.time_ns() - int(time.monotonic() * 1e9)
    sent = Emulator(stab, None, port=rec.port).run()
    res = rec.join()["result"]
    log = read_log(tmp_path / "rtde.mcap", salvage=False)
    r = log.robot
    c = r["controller_time"].to_numpy()
    assert len(r) > 500 and np.all(np.diff(c) > 0)
    for k in range(6):  # each state's values are those the interface gave at its timestamp
        np.testing.assert_allclose(r[f"q_{k}"].to_numpy(), np.sin(c + k), rtol=0, atol=1e-12)
    # truth: state c became current at host wall time h = h1 + c / (1 + r); the target stamped t0_stamp at
    # wall time t0 and counts host time from there
    h = fake.h1 + c * 1e9 / (1 + fake.r)
    t0_wall = sent.t0_monotonic * 1e9 + wall_minus_mono
    t0_stamp = int(np.asarray(stab["log_time_ns"])[9])  # the first datagram's newest sample
    truth = t0_stamp + (h - t0_wall)
    err = r["log_time_ns"].to_numpy() - truth
    assert abs(np.median(err)) < 3e6, np.median(err)  # [ns]: latencies of both streams, poll period 1 ms
    fit = res.clocks["robot_rtde"]
    print(f"RTDE map error median {np.median(err) / 1e6:.3f} ms, max {np.abs(err).max() / 1e6:.3f} ms; "
          f"drift {fit['drift'] * 1e6:.1f} ppm (truth {(1 / (1 + fake.r) - 1) * 1e6:.1f})")
    assert abs(fit["drift"] - (1 / (1 + fake.r) - 1)) < 150e-6, fit  # -500 ppm, seen over ~3 s


def test_clock_envelope_gives_the_fit_of_all_pairs():
    from logging_io.clock import ClockEnvelope

    rng = np.random.default_rng(8)
    s = np.arange(0, 20_000_000_000, 2_000_000, dtype=np.int64) + 123
    h = s + np.rint(5e9 + 30e-6 * (s - s[0]) + rng.exponential(200_000, s.size)).astype(np.int64)
    env = ClockEnvelope()
    for a, b in zip(s.tolist(), h.tolist()):
        env.add(a, b)
    a, b = env.fit(), fit_clock(s, h)
    assert (a.source0_ns, a.offset_ns, a.drift, a.residual_ns, a.windows) == (
        b.source0_ns, b.offset_ns, b.drift, b.residual_ns, b.windows)
