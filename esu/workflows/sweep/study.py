"""Study files (TOML): the base plant and controller, the logs, the spec and the axes; the case grid.

A study file::

    [study]
    name = "gains-and-delay"
    model = "nominal"            # "nominal" (PlantModel.nominal()) or a plant model JSON
    controller = "paper"         # "paper" / "rejection" (tuned on the model) or a controller JSON
    logs = ["push_reference.mcap"]   # reference runs (springs blocked); paths relative to the file
    seed = 0
    draws = "4x1"                # Monte Carlo draws per case (NOISExPLANT or a count); "none": single replay
    max_risk = 0.05
    duration_s = 2.0             # optional: replay only the first seconds of each log

    [spec]                       # replay.Spec fields (SI units)
    max_abs_e_tau_m = 20e-6

    [axes]
    "controller.kp_scale" = [0.8, 1.0, 1.2]
    "plant.extra_delay_s" = { start = 0.0, stop = 2e-4, num = 3 }

The cases are the Cartesian product of the ``log`` axis (the listed logs) and the ``[axes]``, in
file order, the last axis varying fastest.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from esu.workflows.sweep.errors import StudyFileError

__all__ = ["AXIS_KINDS", "Axis", "Case", "Study", "load_study", "parse_study"]

CONTROLLER_FIELDS = ("kp", "ki", "g", "omega_c", "zeta_c")

#: axis name -> (value type, description)
AXIS_KINDS: dict[str, tuple[str, str]] = {
    **{f"controller.{f}_scale": ("float > 0", f"multiplies {f} of both DOFs of the base controller")
       for f in CONTROLLER_FIELDS},
    "plant.mass_kg": ("float > 0", "stabilized mass of tau [kg]; the platform frequencies scale as 1/sqrt(mass) "
                      "(same springs), phi's inertia by the same ratio"),
    "plant.extra_delay_s": ("float >= 0", "extra plant input delay of both DOFs [s]"),
    "plant.draw": ("int >= 0", "index of a plant drawn from the model's parameter standard deviations"),
    "sensor.noise_scale": ("float >= 0", "multiplies the sensor model's white and slow noise levels"),
}

STUDY_KEYS = {"name", "model", "controller", "logs", "seed", "draws", "max_risk", "duration_s"}
TOP_KEYS = {"study", "spec", "axes"}


@dataclass(frozen=True)
class Axis:
    """One axis: its name (a key of :data:`AXIS_KINDS`, or ``"log"``) and its values in order."""

    name: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Case:
    """One point of the grid: its index, the axis values and the hash that identifies it.

    ``case_id`` is the SHA-256 of the study's input hashes (logs, model, controller, spec, seed,
    draws) and the case's values, so a finished case is recognised after a restart and a changed
    input makes a new case.
    """

    index: int
    values: Mapping[str, Any]
    case_id: str


@dataclass(frozen=True, eq=False)
class Study:
    """A parsed study: base inputs (read and hashed), the spec and the axes."""

    name: str
    path: str
    model: Any
    model_sha256: str
    controller: Any
    controller_sha256: str
    logs: tuple[str, ...]
    log_sha256: tuple[str, ...]
    axes: tuple[Axis, ...]
    spec: Any
    seed: int = 0
    draws: Any = None
    max_risk: float = 0.05
    duration_s: float | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def all_axes(self) -> tuple[Axis, ...]:
        return (Axis("log", self.logs),) + self.axes

    def cases(self) -> list[Case]:
        """The Cartesian product of :attr:`all_axes` (last axis fastest)."""
        names = [a.name for a in self.all_axes]
        base = self.input_hash()
        out = []
        for i, combo in enumerate(itertools.product(*(a.values for a in self.all_axes))):
            values = dict(zip(names, combo))
            key = json.dumps({"base": base, "values": values}, sort_keys=True)
            out.append(Case(i, values, hashlib.sha256(key.encode()).hexdigest()))
        return out

    def input_hash(self) -> str:
        """SHA-256 of everything a case's result depends on apart from its axis values."""
        doc = {"logs": dict(zip(self.logs, self.log_sha256)), "model": self.model_sha256,
               "controller": self.controller_sha256, "spec": repr(self.spec), "seed": self.seed,
               "draws": None if self.draws is None else [self.draws.noise, self.draws.plant],
               "max_risk": self.max_risk, "duration_s": self.duration_s}
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _line_of(text: str, key: str) -> int | None:
    """Line (1-based) where ``key`` is assigned or opened as a table, else None."""
    k = re.sub(r"\[\d+\]$", "", key)
    for table in ("axes.", "study.", "spec."):
        if k.startswith(table):
            k = k[len(table):]
    k = re.escape(k)
    pat = re.compile(rf'^\s*(\[\s*)?["\']?{k}["\']?\s*(=|\])')
    for i, line in enumerate(text.splitlines(), 1):
        if pat.search(line):
            return i
    return None


class _Ctx:
    def __init__(self, path: str, text: str) -> None:
        self.path, self.text = path, text

    def fail(self, key: str, msg: str, line_key: str | None = None) -> StudyFileError:
        line = _line_of(self.text, line_key or key)
        where = f"{self.path}:{line}" if line else self.path
        return StudyFileError(f"{where}: {key}: {msg}")


def _number(ctx: _Ctx, key: str, v: Any, *, integer: bool = False, minimum: float | None = None,
            strict: bool = False) -> Any:
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or (not integer and not math.isfinite(v)):
        raise ctx.fail(key, f"expected {'an integer' if integer else 'a finite number'}; found {v!r}")
    if minimum is not None and (v <= minimum if strict else v < minimum):
        raise ctx.fail(key, f"expected a value {'>' if strict else '>='} {minimum}; found {v!r}")
    return int(v) if integer else float(v)


def _axis_values(ctx: _Ctx, name: str, raw: Any) -> tuple[Any, ...]:
    key = f"axes.{name}"
    if isinstance(raw, dict):
        unknown = set(raw) - {"start", "stop", "num"}
        if unknown or not {"start", "stop", "num"} <= set(raw):
            raise ctx.fail(key, f"a range is {{start, stop, num}} (num values from start to stop inclusive); "
                           f"found keys {sorted(raw)}", name)
        num = _number(ctx, key, raw["num"], integer=True)
        if num < 1:
            raise ctx.fail(key, f"empty range: num = {num}; give num >= 1", name)
        a, b = _number(ctx, key, raw["start"]), _number(ctx, key, raw["stop"])
        vals: list[Any] = [a] if num == 1 else [a + (b - a) * i / (num - 1) for i in range(num)]
        if name == "plant.draw":
            vals = [int(round(v)) for v in vals]
    elif isinstance(raw, list):
        if not raw:
            raise ctx.fail(key, "empty list of values; give at least one value", name)
        vals = list(raw)
    else:
        raise ctx.fail(key, f"expected a list of values or {{start, stop, num}}; found {raw!r}", name)
    kind = AXIS_KINDS[name][0]
    integer = kind.startswith("int")
    strict = ">" in kind and ">=" not in kind
    out = tuple(_number(ctx, key, v, integer=integer, minimum=0.0, strict=strict) for v in vals)
    if len(set(out)) != len(out):
        raise ctx.fail(key, f"repeated values {list(out)}; each value once", name)
    return out


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _check_reference(ctx: _Ctx, key: str, path: Path) -> None:
    from logging_io import read_log
    from esu.workflows.validate import classify

    try:
        log = read_log(path)
    except Exception as e:  # the reader's own EsuError, kept as the cause
        raise ctx.fail(key, f"cannot read {path}: {e}", "logs") from e
    kind = classify(log)
    if kind != "reference":
        raise ctx.fail(key, f"{path.name} is a {kind} run, not a reference run (springs blocked, mode 'blocked'); "
                       "a sweep replays reference runs", "logs")


def _load_model(ctx: _Ctx, spec: str, base: Path) -> tuple[Any, str]:
    from esu.core.plant import PlantModel

    if spec == "nominal":
        model = PlantModel.nominal()
    else:
        from replay.files import load_model

        p = (base / spec).resolve()
        if not p.is_file():
            raise ctx.fail("study.model", f"no such file {p}; give \"nominal\" or a plant model JSON", "model")
        model = load_model(p)
    return model, hashlib.sha256(model.to_json().encode()).hexdigest()


def _load_controller(ctx: _Ctx, spec: str, base: Path, model: Any) -> tuple[Any, str]:
    if spec in ("paper", "rejection"):
        from controller.tuning import TuningOptions, tune

        config = tune(model, TuningOptions(strategy=spec)).config
    else:
        from replay.files import load_controller

        p = (base / spec).resolve()
        if not p.is_file():
            raise ctx.fail("study.controller", f"no such file {p}; give \"paper\", \"rejection\" or a controller JSON",
                           "controller")
        config = load_controller(p)
    return config, hashlib.sha256(config.to_json().encode()).hexdigest()


def parse_study(text: str, *, path: str = "<study>", base_dir: str | Path = ".") -> Study:
    """Parse and check a study file's text; read and hash its model, controller and logs.

    Raises
    ------
    StudyFileError
        Unknown table, key or axis; empty range; a value of the wrong type; a missing file; a log
        that is not a reference run. The message names the file, line and key.
    """
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: the same parser as the tomli package
        import tomli as tomllib

    from replay.metrics import Spec
    from replay.montecarlo import Draws

    ctx = _Ctx(path, text)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyFileError(f"{path}: not valid TOML: {e}") from e
    for k in doc:
        if k not in TOP_KEYS:
            raise ctx.fail(k, f"unknown table; expected {sorted(TOP_KEYS)}")
    st = doc.get("study")
    if not isinstance(st, dict):
        raise StudyFileError(f"{path}: missing [study] table (name, model, controller, logs)")
    for k in st:
        if k not in STUDY_KEYS:
            raise ctx.fail(f"study.{k}", f"unknown key; expected one of {sorted(STUDY_KEYS)}", k)
    base = Path(base_dir)
    logs_raw = st.get("logs")
    if not isinstance(logs_raw, list) or not logs_raw or not all(isinstance(x, str) for x in logs_raw):
        raise ctx.fail("study.logs", f"expected a non-empty list of reference-run paths; found {logs_raw!r}", "logs")
    logs, hashes = [], []
    for i, s in enumerate(logs_raw):
        p = (base / s).resolve()
        if not p.is_file():
            raise ctx.fail(f"study.logs[{i}]", f"no such file {p}", "logs")
        _check_reference(ctx, f"study.logs[{i}]", p)
        logs.append(str(p))
        hashes.append(_sha256_file(p))
    model, model_h = _load_model(ctx, str(st.get("model", "nominal")), base)
    config, config_h = _load_controller(ctx, str(st.get("controller", "paper")), base, model)
    seed = _number(ctx, "study.seed", st.get("seed", 0), integer=True, minimum=0)
    max_risk = _number(ctx, "study.max_risk", st.get("max_risk", 0.05), minimum=0.0)
    draws_raw = st.get("draws", "4x1")
    draws = None
    if str(draws_raw).lower() != "none":
        try:
            draws = Draws.parse(draws_raw, plant_uncertain=False)
        except Exception as e:
            raise ctx.fail("study.draws", str(e), "draws") from e
    dur = st.get("duration_s")
    duration = None if dur is None else _number(ctx, "study.duration_s", dur, minimum=0.0, strict=True)
    spec_raw = doc.get("spec", {})
    fields = set(Spec.__dataclass_fields__)
    for k in spec_raw:
        if k not in fields:
            raise ctx.fail(f"spec.{k}", f"unknown spec field; expected one of {sorted(fields)}", k)
    try:
        spec = Spec(**spec_raw)
    except Exception as e:
        raise ctx.fail("spec", str(e)) from e
    axes_raw = doc.get("axes", {})
    axes = []
    for name, raw in axes_raw.items():
        if name not in AXIS_KINDS:
            raise ctx.fail(f"axes.{name}", f"unknown axis; expected one of {sorted(AXIS_KINDS)} "
                           "(logs are the [study] logs list)", name)
        axes.append(Axis(name, _axis_values(ctx, name, raw)))
    if any(a.name == "plant.draw" for a in axes):
        from replay.uncertainty import has_uncertainty

        if not has_uncertainty(model):
            raise ctx.fail("axes.plant.draw", "the model carries no parameter standard deviations to draw from; "
                           "use an identified model (esu identify) or drop the axis", "plant.draw")
    return Study(name=str(st.get("name", Path(path).stem)), path=path, model=model, model_sha256=model_h,
                 controller=config, controller_sha256=config_h, logs=tuple(logs), log_sha256=tuple(hashes),
                 axes=tuple(axes), spec=spec, seed=seed, draws=draws, max_risk=max_risk, duration_s=duration)


def load_study(path: str | Path) -> Study:
    """Read a study file (TOML) and :func:`parse_study` it; paths inside are relative to the file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise StudyFileError(f"{p}: cannot read the study file: {e}") from e
    return parse_study(text, path=str(p), base_dir=p.parent)
