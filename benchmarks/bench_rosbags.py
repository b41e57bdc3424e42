"""Log reading against rosbags: ``read_log`` vs rosbags' ``AnyReader`` + per-message ``deserialize``.

Same file, same run: a ``--seconds`` (default 60) 5 kHz stabilizer log written with ``LogWriter``
(synthetic frames), read by

* ``logging_io.read_log`` (the stabilizer channel into a DataFrame), best of 3, and
* rosbags (an independent ROS 2 bag / MCAP reader): ``AnyReader.messages()`` + ``deserialize`` per
  message into column lists (how one reads such a file with rosbags), once,

and every value compared (identical, not approximately). Prints rows/s of both and their ratio.
Run: ``.venv/bin/python benchmarks/bench_rosbags.py [--seconds 60]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from logging_io import SCHEMAS, TOPIC_STABILIZER, LogWriter, read_log
from logging_io.synthetic import synthetic_frames


def _rosbags_read(path: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader

    fields = SCHEMAS[TOPIC_STABILIZER].fields
    cols: dict[str, list] = {f.name: [] for f in fields}
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == TOPIC_STABILIZER]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            for f in fields:
                cols[f.name].append(getattr(msg, f.name))
    return cols


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="log length [s] (default 60)")
    args = ap.parse_args(argv)
    frames = synthetic_frames(args.seconds, np.random.default_rng(0), truth=False)[TOPIC_STABILIZER]
    n = len(frames["log_time_ns"])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        with LogWriter(path, {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": 0}) as w:
            w.write_stabilizer(frames)
        read_log(path, topics=[TOPIC_STABILIZER])  # warm: imports, page cache
        times = []
        for _ in range(3):
            t = time.perf_counter()
            df = read_log(path, topics=[TOPIC_STABILIZER]).stabilizer
            times.append(time.perf_counter() - t)
        t_ours = min(times)
        t = time.perf_counter()
        cols = _rosbags_read(path)
        t_peer = time.perf_counter() - t
    same = all(
        np.array_equal(np.asarray(v).astype(df[c].dtype), df[c].to_numpy()) for c, v in cols.items() if c in df.columns
    )
    load = os.getloadavg()
    print(
        f"{args.seconds:g} s stabilizer log at 5 kHz = {n} messages; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    print(f"  ours  read_log (best of 3):                       {t_ours:7.3f} s  {n / t_ours / 1e6:6.2f} M rows/s")
    print(
        f"  rosbags AnyReader + deserialize per message:     {t_peer:7.3f} s  {n / t_peer / 1e6:6.3f} M rows/s"
        f"  -> read_log is {t_peer / t_ours:,.0f}x faster; values identical: {'yes' if same else 'NO'}"
    )


if __name__ == "__main__":
    main()
