"""The controller commands end to end: esu tune -> esu export -> esu loop."""

from __future__ import annotations

import json

import pytest

from controller import ControllerConfig
from esu.cli.main import main
from sysid.model import PlantModel


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("ctl")
    model = d / "model.json"
    model.write_text(PlantModel.nominal().to_json())
    ctl = d / "controller.json"
    assert main(["tune", str(model), "-o", str(ctl)]) == 0
    return d, model, ctl


def test_tune_writes_a_loadable_config(files, capsys):
    _, _, ctl = files
    cfg = ControllerConfig.from_json(ctl.read_text())
    assert cfg.tau.omega_c == pytest.approx(2 * 3.141592653589793 * 120.0, rel=1e-6)


def test_export_header_and_json(files, capsys):
    d, _, ctl = files
    h = d / "c.h"
    assert main(["export", str(ctl), "--c-header", "-o", str(h)]) == 0
    assert "esu_ctrl_step" in h.read_text()
    capsys.readouterr()
    assert main(["export", str(ctl), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["delay_samples"] == 1 and len(m["A"]) == 2


def test_loop_json_and_figures(files, capsys):
    d, model, ctl = files
    capsys.readouterr()
    assert main(["loop", str(ctl), "--plant", str(model), "--plot", str(d / "fig"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    cases = {c["name"]: c for c in out["dof"]["tau"]["fig4_cases"]}
    assert not cases["P + I (no PPF)"]["stable_design"] and not cases["P + I (no PPF)"]["stable_implemented"]
    assert cases["PPF + PI (final)"]["stable_implemented"] and cases["P + PPF"]["stable_implemented"]
    assert 115 < cases["high P"]["peak_hz"] < 125 and cases["high P"]["peak_db"] > 40
    assert 20 < cases["low P"]["peak_hz"] < 25
    assert out["dof"]["tau"]["implemented"]["margins"]["stable"]
    for name in ("fig4_tau.png", "loop_tau.png", "fig4_phi.png", "loop_phi.png"):
        assert (d / "fig" / name).stat().st_size > 10_000


def test_missing_file_is_a_clear_error(tmp_path, capsys):
    assert main(["tune", str(tmp_path / "nope.json")]) == 2
    err = capsys.readouterr().err
    assert "cannot read the plant model" in err and "esu identify" in err and "No such file" in err
