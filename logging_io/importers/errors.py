"""Errors of the importers (``esu convert``).

Every class derives from :class:`esu.errors.EsuError` and from the builtin a caller would
catch for it: bad file content is a :class:`ValueError`, an unreadable file an :class:`OSError`,
a missing optional extra an :class:`ImportError`. Messages say what was expected, what was
found and what to do.
"""

from __future__ import annotations

from esu.errors import EsuError, EsuIOError, EsuValueError

__all__ = [
    "ImportError_",
    "UnknownFormatError",
    "MappingError",
    "MissingChannelError",
    "UnknownUnitError",
    "NonNumericDataError",
    "NonFiniteDataError",
    "TimeOrderError",
    "SourceFileError",
    "MissingExtraError",
]


class ImportError_(EsuValueError):
    """A source file cannot be imported into the ESU log schema (base of the content errors)."""


class UnknownFormatError(ImportError_):
    """The file's format could not be recognised, or its structure is not the expected one."""


class MappingError(ImportError_):
    """A column mapping names an unknown schema field or is malformed."""


class MissingChannelError(ImportError_):
    """A signal the schema requires is not in the source file (and no mapping provides it)."""


class UnknownUnitError(ImportError_):
    """A unit is not known, is missing, or does not fit the quantity of the target field."""


class NonNumericDataError(ImportError_):
    """A mapped column holds values that are not numbers."""


class NonFiniteDataError(ImportError_):
    """A mapped column holds NaN or infinite values where the schema needs numbers."""


class TimeOrderError(ImportError_):
    """The time column is not strictly increasing, or signals of one channel disagree in time."""


class SourceFileError(EsuIOError):
    """The source file does not exist or cannot be opened."""


class MissingExtraError(EsuError, ImportError):
    """An optional dependency (``h5py``, ``asammdf``) needed for this format is not installed."""


def missing_extra(package: str, extra: str, what: str) -> MissingExtraError:
    """Build the error for a missing optional dependency, naming the ``pip install`` to run."""
    return MissingExtraError(
        f"{what} needs the optional package {package!r}, which is not installed; "
        f"run `pip install esu-toolkit[{extra}]` (or `pip install {package}`) and retry"
    )
