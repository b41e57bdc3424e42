"""Run a reader in a child process, so a library that crashes on a damaged file cannot take the caller down.

scipy's MAT v5 reader and asammdf's compiled MDF reader were seen to crash the interpreter
(segmentation fault, bus error) on files with a few corrupted bytes. :func:`run_isolated`
runs the import in a fresh interpreter (``spawn``) and turns such a crash into an
:class:`~logging_io.importers.errors.UnknownFormatError`; the child's own ``EsuError`` comes back
unchanged. It costs one interpreter start (about a second), so the CLI uses it for the binary
formats and the library leaves it to the caller.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Callable, TypeVar

from logging_io.importers.errors import UnknownFormatError

__all__ = ["run_isolated"]

T = TypeVar("T")


def run_isolated(func: Callable[..., T], path: str | Path, *args: Any, **kwargs: Any) -> T:
    """``func(path, *args, **kwargs)`` in a child process; ``func`` must be importable by name.

    The child is started with ``spawn``: a script that calls this must guard its own code with
    ``if __name__ == "__main__":`` (the usual :mod:`multiprocessing` rule).

    Raises
    ------
    UnknownFormatError
        If the child dies (the reader crashed on ``path``).
    EsuError
        Whatever the child raised, as it raised it.
    """
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        future = pool.submit(func, path, *args, **kwargs)
        try:
            return future.result()
        except BrokenProcessPool:
            raise UnknownFormatError(
                f"the reader crashed on {Path(path).name!r} (the process died; the library behind it does this "
                f"on damaged files); expected a readable file. The file is probably damaged: export or copy it again"
            ) from None
