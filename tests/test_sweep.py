"""esu sweep / studies: a study on a 2-worker Dask LocalCluster gives the serial table, an interrupted
study resumes without recomputing finished cases, a killed worker loses and duplicates no row, a row
equals the replay made by hand, and bad study files are refused with the line and key."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from esu.errors import EsuError
from esu.workflows.sweep import StudyFileError, evaluate_case, load_study, parse_study, run_study

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "datasets" / "data"
REF = DATA / "horizontal_1mps_reference.mcap"

STUDY = f"""\
[study]
name = "small"
model = "nominal"
controller = "paper"
logs = ["{REF}"]
seed = 3
draws = "2x1"
duration_s = 1.0

[spec]
max_abs_e_tau_m = 7e-6

[axes]
"controller.kp_scale" = [0.9, 1.1]
"plant.extra_delay_s" = {{ start = 0.0, stop = 1e-4, num = 2 }}
"""


@pytest.fixture(scope="module")
def study():
    return parse_study(STUDY, path="small.toml")


@pytest.fixture(scope="module")
def serial(study, tmp_path_factory):
    return run_study(study, tmp_path_factory.mktemp("serial"))


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, memory_limit="1GiB",
                                       dashboard_address=":0")
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_serial_table_is_one_row_per_case_with_the_grid_and_hashes(study, serial):
    t = serial.table
    assert serial.evaluated == 4 and serial.skipped == 0 and len(t) == 4
    assert list(t["case"]) == [0, 1, 2, 3] and t["case_id"].is_unique
    assert list(t["controller.kp_scale"]) == [0.9, 0.9, 1.1, 1.1]
    assert list(t["plant.extra_delay_s"]) == [0.0, 1e-4, 0.0, 1e-4]
    assert set(t["log_sha256"]) == {study.log_sha256[0]} and len(study.log_sha256[0]) == 64
    assert pd.read_parquet(serial.path).equals(t)
    # physics: more loop gain or more delay costs phase margin (the paper design sits near its limit)
    pm = t["phase_margin_deg_tau"].to_numpy()
    assert pm[1] < pm[0] and pm[3] < pm[2] and pm[2] < pm[0]
    # bands bracket the median
    assert np.all(t["max_abs_e_tau_um_p05"] <= t["max_abs_e_tau_um"])
    assert np.all(t["max_abs_e_tau_um"] <= t["max_abs_e_tau_um_p95"])


def test_a_row_equals_the_replay_and_margins_made_by_hand(study, serial):
    """Case 2 (kp x 1.1, no extra delay) against replay.predict and controller.margins called directly."""
    from controller.loop import LoopSpec, margins
    from logging_io import read_log
    from replay import disturbance_from_log, predict
    from replay.montecarlo import Draws

    cfg = study.controller
    p = cfg.tau.replace(kp=cfg.tau.kp * 1.1)
    q = cfg.phi.replace(kp=cfg.phi.kp * 1.1)
    cfg = cfg.replace(tau=p, phi=q)
    dist = disturbance_from_log(read_log(REF), study.model, source=str(REF))
    n = 5000
    ident = hashlib.sha256(f"{dist.run_identity};first {n} samples".encode()).hexdigest()
    dist = dataclasses.replace(dist, t=dist.t[:n], w=dist.w[:n], d=dist.d[:n],
                               **{k: getattr(dist, k)[:n] for k in ("tool", "u") if getattr(dist, k) is not None},
                               identity=ident)
    pred = predict(dist, study.model, cfg, spec=study.spec, seed=3, draws=Draws(2, 1), workers=1)
    row = serial.table.iloc[2]
    med, lo, hi = pred.band("max_abs_e_tau_um")
    assert (row["max_abs_e_tau_um"], row["max_abs_e_tau_um_p05"], row["max_abs_e_tau_um_p95"]) == (med, lo, hi)
    assert row["verdict"] == pred.verdict.label
    m = margins(LoopSpec(study.model.tau, p, cfg.fs_hz, cfg.delay_samples, cfg.discretization, cfg.fs_hz))
    assert row["phase_margin_deg_tau"] == m.phase_margin_deg and row["modulus_margin_tau"] == m.modulus_margin


def test_two_worker_cluster_gives_the_serial_table(study, serial, client, tmp_path):
    res = run_study(study, tmp_path, client=client)
    assert res.evaluated == 4
    pd.testing.assert_frame_equal(res.table, serial.table, check_exact=True)


def test_interrupted_study_resumes_without_recomputing(study, serial, tmp_path):
    class Stop(Exception):
        pass

    def stop_after_two(row):
        if row["case"] == 1:
            raise Stop

    with pytest.raises(Stop):
        run_study(study, tmp_path, on_row=stop_after_two)
    assert len(list((tmp_path / "parts").glob("*.parquet"))) == 2
    calls = []

    def counting(st, case):
        calls.append(case.index)
        return evaluate_case(st, case)

    res = run_study(study, tmp_path, evaluate=counting)
    assert sorted(calls) == [2, 3] and res.evaluated == 2 and res.skipped == 2
    pd.testing.assert_frame_equal(res.table, serial.table, check_exact=True)
    # a third run computes nothing
    calls.clear()
    again = run_study(study, tmp_path, evaluate=counting)
    assert calls == [] and again.skipped == 4


def _die_once(marker_dir: str, study, case):
    """Kill the worker process the first time case 1 is evaluated (the marker file remembers)."""
    marker = Path(marker_dir) / f"died-{case.index}"
    if case.index == 1 and not marker.exists():
        marker.write_text("x")
        os._exit(1)
    return evaluate_case(study, case)


def test_killed_worker_loses_and_duplicates_no_row(study, serial, client, tmp_path):
    import functools

    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        res = run_study(study, tmp_path / "out", client=client,
                        evaluate=functools.partial(_die_once, str(tmp_path)))
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert (tmp_path / "died-1").exists()  # a worker really died
    assert res.evaluated == 4 and list(res.table["case"]) == [0, 1, 2, 3]
    assert len(list((tmp_path / "out" / "parts").glob("*.parquet"))) == 4
    pd.testing.assert_frame_equal(res.table, serial.table, check_exact=True)


BAD = [
    ('"plant.stiffness" = [1.0]', "axes.plant.stiffness", "unknown axis", 15),
    ('"plant.mass_kg" = { start = 0.2, stop = 10.0, num = 0 }', "axes.plant.mass_kg", "empty range", 15),
    ('"sensor.noise_scale" = []', "axes.sensor.noise_scale", "empty list", 15),
    ('"plant.extra_delay_s" = [-1e-4]', "axes.plant.extra_delay_s", ">= 0.0", 15),
]


@pytest.mark.parametrize("line,key,what,lineno", BAD)
def test_bad_axis_is_refused_with_line_and_key(line, key, what, lineno):
    text = STUDY.replace('"plant.extra_delay_s" = { start = 0.0, stop = 1e-4, num = 2 }', line)
    with pytest.raises(StudyFileError) as e:
        parse_study(text, path="bad.toml")
    msg = str(e.value)
    assert isinstance(e.value, EsuError) and isinstance(e.value, ValueError)
    assert f"bad.toml:{lineno}:" in msg and key in msg and what in msg


def test_a_log_that_is_not_a_reference_run_is_refused(tmp_path):
    text = STUDY.replace(str(REF), str(DATA / "ident_open_pose_a.mcap"))
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(StudyFileError, match=rf"{p}:5: study.logs\[0\]: ident_open_pose_a.mcap is a ident run, "
                       "not a reference run"):
        load_study(p)


def test_unknown_study_key_and_model_draw_without_uncertainty_are_refused():
    with pytest.raises(StudyFileError, match=r"bad.toml:3: study.modle: unknown key"):
        parse_study(STUDY.replace('model = "nominal"', 'modle = "nominal"'), path="bad.toml")
    with pytest.raises(StudyFileError, match=r"bad.toml:15: axes.plant.draw: the model carries no parameter"):
        parse_study(STUDY.replace('"plant.extra_delay_s" = { start = 0.0, stop = 1e-4, num = 2 }',
                                  '"plant.draw" = [0, 1]'), path="bad.toml")


def test_cli_runs_a_study_and_refuses_a_bad_one(tmp_path, capsys):
    import json

    from esu.cli.main import main

    good = tmp_path / "one.toml"
    good.write_text(STUDY.split("[axes]")[0])  # one case: the log alone
    assert main(["sweep", str(good), "-o", str(tmp_path / "out"), "--json"]) in (0, 1)
    out = json.loads(capsys.readouterr().out)
    assert out["cases"] == 1 and out["evaluated"] == 1 and sum(out["verdicts"].values()) == 1
    assert pd.read_parquet(out["table"]).shape[0] == 1
    bad = tmp_path / "bad.toml"
    bad.write_text(STUDY.replace('"controller.kp_scale"', '"controller.kq_scale"'))
    assert main(["sweep", str(bad), "-o", str(tmp_path / "out2")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:14: axes.controller.kq_scale: unknown axis" in err
