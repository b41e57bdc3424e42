"""Ingest benchmark: read_log vs mcap's iter_messages + per-message decode, same file, same run.

A 10-minute 5 kHz stabilizer log (3 M samples) is written with LogWriter, then read

* by ``logging_io.read_log`` (vectorised: chunk index -> decompress -> message offsets ->
  one structured gather per chunk), and
* by ``mcap.reader.make_reader(...).iter_messages()`` with a per-message ``struct`` decode
  into column lists (the usual way to read an MCAP file in Python),

and both are checked to return identical values (and read_log the values written). Two logs:
a realistic stabilizing run (quantized signals, zero setpoints) and an incompressible one
(random float64 everywhere). Prints rows/s, MB/s (file bytes), peak traced memory of read_log
against the size of the decoded arrays, and the ratios against the targets (>= 5 M rows/s,
>= 30x, peak <= 2x decoded). Also timed alone, to show where read_log's time goes: zstd
decompression of the chunks, allocating and filling arrays of the output's size, and the checks;
and read_log's first call in a new process, with and without numba's cache of its kernels.
The realistic log is also written at other zstd levels (3, -9, -25, -50) and read again: file
size against rows/s, the price of the rows/s target in compression.
Usage: ``python benchmarks/bench_ingest.py [--minutes 10] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
import tempfile
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np


def _frames(minutes: float, kind: str) -> dict[str, np.ndarray]:
    """Stabilizer samples of a stabilizing run.

    ``realistic``: sensors and currents quantized like a 16-bit ADC/DAC (sensor LSB 10 mm / 2**16
    = 0.15 um, current LSB 20 A / 2**16 = 0.3 mA), a 22 Hz platform vibration of a few um plus
    1 um noise, setpoints and excitation zero (as in a stabilizing run). ``random``: every float
    field random float64 (incompressible; the worst case for decompression).
    """
    from logging_io import TOPIC_STABILIZER
    from logging_io.synthetic import synthetic_frames

    rng = np.random.default_rng(0)
    frames = synthetic_frames(minutes * 60.0, rng, truth=False)[TOPIC_STABILIZER]
    if kind == "random":
        return frames
    n = len(frames["log_time_ns"])
    t = np.arange(n) / 5000.0
    q = lambda x, lsb: np.round(x / lsb) * lsb  # noqa: E731 - quantizer
    lsb_x, lsb_i = 10e-3 / 2**16, 20.0 / 2**16
    vib = 3e-6 * np.sin(2 * np.pi * 22.0 * t)
    frames["x_l"] = q(vib + rng.normal(0, 1e-6, n), lsb_x)
    frames["x_r"] = q(vib * 0.8 + rng.normal(0, 1e-6, n), lsb_x)
    for side in ("l", "r"):
        i_des = q(0.2 * np.sin(2 * np.pi * 14.0 * t) + rng.normal(0, 0.01, n), lsb_i)
        frames[f"i_des_{side}"] = i_des
        frames[f"i_meas_{side}"] = q(i_des + rng.normal(0, 0.003, n), lsb_i)
    for c in ("tau_d", "phi_d", "exc_l", "exc_r"):
        frames[c] = np.zeros(n)
    return frames


def _write(path: Path, frames: dict[str, np.ndarray], **kw) -> float:
    from logging_io import LogWriter

    n = len(frames["log_time_ns"])
    block = 5000  # 1 s blocks, as a recorder hands them over
    t = time.perf_counter()
    with LogWriter(path, {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": 0}, **kw) as w:
        for k in range(0, n, block):
            w.write_stabilizer({c: v[k:k + block] for c, v in frames.items()})
    return time.perf_counter() - t


def _read_toolkit(path: Path, workers: int | None = None):
    from logging_io import read_log

    return read_log(path, topics=["/esu/stabilizer"], workers=workers).stabilizer


def _threads(path: Path, repeat: int, t_floor: float, decoded: int, n: int) -> None:
    """The chunk pipeline: read_log with 1 and 2 threads, against the single-core decompression floor."""
    t1, _ = _best(lambda: _read_toolkit(path, 1), repeat)
    t2, _ = _best(lambda: _read_toolkit(path, 2), repeat)
    tracemalloc.start()
    _read_toolkit(path, 2)
    peak2 = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(f"  read_log workers=1           : {t1:7.3f} s  {n / t1 / 1e6:7.2f} M rows/s  ({t1 / t_floor:.2f} x the "
          "single-core decompression floor)")
    print(f"  read_log workers=2           : {t2:7.3f} s  {n / t2 / 1e6:7.2f} M rows/s  ({t2 / t_floor:.2f} x the "
          f"floor; 2-thread speed-up {t1 / t2:.2f} x; peak {peak2 / 1e6:.1f} MB = {peak2 / decoded:.2f} x decoded)")


def _read_with_threshold(path: Path, threshold: int):
    """read_log with the compiled decode and checks forced on (``threshold`` 0) or off (``2**62``:
    the numpy gather and field-by-field copies the reader used before them)."""
    import logging_io.checks
    import logging_io.reader

    saved = logging_io.reader.COMPILED_MIN_ROWS, logging_io.checks.COMPILED_MIN_ROWS
    logging_io.reader.COMPILED_MIN_ROWS = logging_io.checks.COMPILED_MIN_ROWS = threshold
    try:
        return _read_toolkit(path)
    finally:
        logging_io.reader.COMPILED_MIN_ROWS, logging_io.checks.COMPILED_MIN_ROWS = saved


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


def _decompress_only(path: Path) -> int:
    """Read and zstd-decompress every chunk (into one reused buffer, frame checksum verified, as
    read_log does), nothing else: the floor for any reader of the file."""
    import zstandard
    from mcap.reader import make_reader

    total = 0
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
        d = zstandard.ZstdDecompressor()
        out = memoryview(bytearray(max(ci.uncompressed_size for ci in chunks)))
        for ci in chunks:
            f.seek(ci.chunk_start_offset + ci.chunk_length - ci.compressed_size)
            reader = d.stream_reader(f.read(ci.compressed_size), read_across_frames=False)
            total += reader.readinto(out[:ci.uncompressed_size])
            reader.read(1)  # the end of the frame: zstd checks the checksum
    return total


def _write_columns(df) -> None:
    """Allocate and fill arrays of the decoded frame's dtypes and sizes, all alive at once (so
    each is fresh memory, as read_log's output is): what producing the output costs any reader
    (page faults and the writes), nothing else."""
    cols = [np.empty_like(df[c].to_numpy()) for c in df.columns]
    for a in cols:
        a.fill(1)


def _first_calls(path: Path) -> tuple[float, float]:
    """Wall time of ``read_log`` (default paths) in a new process: with an empty numba cache and
    again with the cache that run left (what every later CLI call pays). Below
    ``COMPILED_MIN_ROWS`` the read stays on numpy, so both calls should cost about the same."""
    import os
    import subprocess

    code = ("import time; t = time.perf_counter(); from logging_io import read_log; "
            f"read_log({str(path)!r}); print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        run = [float(subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True,
                                    text=True).stdout) for _ in range(2)]
    return run[0], run[1]


def _level_sweep(frames: dict[str, np.ndarray], tmp: Path, repeat: int, t_default: float, size_default: int,
                 floor_default: float, compiled_default: float) -> None:
    """The same log at other zstd levels: file size, decompression alone and read_log (default
    numpy path, and the compiled pass forced) side by side, to show what the rows/s target costs
    in compression on this machine."""
    from logging_io.writer import DEFAULT_ZSTD_LEVEL

    n = len(frames["log_time_ns"])
    print(f"  zstd level sweep (same samples; rows/s of read_log's default path / compiled pass forced; "
          f"level {DEFAULT_ZSTD_LEVEL} is LogWriter's default):")
    print(f"    {'level':>6} {'file MB':>8} {'of raw':>7} {'decompress':>11} {'read_log':>9} {'compiled':>9}")
    rows = []
    for level in (3, DEFAULT_ZSTD_LEVEL, -9, -25, -50):
        if level == DEFAULT_ZSTD_LEVEL:
            rows.append((level, size_default, floor_default, t_default, compiled_default))
            continue
        p = tmp / f"ingest_level{level}.mcap"
        _write(p, frames, zstd_level=level)
        t_read, _ = _best(lambda: _read_toolkit(p), repeat)
        t_comp, _ = _best(lambda: _read_with_threshold(p, 0), repeat)
        t_dec, _ = _best(lambda: _decompress_only(p), repeat)
        rows.append((level, p.stat().st_size, t_dec, t_read, t_comp))
        p.unlink()
    for level, size, t_dec, t_read, t_comp in rows:
        print(f"    {level:>6} {size / 1e6:8.1f} {size / (n * 132):7.0%} {n / t_dec / 1e6:9.2f} M {n / t_read / 1e6:7.2f} M "
              f"{n / t_comp / 1e6:7.2f} M")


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
    ap.add_argument("--skip-peer", action="store_true", help="do not run the (slow) per-message peer")
    args = ap.parse_args(argv)
    from logging_io.scatter import COMPILED_MIN_ROWS
    from logging_io.writer import DEFAULT_ZSTD_LEVEL

    warnings.simplefilter("error")  # a clean file must not warn
    load0 = " ".join(f"{x:.2f}" for x in os.getloadavg())
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("realistic", "random"):
            path = Path(tmp) / f"ingest_{kind}.mcap"
            frames = _frames(args.minutes, kind)
            n = len(frames["log_time_ns"])
            t_write = _write(path, frames)
            size = path.stat().st_size
            print(f"{kind} log: {args.minutes:g} min at 5 kHz = {n} stabilizer samples, {size / 1e6:.1f} MB on disk "
                  f"({size / (n * 132):.0%} of the raw records, zstd level {DEFAULT_ZSTD_LEVEL}; message indexes "
                  f"16 bytes a message); LogWriter: {t_write:.2f} s ({n / t_write / 1e6:.2f} M rows/s)")
            t_ours, df = _best(lambda: _read_toolkit(path), args.repeat)
            decoded = int(sum(df[c].to_numpy().nbytes for c in df.columns))
            for c, v in frames.items():
                assert np.array_equal(df[c].to_numpy(), v), c  # the values written, bit for bit
            del df
            tracemalloc.start()
            df = _read_toolkit(path)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            from logging_io.checks import run_checks

            t_checks, _ = _best(lambda: run_checks({"/esu/stabilizer": df}, {"fs_hz": 5000.0}), args.repeat)
            t_cols, _ = _best(lambda: _write_columns(df), args.repeat)
            t_floor, _ = _best(lambda: _decompress_only(path), args.repeat)
            print(f"  zstd decompression alone     : {t_floor:7.3f} s  {n / t_floor / 1e6:7.2f} M rows/s  "
                  f"(the floor for any reader; read_log takes {t_ours / t_floor:.2f} x that)")
            print(f"  writing the decoded columns  : {t_cols:7.3f} s  (fresh arrays of the output's size, filled once)")
            print(f"  checks alone (run_checks)    : {t_checks:7.3f} s  (on the decoded frame)")
            rest = t_ours - t_floor - t_cols - t_checks
            print(f"  read_log - the three above   : {rest:7.3f} s  (file reads, index handling, the decode kernel's own work)")
            _threads(path, args.repeat, t_floor, decoded, n)
            results[kind] = (t_ours, n, size, peak, decoded)
            print(f"  read_log (vectorised)        : {t_ours:7.3f} s  {n / t_ours / 1e6:7.2f} M rows/s  "
                  f"{size / t_ours / 1e6:8.1f} MB/s   peak {peak / 1e6:.1f} MB = {peak / decoded:.2f} x decoded "
                  f"({decoded / 1e6:.1f} MB)")
            if kind == "realistic":
                # the previous configuration in the same run: zstd level 3 chunks, numpy paths
                old = Path(tmp) / "ingest_level3.mcap"
                t_write3 = _write(old, frames, zstd_level=3)
                t_prev, prev = _best(lambda: _read_with_threshold(old, 2**62), args.repeat)
                assert all(np.array_equal(prev[c].to_numpy(), v) for c, v in frames.items())
                del prev
                t_floor3, _ = _best(lambda: _decompress_only(old), args.repeat)
                print(f"  same log at zstd level 3, numpy paths (the previous reader): {old.stat().st_size / 1e6:.1f} MB, "
                      f"LogWriter {t_write3:.2f} s; read_log {t_prev:.3f} s = {n / t_prev / 1e6:.2f} M rows/s, "
                      f"decompression alone {t_floor3:.3f} s: now {t_prev / t_ours:.2f} x faster")
                _read_with_threshold(path, 0)  # load the compiled kernels once (warm, as in a long session)
                t_comp, _ = _best(lambda: _read_with_threshold(path, 0), args.repeat)
                print(f"  read_log, compiled pass forced (warm; default only from {COMPILED_MIN_ROWS / 1e6:g} M rows): "
                      f"{t_comp:.3f} s = {n / t_comp / 1e6:.2f} M rows/s")
                _level_sweep(frames, Path(tmp), args.repeat, t_ours, size, t_floor, t_comp)
                t_cold, t_cached = _first_calls(path)
                print(f"  read_log in a new process    : {t_cold:7.3f} s with an empty numba cache, "
                      f"{t_cached:.3f} s with the cache (imports included; what one CLI call pays)")
            if kind == "realistic" and not args.skip_peer:
                t_peer, peer = _best(lambda: _read_mcap_per_message(path), 1)
                assert len(peer["log_time_ns"]) == n
                for c in ("log_time_ns", "counter", "x_l", "x_r", "i_meas_l", "exc_r", "mode"):
                    assert np.array_equal(df[c].to_numpy(), peer[c].astype(df[c].dtype)), c
                results["peer"] = t_peer
                print(f"  mcap iter_messages + struct  : {t_peer:7.3f} s  {n / t_peer / 1e6:7.2f} M rows/s  "
                      f"{size / t_peer / 1e6:8.1f} MB/s")
            del df, frames

    t_ours, n, _size, peak, decoded = results["realistic"]
    print("summary (realistic log):")
    if "peer" in results:
        print(f"  speed-up read_log / per-message : {results['peer'] / t_ours:7.1f} x   (target >= 30 x)")
    print(f"  rows/s of read_log              : {n / t_ours / 1e6:7.2f} M   (target >= 5 M; random data: "
          f"{results['random'][1] / results['random'][0] / 1e6:.2f} M)")
    print(f"  peak memory / decoded arrays    : {peak / decoded:7.2f}     (target <= 2)")
    print(f"  (load average before / after: {load0} / {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
