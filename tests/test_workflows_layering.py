"""The workflows sit above the libraries: no library imports ``esu.workflows``, and the commands that
orchestrate (validate, demo) call it instead of carrying the orchestration themselves."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LIBRARIES = ("logging_io", "sysid", "controller", "replay", "datasets", "esu/core")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def test_no_library_imports_the_workflows():
    offenders = []
    for lib in LIBRARIES:
        for py in (REPO / lib).rglob("*.py"):
            if any(m == "esu.workflows" or m.startswith("esu.workflows.") for m in _imports(py)):
                offenders.append(str(py.relative_to(REPO)))
    assert not offenders, offenders


def test_validate_and_demo_commands_call_the_workflow():
    for cmd in ("cmd_validate.py", "cmd_demo.py"):
        mods = _imports(REPO / "esu" / "cli" / cmd)
        assert "esu.workflows" in mods, cmd
        assert not any(m.startswith("replay.pipeline") for m in mods), cmd
    assert not (REPO / "replay" / "pipeline.py").exists()
