"""``make bench``'s runner (benchmarks/run_all.py): one run of every benchmark writes the page."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _runner():
    spec = importlib.util.spec_from_file_location("run_all", REPO / "benchmarks" / "run_all.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("run_all", mod)  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def bench_dir(tmp_path: Path) -> Path:
    d = tmp_path / "benchmarks"
    d.mkdir()
    (d / "bench_a.py").write_text(
        "import sys\nprint('peer 12.0 ms, ours 3.0 ms -> ratio 4.0x')\nprint('setup line', sys.argv[1:])\n"
    )
    (d / "bench_b.py").write_text("print('ours 5 ms, target <= 10 ms: met')\nraise SystemExit(3)\n")
    (d / "study_c.py").write_text("raise SystemExit('a study must not run')\n")
    return d


def test_page_has_preamble_every_benchmark_and_its_ratio_lines(bench_dir: Path, tmp_path: Path):
    run_all = _runner()
    out = tmp_path / "benchmarks.md"
    out.write_text("# Hand-written\n\nkept text\n\n" + run_all.GENERATED + "\n\nold numbers\n")
    rc = run_all.main(["--bench-dir", str(bench_dir), "--out", str(out)])
    page = out.read_text()
    assert rc == 1  # bench_b exits with 3: the run fails, the page is still written
    head, generated = page.split(run_all.GENERATED)
    assert head == "# Hand-written\n\nkept text\n\n"
    assert "old numbers" not in generated
    assert "| `bench_a` | 0 |" in generated and "| `bench_b` | 3 |" in generated
    assert "study_c" not in generated
    ratios = generated.split("## Ratios against peers and targets (this run)")[1].split("## Full output")[0]
    assert "peer 12.0 ms, ours 3.0 ms -> ratio 4.0x" in ratios
    assert "ours 5 ms, target <= 10 ms: met" in ratios
    assert "setup line" not in ratios
    assert "setup line []" in generated  # the full output, with the arguments it was given
    assert "threads:" in generated and "load average" in generated


def test_quick_mode_passes_the_shrinking_arguments(bench_dir: Path, tmp_path: Path, monkeypatch):
    run_all = _runner()
    monkeypatch.setitem(run_all.QUICK_ARGS, "bench_a", ["--tiny"])
    out = tmp_path / "b.md"
    run_all.main(["--bench-dir", str(bench_dir), "--out", str(out), "--quick", "--only", "bench_a"])
    page = out.read_text()
    assert page.startswith(run_all.DEFAULT_PREAMBLE)
    assert "**Quick mode**" in page and "setup line ['--tiny']" in page and "bench_b" not in page


def test_unknown_benchmark_is_refused(bench_dir: Path, tmp_path: Path):
    with pytest.raises(SystemExit) as exc:
        _runner().main(["--bench-dir", str(bench_dir), "--out", str(tmp_path / "x.md"), "--only", "bench_zzz"])
    assert exc.value.code == 2
