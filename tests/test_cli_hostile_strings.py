"""Strings from files reach the terminal, matplotlib and the reports only in a harmless form.

A topic name, schema name, config key or file name can carry terminal escape sequences (set the
window title, clear the screen) or mathtext (``$\\foo$``, which makes matplotlib fail to draw).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from esu.cli.main import main

ESC_TITLE = "\x1b]0;pwned\x07"  # xterm: set the window title
ESC_CLEAR = "\x1b[2J\x1b[H"  # clear the screen, cursor home
CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069\ud800-\udfff]")


def _hostile_log(path: Path) -> Path:
    """An ESU log with a hostile config key and value plus a foreign channel with hostile names."""
    from mcap.writer import Writer

    from logging_io import LogWriter
    from logging_io.synthetic import synthetic_frames

    frames = synthetic_frames(0.2, np.random.default_rng(3))
    config = {"fs_hz": 5000.0, "source": "simulator", f"key{ESC_TITLE}": f"value{ESC_CLEAR}\u202eevil",
              "scenario": f"scen{ESC_CLEAR}"}
    with LogWriter(path, config) as w:
        w.write_stabilizer(frames["/esu/stabilizer"])
    # a second file: a foreign channel whose topic and schema names are escape sequences
    foreign = path.with_name(path.stem + "_foreign.mcap")
    with open(foreign, "wb") as f:
        mw = Writer(f)
        mw.start(profile="", library="test")
        sid = mw.register_schema(name=f"schema{ESC_CLEAR}", encoding="jsonschema", data=b"{}")
        cid = mw.register_channel(topic=f"/topic{ESC_TITLE}", message_encoding="json", schema_id=sid)
        for k in range(10):
            mw.add_message(channel_id=cid, log_time=k * 1000, publish_time=k * 1000, data=b"{}")
        mw.finish()
    return foreign


@pytest.mark.parametrize("json_out", [False, True])
def test_info_escapes_control_characters_from_the_file(tmp_path, capsys, json_out):
    name = tmp_path / f"run{ESC_TITLE}.mcap"
    foreign = _hostile_log(name)
    for path in (name, foreign):
        capsys.readouterr()
        code = main(["info", str(path)] + (["--json"] if json_out else []))
        out, err = capsys.readouterr()
        assert code in (0, 1), err
        assert not CONTROL.search(out) and not CONTROL.search(err), (out + err)[:2000]
        if json_out:
            summary = json.loads(out)  # the escapes are valid JSON: the strings decode to the originals
            assert ESC_TITLE in summary["path"]
        else:
            assert "\\u001b]0;pwned\\u0007" in out  # shown, not executed
    text = main(["info", str(name)]) or capsys.readouterr().out
    assert "key\\u001b]0;pwned\\u0007" in text and "\\u202eevil" in text


def test_errors_escape_control_characters_and_undecodable_file_names(tmp_path, capsys):
    import os

    bad = os.fsdecode(bytes(tmp_path) + b"/log\xff" + ESC_CLEAR.encode() + b".mcap")
    assert main(["info", bad]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and not CONTROL.search(err), repr(err)
    assert "log\\udcff\\u001b[2J" in err


def test_matplotlib_draws_user_strings_verbatim(tmp_path):
    """A name with ``$\\foo$`` is drawn as typed (mathtext would fail on the unknown symbol)."""
    from matplotlib.figure import Figure

    from datasets.plot import plot_log
    from esu.core.text import mpl_literal
    from logging_io import read_log

    fig = Figure()
    fig.suptitle(r"run $\foo$")
    with pytest.raises(ValueError):
        fig.savefig(tmp_path / "raw.png")  # the failure the escaping prevents
    fig = Figure()
    text = fig.suptitle(mpl_literal(r"run $\foo$ costs $5"))
    fig.savefig(tmp_path / "ok.png")
    assert text.get_text() == r"run \$\foo\$ costs \$5" and not text._preprocess_math(text.get_text())[1]
    assert text._preprocess_math(text.get_text())[0] == r"run $\foo$ costs $5"
    path = tmp_path / "scenario.mcap"
    _hostile_log(path)
    log = read_log(path)
    log.config["scenario"] = r"scenario $\foo$"
    fig = plot_log(log)
    fig.savefig(tmp_path / "log.png")
    assert fig.get_suptitle() == r"scenario \$\foo\$"


def test_replay_figures_take_run_names_verbatim(tmp_path):
    from replay import figures

    model_fig = figures.model_figure(__import__("sysid").PlantModel.nominal(), label=r"model $\alpha_{bad$")
    model_fig.savefig(tmp_path / "model.png")
    assert model_fig.get_suptitle() == r"model \$\alpha_{bad\$"


def test_identification_report_names_are_escaped_and_sanitised():
    from sysid.report import _prefixes, markdown_text

    names = ["../../etc/passwd.mcap", "<img src=x onerror=alert(1)>.mcap", "run $\\foo$.mcap", "run $\\foo$.mcap"]
    pre = _prefixes(names)
    assert len(set(pre)) == 4
    assert all(re.fullmatch(r"[A-Za-z0-9_.-]+_", p) and not p.startswith(".") for p in pre), pre
    assert markdown_text("# a *b* [c](d)\n<e>") == r"\# a \*b\* \[c\]\(d\) \<e\>"
