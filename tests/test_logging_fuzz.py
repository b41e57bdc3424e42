"""Fuzz test of read_log: mutated logs give a clean error or an exact, reported subset.

The mutations and properties are those of ``logging_io.fuzz`` (shared with the standing
campaign, ``benchmarks/fuzz_campaign.py``): bit flips (half near record headers), truncation,
insertion, deletion, zeroed ranges, duplicated chunks, huge length fields, a damaged config
JSON byte; each mutated log is read with salvage on and off, on the numpy and (threshold
lowered) the compiled path, from a summarised file and from a crashed writer's file. A read
must end within a generous timeout (a hang guard, not a speed check) and stay within a
memory bound (traced allocations).
"""

from __future__ import annotations

import contextlib
import signal

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from logging_io.fuzz import MUTATIONS, check_read, compiled_path, make_original, mutate

HANG_S = 60  # far beyond any read of these 0.3 s logs (~0.02-0.2 s): only a hang reaches it


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    return make_original(d / "indexed.mcap", 0.3, 1), make_original(d / "crashed.mcap", 0.3, 2, crashed=True)


@contextlib.contextmanager
def _hang_guard():
    def fail(signum, frame):  # noqa: ARG001
        raise AssertionError(f"read_log did not return within {HANG_S} s (hang)")

    old = signal.signal(signal.SIGALRM, fail)
    signal.setitimer(signal.ITIMER_REAL, HANG_S)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def test_the_originals_read_whole_and_clean(tmp_path, originals):
    for k, orig in enumerate(originals):
        p = tmp_path / f"o{k}.mcap"
        p.write_bytes(orig.data)
        assert check_read(p, orig, salvage=True) == "ok"
        # the crashed one is truncated (0 bytes lost, the writer's last second unknown): salvage=False raises
        assert check_read(p, orig, salvage=False) == ("ok" if k == 0 else "error")


@settings(max_examples=45, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(kind=st.sampled_from(MUTATIONS), which=st.integers(0, 1), seed=st.integers(0, 2**32 - 1),
       compiled=st.booleans())
def test_mutated_logs_give_a_clean_error_or_an_exact_reported_subset(tmp_path, originals, kind, which, seed,
                                                                     compiled):
    orig = originals[which]
    p = tmp_path / "mutated.mcap"
    p.write_bytes(mutate(orig, kind, np.random.default_rng(seed)))
    with compiled_path() if compiled else contextlib.nullcontext(), _hang_guard():
        for salvage in (True, False):
            check_read(p, orig, salvage)
