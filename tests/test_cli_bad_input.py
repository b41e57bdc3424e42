"""Bad input to every ``esu`` subcommand: exit code 2, exactly one line on stderr, no traceback.

The matrix builds each bad input itself: every file argument of every subcommand is handed a
missing file, a directory, an empty file, random bytes, a file of another kind, a file of the
right kind with the wrong schema, NaN / inf / huge / negative values, non-UTF-8 bytes and a
non-UTF-8 file name; every numeric option gets NaN, inf, huge, negative and zero where those
are out of range; every output option gets a directory where a file belongs, an unwritable
place and (where the command is cheap) a full disk. The calls run ``esu.cli.main.main``
in-process with stderr captured; a few subprocess runs check the real exit code and stream.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import datasets
from esu.cli.main import main

REFERENCE = "horizontal_1mps_reference"
STABILIZED = "horizontal_1mps_stabilized"


def run_cli(argv, capsys) -> tuple[object, str, str]:
    """(exit code, stdout, stderr) of one in-process ``esu`` call."""
    capsys.readouterr()
    try:
        code: object = main([os.fsdecode(a) for a in argv])
    except SystemExit as exc:  # what main must not let out
        code = f"SystemExit({exc.code})"
    except BaseException as exc:  # noqa: BLE001 - reported as the failure
        code = f"raised {type(exc).__name__}: {exc}"[:300]
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(argv, capsys, expect_in: str | None = None) -> str:
    code, _, err = run_cli(argv, capsys)
    lines = err.splitlines()
    shown = " ".join(os.fsdecode(a) for a in argv)
    assert code == 2, f"esu {shown}: exit {code!r}, stderr {err[-600:]!r}"
    assert len(lines) == 1 and "Traceback" not in err, f"esu {shown}: {len(lines)} stderr lines: {err[-600:]!r}"
    assert lines[0].startswith("esu") and ": error: " in lines[0], lines[0]
    assert all(ch == "\t" or ord(ch) >= 0x20 for ch in lines[0]), f"control characters printed: {lines[0]!r}"
    if expect_in is not None:
        assert expect_in in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------------------------- good files
@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """Valid inputs of every kind, so each case breaks exactly one argument."""
    from controller import ControllerConfig
    from logging_io import read_log
    from replay.metrics import Spec
    from replay.sensor import SensorModel
    from sysid.model import PlantModel

    if not datasets.path(REFERENCE).exists():  # pragma: no cover - the shipped logs are in the repo
        pytest.skip("shipped datasets not built (python -m datasets.build)")
    d = tmp_path_factory.mktemp("good")
    files = {"log": datasets.path(REFERENCE), "ctllog": datasets.path(STABILIZED), "dir": d}
    cfg = read_log(datasets.path(STABILIZED), topics=[]).config["controller"]
    texts = {
        "model": PlantModel.nominal().to_json(),
        "controller": ControllerConfig.from_dict(cfg).to_json(),
        "spec": Spec().to_json(),
        "sensor": SensorModel().to_json(),
        "mapping": json.dumps({"x_l": {"column": "x_l", "unit": "m"}}),
        "config": json.dumps({"d_m": 0.05, "scenario": "bench test"}),
    }
    for name, text in texts.items():
        (d / f"{name}.json").write_text(text)
        files[name] = d / f"{name}.json"
    n = 50
    t = np.arange(n) / 5000.0
    rows = "\n".join(f"{a:.6f},{b:.6e},{c:.6e}" for a, b, c in zip(t, 1e-5 * np.sin(t), 1e-5 * np.cos(t)))
    (d / "rig.csv").write_text("t [s],x_l [m],x_r [m]\n" + rows + "\n")
    files["source"] = d / "rig.csv"
    m = 20  # a robot record at 500 Hz over the same 10 ms
    head = "t [s]," + ",".join([f"q_{j} [rad]" for j in range(6)] + [f"tcp_pose_{j} [{'m' if j < 3 else 'rad'}]" for j in range(6)])
    rows = "\n".join(f"{k / 500.0:.6f}," + ",".join(f"{0.01 * k + 0.1 * j:.6f}" for j in range(12)) for k in range(m))
    (d / "robot.csv").write_text(head + "\n" + rows + "\n")
    files["robot"] = d / "robot.csv"
    return files


def _write_log(path: Path, config: dict, good_log: Path) -> Path:
    """An ESU log whose run config is ``config`` as given (the writer's own checks bypassed)."""
    from unittest import mock

    import logging_io.writer as writer
    from logging_io import read_log

    frame = read_log(good_log, topics=["/esu/stabilizer"]).stabilizer.iloc[:200]
    raw = lambda value: {"json": json.dumps(value)}  # noqa: E731 - NaN written as NaN, keys unchecked
    with mock.patch.object(writer, "normalise_config", lambda c: dict(c)), \
            mock.patch.object(writer, "encode_record", raw):
        with writer.LogWriter(path, config) as w:
            w.write_stabilizer(frame)
    return path


# Bad variants of each JSON kind: (kind of the slot) -> {case: dict mutator}
def _set(d: dict, keys: tuple, value) -> dict:
    out = json.loads(json.dumps(d))
    node = out
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    return out


_JSON_VALUES = {
    "model": {"nan": (("tau", "platform", "f_hz"), math.nan), "inf": (("tau", "platform", "zeta"), math.inf),
              "huge": (("tau", "platform", "f_hz"), 1e300), "negative": (("phi", "platform", "gain"), -1.0)},
    "controller": {"nan": (("tau", "kp"), math.nan), "inf": (("phi", "g"), math.inf),
                   "huge": (("delay_samples",), 10**9), "negative": (("fs_hz",), -5000.0)},
    "spec": {"nan": (("max_abs_e_tau_m",), math.nan), "inf": (("settle_s",), math.inf),
             "huge": (("settle_s",), 1e300), "negative": (("rms_force_n",), -1.0)},
    "sensor": {"nan": (("noise_std_m",), math.nan), "inf": (("quantization_m",), math.inf),
               "huge": (("delay_samples",), 10**9), "negative": (("noise_std_m",), -1e-6)},
    "config": {"nan": (("d_m",), math.nan), "inf": (("d_m",), math.inf), "huge": (("d_m",), 1e300),
               "negative": (("d_m",), -0.06)},
    "mapping": {"nan": (("x_l", "scale"), math.nan), "inf": (("x_l", "scale"), math.inf),
                "huge": (("x_l", "scale"), 1e300), "negative": (("x_l", "scale"), -0.0)},
}
_WRONG_SCHEMA = {"config": "model", "model": "controller", "controller": "model", "spec": "model", "sensor": "model",
                 "mapping": "model"}
_LOG_VALUES = {"nan": ("fs_hz", math.nan), "inf": ("fs_hz", math.inf), "huge": ("start_time_ns", 2**70),
               "negative": ("fs_hz", -5000.0)}

KINDS = ("missing", "directory", "empty", "random", "wrong_kind", "wrong_schema", "nan", "inf", "huge",
         "negative", "non_utf8", "non_utf8_name", "nested")


@pytest.fixture(scope="module")
def bad(good, tmp_path_factory):
    """``bad(slot_kind, case) -> path`` (built once per pair)."""
    from logging_io import read_log

    d = tmp_path_factory.mktemp("bad")
    rng = np.random.default_rng(17)
    cache: dict = {}
    good_cfg = read_log(good["log"], topics=[]).config

    def make(kind: str, case: str) -> Path:
        if kind == "ctllog":  # a log that carries a controller: broken the same ways as any log
            kind = "log"
        if (kind, case) in cache:
            return cache[kind, case]
        ext = {"log": ".mcap", "source": ".csv", "robot": ".csv"}.get(kind, ".json")
        p = d / f"{kind}_{case}{ext}"
        if case == "missing":
            p = d / f"absent_{kind}{ext}"
        elif case == "directory":
            p = d / f"dir_{kind}{ext}"
            p.mkdir()
        elif case == "empty":
            p.write_bytes(b"")
        elif case == "random":
            p.write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
        elif case == "non_utf8_name":
            p = Path(os.fsdecode(bytes(d) + f"/{kind}_\xff".encode("latin-1") + b"\x1b]0;pwned\x07" + ext.encode()))
            p.write_bytes(rng.integers(0, 256, 512, dtype=np.uint8).tobytes())
        elif case == "nested":
            p.write_text("[" * 200_000 + "]" * 200_000)
        elif kind == "log":
            if case == "wrong_kind":
                p.write_bytes(good["model"].read_bytes())
            elif case == "wrong_schema":
                _write_log(p, {**good_cfg, "schema_version": "9.0"}, good["log"])
            elif case == "non_utf8":  # config bytes that are not UTF-8, patched in after writing
                _write_log(p, {**good_cfg, "scenario": "ZQZQZQ"}, good["log"])
                p.write_bytes(p.read_bytes().replace(b"ZQZQZQ", b"\xff\xfe\xc3\x28\xa0\xa1"))
            else:
                key, value = _LOG_VALUES[case]
                _write_log(p, {**good_cfg, key: value}, good["log"])
        elif kind in ("source", "robot"):
            text = good[kind].read_text()
            if case == "wrong_kind":
                p.write_bytes(Path(good["log"]).read_bytes()[:65536])
            elif case == "wrong_schema":
                p.write_text("alpha;beta\nfoo;bar\n")
            elif case == "non_utf8":
                head, body = text.split("\n", 1)  # a latin-1 µ in the header's time unit
                p.write_bytes(head.replace("t [s]", "t [\xb5s]").encode("latin-1") + b"\n" + body.encode())
            else:
                value = {"nan": "nan", "inf": "inf", "huge": "1e300", "negative": "-1e300"}[case]
                lines = text.splitlines()
                cells = lines[5].split(",")
                lines[5] = ",".join([cells[0]] + [value] * (len(cells) - 1))
                p.write_text("\n".join(lines) + "\n")
        else:  # JSON files
            base = json.loads(good[kind].read_text())
            if case == "wrong_kind":
                p.write_bytes(Path(good["log"]).read_bytes()[:65536])
            elif case == "wrong_schema":
                p.write_text(good[_WRONG_SCHEMA[kind]].read_text())
            elif case == "non_utf8":
                p.write_bytes(json.dumps(base).encode()[:-1] + b', "note": "\xff\xfe"}')
            else:
                keys, value = _JSON_VALUES[kind][case]
                p.write_text(json.dumps(_set(base, keys, value)))
        cache[kind, case] = p
        return p

    return make


def _slots(good, out):
    """(name, slot kind, argv builder) for every file argument of every subcommand."""
    g = {k: str(v) for k, v in good.items()}
    return [
        ("info LOG", "log", lambda x: ["info", x]),
        ("plot LOG", "log", lambda x: ["plot", x, "-o", out("plot.png")]),
        ("identify LOG", "log", lambda x: ["identify", x]),
        ("validate LOG", "log", lambda x: ["validate", x, "--report", ""]),
        ("replay LOG", "log", lambda x: ["replay", x, "--model", g["model"], "--controller", g["controller"]]),
        ("replay --measured", "log", lambda x: ["replay", g["log"], "--model", g["model"], "--controller",
                                                g["controller"], "--measured", x]),
        ("simulate --controller LOG", "ctllog", lambda x: ["simulate", "standstill_off", "-o", out("sim.mcap"),
                                                        "--duration", "0.05", "--controller", x]),
        ("replay --model", "model", lambda x: ["replay", g["log"], "--model", x, "--controller", g["controller"]]),
        ("replay --controller", "controller", lambda x: ["replay", g["log"], "--model", g["model"],
                                                         "--controller", x]),
        ("replay --spec", "spec", lambda x: ["replay", g["log"], "--model", g["model"], "--controller",
                                             g["controller"], "--spec", x]),
        ("replay --sensor", "sensor", lambda x: ["replay", g["log"], "--model", g["model"], "--controller",
                                                 g["controller"], "--sensor", x]),
        ("validate --spec", "spec", lambda x: ["validate", g["log"], "--spec", x, "--report", ""]),
        ("demo --spec", "spec", lambda x: ["demo", "--spec", x, "--report", ""]),
        ("tune MODEL", "model", lambda x: ["tune", x]),
        ("tune --base", "controller", lambda x: ["tune", g["model"], "--base", x]),
        ("loop CONTROLLER", "controller", lambda x: ["loop", x, "--plant", g["model"]]),
        ("loop --plant", "model", lambda x: ["loop", g["controller"], "--plant", x]),
        ("export CONTROLLER", "controller", lambda x: ["export", x, "--c-header"]),
        ("simulate --controller JSON", "controller", lambda x: ["simulate", "standstill_off", "-o", out("s.mcap"),
                                                                "--duration", "0.05", "--controller", x]),
        # --strict: values the log checks find implausible (1e300 m) are refused instead of written with a finding
        ("convert IN", "source", lambda x: ["convert", x, out("conv.mcap"), "--mode", "blocked", "--strict"]),
        ("convert --mapping", "mapping", lambda x: ["convert", g["source"], out("conv.mcap"), "--mode", "blocked",
                                                    "--strict", "--mapping", x]),
        ("record --config", "config", lambda x: ["record", out("rec.mcap"), "--port", "0", "--duration-s", "0.2",
                                                 "--quiet", "--config", x]),
        ("emulate RUN", "log", lambda x: ["emulate", x, "--port", "9", "--speed", "0"]),
        ("convert --robot", "robot", lambda x: ["convert", g["source"], out("conv.mcap"), "--mode", "blocked",
                                                "--strict", "--robot-offset-s", "0", "--robot", x]),
    ]


def _slot_kinds() -> list[tuple[str, str]]:
    dummy = dict.fromkeys(("config", "log", "ctllog", "model", "controller", "spec", "sensor", "mapping", "source", "robot"), "x")
    return [(name, kind) for name, kind, _ in _slots(dummy, str)]


FILE_CASES = [(i, k) for i, (_, kind) in enumerate(_slot_kinds()) for k in KINDS
              if not (k == "nested" and kind in ("log", "ctllog", "source", "robot"))]

#: Cases the matrix finds that other engineers' parts still miss (reported to them); not strict,
#: so a fix shows up as XPASS and the entry is dropped. Key: (slot name, case).
KNOWN_GAPS: dict[tuple[str, str], str] = {}  # (slot, case) -> reason, for gaps waiting on a fix (none now)


def _file_param(i: int, case: str):
    name = _slot_kinds()[i][0]
    reason = KNOWN_GAPS.get((name, case))
    marks = [pytest.mark.xfail(reason=reason, strict=False)] if reason else []
    return pytest.param(i, case, marks=marks, id=f"{name}-{case}".replace(" ", "_"))


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("out")
    return lambda name: str(d / name)


_CHEAP_SLOTS = ("info LOG", "record --config", "export CONTROLLER", "simulate --controller LOG", "simulate --controller JSON",
                "convert IN", "convert --mapping", "convert --robot")


@pytest.mark.parametrize("slot", [i for i, (name, _) in enumerate(_slot_kinds()) if name in _CHEAP_SLOTS])
def test_the_good_inputs_pass(slot, good, out_dir, capsys):
    """The matrix breaks one argument of a call that succeeds: with the good file the call exits 0."""
    name, kind, argv = _slots(good, out_dir)[slot]
    code, _, err = run_cli(argv(str(good[kind])), capsys)
    told = [ln for ln in err.splitlines() if not ln.startswith("esu record: listening on ")]  # its address
    assert code == 0 and told == [], (name, code, err)


@pytest.mark.parametrize("slot,case", [_file_param(i, k) for i, k in FILE_CASES])
def test_bad_file_is_one_line_exit_2(slot, case, good, bad, out_dir, capsys):
    name, kind, argv = _slots(good, out_dir)[slot]
    if name == "info LOG" and case == "non_utf8":
        # samples intact, metadata damaged: esu info shows what it salvaged and exits 1 (its contract)
        code, out, err = run_cli(argv(str(bad(kind, case))), capsys)
        assert code == 1 and "PROBLEMS" in out and err == "", (code, out[-800:], err)
        return
    if name == "emulate RUN" and case == "non_utf8":
        # emulate needs the samples only: it streams what was salvaged and says what was damaged
        code, out, err = run_cli(argv(str(bad(kind, case))), capsys)
        lines = err.splitlines()
        assert code == 0 and lines and all(ln.startswith("esu: warning: LogSalvageWarning") for ln in lines), err
        return
    assert_one_line_error(argv(str(bad(kind, case))), capsys)


# ------------------------------------------------------------------------------- numeric options
_LOG = str(datasets.path(REFERENCE))


def _numeric_cases():
    """(argv prefix, option, bad values) for every numeric option; the prefix is otherwise valid."""
    sim = ["simulate", "standstill_off", "-o", "/nonexistent-dir/never.mcap"]
    rep = ["replay", _LOG, "--model", "M", "--controller", "C"]
    conv = ["convert", "in.csv", "out.mcap"]
    tune = ["tune", "model.json"]
    nan, inf, neg = "nan", "inf", "-1"
    return [
        (rep, "--seed", [neg, "1.5", str(2**70)]),
        (["validate", _LOG], "--seed", [neg]),
        (["demo"], "--seed", [neg]),
        (sim, "--seed", [neg]),
        (sim, "--truth-seed", [neg]),
        (["plot", _LOG], "--dpi", ["0", "-5", "20000", nan]),
        (sim, "--duration", ["0", neg, nan, inf, "1e9"]),
        (["identify", _LOG], "--pairs", [neg, "100", nan]),
        (["identify", _LOG], "--max-pairs", [neg, "100"]),
        (["identify", _LOG], "--periods", ["0", neg, nan]),
        (["identify", _LOG], "--window", [nan, "0", neg, inf, "1e9"]),
        (["identify", _LOG], "--settle", ["1e9", nan, neg, inf]),
        (["loop", "c.json", "--plant", "m.json"], "--robot-mass-kg", ["0", nan, neg, inf, "1e300"]),
        (conv, "--start-time-ns", [str(2**70), neg, "1e9"]),
        (conv, "--d-m", ["0", nan, inf, "1e9"]),
        (conv, "--actuator-arm-m", ["0", nan, neg]),
        (conv, "--fs-hz", ["0", nan, inf, "1e12"]),
        (conv, "--robot-offset-s", [nan, inf, "1e300"]),
        (rep, "--sensor-delay-samples", ["1e9", str(10**9), neg]),
        (rep, "--max-e-tau-um", [nan, neg, inf]),
        (rep, "--max-risk", [nan, neg, "1"]),
        (["validate", _LOG], "--max-e-tau-um", ["0"]),
        (tune, "--target-hz", ["0", nan, inf, "1e9"]),
        (tune, "--zeta-c", ["0", nan, neg, "1e6"]),
        (tune, "--damping", ["0", nan, "2"]),
        (tune, "--integral-hz", [nan, neg, "1e9"]),
        (tune, "--min-gm-db", [nan, neg, "1e6"]),
        (tune, "--min-pm-deg", [nan, neg, "400"]),
        (tune, "--min-mm", [nan, neg, "2"]),
        (tune, "--fs-hz", ["0", nan, inf, "1e12"]),
        (tune, "--delay-samples", [neg, str(10**9), "0.5"]),
        (["record", "out.mcap"], "--port", [neg, "65536", nan]),
        (["record", "out.mcap"], "--fs-hz", ["0", nan, "1e12"]),
        (["record", "out.mcap"], "--duration-s", ["0", nan, inf, "1e300"]),
        (["record", "out.mcap"], "--idle-timeout-s", ["0", nan, neg]),
        (["record", "out.mcap"], "--flush-interval-s", ["0", nan, "1e9"]),
        (["record", "out.mcap"], "--rtde-hz", ["0", nan, "1e6"]),
        (["record", "out.mcap"], "--foxglove-port", [neg, "65536"]),
        (["record", "out.mcap"], "--foxglove-every", ["0", neg]),
        (["sweep", "study.toml", "-o", "out"], "--workers", ["0", neg, "1e3", str(10**6)]),
        (["emulate", "--synthetic", "1"], "--seed", [neg]),
        (["emulate", _LOG], "--synthetic", ["0", nan, inf, "1e9"]),
        (["emulate", _LOG], "--port", [neg, "70000"]),
        (["emulate", _LOG], "--samples-per-datagram", ["0", neg, str(10**9)]),
        (["emulate", _LOG], "--speed", [nan, neg, inf]),
        (["emulate", _LOG], "--duration-s", ["0", nan, neg]),
        (["emulate", _LOG], "--drop", [nan, neg, "1.5"]),
        (["emulate", _LOG], "--duplicate", [nan, "2"]),
        (["emulate", _LOG], "--reorder", [neg, inf]),
    ]


NUMERIC = [(p, o, v) for p, o, vs in _numeric_cases() for v in vs]
@pytest.mark.parametrize("prefix,option,value", NUMERIC, ids=[f"{p[0]}{o}={v}" for p, o, v in NUMERIC])
def test_bad_numeric_option_is_refused_at_parse_time(prefix, option, value, capsys):
    line = assert_one_line_error([*prefix, option, value], capsys)
    assert f"argument {option}" in line and "expected" in line and repr(value) in line, line


def test_band_and_force_constant_values_are_checked(capsys):
    for band in (["nan", "60"], ["-1", "60"], ["4", "inf"], ["0", "60"]):
        line = assert_one_line_error(["identify", _LOG, "--band", *band], capsys)
        assert "argument --band" in line
    line = assert_one_line_error(["identify", _LOG, "--band", "60", "4"], capsys)
    assert "60" in line and "4" in line
    for kf in ("nan", "0", "-10", "1e300"):
        line = assert_one_line_error(["convert", "in.csv", "out.mcap", "--force-constant", kf], capsys)
        assert "argument --force-constant" in line


def test_a_valid_number_still_parses(good, tmp_path, capsys):
    """The checks refuse what is out of range only: the boundaries themselves are accepted."""
    from esu.cli._options import number

    assert number(int, 0, 5)("0") == 0 and number(int, 0, 5)("5") == 5
    assert number(float, 0, lo_open=True)("1e-300") == 1e-300
    assert number(float, 0, 3600, also=("auto",))("auto") == "auto"
    for text, f in (("0", number(float, 0, lo_open=True)), ("5", number(int, 0, 5, hi_open=True))):
        with pytest.raises(Exception, match="expected"):
            f(text)
    out = tmp_path / "ctl.h"
    code, _, err = run_cli(["export", str(good["controller"]), "--c-header", "-o", str(out)], capsys)
    assert code == 0 and out.stat().st_size > 1000, err


# ------------------------------------------------------------------------------- outputs
def _unwritable_dir(tmp_path) -> Path:
    """A directory nothing can be created in: read-only for a user; root needs a kernel directory."""
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        if not Path("/sys").is_dir():  # pragma: no cover
            pytest.skip("running as root without /sys: no directory refuses writes")
        return Path("/sys")
    d = tmp_path / "readonly"
    d.mkdir()
    d.chmod(0o500)
    return d


def test_outputs_onto_a_directory_or_an_unwritable_place(good, tmp_path, capsys):
    g = {k: str(v) for k, v in good.items()}
    ro = _unwritable_dir(tmp_path)
    a_file = tmp_path / "a_file.txt"
    a_file.write_text("x")
    file_outputs = [
        lambda o: ["record", o, "--port", "0", "--duration-s", "0.1", "--quiet"],
        lambda o: ["identify", g["log"], "-o", o],
        lambda o: ["tune", g["model"], "-o", o],
        lambda o: ["export", g["controller"], "--c-header", "-o", o],
        lambda o: ["simulate", "standstill_off", "--duration", "0.05", "-o", o],
        lambda o: ["convert", g["source"], o, "--mode", "blocked"],
    ]
    dir_outputs = [
        lambda o: ["identify", g["log"], "--report", o],
        lambda o: ["loop", g["controller"], "--plant", g["model"], "--plot", o],
        lambda o: ["replay", g["log"], "--model", g["model"], "--controller", g["controller"], "--report", o],
        lambda o: ["validate", g["log"], "--report", o],
        lambda o: ["demo", "--report", o],
    ]
    for argv in file_outputs:
        for target in (str(tmp_path), str(ro / "out.bin"), str(ro / "sub" / "out.bin")):
            assert_one_line_error(argv(target), capsys)
    for argv in dir_outputs:
        for target in (str(a_file), str(ro / "report")):
            assert_one_line_error(argv(target), capsys)
    for target in (str(ro / "plot.png"), str(tmp_path / "plot.txt")):
        assert_one_line_error(["plot", g["log"], "-o", target], capsys)


def test_plot_prints_the_path_it_writes(good, tmp_path, capsys):
    """``plot -o DIR`` writes DIR/<log>.png, ``-o name`` writes name.png: the path printed is the file."""
    for target, written in ((tmp_path, tmp_path / f"{REFERENCE}.png"), (tmp_path / "fig", tmp_path / "fig.png"),
                            (tmp_path / "fig.svg", tmp_path / "fig.svg")):
        code, out, err = run_cli(["plot", str(good["log"]), "-o", str(target)], capsys)
        assert code == 0 and out == f"wrote {written}\n", (out, err)
        assert written.stat().st_size > 10_000


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (a device whose writes fail: ENOSPC)")
def test_a_full_disk_is_one_clear_error(good, capsys):
    g = {k: str(v) for k, v in good.items()}
    for argv in (["export", g["controller"], "--c-header", "-o", "/dev/full"],
                 ["tune", g["model"], "--strategy", "paper", "-o", "/dev/full"],
                 ["simulate", "standstill_off", "--duration", "0.05", "-o", "/dev/full"],
                 ["convert", g["source"], "/dev/full", "--mode", "blocked"]):
        line = assert_one_line_error(argv, capsys)
        assert "No space left on device" in line, line


class _FullAfter:
    """A file's ``write`` that fails with ENOSPC once ``budget`` bytes were written."""

    def __init__(self, f, budget: int) -> None:
        self._write, self.left = f.write, budget

    def write(self, data) -> int:
        if len(data) > self.left:
            raise OSError(28, "No space left on device")
        self.left -= len(data)
        return self._write(data)


def test_log_writer_on_a_full_disk_raises_one_clean_error(tmp_path):
    """The first error (ENOSPC) surfaces as a LogFileError, and close() does not replace it."""
    from logging_io import LogWriter
    from logging_io.errors import LogFileError
    from logging_io.synthetic import synthetic_frames

    if not Path("/dev/full").exists():  # pragma: no cover
        pytest.skip("needs /dev/full")
    frames = synthetic_frames(2.0, np.random.default_rng(0))
    w = LogWriter("/dev/full", {"fs_hz": 5000.0, "source": "simulator"})
    with pytest.raises(LogFileError, match="No space left on device") as info:
        with w:  # the header is flushed at open: the first write already fails
            w.write_stabilizer(frames["/esu/stabilizer"])
    assert info.value.errno == 28  # a caller (the recorder) tells a full disk by it
    first = info.value.__context__  # the ENOSPC itself, not a second error from close()
    assert type(first) is OSError and first.errno == 28, repr(first)
    w.close()  # closing again is a no-op, not a second error
    # a disk that fills up during the run: the write error raised in the block is the one that
    # surfaces (close() in __exit__ does not raise a second one), and the file is closed
    path = tmp_path / "run.mcap"
    w = LogWriter(path, {"fs_hz": 5000.0, "source": "simulator"}, flush_interval_s=0.05).open()
    w._file.write = w._writer._stream.write = _FullAfter(w._file, 300_000).write
    with pytest.raises(LogFileError, match="No space left on device") as info:
        with w:
            for k in range(0, 10000, 100):  # recorder-style blocks, flushed about every 50 ms of log time
                w.write_stabilizer({c: v[k:k + 100] for c, v in frames["/esu/stabilizer"].items()})
    first = info.value.__context__
    assert type(first) is OSError and first.errno == 28, repr(first)
    assert w._file.closed
    from logging_io import read_log

    with pytest.warns(UserWarning):
        salvaged = read_log(path)  # what reached the disk before it filled up reads back
    n = len(salvaged.stabilizer)
    assert 0 < n < 10000  # an exact prefix of what was written
    np.testing.assert_array_equal(salvaged.stabilizer["x_l"].to_numpy(), frames["/esu/stabilizer"]["x_l"][:n])


# ------------------------------------------------------------------------------- process level
def _esu(*args: str, **kw) -> subprocess.CompletedProcess:
    code = "import sys; from esu.cli.main import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120, **kw)


def test_real_exit_codes_and_streams(tmp_path):
    """In a real process: exit 2 and one stderr line for bad input, no progress on a redirected stderr."""
    r = _esu("plot", _LOG, "--dpi", "0")
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "--dpi" in r.stderr, r.stderr
    r = _esu("info", str(tmp_path / "absent.mcap"))
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "absent.mcap" in r.stderr, r.stderr
    out = tmp_path / "sim.mcap"
    r = _esu("simulate", "standstill_off", "--duration", "0.05", "-o", str(out))
    assert r.returncode == 0 and r.stderr == "" and out.stat().st_size > 0, r.stderr
    r = _esu("simulate", "standstill_off", "--duration", "0.05", "-o", str(out), "--progress")
    assert r.returncode == 0 and "simulating standstill_off: 100 %" in r.stderr, r.stderr


def test_progress_only_when_asked_for_off_a_terminal(tmp_path, capsys):
    out = str(tmp_path / "sim.mcap")
    code, _, err = run_cli(["simulate", "standstill_off", "--duration", "0.05", "-o", out], capsys)
    assert code == 0 and err == ""
    code, _, err = run_cli(["--progress", "simulate", "standstill_off", "--duration", "0.05", "-o", out], capsys)
    assert code == 0 and "simulating standstill_off: 100 %" in err.splitlines()
