"""A reader that crashes the interpreter (as scipy/asammdf do on some damaged files) gives an error, not a dead process."""

from __future__ import annotations

import numpy as np
import pytest

from logging_io.importers import ImportOptions, UnknownFormatError, UnknownUnitError, import_file, run_isolated
from test_importers_helpers import crash_reader, dspace_measurement, failing_reader, stabilizer_truth, write_dspace_mat_v5


def test_a_crashing_reader_becomes_an_error(tmp_path):
    with pytest.raises(UnknownFormatError, match="the reader crashed on 'x.mat'"):
        run_isolated(crash_reader, tmp_path / "x.mat")


def test_the_childs_importer_error_comes_back_as_is(tmp_path):
    with pytest.raises(UnknownUnitError, match="no unit in"):
        run_isolated(failing_reader, tmp_path / "y.csv")


def test_isolated_import_gives_the_same_tables(tmp_path):
    s = stabilizer_truth(n=30)
    path = write_dspace_mat_v5(tmp_path / "a.mat", dspace_measurement(s))
    here = import_file(path, options=ImportOptions(mode="off"))
    there = import_file(path, options=ImportOptions(mode="off"), isolate=True)
    assert there.stabilizer.equals(here.stabilizer) and there.record == here.record
    np.testing.assert_allclose(there.stabilizer["x_l"].to_numpy(), s["x_l"], rtol=1e-12)
