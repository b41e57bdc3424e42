"""``esu emulate RUN``: stream a shipped or simulated run over UDP (loopback) as the real-time target would."""

from __future__ import annotations

import argparse
from pathlib import Path

from esu.cli._options import DURATION_S, PORT, SEED, number

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``esu emulate``."""
    parser.add_argument("run", metavar="RUN", nargs="?",
                        help="a shipped dataset name (e.g. ident_open_pose_a) or an ESU log (.mcap)")
    parser.add_argument("--synthetic", type=DURATION_S, metavar="DURATION_S",
                        help="stream DURATION_S seconds of synthetic 5 kHz samples instead of RUN")
    parser.add_argument("--seed", type=SEED, default=0, help="seed of --synthetic and of the injected faults")
    parser.add_argument("--port", type=PORT, default=50_000, help="UDP port of the recorder (default 50000)")
    parser.add_argument("--host", default="127.0.0.1", help="recorder address: loopback only (default 127.0.0.1)")
    parser.add_argument("--samples-per-datagram", type=number(int, 1, 1000), default=10, help="stabilizer samples per datagram (10)")
    parser.add_argument("--speed", type=number(float, 0, 1e6), default=1.0, help="multiple of real time (default 1; 0 = flat out)")
    parser.add_argument("--duration-s", type=DURATION_S, help="stream only the first DURATION_S seconds of RUN")
    parser.add_argument("--no-robot", action="store_true", help="do not stream the robot states")
    parser.add_argument("--drop", type=number(float, 0, 1), default=0.0, help="fraction of stabilizer datagrams not sent")
    parser.add_argument("--duplicate", type=number(float, 0, 1), default=0.0, help="fraction of stabilizer datagrams sent twice")
    parser.add_argument("--reorder", type=number(float, 0, 1), default=0.0,
                        help="fraction of stabilizer datagrams sent after their successor")
    parser.add_argument("--json", action="store_true", help="print what was sent as JSON")


def run(args: argparse.Namespace) -> int:
    """Stream the run and print what was sent."""
    import numpy as np

    from esu.cli._common import print_json, progress
    from logging_io.emulator import Emulator, EmulatorError, Faults

    if (args.run is None) == (args.synthetic is None):
        raise EmulatorError("expected either RUN (a dataset name or a log) or --synthetic DURATION_S; found "
                            + ("both" if args.run else "neither"))
    if args.synthetic is not None:
        from logging_io.synthetic import synthetic_frames

        if not args.synthetic > 0:
            raise EmulatorError(f"--synthetic expects a duration > 0 [s]; found {args.synthetic}")
        frames = synthetic_frames(args.synthetic, np.random.default_rng(args.seed), truth=False)
        stab, robot, name = frames["/esu/stabilizer"], frames["/robot/state"], f"synthetic {args.synthetic:g} s"
    else:
        from logging_io import read_log

        path = Path(args.run)
        if not path.exists():
            import datasets

            path = datasets.path(args.run)
        log = read_log(path)
        stab, robot, name = log.stabilizer, (log.robot if "/robot/state" in log.topics else None), path.name
        if args.duration_s is not None:
            stab = stab[stab["t"] < args.duration_s]
            robot = None if robot is None else robot[robot["t"] < args.duration_s]
    if args.no_robot:
        robot = None
    n_dg = -(-len(stab["log_time_ns"]) // max(args.samples_per_datagram, 1))
    faults = Faults.random(n_dg, np.random.default_rng(args.seed), drop=args.drop, duplicate=args.duplicate,
                           swap=args.reorder)
    em = Emulator(stab, robot, host=args.host, port=args.port, samples_per_datagram=args.samples_per_datagram,
                  speed=args.speed, faults=faults)
    progress(f"esu emulate: streaming {name} to {em.address[0]}:{em.address[1]} ({n_dg} datagrams)")
    res = em.run()
    out = {"run": name, "address": list(em.address), "datagrams": res.datagrams, "samples": res.samples,
           "wall_s": res.wall_s, "faults": {"dropped": len(faults.drop), "duplicated": len(faults.duplicate),
                                            "reordered": len(faults.swap)}}
    if args.json:
        print_json(out)
    else:
        print(f"sent {res.samples['stabilizer']} stabilizer samples in {res.datagrams['stabilizer']} datagrams and "
              f"{res.datagrams['robot']} robot states in {res.wall_s:.1f} s; faults: {out['faults']}")
    return 0
