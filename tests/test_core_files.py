"""Every JSON file the toolkit reads is checked against its schema before anything is built (issue 17 item 9).

Each bad file is built here; the assertion is the package's EsuError subclass and a message naming
the file kind, the field, what was expected and what was found.
"""

from __future__ import annotations

import copy
import json

import pytest

from controller import ControllerConfig, DofControllerParams
from controller.errors import ConfigError, ControllerFileError
from controller.files import load_controller, load_plant
from esu.cli.main import main
from esu.core.errors import EsuError, ModelError
from replay.errors import ReplayFileError, ReplayInputError
from replay.files import load_controller as replay_load_controller
from replay.files import load_model, load_sensor, load_spec
from sysid import PlantModel

MODEL = PlantModel.nominal().to_dict()
CTRL = ControllerConfig(tau=DofControllerParams(kp=1e5, ki=1e6, g=4e10), phi=DofControllerParams(kp=100.0)).to_dict()


def _with(d, path, value):
    d = copy.deepcopy(d)
    *keys, last = path
    x = d
    for k in keys:
        x = x[k]
    x[last] = value
    return d


@pytest.mark.parametrize("doc, message", [
    (_with(MODEL, ["tau", "platform", "f_hz"], "22"),
     "plant model: tau.platform.f_hz: expected a finite number > 0 and <= 100000 [Hz]; found '22' (str)"),
    (_with(MODEL, ["tau", "platform", "f_hz"], 1e300), "tau.platform.f_hz: expected a finite number > 0"),
    (_with(MODEL, ["phi", "robot_pairs", 0, "zero_zeta"], -0.1), "phi.robot_pairs[0].zero_zeta: expected a finite "
                                                                    "number >= 0 and <= 10; found -0.1"),
    (_with(MODEL, ["tau", "delay_s"], 1e9 / 5000.0), "tau.delay_s: expected a finite number >= 0 and <= 0.1 [s]; "
                                                     "found 200000.0"),
    (_with(MODEL, ["tau", "robot_pairs"], [MODEL["tau"]["robot_pairs"][0]] * 200),
     "tau.robot_pairs: expected a list of 0 to 16 items; found 200 items"),
    ({k: v for k, v in MODEL.items() if k != "phi"}, "plant model: phi: expected a key 'phi' with an object"),
    (_with(MODEL, ["tau", "platform"], {"f_hz": 22.0, "zeta": 0.01}), "tau.platform.gain: expected a key 'gain'"),
    (_with(MODEL, ["tau", "platform", "colour"], "red"), "tau.platform.colour: expected only the keys"),
    (_with(MODEL, ["schema_version"], "2.0"), "plant model schema_version 1.x expected; found 2.0"),
    (_with(MODEL, ["schema_version"], 1), "plant model schema_version 1.x expected; found 1 (int, not a string)"),
    (CTRL, "plant model: schema: expected 'esu.PlantModel' (a plant model file); found 'esu.ControllerConfig' - "
           "this is another kind of file"),
    ([MODEL], "plant model JSON must be an object"),
])
def test_bad_model_files(tmp_path, doc, message):
    p = tmp_path / "model.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(ModelError) as exc:
        load_plant(p)
    assert message in str(exc.value), str(exc.value)
    assert isinstance(exc.value, (EsuError, ValueError))


@pytest.mark.parametrize("doc, message", [
    (_with(CTRL, ["fs_hz"], 1e12), "controller config: fs_hz: expected a finite number >= 1 and <= 1e+06 [Hz]; "
                                   "found 1000000000000.0"),
    (_with(CTRL, ["delay_samples"], 10**9), "delay_samples: expected an integer >= 0 and <= 1000; found 1000000000"),
    (_with(CTRL, ["tau", "kp"], "1e5"), "controller config: tau.kp: expected a finite number >= 0"),
    (_with(CTRL, ["tau", "omega_c"], 1e300), "tau.omega_c: expected a finite number > 0"),
    (_with(CTRL, ["phi", "extra_gain"], 1.0), "phi.extra_gain: expected only the keys"),
    (_with(CTRL, ["discretization"], "euler"), "discretization: expected one of 'tustin', 'zoh'; found 'euler'"),
    (MODEL, "controller config: schema: expected 'esu.ControllerConfig' (a controller config file); "
            "found 'esu.PlantModel' - this is another kind of file"),
])
def test_bad_controller_files(tmp_path, doc, message):
    p = tmp_path / "controller.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(ConfigError) as exc:
        load_controller(p)
    assert message in str(exc.value), str(exc.value)


def test_direct_construction_refuses_absurd_sizes_too():
    with pytest.raises(ConfigError, match="delay_samples must be a whole number >= 0 and <= 1000"):
        ControllerConfig(tau=DofControllerParams(kp=1.0), phi=DofControllerParams(kp=1.0), delay_samples=10**9)
    with pytest.raises(ConfigError, match=r"fs_hz must be in \[1, 1e\+06\] Hz"):
        ControllerConfig(tau=DofControllerParams(kp=1.0), phi=DofControllerParams(kp=1.0), fs_hz=1e12)
    m = PlantModel.nominal()
    from sysid import DofModel

    with pytest.raises(ModelError, match="at most 16 robot pairs"):
        DofModel(m.tau.platform, m.tau.robot_pairs * 17)


def test_non_utf8_and_non_json_files(tmp_path):
    p = tmp_path / "model.json"
    p.write_bytes(b'{"schema": "esu.PlantModel", "notes": "\xe9t\xe9"}')
    with pytest.raises(ControllerFileError, match=r"plant model .* is not UTF-8 text \(byte 39"):
        load_plant(p)
    p.write_text('{"tau": NaN}')
    with pytest.raises(ModelError, match="NaN is not standard JSON"):
        load_plant(p)
    p.write_text("[" * 50_000 + "]" * 50_000)
    with pytest.raises(ModelError, match="nested too deeply"):
        load_plant(p)


@pytest.mark.parametrize("text, message", [
    ("[1, 2]", "replay spec JSON must be an object (Spec.to_json); found list"),
    ('{"max_abs_e_tau_m": "20 um"}', "replay spec: max_abs_e_tau_m: expected a finite number >= 0 or null; "
                                     "found '20 um' (str)"),
    ('{"settle_s": -1}', "replay spec: settle_s: expected a finite number >= 0 and <= 1e+06 [s]; found -1"),
    ('{"schema": "esu.SensorModel", "schema_version": "1.0"}', "replay spec: schema: expected 'esu.ReplaySpec'"),
])
def test_bad_spec_files(tmp_path, text, message):
    p = tmp_path / "spec.json"
    p.write_text(text)
    with pytest.raises(ReplayInputError) as exc:
        load_spec(p)
    assert message in str(exc.value), str(exc.value)


def test_bad_sensor_file(tmp_path):
    p = tmp_path / "sensor.json"
    p.write_text(json.dumps({"schema": "esu.SensorModel", "schema_version": "1.0", "delay_samples": 10**9}))
    with pytest.raises(ReplayInputError, match="sensor model: delay_samples: expected an integer >= 0 and <= 1000"):
        load_sensor(p)
    p.write_bytes(b"\xff\xfe{}")
    with pytest.raises(ReplayFileError, match="not UTF-8"):
        load_sensor(p)


def test_cli_gives_one_line_for_a_controller_passed_as_the_model(tmp_path, capsys):
    ctl = tmp_path / "controller.json"
    ctl.write_text(json.dumps(CTRL))
    rc = main(["loop", str(ctl), "--plant", str(ctl)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "plant model: schema: expected 'esu.PlantModel'" in err and "Traceback" not in err


def test_replay_reads_its_inputs_with_its_own_file_error(tmp_path):
    """esu replay/validate: a missing model or controller is a ReplayFileError (was ControllerFileError)."""
    with pytest.raises(ReplayFileError, match="cannot read the plant model .*model.json"):
        load_model(tmp_path / "model.json")
    with pytest.raises(ReplayFileError, match="cannot read the controller .*ctl.json"):
        replay_load_controller(tmp_path / "ctl.json")
    (tmp_path / "model.json").write_text(json.dumps(CTRL))
    with pytest.raises(ModelError, match="plant model: schema: expected 'esu.PlantModel'"):
        load_model(tmp_path / "model.json")
    assert load_model_ok(tmp_path) == PlantModel.nominal()


def load_model_ok(tmp_path):
    p = tmp_path / "ok.json"
    p.write_text(PlantModel.nominal().to_json())
    return load_model(p)
