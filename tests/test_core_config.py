"""esu.core: the run configuration (RigConfig) and the strict JSON schema checker refuse bad input clearly.

Each bad input is built here; the assertion is the EsuError subclass and the message naming the
field, what was expected and what was found (issue 17 item 8).
"""

from __future__ import annotations

import json
import math

import pytest
from mcap.writer import Writer

from esu.core import DOFS, EsuError, Mode, ModeError, RigConfig, RigConfigError, rig_config
from esu.core.jsonio import Field, Schema, check_document, loads_object, loads_strict, read_document
from esu.core.rigconfig import DEFAULT_D_M, DEFAULT_FS_HZ
from logging_io import LogSchemaError, LogWriter, read_log
from logging_io.synthetic import synthetic_frames

GOOD = {"schema_version": "1.0", "fs_hz": 5000.0, "source": "rig", "start_time_ns": 0}


def test_defaults_filled_once_and_round_trip():
    rig = RigConfig.from_config({"fs_hz": 5000, "source": "simulator", "force_constant_n_per_a": 9.5,
                                 "mode": 3, "excitation": {"kind": "multisine"}})
    assert rig.d_m == DEFAULT_D_M == 0.06 and rig.actuator_arm_m == 0.03
    assert rig.fs_hz == DEFAULT_FS_HZ and isinstance(rig.fs_hz, float)
    assert rig.force_constant_n_per_a == (9.5, 9.5)
    assert rig.mode is Mode.ident_closed and rig.start_time_ns is None
    assert rig.extra == {"excitation": {"kind": "multisine"}} and rig.get("excitation") == {"kind": "multisine"}
    d = rig.to_config()
    assert d["mode"] == "ident_closed" and d["force_constant_n_per_a"] == [9.5, 9.5]
    assert RigConfig.from_config(d) == rig
    assert DOFS == ("tau", "phi")


@pytest.mark.parametrize("config, field, found", [
    ([1, 2], "expected a JSON object", "list"),
    ("fs_hz=5000", "expected a JSON object", "str"),
    ({**GOOD, "start_time_ns": "0"}, "start_time_ns: expected an integer >= 0", "'0' (str)"),
    ({**GOOD, "start_time_ns": math.nan}, "start_time_ns: expected an integer >= 0", "nan"),
    ({**GOOD, "start_time_ns": math.inf}, "start_time_ns: expected an integer >= 0", "inf"),
    ({**GOOD, "start_time_ns": 2**70}, "start_time_ns: expected an integer >= 0 and <= 9223372036854775807",
     str(2**70)),
    ({**GOOD, "start_time_ns": 1.5}, "start_time_ns: expected an integer", "1.5 (float)"),
    ({**GOOD, "start_time_ns": True}, "start_time_ns: expected an integer", "True (bool)"),
    ({**GOOD, "fs_hz": "5000"}, "fs_hz: expected a finite number >= 1 and <= 1e+06 [Hz]", "'5000' (str)"),
    ({**GOOD, "fs_hz": [5000.0]}, "fs_hz: expected a finite number", "[5000.0] (list)"),
    ({**GOOD, "fs_hz": math.nan}, "fs_hz: expected a finite number", "nan"),
    ({**GOOD, "fs_hz": 1e-300}, "fs_hz: expected a finite number >= 1", "1e-300"),
    ({**GOOD, "fs_hz": 1e12}, "fs_hz: expected a finite number >= 1 and <= 1e+06", "1000000000000.0"),
    ({k: v for k, v in GOOD.items() if k != "fs_hz"}, "fs_hz: expected a key 'fs_hz'", "no such key"),
    ({**GOOD, "source": "lab"}, "source: expected one of 'simulator', 'rig', 'import'", "'lab'"),
    ({**GOOD, "d_m": 0.0}, "d_m: expected a finite number > 0 and <= 10 [m]", "0.0"),
    ({**GOOD, "force_constant_n_per_a": [10.0]}, "force_constant_n_per_a: expected a list of 2 to 2 items",
     "1 items"),
    ({**GOOD, "force_constant_n_per_a": [10.0, -1.0]}, "force_constant_n_per_a[1]: expected a finite number > 0",
     "-1.0"),
    ({**GOOD, "mode": "hovering"}, "mode: expected one of 'off', 'stabilizing'", "'hovering'"),
    ({**GOOD, "mode": 9}, "expected a unit mode (0 off, 1 stabilizing", "9"),
])
def test_bad_run_config_gives_one_clear_error(config, field, found):
    with pytest.raises(RigConfigError) as exc:
        RigConfig.from_config(config)
    msg = str(exc.value)
    assert isinstance(exc.value, (EsuError, ValueError)) and msg.startswith("run config")
    assert field in msg and f"found {found}" in msg, msg


def test_the_callers_error_class_is_raised():
    class MyError(EsuError, ValueError):
        pass

    with pytest.raises(MyError, match=r"x.mcap: run config: fs_hz: expected a finite number"):
        RigConfig.from_config({**GOOD, "fs_hz": "fast"}, what="x.mcap: run config", error=MyError)
    with pytest.raises(MyError, match="no run configuration"):
        rig_config({}, error=MyError)


def test_direct_construction_is_validated_too():
    with pytest.raises(RigConfigError, match=r"fs_hz: expected a finite number >= 1"):
        RigConfig(fs_hz=0.0, source="rig")
    with pytest.raises(ModeError, match="found 'on'"):
        Mode.parse("on")


def _log_with_config(path, config_json: str):
    """An MCAP file with only an esu.config record holding ``config_json`` (as another tool could write)."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        w.add_metadata("esu.config", {"json": config_json})
        w.finish()
    return path


@pytest.mark.parametrize("config_json, message", [
    ('[1, 2, 3]', "run config: expected a JSON object (key -> value); found list"),
    ('"hello"', "run config: expected a JSON object (key -> value); found str"),
    (json.dumps({**GOOD, "start_time_ns": "5"}), "start_time_ns: expected an integer >= 0"),
    (json.dumps({**GOOD, "start_time_ns": 2**70}), f"start_time_ns: expected an integer >= 0 and <= {2**63 - 1}"),
    ('{"schema_version": "1.0", "fs_hz": 5000, "source": "rig", "start_time_ns": NaN}', "NaN is not standard JSON"),
    ('{"schema_version": "1.0", "fs_hz": 5000, "source": "rig", "start_time_ns": Infinity}',
     "Infinity is not standard JSON"),
    ('{"schema_version": "1.0", "fs_hz": 1e999, "source": "rig"}', "overflows to infinity"),
    (json.dumps({**GOOD, "fs_hz": "5000"}), "fs_hz: expected a finite number >= 1"),
    (json.dumps({**GOOD, "fs_hz": [5000]}), "fs_hz: expected a finite number >= 1"),
    (json.dumps({**GOOD, "fs_hz": 1e-300}), "fs_hz: expected a finite number >= 1"),
    ('{"schema_version": "1.0", "fs_hz": 5000, "source": "rig", "x": ' + "[" * 100_000 + "]" * 100_000 + "}",
     "nested too deeply"),
    (json.dumps({**GOOD, "schema_version": 1}), "expected a schema_version like '1.0'; found 1"),
])
def test_read_log_refuses_a_bad_config_per_field(tmp_path, config_json, message):
    p = _log_with_config(tmp_path / "bad.mcap", config_json)
    with pytest.raises(LogSchemaError) as exc:
        read_log(p)
    assert message in str(exc.value), str(exc.value)
    assert str(p) in str(exc.value) or "metadata record 'esu.config'" in str(exc.value), str(exc.value)


def test_a_read_log_carries_its_typed_config(tmp_path):
    import numpy as np

    frames = synthetic_frames(0.05, np.random.default_rng(0))
    cfg = {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": 7_000_000_000, "d_m": 0.05, "scenario": "x"}
    with LogWriter(tmp_path / "ok.mcap", cfg) as w:
        w.write_stabilizer(frames["/esu/stabilizer"])
    log = read_log(tmp_path / "ok.mcap")
    assert log.rig == RigConfig(fs_hz=5000.0, source="simulator", d_m=0.05, start_time_ns=7_000_000_000,
                                schema_version="1.0", extra={"scenario": "x"})
    assert log.start_time_ns == 7_000_000_000 and rig_config(log) is log.rig


# -- the schema checker -----------------------------------------------------------------------

PAIR = Schema({"f_hz": Field("number", unit="Hz", lo=0.0, hi=1e5, lo_open=True), "zeta": Field("number", lo=0.0)})
DOC = Schema({"name": Field("string"), "pairs": Field("array", max_items=3, items=Field("object", schema=PAIR)),
              "std": Field("number", required=False, nullable=True)}, kind="esu.Thing", version="1.2")


@pytest.mark.parametrize("doc, message", [
    ({"schema": "esu.Thing", "schema_version": "1.0", "name": "a", "pairs": []}, None),
    ({"schema_version": "1.0", "name": "a", "pairs": [], "std": None}, None),
    ({"schema": "esu.ControllerConfig", "schema_version": "1.0", "name": "a", "pairs": []},
     "thing: schema: expected 'esu.Thing' (a thing file); found 'esu.ControllerConfig' - this is another kind"),
    ({"schema_version": "2.0", "name": "a", "pairs": []}, "thing schema_version 1.x expected; found 2.0"),
    ({"schema_version": 1, "name": "a", "pairs": []}, "thing schema_version 1.x expected; found 1 (int, not a string)"),
    ({"schema_version": "1.0", "name": "a", "pairs": [], "colour": 1}, "thing: colour: expected only the keys"),
    ({"schema_version": "1.0", "pairs": []}, "thing: name: expected a key 'name' with a string; found no such key"),
    ({"schema_version": "1.0", "name": 3, "pairs": []}, "thing: name: expected a string; found 3 (int)"),
    ({"schema_version": "1.0", "name": "a", "pairs": [{"f_hz": 1e300, "zeta": 0.1}]},
     "thing: pairs[0].f_hz: expected a finite number > 0 and <= 100000 [Hz]; found 1e+300"),
    ({"schema_version": "1.0", "name": "a", "pairs": [{"f_hz": 10.0}]}, "thing: pairs[0].zeta: expected a key"),
    ({"schema_version": "1.0", "name": "a", "pairs": [{}] * 200}, "thing: pairs: expected a list of 0 to 3 items; "
                                                                  "found 200 items"),
    ({"schema_version": "1.0", "name": "a", "pairs": [{"f_hz": True, "zeta": 0}]}, "found True (bool)"),
    ({"schema_version": "1.0", "name": "a", "pairs": {}}, "thing: pairs: expected a list"),
    ([1], "thing: the document: expected a JSON object; found list"),
])
def test_check_document(doc, message):
    class E(EsuError, ValueError):
        pass

    if message is None:
        assert check_document(doc, DOC, "thing", E) is doc
        return
    with pytest.raises(E) as exc:
        check_document(doc, DOC, "thing", E, "Do X")
    other_kind = "another kind" in message
    assert message in str(exc.value) and str(exc.value).endswith("is expected" if other_kind else ". Do X"), \
        str(exc.value)


def test_strict_reading(tmp_path):
    class E(EsuError, ValueError):
        pass

    assert loads_strict('{"a": 1.5}', "thing", E) == {"a": 1.5}
    with pytest.raises(E, match="not UTF-8"):
        loads_strict(b'{"a": "\xff\xfe"}', "thing", E)
    p = tmp_path / "t.json"
    p.write_bytes(b'{"name": "caf\xe9"}')  # Latin-1, not UTF-8
    with pytest.raises(E, match=r"the thing file .*t.json is not UTF-8 text \(byte 13"):
        read_document(p, DOC, "thing", E)
    with pytest.raises(E, match="thing file is not valid JSON: NaN is not standard JSON"):
        loads_object('{"a": NaN}', "thing", E)
