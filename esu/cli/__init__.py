"""The ``esu`` command line: a thin layer over the library (see :mod:`esu.cli.main`)."""

from esu.cli.main import main

__all__ = ["main"]
