"""Garbage in gives an EsuError (or a valid import), never a traceback from deep inside a library."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from esu.errors import EsuError
from logging_io.importers import ImportOptions, import_file

OPTS = ImportOptions(mode="off")
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

cell = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text("0123456789.,;-eE naxyz", max_size=6))


@SETTINGS
@given(header=st.lists(st.sampled_from(["t [s]", "x_l [mm]", "x_r [um]", "mode", "counter", "time", "q_0 [deg]",
                                        "x_l", "junk", "t [ms]", "x_r [furlong]"]), min_size=1, max_size=6),
       rows=st.lists(st.lists(cell, min_size=0, max_size=7), max_size=6),
       sep=st.sampled_from([",", ";", " ", "\t"]))
def test_random_tables(tmp_path, header, rows, sep):
    path = tmp_path / "fuzz.csv"
    path.write_text("\n".join([sep.join(header)] + [sep.join(r) for r in rows]) + "\n", encoding="utf-8")
    try:
        import_file(path, options=OPTS)
    except EsuError:
        pass


@SETTINGS
@given(blob=st.binary(max_size=600), suffix=st.sampled_from([".csv", ".txt", ".csv.gz"]))
def test_random_bytes_as_text(tmp_path, blob, suffix):
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(blob)
    try:
        import_file(path, options=OPTS)
    except EsuError:
        pass


@pytest.mark.parametrize("prefix, suffix", [
    (b"MATLAB 5.0 MAT-file" + b" " * 109 + b"\x00\x01IM", ".mat"),
    (b"MDF     4.10    ", ".mf4"),
])
def test_random_bytes_behind_binary_headers_isolated(tmp_path, prefix, suffix):
    """scipy and asammdf can crash the interpreter on such input, so it goes through the isolated path."""
    import numpy as np

    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(prefix + np.random.default_rng(7).integers(0, 256, 600, dtype=np.uint8).tobytes())
    try:
        import_file(path, options=OPTS, isolate=True)
    except EsuError:
        pass


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
def test_truncated_real_files(tmp_path):
    """Every prefix length class of a real MAT v5, v7.3 and MDF4 file fails cleanly or imports."""
    import gc

    from test_importers_helpers import (
        dspace_measurement,
        stabilizer_truth,
        write_dspace_mat_v5,
        write_dspace_mat_v73,
        write_mdf4,
    )

    s = stabilizer_truth(n=50)
    sources = [write_dspace_mat_v5(tmp_path / "a.mat", dspace_measurement(s)),
               write_dspace_mat_v73(tmp_path / "b.mat", dspace_measurement(s)),
               write_mdf4(tmp_path / "c.mf4", s, None)]
    for source in sources:
        data = source.read_bytes()
        for cut in sorted({1, 64, 128, 600, len(data) // 3, len(data) // 2, len(data) - 100, len(data) - 1}):
            path = tmp_path / f"cut_{cut}{source.suffix}"
            path.write_bytes(data[:cut])
            try:
                import_file(path, options=OPTS)
            except EsuError:
                pass
    gc.collect()
