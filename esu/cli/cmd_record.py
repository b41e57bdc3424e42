"""``esu record OUT.mcap``: record the real-time target's UDP stream (packet layout 1) into an ESU log."""

from __future__ import annotations

import argparse
import signal
import sys

from esu.cli._options import FS_HZ, PORT, number, output_file
from esu.core.limits import DURATION_S_RANGE
from esu.core.rigconfig import DEFAULT_FS_HZ

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``esu record``."""
    parser.add_argument("output", metavar="OUT.mcap", type=output_file("OUT.mcap"), help="log to write (overwritten)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1; at the rig the interface facing the target)")
    parser.add_argument("--port", type=PORT, default=50_000, help="UDP port (default 50000; 0 = any free port)")
    parser.add_argument("--fs-hz", type=FS_HZ, default=DEFAULT_FS_HZ,
                        help=f"stabilizer sample rate [Hz] (default {DEFAULT_FS_HZ:g})")
    parser.add_argument("--config", metavar="RUN.json",
                        help="run configuration merged into esu.config (d_m, force constants, controller, ...)")
    parser.add_argument("--duration-s", type=number(float, *DURATION_S_RANGE, lo_open=True, unit="s"), help="stop after this many seconds")
    parser.add_argument("--idle-timeout-s", type=number(float, *DURATION_S_RANGE, lo_open=True, unit="s"),
                        help="stop when no datagram arrived for this long after the first one")
    parser.add_argument("--flush-interval-s", type=number(float, 0, 60, lo_open=True, unit="s"), default=0.5,
                        help="seconds between writes: each write flushes what was received as one chunk (default "
                             "0.5: a crash loses about that much)")
    parser.add_argument("--rtde", metavar="ROBOT_IP",
                        help="also record the robot over RTDE (needs the optional extra: pip install esu-toolkit[rtde])")
    parser.add_argument("--rtde-hz", type=number(float, 1, 1000, unit="Hz"), default=500.0,
                        help="RTDE output rate [Hz] (500 e-Series, 125 CB3; default 500)")
    parser.add_argument("--foxglove", action="store_true",
                        help="serve the signals live to Foxglove (ws://127.0.0.1:PORT; needs the optional extra: "
                             "pip install esu-toolkit[foxglove])")
    parser.add_argument("--foxglove-port", type=PORT, default=8765, help="port of the Foxglove server (default 8765)")
    parser.add_argument("--foxglove-every", type=number(int, 1, 10**6), default=10,
                        help="publish every N-th stabilizer sample to Foxglove (default 10 = 500 Hz)")
    parser.add_argument("--quiet", action="store_true", help="no live status line")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def _status_printer(tty: bool):
    def show(st) -> None:
        line = (f"rec {st.elapsed_s:7.1f} s  {st.rate_hz:7.0f} samples/s  {st.samples} samples  drops {st.dropped}  "
                f"reord {st.reordered}  dup {st.duplicates}  bad {st.malformed}  queue {st.queue_depth}"
                + (f" (overflow {st.queue_overflows})" if st.queue_overflows else "")
                + f"  {st.file_bytes / 1e6:.1f} MB")
        print(("\r" + line + "  ") if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)
    return show


def run(args: argparse.Namespace) -> int:
    """Record until SIGINT/SIGTERM, ``--duration-s`` or ``--idle-timeout-s``; print what was recorded."""
    from esu.cli._common import print_json
    from logging_io.recorder import Recorder

    if args.rtde:
        from logging_io.rtde_source import RtdeSource, require_ur_rtde

        require_ur_rtde()
        robot_source = RtdeSource(args.rtde, frequency_hz=args.rtde_hz)
    else:
        robot_source = None
    live_view = None
    if args.foxglove:
        from logging_io.live_view import LiveView

        live_view = LiveView(port=args.foxglove_port, every=args.foxglove_every)
        print(f"esu record: Foxglove live view on ws://127.0.0.1:{live_view.port}", file=sys.stderr, flush=True)
    config = _run_config(args.config, args.fs_hz) if args.config else {}
    rec = Recorder(
        args.output, host=args.host, port=args.port, config=config, fs_hz=args.fs_hz, duration_s=args.duration_s,
        idle_timeout_s=args.idle_timeout_s, flush_interval_s=args.flush_interval_s,
        status_interval_s=1.0 if sys.stderr.isatty() else 2.0,
        on_status=None if args.quiet else _status_printer(sys.stderr.isatty()),
        robot_source=robot_source, live_view=live_view,
        # not progress: the address (with --port 0 the only place the port is told), always on stderr
        on_ready=lambda a: print(f"esu record: listening on {a[0]}:{a[1]} -> {args.output} "
                                 "(Ctrl-C or SIGTERM to finish)", file=sys.stderr, flush=True),
    )
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: rec.stop(signal.Signals(signum).name))
    if hasattr(signal, "SIGXFSZ"):  # a file-size limit must fail the write (EFBIG), not kill the process
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    result = rec.run()
    if not args.quiet and sys.stderr.isatty():
        print(file=sys.stderr)
    if args.json:
        print_json(result.to_dict())
        return 0
    print(f"{args.output}: {result.samples.get('stabilizer', 0)} stabilizer samples, "
          f"{result.samples.get('robot', 0)} robot states, {result.duration_s:.1f} s, {result.file_bytes / 1e6:.2f} MB "
          f"(stopped by {result.stopped_by})")
    for name, st in result.streams.items():
        print(f"  {name}: {st['received']} datagrams, {st['dropped']} dropped, {st['reordered']} reordered, "
              f"{st['duplicates']} duplicates, {st['late']} late")
    if result.malformed or result.wrong_version or result.queue_overflows:
        print(f"  malformed {result.malformed}, wrong layout version {result.wrong_version}, "
              f"queue overflows {result.queue_overflows}")
    return 0


def _run_config(path: str, fs_hz: float) -> dict:
    """The ``--config`` file as a dict, read strictly and checked as the run configuration it joins."""
    from esu.core.jsonio import loads_object, read_text_file
    from esu.core.rigconfig import rig_config
    from logging_io.importers import SourceFileError

    what = f"the run configuration {path!r}"
    config = loads_object(read_text_file(path, "run configuration", SourceFileError), what, SourceFileError,
                          hint="d_m, force constants, controller, ...")
    kind = config.get("schema")
    if kind is not None and kind != "esu.config":
        raise SourceFileError(f"{what} is a {kind!r} file, not a run configuration; expected a JSON object of "
                              "esu.config keys (d_m, actuator_arm_m, force_constant_n_per_a, ...)")
    # checked as the config the recorder will write (its own fs_hz and source filled in)
    rig_config({**config, "fs_hz": config.get("fs_hz", fs_hz), "source": config.get("source", "rig")},
               error=SourceFileError)
    return config

