"""Tuning speed: ``controller.tune`` (rejection strategy) on the nominal plant and ``esu tune`` end to end.

* ``tune(PlantModel.nominal())`` in this process, warm, with one BLAS thread (what ``tune`` uses) —
  CPU and wall time, median of 3;
* the same search through the reference path (every grid design evaluated with its margins first,
  ``LoopSearch.evaluate``, then checked in order), one DOF, to show what the fast path saves; both
  must choose the same design (the test suite checks it bit for bit);
* ``esu tune MODEL.json -o controller.json`` in a new process: CPU (user + system, from the child's
  resource usage) and wall time, imports included; and the imports alone (``import controller``).

Target: ``esu tune`` <= 2 s. Run: ``.venv/bin/python benchmarks/bench_tune.py``.
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


from controller import tune
from controller.rejection import search_design, search_design_reference
from controller.tuning import TuningOptions, rejection_search_inputs
from sysid.identify import single_thread_blas
from sysid.model import PlantModel

REPO = Path(__file__).resolve().parents[1]


def _timed(fn, n: int = 3) -> tuple[float, float]:
    cpu, wall = [], []
    for _ in range(n):
        c, w = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    return statistics.median(cpu), statistics.median(wall)


def _child(argv: list[str]) -> tuple[float, float]:
    """CPU (user + sys) and wall time of a child process."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, cwd=REPO)
    wall = time.perf_counter() - w
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), wall


def main() -> None:
    model = PlantModel.nominal()
    tune(model)  # warm: imports, caches
    load = os.getloadavg()
    print(
        f"tune(PlantModel.nominal()), rejection strategy, both DOF; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    c, w = _timed(lambda: tune(model))
    print(f"  ours  tune() in process (warm, one BLAS thread):  CPU {c:6.2f} s  wall {w:6.2f} s")

    rs = rejection_search_inputs(model.tau, "tau", TuningOptions(), fs_hz=5000.0, delay_samples=1, method="tustin")
    ls, args = rs.ls, (*rs.search_args[:-1], lambda p: True)  # no exact check: the grid walk alone
    with single_thread_blas():
        c_f, w_f = _timed(lambda: search_design(ls, *args), 1)
        c_r, w_r = _timed(lambda: search_design_reference(ls, *args), 1)
    print(
        f"  grid search, tau (12600 designs, no exact check): fast path CPU {c_f:.2f} s, reference path "
        f"(whole grid with margins first) CPU {c_r:.2f} s -> fast path {c_r / c_f:.1f}x faster"
    )

    with tempfile.TemporaryDirectory() as tmp:
        mj = Path(tmp) / "model.json"
        mj.write_text(model.to_json())
        esu = str(Path(sys.executable).with_name("esu"))
        c_i, w_i = _child([sys.executable, "-c", "import controller"])
        c_e, w_e = _child([esu, "tune", str(mj), "-o", str(Path(tmp) / "c.json")])
    print(
        f"  esu tune MODEL.json -o controller.json (new process): CPU {c_e:6.2f} s  wall {w_e:6.2f} s "
        f"(target <= 2 s CPU: {'met' if c_e <= 2.0 else 'NOT met'}); of it `import controller` alone: "
        f"CPU {c_i:.2f} s, wall {w_i:.2f} s"
    )
    print(f"  load average now {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
