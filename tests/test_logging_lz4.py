"""lz4-compressed chunks (what `ros2 bag record -s mcap` and other writers may produce) read in a plain install."""

from __future__ import annotations

import subprocess
import sys

from pathlib import Path

import numpy as np
import pytest

from logging_io import SCHEMAS, TOPIC_STABILIZER, read_log
from logging_io.frames import frame_to_records
from logging_io.schema import MESSAGE_HEADER_SIZE
from logging_io.synthetic import synthetic_frames

ROOT = Path(__file__).resolve().parents[1]


def _lz4_file(path: Path, frame: dict) -> None:
    """Our stabilizer channel in lz4 chunks, written by mcap's own Writer."""
    from mcap.writer import CompressionType, Writer

    schema = SCHEMAS[TOPIC_STABILIZER]
    _, recs = frame_to_records(schema, frame)
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.LZ4, chunk_size=64 * 1024)
        w.start(profile="ros2", library="another writer")
        cid = w.register_channel(TOPIC_STABILIZER, "cdr", w.register_schema(schema.name, "ros2msg", schema.ros2msg.encode()))
        for i, rec in enumerate(recs):
            t = int(rec["log_time"])
            w.add_message(cid, t, rec.tobytes()[MESSAGE_HEADER_SIZE:], t, i)
        w.finish()


def test_lz4_is_a_runtime_dependency():
    """A plain `pip install esu-toolkit` brings lz4 (not only the test extra)."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert any(d.split(">")[0].split("=")[0].strip() == "lz4" for d in project["dependencies"])


def test_lz4_chunks_read_exactly(tmp_path):
    frame = synthetic_frames(0.5, np.random.default_rng(3), truth=False)[TOPIC_STABILIZER]
    p = tmp_path / "lz4.mcap"
    _lz4_file(p, frame)
    log = read_log(p, salvage=False)
    assert len(log.checks.of_kind("salvage")) == 0
    assert len(log.stabilizer) == len(frame["log_time_ns"]) == 2500
    for col, values in frame.items():
        np.testing.assert_array_equal(log.stabilizer[col].to_numpy(), values)


def test_lz4_missing_is_a_clear_error(tmp_path):
    """Without the lz4 package (a broken install) the reader names the package, not 'damaged chunks'."""
    frame = synthetic_frames(0.1, np.random.default_rng(3), truth=False)[TOPIC_STABILIZER]
    p = tmp_path / "lz4.mcap"
    _lz4_file(p, frame)
    code = (
        "import sys; sys.modules['lz4'] = None; sys.modules['lz4.frame'] = None\n"
        "import warnings; warnings.simplefilter('error')\n"
        "from esu.errors import EsuError\n"
        "from logging_io import read_log, LogDependencyError\n"
        "try:\n"
        f"    read_log({str(p)!r})\n"
        "except LogDependencyError as exc:\n"
        "    assert isinstance(exc, EsuError) and isinstance(exc, ImportError)\n"
        "    print('ERR', exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ERR ") and "'lz4' package" in out.stdout and "pip install lz4" in out.stdout
