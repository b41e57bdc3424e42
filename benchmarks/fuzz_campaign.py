"""Standing fuzz campaign of ``read_log``: the suite's fuzz properties over many mutated logs.

Each case is one read of one mutated log (``logging_io.fuzz.mutate``: bit flips, header flips,
truncation, insertion, deletion, zeroed ranges, duplicated chunks, huge length fields, bad
config JSON) of a valid toolkit log, with ``salvage=True`` or ``False`` (each mutated log is read
both ways, so cases = 2 x logs); half the logs start from a crashed writer's file (no summary),
every fourth log is read on the compiled (numba) path. Properties (``logging_io.fuzz.check_read``):
only an ``EsuError`` or success; rows an exact subsequence of the original; every loss reported
(an error finding, or a raise with ``salvage=False``); a read that takes longer than
``--timeout`` seconds counts as a hang. Prints the tally: cases, clean errors, successes,
unhandled exceptions, property violations, hangs, peak RSS. Exit code 1 when any case broke a
property. Failing inputs are kept in ``--keep DIR`` for a regression test.

    python benchmarks/fuzz_campaign.py --cases 10000 --workers 2
"""

from __future__ import annotations

import argparse
import collections
import os
import resource
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np


class _Hang(Exception):
    pass


def _alarm(signum, frame):  # noqa: ARG001
    raise _Hang()


def run(worker: int, workers: int, logs: int, seed: int, timeout: float, keep: str | None) -> dict:
    from logging_io.fuzz import MUTATIONS, PropertyViolation, check_read, compiled_path, make_original, mutate

    tmp = Path(tempfile.mkdtemp(prefix=f"esu-fuzz-{worker}-"))
    originals = [make_original(tmp / "indexed.mcap", 0.4, seed), make_original(tmp / "crashed.mcap", 0.4, seed + 1,
                                                                               crashed=True)]
    signal.signal(signal.SIGALRM, _alarm)
    tally: collections.Counter = collections.Counter()
    failures = []
    path = tmp / "case.mcap"
    slowest = (0.0, None)
    for k in range(worker, logs, workers):
        rng = np.random.default_rng([seed, k])
        orig = originals[k % 2]
        kind = MUTATIONS[(k // 2) % len(MUTATIONS)]
        data = mutate(orig, kind, rng)
        path.write_bytes(data)
        for salvage in (True, False):
            tally["cases"] += 1
            t = time.perf_counter()
            signal.setitimer(signal.ITIMER_REAL, timeout)
            try:
                if k % 4 == 3:
                    with compiled_path():
                        outcome = check_read(path, orig, salvage, trace=False)
                else:
                    outcome = check_read(path, orig, salvage, trace=False)
                name = "clean errors" if outcome == "error" else "successes"
                tally[name] += 1
                tally[f"{name} salvage={salvage}"] += 1
            except _Hang:
                tally["hangs"] += 1
                failures.append((k, kind, salvage, f"no result after {timeout} s"))
            except PropertyViolation as exc:
                tally["property violations"] += 1
                failures.append((k, kind, salvage, str(exc)))
            except Exception:  # noqa: BLE001 - the tally counts them
                tally["unhandled"] += 1
                failures.append((k, kind, salvage, traceback.format_exc(limit=3)[-500:]))
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            slowest = max(slowest, (time.perf_counter() - t, (k, kind, salvage)), key=lambda x: x[0])
            if failures and failures[-1][0] == k and keep:
                Path(keep).mkdir(parents=True, exist_ok=True)
                (Path(keep) / f"case_{seed}_{k}_{kind}.mcap").write_bytes(data)
    return {"tally": dict(tally), "failures": failures, "slowest_s": slowest,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def _worker(args):
    return run(*args)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000, help="reads (2 per mutated log); default 10000")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds after which a read counts as a hang")
    ap.add_argument("--keep", default=None, help="directory for the inputs of failing cases")
    a = ap.parse_args(argv)
    logs = (a.cases + 1) // 2
    t = time.perf_counter()
    jobs = [(w, a.workers, logs, a.seed, a.timeout, a.keep) for w in range(a.workers)]
    if a.workers == 1:
        results = [_worker(jobs[0])]
    else:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(a.workers) as pool:
            results = pool.map(_worker, jobs)
    tally: collections.Counter = collections.Counter()
    for r in results:
        tally.update(r["tally"])
    failures = [f for r in results for f in r["failures"]]
    wall = time.perf_counter() - t
    print(f"fuzz campaign: {logs} mutated logs, seed {a.seed}, {a.workers} worker(s), {wall:.0f} s wall, "
          f"load average {os.getloadavg()[0]:.1f}")
    for key in ("cases", "clean errors", "successes", "unhandled", "property violations", "hangs"):
        extra = ""
        if key in ("clean errors", "successes"):
            extra = f"   (salvage=True {tally.get(key + ' salvage=True', 0)}, salvage=False {tally.get(key + ' salvage=False', 0)})"
        print(f"  {key:<20} {tally.get(key, 0)}{extra}")
    print(f"  {'peak RSS':<20} {max(r['peak_rss_mb'] for r in results):.0f} MB (per worker process)")
    t_max, (k, kind, salvage) = max((r["slowest_s"] for r in results), key=lambda x: x[0])
    print(f"  {'slowest read':<20} {t_max:.2f} s (log {k}, {kind}, salvage={salvage}; wall time, load included)")
    for k, kind, salvage, what in failures[:20]:
        print(f"  FAIL log {k} ({kind}, salvage={salvage}): {what}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
