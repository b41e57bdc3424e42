"""Unit conversion to SI as a property: any known unit, any finite values, comes back as the SI truth."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from logging_io.importers import ImportOptions, import_file
from logging_io.importers.units import split_header_unit
from test_importers_helpers import write_text_table

# Definitions (SI brochure), written here independently of the importer's table.
LENGTH = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "µm": 1e-6, "um": 1e-6, "nm": 1e-9}
CURRENT = {"A": 1.0, "mA": 1e-3, "µA": 1e-6}
ANGLE = {"rad": 1.0, "mrad": 1e-3, "deg": math.pi / 180.0, "°": math.pi / 180.0}
TIME = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}

finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    x_unit=st.sampled_from(sorted(LENGTH)),
    i_unit=st.sampled_from(sorted(CURRENT)),
    a_unit=st.sampled_from(sorted(ANGLE)),
    t_unit=st.sampled_from(sorted(TIME)),
    values=st.lists(st.tuples(finite, finite, finite), min_size=2, max_size=8),
)
def test_any_known_unit_converts_to_si(tmp_path, x_unit, i_unit, a_unit, t_unit, values):
    raw = np.array(values, dtype=float)
    n = raw.shape[0]
    t_raw = np.arange(n) * 2.0  # strictly increasing, in t_unit
    path = write_text_table(tmp_path / "u.csv", {
        f"t [{t_unit}]": t_raw, f"x_l [{x_unit}]": raw[:, 0], f"x_r [{x_unit}]": raw[:, 0],
        f"i_meas_l [{i_unit}]": raw[:, 1], f"phi_d [{a_unit}]": raw[:, 2],
    })
    st_ = import_file(path, options=ImportOptions(mode="off")).stabilizer
    np.testing.assert_allclose(st_["x_l"].to_numpy(), raw[:, 0] * LENGTH[x_unit], rtol=1e-14, atol=0)
    np.testing.assert_allclose(st_["i_meas_l"].to_numpy(), raw[:, 1] * CURRENT[i_unit], rtol=1e-14, atol=0)
    np.testing.assert_allclose(st_["phi_d"].to_numpy(), raw[:, 2] * ANGLE[a_unit], rtol=1e-14, atol=0)
    expected_ns = np.rint(t_raw * TIME[t_unit] * 1e9).astype(np.int64)
    np.testing.assert_array_equal(st_["log_time_ns"].to_numpy(), expected_ns)


def test_header_unit_split():
    assert split_header_unit("x_l [mm]") == ("x_l", "mm")
    assert split_header_unit(" i_des_l (mA) ") == ("i_des_l", "mA")
    assert split_header_unit("x_l") == ("x_l", None)
    assert split_header_unit("a [b] c") == ("a [b] c", None)
