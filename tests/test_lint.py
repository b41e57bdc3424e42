"""``ruff check`` passes on the whole repository with the rule set in pyproject.toml ([tool.ruff])."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _ruff() -> list[str]:
    exe = Path(sys.executable).with_name("ruff")
    if exe.is_file():
        return [str(exe)]
    if shutil.which("ruff"):
        return ["ruff"]
    pytest.skip("ruff is not installed (it is in the project's test extras: pip install -e '.[test]')")


def test_ruff_check_passes():
    out = subprocess.run(
        [*_ruff(), "check", "--no-cache", "--output-format", "concise", str(REPO)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert out.returncode == 0, (
        f"ruff check found problems (fix them or discuss the rule set):\n{out.stdout}{out.stderr}"
    )


#: files kept in ``ruff format`` style (checked below); the rest of the code base is not reformatted
#: wholesale (it would touch every line of every branch at once): add a file here once it is formatted
FORMATTED = (
    "benchmarks/run_all.py",
    "benchmarks/bench_tune.py",
    "benchmarks/bench_rosbags.py",
    "tests/test_bench_runner.py",
    "tests/test_startup.py",
    "tests/test_stabilizer_law.py",
    "tests/test_controller_search_paths.py",
    "tests/test_lint.py",
)


def test_ruff_format_check_on_the_formatted_files():
    out = subprocess.run(
        [*_ruff(), "format", "--check", "--no-cache", *FORMATTED], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert out.returncode == 0, f"run `ruff format` on these files:\n{out.stdout}{out.stderr}"


def test_ruff_finds_what_the_rule_set_is_for(tmp_path):
    """The check is live: an unused import and an undefined name in a scratch file are reported."""
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\n\ndef f():\n    return undefined_name\n")
    out = subprocess.run(
        [
            *_ruff(),
            "check",
            "--no-cache",
            "--output-format",
            "concise",
            "--config",
            str(REPO / "pyproject.toml"),
            str(bad),
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 1 and "F401" in out.stdout and "F821" in out.stdout


def test_mypy_passes_on_the_core_layer():
    """``mypy`` with the configuration in pyproject.toml ([tool.mypy]: esu/core)."""
    pytest.importorskip("mypy", reason="mypy is in the project's test extras: pip install -e '.[test]'")
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--no-incremental", "--config-file", str(REPO / "pyproject.toml")],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert out.returncode == 0, f"mypy found problems in esu/core:\n{out.stdout}{out.stderr}"
