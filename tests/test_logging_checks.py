"""Checks: each defect planted in a log is found with its exact count; ``esu info`` shows them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from esu.cli.main import main
from logging_io import TOPIC_ROBOT, TOPIC_STABILIZER, LogWriter, Mode, read_log
from logging_io.summary import mode_segments
from logging_io.synthetic import synthetic_frames

CONFIG = {"fs_hz": 5000.0, "source": "rig", "start_time_ns": 0}


def _write(path, stab, robot=None, config=CONFIG, truth=None):
    with LogWriter(path, config, truth=truth) as w:
        w.write_stabilizer(stab)
        if robot is not None:
            w.write_robot_state(robot)


@pytest.fixture
def frames():
    return synthetic_frames(1.0, np.random.default_rng(3), truth=False)


def test_clean_log_has_no_findings(tmp_path, frames):
    _write(tmp_path / "ok.mcap", frames[TOPIC_STABILIZER], frames[TOPIC_ROBOT])
    log = read_log(tmp_path / "ok.mcap")
    assert log.checks.findings == () and log.checks.ok
    st = {c.topic: c for c in log.checks.channels}[TOPIC_STABILIZER]
    assert st.n == 5000 and st.dt_std_s == 0.0 and st.rate_hz == pytest.approx(5000.0)


def test_drops_are_counter_gaps(tmp_path, frames):
    stab = frames[TOPIC_STABILIZER]
    keep = np.ones(5000, bool)
    keep[100:107] = False  # 7 samples lost in one gap
    keep[2000] = False  # and one more
    _write(tmp_path / "d.mcap", {c: v[keep] for c, v in stab.items()})
    log = read_log(tmp_path / "d.mcap")
    (drops,) = log.checks.of_kind("drops")
    assert drops.count == 8 and "2 counter gaps" in drops.message and drops.t_s == pytest.approx(107 * 2e-4)
    (gap,) = log.checks.of_kind("time_gap")
    assert gap.count == 8  # the stamps agree with the counter
    assert not log.checks.ok


def test_time_order_duplicates_and_jitter(tmp_path, frames):
    stab = {c: v.copy() for c, v in frames[TOPIC_STABILIZER].items()}
    lt = stab["log_time_ns"]
    lt[500] = lt[499]  # one duplicated stamp
    lt[1000], lt[1001] = lt[1001], lt[1000]  # one step backwards
    jitter_idx = np.arange(2000, 2400, 40)  # 10 stamps late by 30 % of a period
    lt[jitter_idx] += 60_000
    _write(tmp_path / "t.mcap", stab)
    log = read_log(tmp_path / "t.mcap")
    (dup,) = log.checks.of_kind("duplicate_time")
    assert dup.count == 1
    (back,) = log.checks.of_kind("time_order")
    assert back.count == 1
    (jit,) = log.checks.of_kind("jitter")
    # each late stamp makes one interval 1.3 and the next 0.7 periods long (20 in all); the
    # duplicate and the swap give intervals of 0, 2, -1 and 3 periods, outside the jitter band
    assert jit.count == 2 * 10


def test_non_finite_and_wrong_units(tmp_path, frames):
    stab = {c: v.copy() for c, v in frames[TOPIC_STABILIZER].items()}
    stab["x_l"][[10, 20, 30]] = np.nan
    stab["i_meas_r"][40] = np.inf
    stab["x_r"] = stab["x_r"] * 1e3 + 2.0  # a 2 mm gap logged in mm as if it were metres
    robot = {c: v.copy() for c, v in frames[TOPIC_ROBOT].items()}
    robot["q_2"] = np.degrees(robot["q_2"])  # degrees instead of rad
    _write(tmp_path / "u.mcap", stab, robot)
    log = read_log(tmp_path / "u.mcap")
    nf = {f.message.split(":")[0]: f.count for f in log.checks.of_kind("non_finite")}
    assert nf == {"x_l": 3, "i_meas_r": 1}
    rng = {(f.topic, f.message.split(":")[0]): f.count for f in log.checks.of_kind("range")}
    over_q = int((np.abs(robot["q_2"]) > 2 * np.pi + 0.01).sum())
    assert rng == {(TOPIC_STABILIZER, "x_r"): 5000, (TOPIC_ROBOT, "q_2"): over_q}
    assert over_q > 0


def test_mode_segments():
    t = np.arange(10) * 0.1
    m = np.array([0, 0, 2, 2, 2, 1, 1, 1, 1, 4], np.uint8)
    seg = mode_segments(t, m)
    assert [(s["mode"], s["samples"]) for s in seg] == [("off", 2), ("ident_open", 3), ("stabilizing", 4), ("blocked", 1)]
    assert seg[1]["start_s"] == pytest.approx(0.2) and seg[1]["end_s"] == pytest.approx(0.4)


def test_esu_info_json_and_text(tmp_path, frames, capsys):
    stab = {c: v.copy() for c, v in frames[TOPIC_STABILIZER].items()}
    stab["mode"][:1000] = Mode.ident_open
    truth = {"params": {"zeta_p": 0.012}, "plant": {"tau": {"platform": {"f_hz": 21.7, "zeta": 0.012}}}}
    p = tmp_path / "i.mcap"
    _write(p, stab, frames[TOPIC_ROBOT], truth=truth)
    assert main(["info", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    chans = {c["topic"]: c for c in out["channels"]}
    assert chans[TOPIC_STABILIZER]["messages"] == 5000 and chans[TOPIC_ROBOT]["rate_hz"] == pytest.approx(500.0)
    assert out["duration_s"] == pytest.approx(0.9998)
    assert [(m["mode"], m["samples"]) for m in out["modes"]] == [("ident_open", 1000), ("stabilizing", 4000)]
    assert out["truth"]["plant"]["tau"]["platform"]["f_hz"] == 21.7
    assert out["config"]["fs_hz"] == 5000.0 and out["checks"]["ok"] is True
    assert main(["info", str(p)]) == 0
    text = capsys.readouterr().out
    assert "/esu/stabilizer" in text and "ident_open" in text and "21.7" in text and "checks: ok" in text
    # a truncated file: exit code 1, the loss is shown with the checks, no traceback
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    assert main(["info", str(cut)]) == 1
    captured = capsys.readouterr()
    assert "salvage" in captured.out and "lost" in captured.out and "Traceback" not in captured.err
    assert main(["info", str(cut), "--no-salvage"]) == 2
    assert "salvage=True" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "none.mcap")]) == 2
    assert "not found" in capsys.readouterr().err


@pytest.mark.parametrize("threshold", [0, 2**62], ids=["compiled", "numpy"])
def test_single_pass_reductions_match_numpy(threshold, monkeypatch):
    """The compiled reductions the checks use agree with numpy on edge cases."""
    import logging_io.checks
    from logging_io.checks import _abs_max, _step_extremes

    monkeypatch.setattr(logging_io.checks, "COMPILED_MIN_ROWS", threshold)

    rng = np.random.default_rng(5)
    v = rng.normal(0, 3e-3, 10_001)
    v[17] = -0.02
    assert _abs_max(v) == (True, 0.02)
    assert _abs_max(np.array([-0.0, 0.0])) == (True, 0.0)
    for bad in (np.nan, np.inf, -np.inf):
        w = v.copy()
        w[-1] = bad
        assert _abs_max(w)[0] is False
    assert _abs_max(v.astype(np.float32))[0] is True  # other float types: numpy's min/max
    ns = np.cumsum(rng.integers(150_000, 250_000, 5_000)).astype(np.int64)
    ns[100] = ns[99] - 7  # a step back
    d = np.diff(ns)
    assert _step_extremes(ns) == (int(d.min()), int(d.max()))
    wrap = np.array([2**63 - 2, -(2**63) + 1, 5], np.int64)  # steps overflow int64: modulo 2**64, as np.diff
    with np.errstate(over="ignore"):
        d = np.diff(wrap)
    assert _step_extremes(wrap) == (int(d.min()), int(d.max()))
    assert _step_extremes(np.array([3.0, 1.0, 4.0])) == (-2, 3)


def test_regular_stream_off_the_nominal_rate(tmp_path):
    """Every interval equal but twice the nominal period: a gap finding on every interval."""
    frames = synthetic_frames(1.0, np.random.default_rng(3), start_time_ns=0)
    stab = {c: v[::2] for c, v in frames[TOPIC_STABILIZER].items()}
    stab["counter"] = np.arange(len(stab["log_time_ns"]), dtype=np.uint64)
    p = tmp_path / "half.mcap"
    with LogWriter(p, {"fs_hz": 5000.0, "source": "simulator", "start_time_ns": 0}) as w:
        w.write_stabilizer(stab)
    gap = read_log(p).checks.of_kind("time_gap")
    n = len(stab["log_time_ns"])
    assert len(gap) == 1 and gap[0].count == n - 1 and f"{n - 1} gaps" in gap[0].message
