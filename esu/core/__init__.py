"""The core layer: what every library of the toolkit shares, importing none of them.

``esu.core`` depends only on numpy, scipy and the standard library. ``logging_io``, ``sysid``,
``controller``, ``replay`` and ``datasets`` import it; the command line (``esu.cli``) sits on top
of all of them (``docs/architecture.md``).

Modules: :mod:`~esu.core.errors` (the error family), :mod:`~esu.core.jsonio` (strict JSON and the
schema checker), :mod:`~esu.core.units`, :mod:`~esu.core.limits` (sensible ranges),
:mod:`~esu.core.modes` (:class:`Mode`), :mod:`~esu.core.dofs` (:data:`DOFS`) and
:mod:`~esu.core.rigconfig` (:class:`RigConfig`).
"""

from esu.core.dofs import DOFS
from esu.core.errors import EsuError, EsuIOError, EsuSchemaError, EsuValueError, ModeError, RigConfigError
from esu.core.jsonio import Field, Schema, check_document, read_document
from esu.core.modes import Mode
from esu.core.rigconfig import RigConfig, rig_config

__all__ = [
    "DOFS",
    "EsuError",
    "EsuIOError",
    "EsuSchemaError",
    "EsuValueError",
    "Field",
    "Mode",
    "ModeError",
    "RigConfig",
    "RigConfigError",
    "Schema",
    "check_document",
    "read_document",
    "rig_config",
]
