"""Strict JSON I/O and a small schema checker (shared by every package).

Each package passes its own error class, so callers still catch ``ControllerFileError``,
``ModelError``, ... as before; the wording of the messages lives here once.

Reading is strict: the text must be UTF-8, standard JSON (no ``NaN``/``Infinity``, no number that
overflows to infinity), not absurdly large or deeply nested. :func:`check_document` then checks a
parsed object against a :class:`Schema`: its kind (the ``schema`` key), the major
``schema_version``, required keys, types, finite values and ranges, and refuses unknown keys. The
first problem raises one error that names the file, the field (``tau.robot_pairs[2].pole_f_hz``),
what was expected and what was found.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, NoReturn

from esu.core.errors import EsuSchemaError
from esu.core.limits import MAX_JSON_BYTES

__all__ = [
    "read_text_file",
    "loads_strict",
    "loads_object",
    "check_major_version",
    "Field",
    "Schema",
    "check_document",
    "read_document",
]


def _short(value: Any, limit: int = 60) -> str:
    r = repr(value)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def read_text_file(path: str | Path, what: str, error: type[Exception]) -> str:
    """Text of ``path`` (UTF-8, at most :data:`~esu.core.limits.MAX_JSON_BYTES`).

    Raises ``error`` saying which file was expected when it cannot be read, is too large or is
    not UTF-8 text.
    """
    p = Path(path)
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_JSON_BYTES + 1)
    except OSError as exc:
        raise error(
            f"cannot read the {what} file {p}: {exc.strerror or exc}; expected a JSON file written by the toolkit"
        ) from exc
    if len(raw) > MAX_JSON_BYTES:
        raise error(f"the {what} file {p} is larger than {MAX_JSON_BYTES >> 20} MiB; expected a small JSON file "
                    "written by the toolkit")
    return _decode_utf8(raw, f"the {what} file {p}", error)


def _decode_utf8(raw: bytes, where: str, error: type[Exception]) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{where} is not UTF-8 text (byte {exc.start}: {raw[exc.start:exc.start + 4]!r}); "
                    "expected a JSON file written by the toolkit") from None


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not standard JSON (write null for a missing value)")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"the number {text[:40]} overflows to infinity")
    return v


def loads_strict(text: str | bytes, what: str, error: type[Exception]) -> Any:
    """Parse strict JSON; raises ``error`` for invalid or non-UTF-8 text, NaN/Infinity, overflow, deep nesting."""
    if isinstance(text, (bytes, bytearray)):
        text = _decode_utf8(bytes(text), what, error)
    try:
        return json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
    except RecursionError:
        raise error(f"{what} is nested too deeply to be read; expected JSON written by the toolkit") from None
    except ValueError as exc:  # JSONDecodeError, and the refusals above
        raise error(f"{what} is not valid JSON: {exc}") from None


def loads_object(text: str | bytes, what: str, error: type[Exception], hint: str = "") -> dict[str, Any]:
    """Parse ``text`` as one strict JSON object; raises ``error`` for invalid JSON or another JSON type."""
    d = loads_strict(text, f"{what} file", error)
    if not isinstance(d, dict):
        raise error(f"{what} JSON must be an object{f' ({hint})' if hint else ''}; found {type(d).__name__}")
    return d


def check_major_version(d: Mapping[str, Any], expected: str, what: str, error: type[Exception],
                        hint: str = "") -> None:
    """Refuse ``d`` unless its ``schema_version`` is a string ``"major.minor"`` of ``expected``'s major."""
    found = d.get("schema_version", "")
    major = expected.split(".")[0]
    if not isinstance(found, str) or found.split(".")[0] != major:
        shown = (found or "none") if isinstance(found, str) else f"{found!r} ({type(found).__name__}, not a string)"
        raise error(f"{what} schema_version {major}.x expected; found {shown}"
                    + (f". {hint}" if hint else ""))


# -- schema checker --------------------------------------------------------------------------

_TYPES = ("number", "integer", "string", "boolean", "object", "array", "any")


@dataclass(frozen=True)
class Field:
    """One key of a JSON object.

    Parameters
    ----------
    type : {"number", "integer", "string", "boolean", "object", "array", "any"}
        JSON type. ``number`` accepts integers too (never booleans); ``integer`` accepts only
        whole numbers.
    required : bool
        The key must be present.
    unit : str
        Unit shown in messages (``"Hz"``, ``"s"``).
    lo, hi : float, optional
        Range of a number; ``lo_open``/``hi_open`` make the bound exclusive. A number must be finite.
    nullable : bool
        JSON ``null`` is accepted (a NaN, "not estimated").
    choices : tuple, optional
        The accepted values of a string (or any scalar).
    items : Field, optional
        The type of an array's items.
    min_items, max_items : int
        Length range of an array (checked before its items).
    schema : Schema, optional
        The keys of a nested object.
    """

    type: str
    required: bool = True
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    nullable: bool = False
    choices: tuple[Any, ...] | None = None
    items: "Field | None" = None
    min_items: int = 0
    max_items: int | None = None
    schema: "Schema | None" = None

    def __post_init__(self) -> None:
        if self.type not in _TYPES:
            raise ValueError(f"Field type must be one of {_TYPES}; found {self.type!r}")

    def expectation(self) -> str:
        """What this field accepts, in words (for messages)."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.type in ("number", "integer"):
            what = "a finite number" if self.type == "number" else "an integer"
            rng = []
            fmt = (lambda b: str(int(b))) if self.type == "integer" else (lambda b: f"{b:g}")
            if self.lo is not None:
                rng.append(f"{'>' if self.lo_open else '>='} {fmt(self.lo)}")
            if self.hi is not None:
                rng.append(f"{'<' if self.hi_open else '<='} {fmt(self.hi)}")
            s = what + (" " + " and ".join(rng) if rng else "") + (f" [{self.unit}]" if self.unit else "")
            return s + (" or null" if self.nullable else "")
        if self.type == "array":
            n = (f" of {self.min_items} to {self.max_items}" if self.max_items is not None
                 else (f" of at least {self.min_items}" if self.min_items else ""))
            return f"a list{n} items" if n else "a list"
        return {"string": "a string", "boolean": "true or false", "object": "an object", "any": "a value"}[self.type] \
            + (" or null" if self.nullable else "")


@dataclass(frozen=True)
class Schema:
    """The keys of one JSON object (a file, or an object nested in one).

    Parameters
    ----------
    fields : mapping of str -> Field
    kind : str, optional
        Value of the object's ``schema`` key (``"esu.PlantModel"``). When the document carries
        another kind the error names it (a controller passed as a model).
    version : str, optional
        ``"major.minor"``; the document's ``schema_version`` must be a string of the same major.
    open : bool
        Accept keys not in ``fields`` (kept as they are); default refuses them.
    version_required : bool
        With ``version``: a document without ``schema_version`` is refused (default) or read as
        this version (hand-written files such as a replay spec).
    """

    fields: Mapping[str, Field]
    kind: str | None = None
    version: str | None = None
    open: bool = False
    version_required: bool = True
    meta_keys: tuple[str, ...] = field(default=("schema", "schema_version"), repr=False)


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def _fail(error: type[Exception], what: str, path: str, expected: str, found: Any, hint: str) -> NoReturn:
    raise error(f"{what}: {path or 'the document'}: expected {expected}; found {found}"
                + (f". {hint}" if hint else ""))


def _check_value(v: Any, f: Field, path: str, what: str, error: type[Exception], hint: str) -> None:
    if v is None:
        if not f.nullable:
            _fail(error, what, path, f.expectation(), "null", hint)
        return
    t = f.type
    if t == "any":
        pass
    elif t in ("number", "integer"):
        ok = isinstance(v, (int, float)) and not isinstance(v, bool)
        if ok and t == "integer" and isinstance(v, float):
            ok = v.is_integer()
        if not ok:
            _fail(error, what, path, f.expectation(), f"{_short(v)} ({type(v).__name__})", hint)
        if isinstance(v, float) and not math.isfinite(v):
            _fail(error, what, path, f.expectation(), _short(v), hint)
        bad = ((f.lo is not None and (v <= f.lo if f.lo_open else v < f.lo))
               or (f.hi is not None and (v >= f.hi if f.hi_open else v > f.hi)))
        if bad:
            _fail(error, what, path, f.expectation(), _short(v), hint)
    elif t == "string":
        if not isinstance(v, str):
            _fail(error, what, path, f.expectation(), f"{_short(v)} ({type(v).__name__})", hint)
    elif t == "boolean":
        if not isinstance(v, bool):
            _fail(error, what, path, f.expectation(), f"{_short(v)} ({type(v).__name__})", hint)
    elif t == "array":
        if not isinstance(v, (list, tuple)):
            _fail(error, what, path, f.expectation(), f"{_short(v)} ({type(v).__name__})", hint)
        if len(v) < f.min_items or (f.max_items is not None and len(v) > f.max_items):
            _fail(error, what, path, f.expectation(), f"{len(v)} items", hint)
        if f.items is not None:
            for i, x in enumerate(v):
                _check_value(x, f.items, _join(path, i), what, error, hint)
    elif t == "object":
        if not isinstance(v, Mapping):
            _fail(error, what, path, "an object", f"{_short(v)} ({type(v).__name__})", hint)
        if f.schema is not None:
            _check_object(v, f.schema, path, what, error, hint)
    if f.choices is not None and v not in f.choices:
        _fail(error, what, path, f.expectation(), _short(v), hint)


def _check_object(d: Mapping[str, Any], schema: Schema, path: str, what: str, error: type[Exception],
                  hint: str) -> None:
    if schema.kind is not None and "schema" in d and d["schema"] != schema.kind:
        found = d["schema"]
        other = isinstance(found, str) and found.startswith("esu.")
        _fail(error, what, _join(path, "schema"), f"{schema.kind!r} (a {what} file)",
              _short(found) + (" - this is another kind of file; pass it where that kind is expected" if other else ""),
              "" if other else hint)  # "re-create it" would mislead when the file is of another kind
    if schema.version is not None and (schema.version_required or "schema_version" in d):
        check_major_version(d, schema.version, f"{what}: {path}" if path else what, error, hint)
    if not schema.open:
        known = set(schema.fields) | (set(schema.meta_keys) if (schema.kind or schema.version) else set())
        unknown = [k for k in d if k not in known]
        if unknown:
            _fail(error, what, _join(path, str(unknown[0])), f"only the keys {sorted(schema.fields)}",
                  f"unknown key(s) {sorted(map(str, unknown))}", hint or "Remove them or check their spelling")
    for key, f in schema.fields.items():
        if key not in d:
            if f.required:
                _fail(error, what, _join(path, key), f"a key {key!r} with {f.expectation()}", "no such key", hint)
            continue
        _check_value(d[key], f, _join(path, key), what, error, hint)


def check_document(d: Any, schema: Schema, what: str, error: type[Exception] = EsuSchemaError,
                   hint: str = "") -> Mapping[str, Any]:
    """Check the parsed JSON ``d`` against ``schema``; return it unchanged.

    Parameters
    ----------
    d : object
        A parsed JSON value (the whole file).
    schema : Schema
    what : str
        The kind of file in messages (``"plant model"``).
    error : type of Exception
        Raised, once, for the first problem found.
    hint : str
        What to do, appended to every message.

    Raises
    ------
    error
        ``"<what>: <field path>: expected <...>; found <...>. <hint>"``.
    """
    if not isinstance(d, Mapping):
        _fail(error, what, "", "a JSON object", type(d).__name__, hint)
    _check_object(d, schema, "", what, error, hint)
    return d


def read_document(path: str | Path, schema: Schema, what: str, error: type[Exception] = EsuSchemaError,
                  hint: str = "") -> dict[str, Any]:
    """Read, parse and check one JSON file (:func:`read_text_file`, :func:`loads_object`, :func:`check_document`)."""
    d = loads_object(read_text_file(path, what, error), what, error)
    check_document(d, schema, what, error, hint)
    return d
