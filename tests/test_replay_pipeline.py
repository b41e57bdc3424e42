"""End to end on simulator runs: prediction vs the simulator's truth, esu replay/validate, report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from esu.cli.main import main

SEED = 7


@pytest.fixture(scope="module")
def sim_logs(tmp_path_factory) -> dict[str, Path]:
    """Identification, reference and stabilized simulator runs: the shipped datasets when present,
    else simulated here (same seed, so the same truth parameters)."""
    import datasets
    names = ("ident_open_pose_b", "horizontal_1mps_reference", "horizontal_1mps_stabilized")
    try:
        paths = {n: Path(datasets.path(n)) for n in names}
        if all(p.is_file() for p in paths.values()):
            return paths
    except Exception:  # noqa: BLE001 - no shipped data: simulate
        pass
    out = tmp_path_factory.mktemp("sim")
    return {n: datasets.simulate(n, SEED).write(out / f"{n}.mcap") for n in names}


@pytest.fixture(scope="module")
def model_and_controller(sim_logs, tmp_path_factory):
    from logging_io import read_log

    stab = read_log(sim_logs["horizontal_1mps_stabilized"])
    d = tmp_path_factory.mktemp("json")
    (d / "model.json").write_text(json.dumps(stab.truth["plant_model"]))
    (d / "controller.json").write_text(json.dumps(stab.config["controller"]))
    return d / "model.json", d / "controller.json"


def test_replay_predicts_simulator_truth_within_tolerance(sim_logs, model_and_controller, capsys):
    """Truth plant + the controller that ran: predicted max |e_tau| within max(20 %, 3 µm) of /esu/truth."""
    model, ctrl = model_and_controller
    rc = main(["replay", str(sim_logs["horizontal_1mps_reference"]), "--model", str(model), "--controller", str(ctrl),
               "--measured", str(sim_logs["horizontal_1mps_stabilized"]), "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("verdict", "max_abs_e_tau_um", "rms_e_tau_um", "max_abs_e_phi_urad", "reduction_factor",
                "peak_force_n", "rms_force_n", "measured_max_abs_e_tau_um"):
        assert key in s, key
    truth = s["truth_max_abs_e_tau_um"]
    assert abs(s["max_abs_e_tau_um"] - truth) <= max(0.2 * truth, 3.0)
    assert s["within_tolerance"] is True
    # as the sensors would show it: predicted vs measured max within 20 %
    assert abs(s["sensed_max_abs_e_tau_um"] / s["measured_max_abs_e_tau_um"] - 1) < 0.2
    assert s["verdict"] == "pass" and s["reduction_factor"] > 50


@pytest.fixture(scope="module")
def validate_rows(sim_logs):
    """``esu validate IDENT REF STAB --json`` (exit code, rows)."""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["validate", *(str(p) for p in sim_logs.values()), "--report", "", "--json"])
    return rc, json.loads(buf.getvalue())


def test_validate_identifies_tunes_replays_and_compares(validate_rows):
    rc, rows = validate_rows
    assert rc == 0  # every run passes at 20 µm (exit code of the verdict)
    names = [r["run"] for r in rows]
    assert any(n.endswith("-> measured controller") for n in names)
    assert any(n.endswith("-> tuned controller") for n in names)
    assert all(r["model"].startswith("identified from") for r in rows)
    for r in rows:
        assert r["verdict"] == "pass" and r["limits"]["max_abs_e_tau_um"] == 20.0 and r["draws"] == 50
        assert r["toolkit_version"] and len(r["inputs"]) == 3
        if "truth_max_abs_e_tau_um" in r:  # identified model + measured controller vs the truth
            assert abs(r["prediction_deviation_um"]) <= max(0.2 * r["truth_max_abs_e_tau_um"], 3.0), r["run"]


def _numbers(row):
    """The predicted numbers of a summary row (names, paths and the run's label left out)."""
    drop = {"run", "model", "inputs", "toolkit_version", "measured_run"}
    return {k: v for k, v in row.items() if k not in drop}


def test_same_run_gives_bit_identical_numbers_in_replay_and_validate_in_any_order(sim_logs, validate_rows, tmp_path,
                                                                                 capsys):
    """The draws derive from each run's content and the seed: validate on the files in another order
    and together with another pair (what esu demo does), and esu replay on the one run with the same
    model, controller and noise logs (the identification run), give the same numbers to the last bit."""
    import datasets
    from logging_io import read_log
    from esu.workflows import NamedLog, identify_model

    _, rows_a = validate_rows
    extra = [str(datasets.path("push_reference")), str(datasets.path("push_stabilized"))]
    files = [str(sim_logs["horizontal_1mps_stabilized"]), extra[0], str(sim_logs["ident_open_pose_b"]),
             str(sim_logs["horizontal_1mps_reference"]), extra[1]]
    rc = main(["validate", *files, "--report", "", "--json"])
    rows_b = json.loads(capsys.readouterr().out)
    assert rc == 0
    by_name_b = {r["run"]: r for r in rows_b}
    assert len(rows_b) == len(rows_a) + 3
    for r in rows_a:
        assert _numbers(by_name_b[r["run"]]) == _numbers(r), r["run"]
    # esu replay of the reference run under the measured controller, with the model validate identified
    ident = sim_logs["ident_open_pose_b"]
    model, _ = identify_model([NamedLog(str(ident), read_log(ident))])
    stab = read_log(sim_logs["horizontal_1mps_stabilized"])
    (tmp_path / "model.json").write_text(model.to_json())
    (tmp_path / "ctrl.json").write_text(json.dumps(stab.config["controller"]))
    ref = str(sim_logs["horizontal_1mps_reference"])
    rc = main(["replay", ref, "--model", str(tmp_path / "model.json"), "--controller", str(tmp_path / "ctrl.json"),
               "--noise-from", str(ident), "--json"])  # the sensor-noise fit uses the identification run too
    single = json.loads(capsys.readouterr().out)
    assert rc == 0
    row = next(r for r in rows_a if r["run"] == f"{ref} -> measured controller")
    keys = [k for k in single if k.startswith(("max_abs", "rms_", "p99_", "sensed_", "peak_force", "p_exceed"))]
    assert len(keys) > 20
    assert {k: single[k] for k in keys} == {k: row[k] for k in keys}
    assert single["monte_carlo"] == row["monte_carlo"] and single["nominal_draw"] == row["nominal_draw"]


def test_report_escapes_strings_from_logs(tmp_path):
    from replay.disturbance import Disturbance
    from replay.predict import predict
    from replay.report import RunResult, write_report
    from replay.sensor import SensorModel
    from sysid.model import PlantModel
    from test_replay_kernel import paper_config

    model = PlantModel.nominal()
    n = 5000
    w = np.zeros((n, 2)); w[:, 0] = 1e-5 * np.sin(np.arange(n) / 200.0)
    evil = "<script>alert('x')</script>&"
    dist = Disturbance(np.arange(n) / 5000.0, w, w, 5000.0, True, SensorModel(source=evil), (1.0, 1.0), evil)
    p = predict(dist, model, paper_config(model))
    path = write_report(tmp_path, [RunResult(evil, p)], model, paper_config(model), model_label=evil, notes=[evil])
    html = path.read_text()
    assert "<script>" not in html
    pngs = sorted(q.name for q in tmp_path.glob("*.png"))
    assert html.count("data:image/png;base64,") == len(pngs) == 4  # error, spectra, Bode, model
    assert "src='http" not in html and 'src="http' not in html  # self-contained
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt;&amp;" in html


def test_cli_errors_are_one_clear_line(tmp_path, capsys, sim_logs):
    rc = main(["replay", str(sim_logs["horizontal_1mps_reference"]), "--model", str(tmp_path / "none.json"),
               "--controller", str(tmp_path / "none.json")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "cannot read the plant model" in err and "No such file" in err and "esu identify" in err
    bad = tmp_path / "spec.json"
    bad.write_text('{"max_abs_e_tau": 1}')
    rc = main(["validate", str(sim_logs["ident_open_pose_b"]), "--spec", str(bad), "--report", ""])
    assert rc == 2 and "replay spec: max_abs_e_tau: expected only the keys" in capsys.readouterr().err


@pytest.mark.parametrize("pair", ["horizontal_003mps", "horizontal_1mps", "push"])
def test_every_shipped_pair_is_predicted_within_tolerance_of_truth(pair):
    """Truth plant of the run + the controller that ran, sensor noise fitted to the run's stillness and
    the identification run at pose b (as esu validate does), 10 x 5 draws:

    * reference path: the truth's max |e_tau| lies inside the predicted 5-95 % band, and the median is
      within max(20 %, 3 µm) of it;
    * stabilized path (Kalman reconstruction of the measured run): median within max(20 %, 3 µm);
    * the sensed RMS of e_tau (noise floor included) within 15 % of the measured run's (0.03 m/s: +2.8 %).

    Measured: bands 6.25-8.50 vs 8.30 µm (0.03 m/s), 5.86-9.07 vs 6.10 (1 m/s), 6.59-8.18 vs 7.48 (push).
    """
    import datasets
    from controller.config import ControllerConfig
    from replay.disturbance import disturbance_from_log
    from replay.predict import predict
    from replay.validation import tolerance_um, validate_prediction
    from sysid.model import PlantModel

    # the datasets ship with the repository: a load failure is a defect, never a skip
    ref, stab = datasets.load(f"{pair}_reference"), datasets.load(f"{pair}_stabilized")
    ident = datasets.load("ident_open_pose_b")
    model = PlantModel.from_dict(stab.truth["plant_model"])
    cfg = ControllerConfig.from_dict(stab.config["controller"])
    dist = disturbance_from_log(ref, model, source=pair, noise_logs=[("ident_open_pose_b", ident)])
    assert dist.sensor.coloured_corner_hz_std > 0 and "Whittle" in dist.sensor.source
    p = predict(dist, model, cfg)
    est = disturbance_from_log(stab, model, sensor=dist.sensor, source=pair)  # Kalman over the measured run
    v = validate_prediction(p, stab, name=pair, measured_estimate=est)
    assert v.truth is not None
    assert v.truth_in_band, (v.predicted_band, v.truth.max_abs)
    assert abs(v.deviation_um) <= tolerance_um(v.truth.max_abs), (p.stats["tau_true"].max_abs, v.truth.max_abs)
    # what a rig without truth can compare with: the smoother's estimate of the run's true error
    # (it cannot see the tool following slow sensor noise, so its RMS runs up to ~25 % low)
    assert abs(v.estimated.max_abs - v.truth.max_abs) <= tolerance_um(v.truth.max_abs)
    assert abs(v.predicted_sensed.rms / v.measured_sensed.rms - 1) < 0.15
    v2 = validate_prediction(predict(est, model, cfg), stab, name=pair)
    assert abs(v2.deviation_um) <= tolerance_um(v2.truth.max_abs), (v2.predicted_band, v2.truth.max_abs)


def test_a_log_with_dropped_samples_is_refused_with_the_place(sim_logs):
    from dataclasses import replace

    from logging_io import read_log
    from replay.disturbance import disturbance_from_log
    from replay.errors import ReplayDataError
    from sysid.model import PlantModel

    log = read_log(sim_logs["horizontal_1mps_reference"])
    df = log.stabilizer.drop(index=range(1000, 1003)).reset_index(drop=True)
    gappy = replace(log, topics={**log.topics, "/esu/stabilizer": df})
    with pytest.raises(ReplayDataError, match=r"counter jumps at 1 place\(s\) \(first after t = 0\.1998 s, by 4\)"):
        disturbance_from_log(gappy, PlantModel.from_dict(log.truth["plant_model"]), source="gappy")
