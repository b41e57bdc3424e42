"""Foreign-shape family study: random plants of other shapes through ``sysid.siso.identify_siso``.

Per seed a plant from :func:`sysid.foreign.draw_foreign_plant` (1-4 modes, random sign, relative
degree 0-2, real poles, a non-minimum-phase real zero in the band, delay 0-3 samples, fs 1-10 kHz)
excited by white noise, a single log sweep and a periodic multisine (:func:`sysid.foreign.foreign_data`,
1-10 % output noise). Counts how often the number of modes is right and how many mode frequencies,
dampings and zeros (complex pairs, the RHP real zero) lie inside 3 sigma when it is.

Run: ``.venv/bin/python benchmarks/study_sysid_family.py [n_seeds] [first_seed]`` (one core; about
1-10 s CPU per identification).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from sysid.foreign import EXCITATIONS, draw_foreign_plant, foreign_data, z_scores  # noqa: E402
from sysid.siso import identify_siso  # noqa: E402


def main(n_seeds: int, first: int) -> None:
    warnings.simplefilter("ignore")
    for kind in EXCITATIONS:
        right = n = refused = 0
        zs: list[float] = []
        cpu = 0.0
        for seed in range(first, first + n_seeds):
            rng = np.random.default_rng(seed)
            truth, band = draw_foreign_plant(rng)
            u, y, desc = foreign_data(truth, band, kind, rng)
            t0 = time.process_time()
            n += 1
            try:
                res = identify_siso(u, y, truth.fs_hz, band_hz=band, excitation=desc,
                                    holdout_fraction=0.0 if kind == "sweep" else 0.2, subspace_check=False)
            except Exception as exc:  # noqa: BLE001 - a study counts refusals
                refused += 1
                print(f"  {kind} seed {seed}: refused: {exc}")
                continue
            finally:
                cpu += time.process_time() - t0
            if res.model.structure.n_modes == truth.structure.n_modes:
                right += 1
                zs += z_scores(truth, res.model)
            else:
                print(f"  {kind} seed {seed}: {truth.structure.label} -> {res.model.structure.label}")
        z = np.abs(np.asarray(zs))
        print(f"{kind:9s}: modes right {right}/{n} ({100 * right / n:.0f} %), refused {refused}; "
              f"inside 3 sigma {np.sum(z <= 3)}/{z.size} ({100 * np.mean(z <= 3):.1f} %); "
              f"CPU {cpu / n:.1f} s per identification", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30, int(sys.argv[2]) if len(sys.argv) > 2 else 100)
