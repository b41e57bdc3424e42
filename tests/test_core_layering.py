"""The layer direction (docs/architecture.md): esu.core imports no toolkit package; no library imports esu.cli.

Checked on the source (every ``import`` statement, also the lazy ones inside functions) and at run
time (importing ``esu.core`` in a fresh interpreter loads none of the libraries).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIBRARIES = ("logging_io", "sysid", "controller", "replay", "datasets")
TOOLKIT = LIBRARIES + ("esu",)
#: what the core layer may import besides the standard library and itself
CORE_THIRD_PARTY = {"numpy", "scipy"}
#: optional interop packages the core may import lazily, inside the function that needs them
CORE_OPTIONAL_LAZY = {"control"}


def _lazy_lines(tree: ast.AST) -> set[int]:
    """Line numbers of the import statements inside a function body."""
    return {n.lineno for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
            for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))}


def _imports(path: Path, *, lazy: bool | None = None) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path`` (relative imports resolved).

    ``lazy=True`` keeps only the imports inside functions, ``False`` only the others.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    inside = _lazy_lines(tree) if lazy is not None else set()
    out = []
    for node in ast.walk(tree):
        if lazy is not None and isinstance(node, (ast.Import, ast.ImportFrom)) and (node.lineno in inside) != lazy:
            continue
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
    return out


def _files(top: str) -> list[Path]:
    return sorted((ROOT / top).rglob("*.py"))


def test_the_scan_sees_imports():
    """The scanner is not vacuous: it finds the known imports of a known module."""
    found = {m for _, m in _imports(ROOT / "esu" / "core" / "rigconfig.py")}
    assert {"esu.core.errors", "esu.core.jsonio", "esu.core.modes"} <= found
    assert any(m.startswith("esu.core") for _, m in _imports(ROOT / "logging_io" / "metadata.py"))


def test_core_imports_only_stdlib_numpy_scipy_and_itself():
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    bad = []
    files = _files("esu/core") + [ROOT / "esu" / "errors.py", ROOT / "esu" / "jsonio.py", ROOT / "esu" / "__init__.py"]
    for path in files:
        for lazy in (False, True):
            for line, mod in _imports(path, lazy=lazy):
                top = mod.split(".")[0]
                ok = (top in stdlib or top in CORE_THIRD_PARTY or mod == "esu.core" or mod.startswith("esu.core.")
                      or (lazy and top in CORE_OPTIONAL_LAZY))
                if not ok:
                    bad.append(f"{path.relative_to(ROOT)}:{line} imports {mod}")
    assert not bad, "the core layer must import no toolkit package:\n" + "\n".join(bad)


@pytest.mark.parametrize("lib", LIBRARIES)
def test_libraries_never_import_the_cli(lib):
    bad = [f"{p.relative_to(ROOT)}:{line} imports {mod}" for p in _files(lib) for line, mod in _imports(p)
           if mod == "esu.cli" or mod.startswith("esu.cli.") or mod in ("esu.cli.main",)]
    assert not bad, "libraries sit below the command line:\n" + "\n".join(bad)


def test_importing_core_loads_no_library():
    code = ("import sys, esu.core; "
            f"print(sorted({{m.split('.')[0] for m in sys.modules}} & {set(LIBRARIES)!r}), "
            "sorted(m for m in sys.modules if m.startswith('esu.') and not m.startswith('esu.core') "
            "and m not in ('esu.errors',)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.split() == ["[]", "[]"], out.stdout


def test_importing_controller_loads_no_sysid_and_no_numba():
    """The plant model lives in the core, so the controller package stands without the identification one."""
    code = ("import sys, controller; "
            "print(sorted(m for m in sys.modules if m == 'sysid' or m.startswith('sysid.') or m == 'numba'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout
