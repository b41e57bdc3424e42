"""Bad input gets a clear EsuError subclass that also is the matching builtin and says expected/found/what to do."""

from __future__ import annotations

import builtins
import sys

import numpy as np
import pytest

from esu.errors import EsuError
from logging_io.importers import (
    ColumnMapping,
    ImportOptions,
    MappingError,
    MissingChannelError,
    MissingExtraError,
    NonFiniteDataError,
    NonNumericDataError,
    SourceFileError,
    TimeOrderError,
    UnknownFormatError,
    UnknownUnitError,
    import_file,
)

OK = ImportOptions(mode="stabilizing")


def _csv(tmp_path, text: str, name: str = "in.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _raises(exc_type, builtin, *fragments, call):
    with pytest.raises(exc_type) as info:
        call()
    assert isinstance(info.value, EsuError) and isinstance(info.value, builtin)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, message
    return message


HEAD = "t [s],x_l [mm],x_r [mm]\n"

#: (csv text, options, error class, fragments the message must contain)
CSV_CASES = {
    "missing required field": ("t [s],x_l [mm],other\n0,1,2\n0.001,1,2\n", OK, MissingChannelError,
                               ("['x_r'] are missing", "'other'", "--map")),
    "no schema field at all": ("time,a,b\n0,1,2\n1,1,2\n", OK, MissingChannelError, ("no schema field", "'a'")),
    "unknown unit": ("t [s],x_l [furlong],x_r [mm]\n0,1,2\n0.001,1,2\n", OK, UnknownUnitError,
                     ("'x_l'", "unknown unit 'furlong'", "'mm'")),
    "unit of another quantity": ("t [s],x_l [mA],x_r [mm]\n0,1,2\n0.001,1,2\n", OK, UnknownUnitError,
                                 ("expects a unit of length", "a unit of current")),
    "missing unit": ("t [s],x_l,x_r [mm]\n0,1,2\n0.001,1,2\n", OK, UnknownUnitError,
                     ("needs a unit of length", "x_l=x_l:m")),
    "text cell": (HEAD + "0,1,2\n0.001,oops,2\n0.002,1,2\n", OK, NonNumericDataError, ("'oops'", "file line 3")),
    "NaN and empty cells": (HEAD + "0,1,2\n0.001,nan,2\n0.002,,2\n", OK, NonFiniteDataError,
                            ("'x_l'", "2 of 3 samples")),
    "time going back": (HEAD + "0,1,2\n0.002,1,2\n0.001,1,2\n", OK, TimeOrderError,
                        ("strictly increasing", "0.002", "0.001")),
    "no mode anywhere": (HEAD + "0,1,2\n0.001,1,2\n", ImportOptions(), MissingChannelError, ("--mode", "stabilizing")),
    "unknown mode value": ("t [s],x_l [mm],x_r [mm],mode\n0,1,2,1\n0.001,1,2,7\n", ImportOptions(),
                           NonNumericDataError, ("'mode'", "found 7.0")),
    "fill refused": (HEAD + "0,1,2\n0.001,1,2\n", ImportOptions(mode="off", fill_missing=False),
                     MissingChannelError, ("'counter'", "fill_missing is off")),
    "ragged rows": (HEAD + "0,1,2\n0.001,1,2,3,4\n", OK, UnknownFormatError, ("as many values as the header",)),
}


@pytest.mark.parametrize("case", list(CSV_CASES))
def test_bad_csv_content(tmp_path, case):
    text, options, error, fragments = CSV_CASES[case]
    path = _csv(tmp_path, text)
    _raises(error, ValueError, *fragments, call=lambda: import_file(path, options=options))


def test_mapping_errors(tmp_path):
    path = _csv(tmp_path, "t [s],x_l [mm],x_r [mm]\n0,1,2\n0.001,1,2\n")
    _raises(MappingError, ValueError, "unknown schema field", "'x_middle'", call=lambda: ColumnMapping.parse(["x_middle=a"]))
    _raises(MappingError, ValueError, "FIELD=COLUMN", call=lambda: ColumnMapping.parse(["x_l"]))
    _raises(MissingChannelError, ValueError, "'nope'", "the file has", call=lambda: import_file(
        path, mapping={"x_l": "nope"}, options=OK))


def test_ambiguous_name_match(tmp_path):
    path = _csv(tmp_path, "t [s],left/x_l [mm],right/x_l [mm],x_r [mm]\n0,1,2,3\n0.001,1,2,3\n")
    _raises(MappingError, ValueError, "several source signals", "x_l", call=lambda: import_file(path, options=OK))
    log = import_file(path, mapping={"x_l": "left/x_l"}, options=OK)
    np.testing.assert_allclose(log.stabilizer["x_l"], [1e-3, 1e-3])


def test_file_and_format_errors(tmp_path):
    _raises(SourceFileError, OSError, "does not exist", call=lambda: import_file(tmp_path / "absent.csv"))
    blob = tmp_path / "x.bin"
    blob.write_bytes(b"\x00\x01garbage")
    _raises(UnknownFormatError, ValueError, "--format", call=lambda: import_file(blob))
    fake = tmp_path / "fake.mat"
    fake.write_bytes(b"not a mat file at all" * 10)
    _raises(UnknownFormatError, ValueError, "not a MATLAB MAT file", call=lambda: import_file(fake))


@pytest.mark.parametrize("package, extra, reader", [
    ("asammdf", "mdf", "read_mdf4"),
    ("h5py", "mat73", "read_dspace_mat"),
])
def test_missing_optional_extra_says_which_pip_install(tmp_path, monkeypatch, package, extra, reader):
    import logging_io.importers as imp
    from test_importers_helpers import dspace_measurement, stabilizer_truth, write_dspace_mat_v73, write_mdf4

    s = stabilizer_truth(n=10)
    if package == "asammdf":
        path = write_mdf4(tmp_path / "a.mf4", s, None)
    else:
        path = write_dspace_mat_v73(tmp_path / "a.mat", dspace_measurement(s))
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == package or name.startswith(package + "."):
            raise ImportError(f"No module named {package!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, package, raising=False)
    monkeypatch.setattr(builtins, "__import__", fake_import)
    _raises(MissingExtraError, ImportError, f"pip install esu-toolkit[{extra}]", package,
            call=lambda: getattr(imp, reader)(path))


@pytest.mark.parametrize("kwargs, fragment", [
    ({"mode": "hovering"}, "mode must be one of"),
    ({"d_m": 0.0}, "d_m must be a finite positive"),
    ({"force_constant_n_per_a": (10.0,)}, "two finite positive values"),
    ({"start_time_ns": -1}, "start_time_ns must be an integer >= 0"),
    ({"fs_hz": float("nan")}, "fs_hz must be a finite positive"),
])
def test_options_validate_themselves(kwargs, fragment):
    _raises(MappingError, ValueError, fragment, call=lambda: ImportOptions(**kwargs))
