"""The verdict to gate on: exit codes, the limit in the verdict, the JSON and the figures."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from esu.cli.main import main


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """The shipped 1 m/s pair with the truth plant and the controller that ran (truth max |e_tau| 6.5 µm)."""
    import datasets
    from logging_io import read_log

    ref, stab = Path(datasets.path("horizontal_1mps_reference")), Path(datasets.path("horizontal_1mps_stabilized"))
    log = read_log(stab)
    d = tmp_path_factory.mktemp("json")
    (d / "model.json").write_text(json.dumps(log.truth["plant_model"]))
    (d / "controller.json").write_text(json.dumps(log.config["controller"]))
    truth_um = float(log.truth["summary"]["e_tau_max_abs_m"]) * 1e6
    return ref, stab, d / "model.json", d / "controller.json", truth_um


def _limit_lines(fig):
    """y data of the lines tagged as the ±limit of e_tau."""
    return {ln.get_gid(): np.asarray(ln.get_ydata(), float) for ax in fig.axes for ln in ax.lines
            if (ln.get_gid() or "").startswith("limit")}


def test_a_run_failing_at_5_um_exits_1_says_so_and_shows_5_um_everywhere(pair, tmp_path, capsys, monkeypatch):
    ref, stab, model, ctrl, truth_um = pair
    assert truth_um > 5.0  # the truth fails at 5 µm too
    import replay.report as report

    figures = {}
    real_png = report._png

    def spy(fig, path):
        figures[path.name] = _limit_lines(fig)
        return real_png(fig, path)

    monkeypatch.setattr(report, "_png", spy)
    rc = main(["replay", str(ref), "--model", str(model), "--controller", str(ctrl), "--max-e-tau-um", "5",
               "--draws", "20", "--report", str(tmp_path / "rep"), "--json"])
    out = capsys.readouterr()
    assert rc == 1
    assert "verdict FAIL" in out.err and "max |e_tau| > 5 µm" in out.err
    s = json.loads(out.out)
    assert s["verdict"] == "fail" and s["limits"]["max_abs_e_tau_um"] == 5.0 and s["limits"]["max_risk"] == 0.05
    assert s["p_exceed_e_tau"] > 0.05 and "> 5 µm" in s["failed_checks"][0]
    assert "4.99999" not in out.out + out.err
    assert s["toolkit_version"] not in ("", "unknown")
    hashes = {i["role"]: i["sha256"] for i in s["inputs"]}
    for role, path in (("log", ref), ("model", model), ("controller", ctrl)):
        assert hashes[role] == hashlib.sha256(Path(path).read_bytes()).hexdigest()
    # the figures: the error figure's ±limit lines sit at ±5 µm, no line at ±20 µm
    err_fig = next(v for k, v in figures.items() if k.endswith("_error.png"))
    assert set(err_fig) == {"limit+", "limit-"}
    np.testing.assert_array_equal(err_fig["limit+"], [5.0, 5.0])
    np.testing.assert_array_equal(err_fig["limit-"], [-5.0, -5.0])
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "±5 µm" in html or "5 µm" in html
    assert "20 µm" not in html


def test_the_same_run_passes_at_20_um_and_bad_input_exits_2(pair, capsys):
    ref, _, model, ctrl, _ = pair
    rc = main(["replay", str(ref), "--model", str(model), "--controller", str(ctrl), "--draws", "20", "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0 and s["verdict"] == "pass" and s["limits"]["max_abs_e_tau_um"] == 20.0
    for bad in (["--max-risk", "1.5"], ["--max-e-tau-um", "-1"], ["--draws", "many"]):
        rc = main(["replay", str(ref), "--model", str(model), "--controller", str(ctrl), *bad])
        err = capsys.readouterr().err
        assert rc == 2 and "error" in err, bad
