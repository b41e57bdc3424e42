"""ESU toolkit: shared error family and the ``esu`` command line.

The library lives in the packages ``logging_io``, ``sysid``, ``controller``, ``replay`` and
``datasets``; this package only holds what they all share (the error base) and the thin CLI.
"""

from esu.core.errors import EsuError

__all__ = ["EsuError"]
