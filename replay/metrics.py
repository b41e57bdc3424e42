"""Error and force metrics of a replay and the verdict against a configurable spec.

Errors are ``e = setpoint - y`` (``e_tau`` [m], ``e_phi`` [rad]); the metrics carry person-facing
units (µm, µrad) in their names. Statistics skip the first ``settle_s`` seconds (loop start-up).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

import numpy as np

from esu.core.jsonio import Field, Schema, check_document, loads_object
from esu.core.limits import DURATION_S_RANGE
from replay.errors import ReplayInputError

__all__ = ["SPEC_SCHEMA_VERSION", "SPEC_SCHEMA", "Spec", "Check", "Verdict", "ErrorStats", "error_stats", "verdict",
           "fmt_num"]


def fmt_num(x: float) -> str:
    """A limit as a person writes it: ``5e-06 m * 1e6 -> "5"`` (rounded to 9 significant digits,
    so 4.9999999999999996 prints as 5)."""
    return f"{float(f'{x:.9g}'):g}"

SPEC_SCHEMA_VERSION = "1.0"


@dataclass(frozen=True)
class ErrorStats:
    """Max, RMS and 99th percentile of ``|e|`` in display units (µm or µrad), and when the max occurs [s]."""

    max_abs: float
    rms: float
    p99: float
    t_max_s: float


def error_stats(t: np.ndarray, e: np.ndarray, scale: float = 1e6) -> ErrorStats:
    """Statistics of one error signal ``e (N,)`` [m or rad] at times ``t (N,)`` [s], scaled by ``scale``."""
    e = np.asarray(e, dtype=float)
    if e.size == 0:
        raise ReplayInputError("no samples left to evaluate; the run is shorter than settle_s")
    a = np.abs(e)
    i = int(np.argmax(a))
    return ErrorStats(float(a[i] * scale), float(np.sqrt(np.mean(e**2)) * scale),
                      float(np.percentile(a, 99.0) * scale), float(t[i]))


@dataclass(frozen=True)
class Spec:
    """Limits a prediction is judged against (``None`` switches a check off).

    Parameters
    ----------
    max_abs_e_tau_m : float or None
        Limit on the true ``max |e_tau|`` [m]; default 20 µm (the requirement).
    max_abs_e_phi_rad : float or None
        Limit on the true ``max |e_phi|`` [rad].
    rms_force_n : float or None
        Limit on each actuator's continuous (thermal-monitor) RMS force [N]; default 20 N.
    max_saturation_s : float or None
        Limit on the total time in force saturation [s].
    settle_s : float
        Start-up time excluded from all statistics and checks [s].
    """

    max_abs_e_tau_m: float | None = 20e-6
    max_abs_e_phi_rad: float | None = None
    rms_force_n: float | None = 20.0
    max_saturation_s: float | None = None
    settle_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("max_abs_e_tau_m", "max_abs_e_phi_rad", "rms_force_n", "max_saturation_s"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ReplayInputError(f"spec {name} must be a number >= 0 or None; found {v!r}")
        if not (math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise ReplayInputError(f"spec settle_s must be >= 0 s; found {self.settle_s!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"schema": "esu.ReplaySpec", "schema_version": SPEC_SCHEMA_VERSION, **asdict(self)}

    @property
    def max_abs_e_tau_um(self) -> float | None:
        """The ``e_tau`` limit in µm as a person reads it (``5e-6 m -> 5.0``), or None."""
        return None if self.max_abs_e_tau_m is None else float(fmt_num(self.max_abs_e_tau_m * 1e6))

    def limits(self) -> dict[str, Any]:
        """The limits in display units (what the replay JSON records)."""
        ph = self.max_abs_e_phi_rad
        return {"max_abs_e_tau_um": self.max_abs_e_tau_um,
                "max_abs_e_phi_urad": None if ph is None else float(fmt_num(ph * 1e6)),
                "rms_force_n": self.rms_force_n, "max_saturation_s": self.max_saturation_s, "settle_s": self.settle_s}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Spec":
        """A spec from its dict; checked against :data:`SPEC_SCHEMA` (kind, version, keys, types, ranges)."""
        check_document(d, SPEC_SCHEMA, "replay spec", ReplayInputError,
                       "Write the spec as Spec().to_json() does (keys of replay.Spec)")
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})

    @classmethod
    def from_json(cls, text: str) -> "Spec":
        return cls.from_dict(loads_object(text, "replay spec", ReplayInputError, "Spec.to_json"))


_LIMIT = Field("number", required=False, nullable=True, lo=0.0)
#: The keys of a replay spec file (``--spec``); every limit >= 0 or null (check off).
SPEC_SCHEMA = Schema(
    fields={"max_abs_e_tau_m": _LIMIT, "max_abs_e_phi_rad": _LIMIT, "rms_force_n": _LIMIT,
            "max_saturation_s": _LIMIT,
            "settle_s": Field("number", required=False, unit="s", lo=DURATION_S_RANGE[0], hi=DURATION_S_RANGE[1])},
    kind="esu.ReplaySpec",
    version=SPEC_SCHEMA_VERSION,
    version_required=False,
)


@dataclass(frozen=True)
class Check:
    """One limit: its value, whether it held, and when it was first violated (``None`` if never)."""

    name: str
    value: float
    limit: float
    unit: str
    passed: bool
    first_violation_s: float | None = None
    violation_s: float = 0.0
    detail: str = ""

    def describe(self) -> str:
        """One line a person reads."""
        if self.detail:
            return self.detail
        if self.passed:
            return f"{self.name} = {self.value:.4g} {self.unit} <= {fmt_num(self.limit)} {self.unit}"
        when = f" first at t = {self.first_violation_s:.3f} s" if self.first_violation_s is not None else ""
        return (f"{self.name} = {self.value:.4g} {self.unit} exceeds {fmt_num(self.limit)} {self.unit}{when} "
                f"({self.violation_s:.3f} s above the limit)")


@dataclass(frozen=True)
class Verdict:
    """``passed`` when every check holds; ``failed`` lists the failing checks' descriptions."""

    passed: bool
    checks: tuple[Check, ...] = field(default_factory=tuple)

    @property
    def label(self) -> str:
        return "pass" if self.passed else "fail"

    @property
    def failed(self) -> tuple[str, ...]:
        return tuple(c.describe() for c in self.checks if not c.passed)


def _exceed_check(name: str, t: np.ndarray, v: np.ndarray, limit: float, scale: float, unit: str, dt: float) -> Check:
    over = v > limit
    first = float(t[int(np.argmax(over))]) if over.any() else None
    return Check(name, float(v.max() * scale), float(limit * scale), unit, not bool(over.any()), first,
                 float(over.sum() * dt))


def verdict(spec: Spec, t: np.ndarray, e_true: np.ndarray, f_rms_monitor: np.ndarray, saturated: np.ndarray) -> Verdict:
    """Judge a run (already cut to ``t >= settle_s``).

    Parameters
    ----------
    t : (N,) s
    e_true : (N, 2) true ``[e_tau, e_phi]`` [m, rad]
    f_rms_monitor : (N, 2) continuous RMS force per actuator [N] (sqrt of the thermal monitor)
    saturated : (N,) bool
    """
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    checks: list[Check] = []
    if spec.max_abs_e_tau_m is not None:
        checks.append(_exceed_check("max |e_tau|", t, np.abs(e_true[:, 0]), spec.max_abs_e_tau_m, 1e6, "µm", dt))
    if spec.max_abs_e_phi_rad is not None:
        checks.append(_exceed_check("max |e_phi|", t, np.abs(e_true[:, 1]), spec.max_abs_e_phi_rad, 1e6, "µrad", dt))
    if spec.rms_force_n is not None:
        checks.append(_exceed_check("continuous RMS force", t, np.maximum(f_rms_monitor[:, 0], f_rms_monitor[:, 1]),
                                    spec.rms_force_n, 1.0, "N", dt))
    if spec.max_saturation_s is not None:
        sat_s = float(np.sum(saturated) * dt)
        first = float(t[int(np.argmax(saturated))]) if saturated.any() else None
        checks.append(Check("time in saturation", sat_s, spec.max_saturation_s, "s", sat_s <= spec.max_saturation_s,
                            first if sat_s > spec.max_saturation_s else None, sat_s))
    return Verdict(all(c.passed for c in checks), tuple(checks))
