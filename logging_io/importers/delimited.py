"""Reading a delimited text table (CSV, space- or tab-separated) into named columns.

Tables compressed with gzip, bzip2 or xz (``.csv.gz``, ``.csv.bz2``, ``.csv.xz``) are read as they are.
"""

from __future__ import annotations

import bz2
import gzip
import lzma
from pathlib import Path
from typing import IO, Callable

import numpy as np
import pandas as pd

from logging_io.importers.errors import SourceFileError, UnknownFormatError

__all__ = ["COMPRESSED_SUFFIXES", "table_suffix", "header_line", "read_table"]

#: Compression suffix -> text opener (the same ones pandas infers from the suffix).
COMPRESSED_SUFFIXES: dict[str, Callable[..., IO[str]]] = {".gz": gzip.open, ".bz2": bz2.open, ".xz": lzma.open}


def table_suffix(path: str | Path) -> str:
    """The table's own suffix, below a compression suffix (``run.csv.gz`` -> ``.csv``)."""
    p = Path(path)
    return Path(p.stem).suffix.lower() if p.suffix.lower() in COMPRESSED_SUFFIXES else p.suffix.lower()


def _open_check(path: str | Path) -> Path:
    p = Path(path)
    if not p.is_file():
        raise SourceFileError(f"source file {str(path)!r} does not exist or is not a file; check the path")
    return p


def header_line(path: str | Path) -> tuple[int, str]:
    """Index and text of the header: the first line that is not empty and not a ``#`` comment."""
    p = _open_check(path)
    try:
        opener = COMPRESSED_SUFFIXES.get(p.suffix.lower(), open)
        with opener(p, "rt", encoding="utf-8-sig", errors="replace") as fh:
            for index, line in enumerate(fh):
                if line.strip() and not line.lstrip().startswith("#"):
                    return index, line.rstrip("\r\n")
    except (OSError, EOFError, lzma.LZMAError) as exc:
        raise SourceFileError(f"cannot read {str(path)!r}: {exc}; check the file is complete") from exc
    raise UnknownFormatError(f"{p.name!r} has no header line; expected a text table with column names in its first line")


def _delimiter(header: str) -> str:
    for sep in (",", ";", "\t"):
        if sep in header:
            return sep
    return r"\s+"


def read_table(path: str | Path, decimal: str = ".") -> tuple[list[str], dict[str, np.ndarray], dict[str, object]]:
    """Read a delimited table with one header line.

    The delimiter is taken from the header (``,`` then ``;`` then tab, else runs of whitespace,
    as UR's ``record.py`` writes). Columns stay as pandas parsed them (numeric where every cell
    is a number, ``object`` otherwise); the importer checks the ones it maps.

    Returns
    -------
    headers
        Column headers in file order, as written.
    columns
        Header -> values ``(n_rows,)``.
    info
        ``{"delimiter", "first_data_line"}`` (1-based file line of the first data row).
    """
    p = _open_check(path)
    skip, header = header_line(p)
    sep = _delimiter(header)
    try:
        frame = pd.read_csv(
            p, sep=sep, skiprows=skip, header=0, decimal=decimal, skipinitialspace=True,
            comment=None, dtype=None, engine="c", encoding="utf-8-sig", on_bad_lines="error",
        )
    except (OSError, EOFError, lzma.LZMAError) as exc:
        raise SourceFileError(f"cannot read {p.name!r}: {exc}; check the file is complete") from exc
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise UnknownFormatError(
            f"{p.name!r} is not a consistent delimited table (delimiter {sep!r}): {exc}. Every row needs "
            f"as many values as the header has names"
        ) from exc
    headers = [str(h).strip() for h in frame.columns]
    if len(set(headers)) != len(headers):
        dup = sorted({h for h in headers if headers.count(h) > 1})
        raise UnknownFormatError(f"{p.name!r} has duplicate column names {dup}; expected unique headers")
    if any(h.startswith("Unnamed:") for h in headers):
        # a trailing delimiter (as some loggers write) gives an empty last column
        frame = frame.loc[:, [not h.startswith("Unnamed:") or frame[c].notna().any() for h, c in zip(headers, frame.columns)]]
        headers = [str(h).strip() for h in frame.columns]
    columns = {h: frame[c].to_numpy() for h, c in zip(headers, frame.columns)}
    return headers, columns, {"delimiter": "whitespace" if sep == r"\s+" else sep, "first_data_line": skip + 2}
