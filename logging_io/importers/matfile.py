"""Load a MATLAB MAT file (v5 via scipy, v7.3 via h5py) into plain Python values.

Structs become dicts, struct arrays lists of dicts, char arrays ``str``, numeric arrays numpy
arrays (a row or column vector becomes ``(n,)``, a 1x1 array a float). Only what dSPACE
ControlDesk exports needs (numeric, char, struct, cell) is decoded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from logging_io.importers.errors import SourceFileError, UnknownFormatError, missing_extra

__all__ = ["mat_version", "load_mat", "H5Array", "read_h5_arrays"]

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def mat_version(path: str | Path) -> str:
    """``"7.3"`` for an HDF5-based MAT file, ``"5"`` for a v5/v7 file.

    Raises
    ------
    UnknownFormatError
        If the file is neither.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            head = fh.read(520)
    except OSError as exc:
        raise SourceFileError(f"cannot read {str(path)!r}: {exc}; check the path") from exc
    if head[512:520] == _HDF5_SIGNATURE or head[:8] == _HDF5_SIGNATURE:
        return "7.3"
    if head.startswith(b"MATLAB 7.3"):
        raise UnknownFormatError(
            f"{p.name!r} has a MATLAB 7.3 header but no HDF5 data after it ({len(head)} bytes read); the "
            f"file is truncated. Copy or export it again"
        )
    if head[:6] == b"MATLAB" and len(head) >= 128:
        return "5"
    raise UnknownFormatError(
        f"{p.name!r} is not a MATLAB MAT file (v5 or v7.3): its header starts {head[:20]!r}. "
        f"Export the measurement from ControlDesk as MAT"
    )


def _simplify(value: Any) -> Any:
    """Squeeze numeric arrays: 1x1 -> float, vectors -> (n,)."""
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        if value.size == 1:
            return value.reshape(()).item()
        if value.ndim == 2 and 1 in value.shape:
            return value.reshape(-1)
    return value


def _load_v5(path: Path) -> dict[str, Any]:
    import scipy.io

    try:
        raw = scipy.io.loadmat(str(path), simplify_cells=True)
    except Exception as exc:  # noqa: BLE001 - scipy raises many types on damaged files
        raise UnknownFormatError(f"scipy cannot read {path.name!r} as MAT v5: {exc}") from exc

    def walk(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: walk(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [walk(x) for x in v]
        if isinstance(v, np.ndarray) and v.dtype == object:
            return [walk(x) for x in v.ravel()]
        return _simplify(v)

    return {k: walk(v) for k, v in raw.items() if not k.startswith("__")}


@dataclass(frozen=True)
class H5Array:
    """A numeric MAT v7.3 array not read yet: the HDF5 dataset ``name`` in ``path``."""

    path: Path
    name: str

    def read(self) -> np.ndarray:
        """The array, as :func:`load_mat` would return it."""
        return read_h5_arrays(self.path, [self.name])[self.name]


def _h5py() -> Any:
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - exercised where h5py is absent
        raise missing_extra("h5py", "mat73", "reading a MAT v7.3 (HDF5) file") from exc
    return h5py


def read_h5_arrays(path: Path, names: Sequence[str]) -> dict[str, np.ndarray]:
    """Read numeric datasets of a MAT v7.3 file by HDF5 name (MATLAB's column-major layout undone)."""
    h5py = _h5py()
    try:
        with h5py.File(path, "r") as f:
            return {n: _simplify(np.asarray(f[n][()]).T) for n in names}
    except Exception as exc:  # noqa: BLE001 - h5py/HDF5 raise many types on damaged files
        raise UnknownFormatError(
            f"h5py cannot read {path.name!r} as MAT v7.3 (HDF5): {type(exc).__name__}: {exc}. The file is damaged"
        ) from exc


def _load_v73(path: Path, lazy: frozenset[str]) -> dict[str, Any]:
    h5py = _h5py()

    def decode(obj: Any, f: Any, key: str = "") -> Any:
        cls = obj.attrs.get("MATLAB_class", b"")
        cls = cls.decode() if isinstance(cls, bytes) else str(cls)
        if isinstance(obj, h5py.Group):
            fields = {k: obj[k] for k in obj.keys()}
            refs = {k: d for k, d in fields.items() if isinstance(d, h5py.Dataset) and d.dtype == h5py.ref_dtype
                    and d.attrs.get("MATLAB_class", b"") in (b"", "")}
            if refs and len(refs) == len(fields):
                # struct array: each field is an array of references (without MATLAB_class, which
                # is what tells it from a cell array), one per element
                n = next(iter(refs.values())).size
                return [{k: decode(f[d[()].ravel(order="F")[j]], f, k) for k, d in refs.items()} for j in range(n)]
            return {k: decode(d, f, k) for k, d in fields.items()}
        if obj.attrs.get("MATLAB_empty", 0):
            return "" if cls == "char" else np.zeros(0)
        if key in lazy and cls not in ("char", "cell") and obj.dtype != h5py.ref_dtype:
            return H5Array(path, obj.name)
        data = obj[()]
        if obj.dtype == h5py.ref_dtype:  # cell array
            return [decode(f[r], f) for r in np.asarray(data).ravel(order="F")]
        if cls == "char":
            # MATLAB may pad char arrays with NUL characters
            return "".join(chr(c) for c in np.asarray(data).ravel(order="F")).replace("\x00", "")
        # HDF5 stores MATLAB's column-major arrays transposed
        return _simplify(np.asarray(data).T)

    try:
        with h5py.File(path, "r") as f:
            return {k: decode(f[k], f, k) for k in f.keys() if not k.startswith("#")}
    except Exception as exc:  # noqa: BLE001 - h5py/HDF5 raise many types on damaged files
        raise UnknownFormatError(
            f"h5py cannot read {path.name!r} as MAT v7.3 (HDF5): {type(exc).__name__}: {exc}. The file is "
            f"damaged or not written by MATLAB; export it again"
        ) from exc


def load_mat(path: str | Path, lazy: Sequence[str] = ()) -> tuple[str, dict[str, Any]]:
    """Load every variable of a MAT file; returns ``(version, {name: value})``.

    In a v7.3 file, numeric struct fields named in ``lazy`` (e.g. ``"Data"``) are not read but
    returned as :class:`H5Array` handles; v5 files are always read whole (scipy).
    """
    p = Path(path)
    if not p.is_file():
        raise SourceFileError(f"source file {str(path)!r} does not exist or is not a file; check the path")
    version = mat_version(p)
    return version, (_load_v73(p, frozenset(lazy)) if version == "7.3" else _load_v5(p))
