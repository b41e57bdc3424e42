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
    from controller import TuningOptions, loop_spec, margins, robot_attenuation

    cfg = ControllerConfig.from_json(ctl.read_text())
    # esu tune runs the default (rejection) strategy: the written design meets the stated margins
    # on the model and rejects robot motion far better than the paper's ~10x at 14-16 Hz
    o = TuningOptions()
    for dof in ("tau", "phi"):
        spec = loop_spec(PlantModel.nominal().dof(dof), cfg, dof)
        m = margins(spec)
        assert m.stable and abs(m.gain_margin_db) >= o.min_gain_margin_db
        assert abs(m.phase_margin_deg) >= o.min_phase_margin_deg and m.modulus_margin >= o.min_modulus_margin * (1 - 1e-3)
        assert robot_attenuation(spec) > 60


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
    # high P: the resonance sqrt((k + kp) / m) of the tuned kp (closed form, delay-free), here ~207 Hz
    import math

    tau = PlantModel.nominal().tau
    cfg = ControllerConfig.from_json(ctl.read_text())
    f_hp = math.sqrt((1 / tau.platform.gain + cfg.tau.kp) / tau.mass) / (2 * math.pi)
    assert cases["high P"]["peak_hz"] == pytest.approx(f_hp, rel=0.03) and cases["high P"]["peak_db"] > 40
    assert 20 < cases["low P"]["peak_hz"] < 25
    assert out["dof"]["tau"]["implemented"]["margins"]["stable"]
    for name in ("fig4_tau.png", "loop_tau.png", "fig4_phi.png", "loop_phi.png"):
        assert (d / "fig" / name).stat().st_size > 10_000


def test_missing_file_is_a_clear_error(tmp_path, capsys):
    assert main(["tune", str(tmp_path / "nope.json")]) == 2
    err = capsys.readouterr().err
    assert "cannot read the plant model" in err and "esu identify" in err and "No such file" in err


def test_tune_strategy_paper_places_the_p_resonance_at_the_target(files, tmp_path):
    """``esu tune --strategy paper --target-hz 120``: with kp alone, the sampled loop (ZOH plant, one
    sample of computation delay) has its resonant closed-loop pole at 120 Hz, checked with python-control;
    omega_c sits there and zeta_c = 0.5 (the paper's choices)."""
    import math

    import control
    import numpy as np

    _, model, _ = files
    ctl = tmp_path / "paper.json"
    assert main(["tune", str(model), "--strategy", "paper", "--target-hz", "120", "-o", str(ctl)]) == 0
    cfg = ControllerConfig.from_json(ctl.read_text())
    dt = 1.0 / cfg.fs_hz
    P = PlantModel.nominal().tau.to_control(cfg.fs_hz)
    delay = control.tf([1.0], [1.0, 0.0], dt) ** cfg.delay_samples
    # u = kp e, e = -tau (P part only, the paper's step 1): closed loop of kp z^-d P in negative feedback
    cl = control.feedback(cfg.tau.kp * delay * P, 1)
    s = np.log(control.poles(cl).astype(complex)) / dt
    f = np.abs(s) / (2 * math.pi)
    zeta = -s.real / np.abs(s)
    resonant = f[(zeta < 0.3) & (f > 60) & (f < 400)]
    assert resonant.max() == pytest.approx(120.0, rel=1e-2)
    assert cfg.tau.omega_c == pytest.approx(2 * math.pi * 120.0, rel=1e-9)
    assert cfg.tau.zeta_c == 0.5


def test_tune_rejects_an_unknown_strategy(files, capsys):
    _, model, _ = files
    assert main(["tune", str(model), "--strategy", "lqr"]) == 2
    assert "invalid choice" in capsys.readouterr().err
