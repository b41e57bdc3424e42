"""``esu info LOG [--json]``: channels, duration, rates, modes, metadata (incl. truth) and checks."""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``esu info``."""
    parser.add_argument("log", metavar="LOG", help="an ESU log (.mcap)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="read only these topics")
    parser.add_argument("--no-salvage", action="store_true",
                        help="fail on a truncated or damaged file instead of reading what is intact")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def _fmt(v: Any, spec: str = ".6g") -> str:
    return "-" if v is None or v != v else format(v, spec)


def _print_text(s: dict[str, Any]) -> None:
    size = s["file_size_bytes"]
    print(f"{s['path']}  ({size / 1e6:.3f} MB)" if size is not None else s["path"])
    print(f"duration {s['duration_s']:.6g} s, start_time_ns {s['start_time_ns']}")
    print("channels:")
    for c in s["channels"]:
        print(f"  {c['topic']:<18} {c['schema'] or '(no schema)':<32} {c['messages']:>9} msgs  "
              f"{_fmt(c['rate_hz'], '.6g'):>9} Hz  jitter {_fmt(None if c['dt_std_s'] is None else c['dt_std_s'] * 1e6, '.3g')} us"
              + ("" if c["decoded"] else "  (raw bytes)"))
    if s["modes"]:
        print("modes:")
        for m in s["modes"][:20]:
            print(f"  {m['mode']:<13} {m['start_s']:10.4f} .. {m['end_s']:10.4f} s  ({m['samples']} samples)")
        if len(s["modes"]) > 20:
            print(f"  ... {len(s['modes']) - 20} more mode changes")
    cfg = s["config"]
    if cfg:
        print("config: " + ", ".join(f"{k}={json.dumps(v)}" for k, v in cfg.items()
                                     if not isinstance(v, (dict, list)) or k == "force_constant_n_per_a"))
        for k, v in cfg.items():
            if isinstance(v, dict):
                print(f"  {k}: {json.dumps(v)[:200]}")
    if s["truth"]:
        print("truth:")
        for k, v in s["truth"].items():
            print(f"  {k}: {json.dumps(v)[:300]}")
    checks = s["checks"]
    print("checks: " + ("ok" if checks["ok"] and not checks["findings"] else
                        ("ok (warnings)" if checks["ok"] else "PROBLEMS")))
    for f in checks["findings"]:
        where = f" [{f['topic']}]" if f["topic"] else ""
        at = "" if f["t_s"] is None else f" (first at t = {f['t_s']:.4f} s)"
        print(f"  {f['severity']:<7} {f['kind']}{where}: {f['message']}{at}")


def run(args: argparse.Namespace) -> int:
    """Read the log and print its summary; exit code 0 (1 if the checks found errors)."""
    import warnings

    from esu.cli._common import print_json
    from logging_io import LogSalvageWarning, read_log
    from logging_io.summary import summarize

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogSalvageWarning)  # the losses are shown with the checks
        log = read_log(args.log, topics=args.topics, salvage=not args.no_salvage)
    summary = summarize(log, file_size=os.path.getsize(args.log))
    if args.json:
        print_json(summary)
    else:
        _print_text(summary)
    return 0 if summary["checks"]["ok"] else 1
