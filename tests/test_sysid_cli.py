"""``esu identify`` end to end on an MCAP log written with logging_io from synthetic truth data."""

from __future__ import annotations

import json

import numpy as np
import pytest

from esu.cli.main import main
from sysid import PlantModel, multisine, scale_to_limits
from sysid.synthetic import stabilizer_frame

FS = 5000.0
TRUTH = PlantModel.nominal()


@pytest.fixture(scope="module")
def ident_log(tmp_path_factory):
    import logging_io
    rng = np.random.default_rng(8)
    # tau on even, phi on odd lines of a 2 s period (both DOF at once, separable)
    e_tau = multisine(FS, 2.0, 15, 3.0, 80.0, line_step=2, rng=rng, phase="random")
    e_phi = multisine(FS, 2.0, 15, 3.5, 80.0, line_step=2, rng=rng, phase="random")
    e_tau = scale_to_limits(e_tau, TRUTH.tau, force_limit=8.0)
    e_phi = scale_to_limits(e_phi, TRUTH.phi, force_limit=0.24, stroke_m=2.5e-3 / 0.03)
    frame = stabilizer_frame(TRUTH, e_tau.signal, e_phi.signal, FS, rng, sensor_white_std=1e-6)
    frame["log_time_ns"] = (np.arange(len(frame)) * 200_000).astype(np.int64)
    frame["counter"] = np.arange(len(frame), dtype=np.uint64)
    path = tmp_path_factory.mktemp("ident") / "ident_open.mcap"
    config = {"schema_version": "1.0", "fs_hz": FS, "d_m": 0.06, "actuator_arm_m": 0.03,
              "force_constant_n_per_a": [10.0, 10.0], "mode": "ident_open", "source": "simulator",
              "start_time_ns": 0, "excitation": {"tau": e_tau.description, "phi": e_phi.description}}
    with logging_io.LogWriter(path, config, truth={"plant_model": TRUTH.to_dict()}) as w:
        w.write_stabilizer(frame)
    return path


def test_identify_json_model_and_report(ident_log, tmp_path, capsys):
    import shutil

    model_path = tmp_path / "model.json"
    report = tmp_path / "report"
    hostile = tmp_path / "ident <b>&'$\\foo$.mcap"  # HTML, quote and mathtext in the file name
    shutil.copy(ident_log, hostile)
    rc = main(["identify", str(hostile), "-o", str(model_path), "--report", str(report), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    model = PlantModel.from_json(model_path.read_text())
    for dof in ("tau", "phi"):
        t = TRUTH.dof(dof)
        s = out[dof]
        assert abs(s["platform"]["f_hz"] / t.platform.f_hz - 1) < 1e-3
        assert abs(s["platform"]["zeta"] / t.platform.zeta - 1) < 0.1
        assert s["platform"]["f_hz_std"] > 0 and s["platform"]["zeta_std"] > 0
        pair = s["robot_pairs"][0]
        assert set(pair) >= {"pole_f_hz", "pole_zeta", "zero_f_hz", "zero_zeta", "pole_f_hz_std", "zero_f_hz_std"}
        assert abs(pair["zero_f_hz"] / t.robot_pairs[0].zero_f_hz - 1) < 0.01
        assert s["order"] == 1 and s["validation"]["nrmse_percent"] < 10
        assert model.dof(dof).platform.f_hz == pytest.approx(s["platform"]["f_hz"])
    for name in ("tau_bode", "tau_coherence", "tau_stabilization", "phi_validation"):
        assert (report / f"{name}.png").stat().st_size > 10_000
    page = (report / "report.html").read_text()
    assert "<h2>ident &lt;b&gt;&amp;&#x27;$\\foo$.mcap</h2>" in page and "<b>" not in page
    assert page.count("data:image/png;base64,") == 8
    assert f"{model.tau.platform.f_hz:.6g}" in page  # the modes table carries the fitted numbers
    summary = (report / "report.md").read_text()
    assert "## ident \\<b\\>&'\\$\\\\foo\\$\\.mcap" in summary and "platform" in summary
    assert sorted(p.name for p in report.iterdir()) == sorted(
        ["report.html", "report.md"] + [f"{d}_{n}.png" for d in ("tau", "phi")
                                        for n in ("bode", "coherence", "stabilization", "validation")])


def test_identify_refuses_a_log_without_identification_samples(tmp_path, capsys):
    import logging_io
    n = 5000
    frame = {"log_time_ns": (np.arange(n) * 200_000).astype(np.int64), "counter": np.arange(n, dtype=np.uint64),
             **{c: np.zeros(n) for c in ("x_l", "x_r", "i_des_l", "i_des_r", "i_meas_l", "i_meas_r", "tau_d", "phi_d",
                                         "exc_l", "exc_r")},
             "mode": np.ones(n, dtype=np.uint8)}
    path = tmp_path / "stab.mcap"
    with logging_io.LogWriter(path, {"schema_version": "1.0", "fs_hz": FS, "source": "simulator",
                                     "mode": "stabilizing"}) as w:
        w.write_stabilizer(frame)
    assert main(["identify", str(path)]) == 2
    assert "no identification samples" in capsys.readouterr().err


def test_identify_windows_report_the_modes_per_window(ident_log, capsys):
    assert main(["identify", str(ident_log), "--window", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["windows"]["ident_open.mcap"]["tau"]
    assert [r["label"] for r in rows] == ["6.00-16.00 s", "16.00-26.00 s"]
    for r in rows:
        assert abs(r["pair0_zero_f_hz"] / TRUTH.tau.robot_pairs[0].zero_f_hz - 1) < 0.01
        assert abs(r["platform_f_hz"] / TRUTH.tau.platform.f_hz - 1) < 1e-3


def test_identify_settle_auto_keeps_steady_periods_and_meets_the_targets(ident_log, capsys):
    """``--settle auto`` (the synthetic log starts in periodic steady state): platform f within 0.1 %
    and damping within 10 % of the truth, like the default; a bad value is a one-line usage error."""
    assert main(["identify", str(ident_log), "--settle", "auto", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for dof in ("tau", "phi"):
        true = TRUTH.dof(dof).platform
        assert out[dof]["platform"]["f_hz"] == pytest.approx(true.f_hz, rel=1e-3)
        assert out[dof]["platform"]["zeta"] == pytest.approx(true.zeta, rel=0.10)
    assert main(["identify", str(ident_log), "--settle", "soon"]) == 2
    assert "expected a finite number from 0 to 3600 [s] or 'auto'; found 'soon'" in capsys.readouterr().err
