"""The result table on disk: one Parquet part file per finished case, and the assembled table.

``OUT/parts/case-<index>-<case_id[:16]>.parquet`` is written to a temporary name and renamed, so a
part is either complete or absent (an interrupted study never leaves a half-written row). A restart
skips every case whose part exists; ``OUT/results.parquet`` is assembled from the parts of the
study's current cases, sorted by case index.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable, Mapping

from esu.workflows.sweep.errors import StudyError

__all__ = ["PartStore"]


class PartStore:
    """Part files of one study's output directory."""

    def __init__(self, out_dir: str | Path) -> None:
        self.root = Path(out_dir)
        self.parts = self.root / "parts"
        try:
            self.parts.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StudyError(f"cannot create the output directory {self.parts}: {e}") from e

    def _name(self, index: int, case_id: str) -> Path:
        return self.parts / f"case-{index:07d}-{case_id[:16]}.parquet"

    def done(self, cases: Iterable[Any]) -> set[str]:
        """The case ids among ``cases`` whose part exists."""
        present = {p.name for p in self.parts.glob("case-*.parquet")}
        return {c.case_id for c in cases if self._name(c.index, c.case_id).name in present}

    def write(self, row: Mapping[str, Any]) -> Path:
        """Write one row atomically (temporary file, then rename)."""
        import pandas as pd

        path = self._name(int(row["case"]), str(row["case_id"]))
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        try:
            pd.DataFrame([dict(row)]).to_parquet(tmp, index=False)
            os.replace(tmp, path)
        except OSError as e:
            raise StudyError(f"cannot write the result part {path}: {e}") from e
        return path

    def table(self, cases: Iterable[Any]) -> Any:
        """The rows of ``cases`` that are done, one per case, sorted by case index."""
        import pandas as pd

        files = [self._name(c.index, c.case_id) for c in cases]
        frames = [pd.read_parquet(f) for f in files if f.is_file()]
        if not frames:
            return pd.DataFrame()
        return pd.concat(frames, ignore_index=True).sort_values("case", kind="stable").reset_index(drop=True)
