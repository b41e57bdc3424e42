"""Build the shipped datasets: ``python -m datasets.build [--only NAME ...] [--out DIR]``.

Every file in ``datasets/data/`` comes from here: scenario + seeds -> :func:`datasets.simulate`
-> :class:`logging_io.LogWriter`, and the manifest lists what was built. All datasets share one
``truth_seed`` (one physical rig: identification logs and trajectory logs of the same unit);
reference and stabilized runs of one trajectory share their noise seed too.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Callable, Sequence

from datasets.registry import DATA_DIR, MANIFEST_SCHEMA_VERSION, DatasetInfo, read_manifest

__all__ = ["BUILD", "TRUTH_SEED", "SHIPPED_ZSTD_LEVEL", "build", "main"]

#: the rig of all shipped datasets
TRUTH_SEED = 2026

#: zstd level of the shipped files, fixed here so their size does not follow ``LogWriter``'s default
#: (tuned for fast reading of long logs: level -2 made these files ~4 % larger than level 3). They are
#: written once and must stay <= 30 MB in total; level 9 is 3 % smaller than 3 and decompresses as fast.
SHIPPED_ZSTD_LEVEL = 9

#: dataset name -> (scenario, noise seed)
BUILD: dict[str, tuple[str, int]] = {
    "ident_open_pose_a": ("ident_open_pose_a", 101),
    "ident_open_pose_b": ("ident_open_pose_b", 102),
    "ident_open_pose_c": ("ident_open_pose_c", 103),
    "ident_closed_loop": ("ident_closed_loop", 104),
    "horizontal_003mps_reference": ("horizontal_003mps_reference", 201),
    "horizontal_003mps_stabilized": ("horizontal_003mps_stabilized", 201),
    "horizontal_1mps_reference": ("horizontal_1mps_reference", 202),
    "horizontal_1mps_stabilized": ("horizontal_1mps_stabilized", 202),
    "push_reference": ("push_reference", 301),
    "push_stabilized": ("push_stabilized", 301),
}


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def build(names: Sequence[str] | None = None, out_dir: Path = DATA_DIR,
          progress: Callable[[str], None] | None = None) -> list[DatasetInfo]:
    """Simulate and write the datasets ``names`` (default all) and update the manifest in ``out_dir``.

    Returns every entry of the updated manifest (the ones built and the ones kept), in :data:`BUILD` order.
    """
    from datasets.scenarios import get_scenario
    from datasets.simulator import simulate

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    todo = list(BUILD) if not names else list(names)
    for n in todo:
        if n not in BUILD:
            from datasets.errors import UnknownDatasetError

            raise UnknownDatasetError(f"unknown dataset {n!r}; buildable: {', '.join(BUILD)}")
    manifest = out_dir / "manifest.json"
    try:
        entries = {e.name: e for e in read_manifest(manifest)}
    except Exception:  # noqa: BLE001 - a missing or stale manifest is rebuilt
        entries = {}
    for n in todo:
        scenario, seed = BUILD[n]
        if progress:
            progress(f"{n}: simulating {scenario} (seed {seed}, truth seed {TRUTH_SEED})")
        res = simulate(scenario, seed, truth_seed=TRUTH_SEED)
        f = res.write(out_dir / f"{n}.mcap", zstd_level=SHIPPED_ZSTD_LEVEL)
        sc = get_scenario(scenario)
        entries[n] = DatasetInfo(
            name=n, file=f.name, scenario=scenario, seed=seed, truth_seed=TRUTH_SEED, duration_s=sc.duration_s,
            mode=sc.mode, description=sc.description, size_bytes=f.stat().st_size, sha256=_sha256(f),
            truth={"params": res.truth["params"], "plant": res.truth["plant"], "summary": res.truth["summary"],
                   "robot_modes": res.truth["robot_modes"]},
            command=f"esu simulate {scenario} -o {f.name} --seed {seed} --truth-seed {TRUTH_SEED}"
                    + (f" --controller {f.name}" if "controller" in res.config else ""),
        )
        if progress:
            s = res.truth["summary"]
            progress(f"{n}: {f.stat().st_size / 1e6:.2f} MB, max |e_tau| = {s['e_tau_max_abs_m'] * 1e6:.1f} um")
    ordered = [entries[n] for n in BUILD if n in entries]
    manifest.write_text(json.dumps({"schema_version": MANIFEST_SCHEMA_VERSION,
                                    "generator": "python -m datasets.build",
                                    "total_bytes": sum(e.size_bytes for e in ordered),
                                    "datasets": [e.to_dict() for e in ordered]}, indent=1) + "\n")
    return ordered


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m datasets.build", description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="NAME", help="build only these datasets")
    ap.add_argument("--out", type=Path, default=DATA_DIR, help="output directory (default: the package data)")
    args = ap.parse_args(argv)
    listed = build(args.only, args.out, progress=lambda m: print(m, file=sys.stderr, flush=True))
    n_built = len(args.only) if args.only else len(listed)
    print(f"built {n_built}; manifest: {len(listed)} datasets, {sum(e.size_bytes for e in listed) / 1e6:.1f} MB "
          f"in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
