"""Recorder over loopback (esu record <- esu emulate) and foreign-MCAP import speed.

1. ``esu record`` as its own process receives ``--duration-s`` (default 600 s = 10 min) of
   synthetic 5 kHz samples streamed at real rate by the emulator in this process (10 samples per
   datagram, 500 datagrams/s, plus 500 Hz robot states). Reported: datagrams dropped / reordered /
   duplicated (the recorder's counts, which must be 0 on loopback), the recorder's CPU time as a
   percentage of the wall time (from ``wait4``), latency from datagram to disk (a watcher polls
   the file size every 5 ms; a chunk's latency is the time the file grew past the chunk minus the
   send time of its newest and oldest sample), the file size and bytes per sample, and whether
   the file is bit-exact.
2. Import of a ROS 2 bag (one custom message per 5 kHz sample, ``--bag-s`` seconds) with
   ``esu convert`` (``import_file``) against iterating the same bag with mcap-ros2-support's
   decoder per message (``iter_decoded_messages``) and collecting the same fields.

Run: ``.venv/bin/python benchmarks/bench_record.py [--quick] [--duration-s 600] [--bag-s 20]``.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))


def bench_recorder(duration_s: float, tmp: Path) -> None:
    from mcap.reader import make_reader

    from logging_io import read_log
    from logging_io.emulator import Emulator
    from logging_io.synthetic import synthetic_frames

    fr = synthetic_frames(duration_s, np.random.default_rng(0), truth=False)
    stab, robot = fr["/esu/stabilizer"], fr["/robot/state"]
    path = tmp / "recorded.mcap"
    code = "import sys; from esu.cli.main import main; sys.exit(main(sys.argv[1:]))"
    t_rec0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-c", code, "record", str(path), "--port", "0", "--quiet", "--json",
                             "--idle-timeout-s", "2"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    port = None
    for _ in range(20):
        m = re.search(r"listening on 127\.0\.0\.1:(\d+)", proc.stderr.readline())
        if m:
            port = int(m.group(1))
            break
    assert port is not None, "recorder did not start"
    growth: list[tuple[float, int]] = []
    done = threading.Event()

    def watch() -> None:
        last = -1
        while not done.is_set():
            try:
                size = path.stat().st_size
            except OSError:
                size = -1
            if size != last:
                growth.append((time.monotonic(), size))
                last = size
            time.sleep(0.005)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    em = Emulator(stab, robot, port=port)
    sent = em.run()
    t_send0 = sent.t0_monotonic  # when the first datagram was due; due times follow the stamps
    _pid, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - t_rec0
    proc.returncode = os.waitstatus_to_exitcode(status)
    out = proc.stdout.read()
    done.set()
    watcher.join()
    import json

    result = json.loads(out)
    cpu = usage.ru_utime + usage.ru_stime
    st = result["streams"]["stabilizer"]
    print(f"recorder: {duration_s:g} s at 5 kHz over loopback, {sent.datagrams['stabilizer']} + "
          f"{sent.datagrams['robot']} datagrams sent in {sent.wall_s:.1f} s")
    print(f"  dropped {st['dropped']}, reordered {st['reordered']}, duplicates {st['duplicates']}, late {st['late']}, "
          f"queue overflows {result['queue_overflows']}, malformed {result['malformed']}")
    print(f"  recorder CPU {cpu:.1f} s over {wall:.1f} s wall (start-up and the 2 s idle stop included) = {100 * cpu / wall:.1f} % of one core "
          f"(user {usage.ru_utime:.1f} s, system {usage.ru_stime:.1f} s, max RSS {usage.ru_maxrss / 1024:.0f} MB)")
    size = path.stat().st_size
    n = result["samples"]["stabilizer"]
    print(f"  file {size / 1e6:.1f} MB = {size / max(n, 1):.1f} bytes per stabilizer sample ({n} samples, "
          f"{result['samples']['robot']} robot states)")
    # latency datagram -> disk, per chunk: time the file grew past the chunk's end minus the send
    # times of its newest (smallest latency) and oldest (largest) samples
    stamp0 = int(np.asarray(stab["log_time_ns"])[0])
    with open(path, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    g_t = np.array([t for t, _ in growth])
    g_s = np.array([s for _, s in growth])
    lo, hi = [], []
    for c in chunks:
        end = c.chunk_start_offset + c.chunk_length
        k = int(np.argmax(g_s >= end)) if np.any(g_s >= end) else None
        if k is None:
            continue
        on_disk = g_t[k]
        lo.append(on_disk - (t_send0 + (c.message_end_time - stamp0) * 1e-9))
        hi.append(on_disk - (t_send0 + (c.message_start_time - stamp0) * 1e-9))
    lo_a, hi_a = np.array(lo), np.array(hi)
    print(f"  latency datagram -> disk over {len(lo)} chunks: newest sample of a chunk median {np.median(lo_a):.3f} s "
          f"(max {lo_a.max():.3f} s), oldest sample median {np.median(hi_a):.3f} s (max {hi_a.max():.3f} s); "
          f"target: a kill loses <= 1.1 s")
    log = read_log(path, salvage=False)
    exact = len(log.stabilizer) == len(stab["log_time_ns"]) and all(
        np.array_equal(log.stabilizer[c].to_numpy(), np.asarray(stab[c])) for c in stab)
    print(f"  file bit-exact against the samples sent: {exact}")


def bench_import(bag_s: float, tmp: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from foreign_bags import REPACK_MAPPING, repack_as_ros2_bag
    from logging_io import read_log
    from logging_io.importers import ImportOptions, import_file

    src = read_log(REPO / "datasets" / "data" / "ident_open_pose_a.mcap")
    # a bag_s-second run: the shipped 6 s run repeated with continuing stamps and counter
    reps = max(1, int(round(bag_s / 6.0)))
    stab = src.stabilizer
    period_ns = int(stab["log_time_ns"].iloc[-1] - stab["log_time_ns"].iloc[0]) + 200_000
    import pandas as pd

    parts = []
    for r in range(reps):
        p = stab.copy()
        p["log_time_ns"] = p["log_time_ns"] + r * period_ns
        p["counter"] = p["counter"] + r * len(stab)
        parts.append(p)

    class _Log:
        stabilizer = pd.concat(parts, ignore_index=True)
        robot = src.robot.iloc[:10]

    bag = tmp / "bag.mcap"
    t = time.perf_counter()
    repack_as_ros2_bag(_Log, bag)
    n = len(_Log.stabilizer)
    print(f"ROS 2 bag of {n} per-sample messages ({n / 5000:.0f} s at 5 kHz, {bag.stat().st_size / 1e6:.1f} MB) "
          f"written in {time.perf_counter() - t:.1f} s with mcap-ros2-support")
    mapping = {f: {"column": c, "unit": u} for f, (c, u) in REPACK_MAPPING.items() if not f.startswith(("q_", "tcp"))}
    t = time.perf_counter()
    imp = import_file(bag, mapping=mapping, options=ImportOptions(fs_hz=5000.0))
    t_esu = time.perf_counter() - t
    assert len(imp.stabilizer) == n
    fields = ("counter", "x_l", "x_r", "mode")
    t = time.perf_counter()
    cols: dict[str, list] = {f: [] for f in fields}
    cur: list = []
    with open(bag, "rb") as fh:
        for _s, _c, _m, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/rig/sample"]):
            for f in fields:
                cols[f].append(getattr(msg, f))
            cur.append(msg.currents[0])
    arrays = {f: np.array(v) for f, v in cols.items()}
    t_peer = time.perf_counter() - t
    assert np.array_equal(arrays["x_l"], imp.stabilizer["x_l"].to_numpy())
    print(f"import: esu convert (import_file, all 12 mapped fields) {t_esu:.2f} s = {n / t_esu / 1e3:.1f} k msgs/s; "
          f"mcap-ros2-support iter_decoded_messages collecting 5 fields {t_peer:.2f} s = {n / t_peer / 1e3:.1f} k msgs/s; "
          f"ratio peer / esu = {t_peer / t_esu:.2f} (esu faster when > 1)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 s recording, 6 s bag")
    ap.add_argument("--duration-s", type=float, default=600.0)
    ap.add_argument("--bag-s", type=float, default=30.0)
    ap.add_argument("--skip-record", action="store_true")
    ap.add_argument("--skip-import", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.duration_s, args.bag_s = 20.0, 6.0
    print(f"load average at start: {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as d:
        if not args.skip_import:
            bench_import(args.bag_s, Path(d))
        if not args.skip_record:
            bench_recorder(args.duration_s, Path(d))
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
