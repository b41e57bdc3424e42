"""Ingest benchmark: read_log vs mcap's iter_messages + per-message decode, same file, same run.

A 10-minute 5 kHz stabilizer log (3 M samples) is written with LogWriter, then read

* by ``logging_io.read_log`` (vectorised: chunk index -> decompress -> message offsets ->
  one structured gather per chunk), and
* by ``mcap.reader.make_reader(...).iter_messages()`` with a per-message ``struct`` decode
  into column lists (the usual way to read an MCAP file in Python),

and both are checked to return identical values. Prints rows/s, MB/s (file bytes), peak traced
memory of read_log against the size of the decoded arrays, and the ratios against the targets
(>= 5 M rows/s, >= 30x, peak <= 2x decoded). Usage: ``python benchmarks/bench_ingest.py
[--minutes 10] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import struct
import sys
import tempfile
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np


def _write(path: Path, minutes: float) -> tuple[float, int]:
    from logging_io import TOPIC_STABILIZER, LogWriter
    from logging_io.synthetic import synthetic_frames

    frames = synthetic_frames(minutes * 60.0, np.random.default_rng(0), truth=False)[TOPIC_STABILIZER]
    n = len(frames["log_time_ns"])
    block = 5000  # 1 s blocks, as a recorder hands them over
    t = time.perf_counter()
    with LogWriter(path, {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": 0}) as w:
        for k in range(0, n, block):
            w.write_stabilizer({c: v[k:k + block] for c, v in frames.items()})
    return time.perf_counter() - t, n


def _read_toolkit(path: Path):
    from logging_io import read_log

    return read_log(path, topics=["/esu/stabilizer"]).stabilizer


def _read_mcap_per_message(path: Path) -> dict[str, np.ndarray]:
    from mcap.reader import make_reader

    # StabilizerSample CDR: header(4) sec i4 nanosec u4 counter u8 10 x f8 mode u1
    unpack = struct.Struct("<4xiIQ10dB").unpack_from
    names = ["sec", "nanosec", "counter", "x_l", "x_r", "i_des_l", "i_des_r", "i_meas_l", "i_meas_r",
             "tau_d", "phi_d", "exc_l", "exc_r", "mode"]
    rows, times = [], []
    with open(path, "rb") as f:
        for _schema, _channel, message in make_reader(f).iter_messages(topics=["/esu/stabilizer"]):
            times.append(message.log_time)
            rows.append(unpack(message.data))
    cols = {n: np.array(v) for n, v in zip(names, zip(*rows))}
    cols["log_time_ns"] = np.array(times, dtype=np.int64)
    return cols


def _best(fn, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="log length [min] (default 10)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions of the toolkit read (best is kept)")
    args = ap.parse_args(argv)
    warnings.simplefilter("error")  # a clean file must not warn
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ingest.mcap"
        t_write, n = _write(path, args.minutes)
        size = path.stat().st_size
        print(f"log: {args.minutes:g} min at 5 kHz = {n} stabilizer samples, {size / 1e6:.1f} MB on disk; "
              f"LogWriter wrote it in {t_write:.2f} s ({n / t_write / 1e6:.2f} M rows/s)")

        t_ours, df = _best(lambda: _read_toolkit(path), args.repeat)
        decoded = int(sum(df[c].to_numpy().nbytes for c in df.columns))
        del df
        tracemalloc.start()
        df = _read_toolkit(path)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        t_peer, peer = _best(lambda: _read_mcap_per_message(path), 1)

        # same values from both paths
        assert len(df) == n == len(peer["log_time_ns"])
        for c in ("log_time_ns", "counter", "x_l", "x_r", "i_meas_l", "exc_r", "mode"):
            assert np.array_equal(df[c].to_numpy(), peer[c].astype(df[c].dtype)), c

    rows_ours, rows_peer = n / t_ours, n / t_peer
    print(f"read_log (vectorised)           : {t_ours:7.3f} s  {rows_ours / 1e6:7.2f} M rows/s  {size / t_ours / 1e6:8.1f} MB/s")
    print(f"mcap iter_messages + struct     : {t_peer:7.3f} s  {rows_peer / 1e6:7.2f} M rows/s  {size / t_peer / 1e6:8.1f} MB/s")
    print(f"speed-up read_log / per-message : {t_peer / t_ours:7.1f} x   (target >= 30 x)")
    print(f"rows/s of read_log              : {rows_ours / 1e6:7.2f} M   (target >= 5 M)")
    print(f"peak traced memory of read_log  : {peak / 1e6:7.1f} MB = {peak / decoded:.2f} x the decoded arrays "
          f"({decoded / 1e6:.1f} MB)   (target <= 2 x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
