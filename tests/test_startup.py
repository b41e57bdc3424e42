"""Start-up stays light: ``esu --help``, ``esu info LOG`` and listing the datasets import no heavy modules.

Each case runs in a fresh interpreter and reports which of the heavy packages it loaded.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LOG = REPO / "datasets" / "data" / "push_reference.mcap"
HEAVY = ("numba", "matplotlib", "scipy", "sysid", "controller", "replay", "datasets.simulator")

REPORT = f"""
import json, sys
print("\\n" + json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))
"""


def _heavy_loaded(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code + REPORT], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_esu_help_loads_no_library():
    code = (
        "from esu.cli.main import main\ntry:\n    main(['--help'])\nexcept SystemExit as e:\n    assert e.code == 0\n"
    )
    assert _heavy_loaded(code) == []


@pytest.mark.skipif(not LOG.is_file(), reason="shipped dataset push_reference.mcap not built")
def test_esu_info_loads_no_numba_scipy_or_matplotlib():
    code = f"from esu.cli.main import main\nassert main(['info', {str(LOG)!r}]) in (0, 1)\n"
    assert _heavy_loaded(code) == []


def test_import_controller_loads_no_scipy_signal_sysid_or_numba():
    code = "import controller\n"
    assert [m for m in _heavy_loaded(code) if m not in ("scipy", "controller")] == []
    out = subprocess.run(
        [sys.executable, "-c", "import controller, sys; print('scipy.signal' in sys.modules)"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert out.stdout.strip() == "False", out.stderr


def test_listing_locating_and_loading_datasets_does_not_start_the_simulator():
    code = (
        "import datasets\n"
        "names = [d.name for d in datasets.list()]\n"
        "assert 'push_reference' in names, names\n"
        "datasets.path('push_reference')\n"
        "if datasets.path('push_reference').is_file():\n    datasets.load('push_reference')\n"
    )
    assert _heavy_loaded(code) == []


def test_lazy_dataset_names_are_the_simulator_objects():
    import datasets
    import datasets.physics
    import datasets.simulator

    for name, module in datasets._LAZY.items():
        assert name in datasets.__all__
        assert getattr(datasets, name) is getattr(sys.modules[module], name)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        datasets.nope  # noqa: B018
