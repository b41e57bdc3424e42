"""Controller parameters: per-DOF PI + PPF gains and the whole stabilizer's configuration.

Per DOF (paper eqs. 3-6) the control law on the error ``e = r - y`` and the measurement ``y`` is

    u = C_pi(s) e + C_ppf(s) y,    C_pi = kp + ki / s,    C_ppf = g / (s^2 + 2 zeta_c omega_c s + omega_c^2)

(the PPF output is fed back *positively*).  Both classes are frozen, validate themselves and
serialise to JSON with a schema version.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Any, Mapping

from controller.errors import ConfigError
from esu.core.dofs import DOFS
from esu.core.rigconfig import DEFAULT_ACTUATOR_ARM_M, DEFAULT_D_M, DEFAULT_FORCE_CONSTANT_N_PER_A, DEFAULT_FS_HZ
from esu.core.jsonio import Field, Schema, check_document, loads_object
from esu.core.limits import (
    CONTROLLER_GAIN_MAX,
    DURATION_S_RANGE,
    F_HZ_RANGE,
    FORCE_CONSTANT_RANGE,
    FORCE_N_RANGE,
    FS_HZ_RANGE,
    LENGTH_M_RANGE,
    MAX_DELAY_SAMPLES,
    ZETA_RANGE,
)

__all__ = ["SCHEMA_VERSION", "DofControllerParams", "ControllerConfig", "CONTROLLER_SCHEMA"]

#: JSON schema version of :class:`ControllerConfig` ("major.minor"; a reader refuses another major).
SCHEMA_VERSION = "1.0"

_DISCRETIZATIONS = ("tustin", "zoh")
_THERMAL_ACTIONS = ("flag", "limit")
_TRANSFERS = ("integrator", "ramp")

_GAIN = Field("number", lo=0.0, hi=CONTROLLER_GAIN_MAX)
_DOF_SCHEMA = Schema({
    "kp": _GAIN, "ki": _GAIN, "g": _GAIN,
    "omega_c": Field("number", unit="rad/s", lo=0.0, hi=2.0 * math.pi * F_HZ_RANGE[1], lo_open=True),
    "zeta_c": Field("number", lo=ZETA_RANGE[0], hi=ZETA_RANGE[1], lo_open=True),
})


def _positive(unit: str, rng: tuple[float, float]) -> Field:
    return Field("number", required=False, unit=unit, lo=rng[0], hi=rng[1], lo_open=True)


#: The keys of a controller JSON file (``esu tune -o controller.json``), checked before anything is built.
CONTROLLER_SCHEMA = Schema(
    fields={
        "tau": Field("object", schema=_DOF_SCHEMA),
        "phi": Field("object", schema=_DOF_SCHEMA),
        "fs_hz": Field("number", required=False, unit="Hz", lo=FS_HZ_RANGE[0], hi=FS_HZ_RANGE[1]),
        "d_m": _positive("m", LENGTH_M_RANGE),
        "actuator_arm_m": _positive("m", LENGTH_M_RANGE),
        "force_constant_n_per_a": Field("array", required=False, min_items=2, max_items=2,
                                        items=Field("number", unit="N/A", lo=FORCE_CONSTANT_RANGE[0],
                                                    hi=FORCE_CONSTANT_RANGE[1], lo_open=True)),
        "f_peak_n": _positive("N", FORCE_N_RANGE),
        "f_rms_n": _positive("N", FORCE_N_RANGE),
        "thermal_time_constant_s": _positive("s", DURATION_S_RANGE),
        "delay_samples": Field("integer", required=False, lo=0, hi=MAX_DELAY_SAMPLES),
        "discretization": Field("string", required=False, choices=_DISCRETIZATIONS),
        "thermal_action": Field("string", required=False, choices=_THERMAL_ACTIONS),
        "ramp_time_s": Field("number", required=False, unit="s", lo=DURATION_S_RANGE[0], hi=DURATION_S_RANGE[1]),
        "transfer": Field("string", required=False, choices=_TRANSFERS),
    },
    kind="esu.ControllerConfig",
    version=SCHEMA_VERSION,
)


def _finite(name: str, value: Any, *, minimum: float | None = None, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{name} must be a finite number; found {value!r}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        rel = ">" if strict else ">="
        raise ConfigError(f"{name} must be {rel} {minimum}; found {value!r}. Check the controller file.")
    return float(value)


@dataclass(frozen=True)
class DofControllerParams:
    """PI + PPF gains of one DOF.

    Parameters
    ----------
    kp : float
        Proportional gain [N/m] (tau) or [N m/rad] (phi), >= 0.
    ki : float
        Integral gain [N/(m s)] or [N m/(rad s)], >= 0 (``u_i = ki * integral(e) dt``).
    g : float
        PPF gain [N/(m s^2)] or [N m/(rad s^2)], >= 0; ``C_ppf(0) = g / omega_c^2``.
    omega_c : float
        PPF filter eigenfrequency [rad/s], > 0.
    zeta_c : float
        PPF filter damping ratio [-], > 0.
    """

    kp: float
    ki: float = 0.0
    g: float = 0.0
    omega_c: float = 2.0 * math.pi * 120.0
    zeta_c: float = 0.5

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "g"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), minimum=0.0))
        object.__setattr__(self, "omega_c", _finite("omega_c [rad/s]", self.omega_c, minimum=0.0, strict=True))
        object.__setattr__(self, "zeta_c", _finite("zeta_c", self.zeta_c, minimum=0.0, strict=True))

    @property
    def f_c_hz(self) -> float:
        """PPF eigenfrequency [Hz]."""
        return self.omega_c / (2.0 * math.pi)

    def replace(self, **changes: float) -> "DofControllerParams":
        """A copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "DofControllerParams":
        """Parameters from a dict with exactly the keys kp, ki, g, omega_c, zeta_c (checked first)."""
        check_document(d, _DOF_SCHEMA, "DOF controller parameters", ConfigError)
        return cls(**{k: d[k] for k in ("kp", "ki", "g", "omega_c", "zeta_c")})


@dataclass(frozen=True)
class ControllerConfig:
    """The 2-DOF stabilizer: gains per DOF, sample rate, geometry, actuator limits, delay.

    Parameters
    ----------
    tau, phi : DofControllerParams
        Gains of the translation and rotation DOF.
    fs_hz : float
        Controller sample rate [Hz] (5 kHz on the real-time target).
    d_m : float
        Sensor spacing ``d`` [m] of eq. 2.
    actuator_arm_m : float
        Lever arm ``r_a`` [m] of each actuator from the platform centre.
    force_constant_n_per_a : float or tuple of 2 floats
        Force constant of the left and right actuator [N/A] (a single value applies to both).
    f_peak_n : float
        Peak force per actuator [N]; commands are saturated here.
    f_rms_n : float
        Continuous (RMS) force per actuator [N] watched by the thermal monitor.
    thermal_time_constant_s : float
        Time constant [s] of the first-order mean of ``F^2`` the monitor compares with ``f_rms_n^2``.
    delay_samples : int
        Computation delay in whole samples: the current computed from sample ``k`` is output at ``k + delay_samples``.
    discretization : {"tustin", "zoh"}
        PPF filter discretization: Tustin prewarped at ``omega_c`` or zero-order hold. The
        integrator is always the exact ZOH (forward) integrator.
    thermal_action : {"flag", "limit"}
        What the monitor does above ``f_rms_n``: only flag, or also limit each actuator to ``f_rms_n``.
    ramp_time_s : float
        Length [s] of the enable/disable ramps (0: immediate).
    transfer : {"integrator", "ramp"}
        Bumpless transfer. ``"integrator"``: on enable the full controller starts at once with its
        integrator set so that the output continues from the current value; on disable the
        controller is cut at once and its last output ramps linearly to zero over ``ramp_time_s``.
        ``"ramp"``: the controller output is scaled by a factor ramping 0 -> 1 (enable) or
        1 -> 0 (disable) over ``ramp_time_s`` (passes through reduced loop gains).
    """

    tau: DofControllerParams
    phi: DofControllerParams
    fs_hz: float = DEFAULT_FS_HZ
    d_m: float = DEFAULT_D_M
    actuator_arm_m: float = DEFAULT_ACTUATOR_ARM_M
    force_constant_n_per_a: float | tuple[float, float] = DEFAULT_FORCE_CONSTANT_N_PER_A
    f_peak_n: float = 35.0
    f_rms_n: float = 20.0
    thermal_time_constant_s: float = 10.0
    delay_samples: int = 1
    discretization: str = "tustin"
    thermal_action: str = "flag"
    ramp_time_s: float = 0.01
    transfer: str = "integrator"

    def __post_init__(self) -> None:
        for name in DOFS:
            if not isinstance(getattr(self, name), DofControllerParams):
                raise ConfigError(
                    f"{name} must be DofControllerParams; found {type(getattr(self, name)).__name__}"
                )
        for name in ("fs_hz", "d_m", "actuator_arm_m", "f_peak_n", "f_rms_n", "thermal_time_constant_s"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), minimum=0.0, strict=True))
        object.__setattr__(self, "ramp_time_s", _finite("ramp_time_s", self.ramp_time_s, minimum=0.0))
        kf = self.force_constant_n_per_a
        kf_t = (kf, kf) if isinstance(kf, (int, float)) and not isinstance(kf, bool) else tuple(kf)
        if len(kf_t) != 2:
            raise ConfigError(f"force_constant_n_per_a must be one number or two (left, right); found {kf!r}")
        kf_t = tuple(_finite("force_constant_n_per_a", v, minimum=0.0, strict=True) for v in kf_t)
        object.__setattr__(self, "force_constant_n_per_a", kf_t)
        if (isinstance(self.delay_samples, bool) or not isinstance(self.delay_samples, (int, float))
                or int(self.delay_samples) != self.delay_samples or not 0 <= self.delay_samples <= MAX_DELAY_SAMPLES):
            raise ConfigError(f"delay_samples must be a whole number >= 0 and <= {MAX_DELAY_SAMPLES}; "
                              f"found {self.delay_samples!r}")
        if not FS_HZ_RANGE[0] <= self.fs_hz <= FS_HZ_RANGE[1]:
            raise ConfigError(f"fs_hz must be in [{FS_HZ_RANGE[0]:g}, {FS_HZ_RANGE[1]:g}] Hz; found {self.fs_hz!r}")
        object.__setattr__(self, "delay_samples", int(self.delay_samples))
        if self.discretization not in _DISCRETIZATIONS:
            raise ConfigError(f"discretization must be one of {_DISCRETIZATIONS}; found {self.discretization!r}")
        if self.transfer not in _TRANSFERS:
            raise ConfigError(f"transfer must be one of {_TRANSFERS}; found {self.transfer!r}")
        if self.thermal_action not in _THERMAL_ACTIONS:
            raise ConfigError(f"thermal_action must be one of {_THERMAL_ACTIONS}; found {self.thermal_action!r}")
        if self.f_rms_n > self.f_peak_n:
            raise ConfigError(
                f"f_rms_n ({self.f_rms_n} N) must not exceed f_peak_n ({self.f_peak_n} N); check the actuator data"
            )
        nyq = math.pi * self.fs_hz
        for name in DOFS:
            p = getattr(self, name)
            if p.omega_c >= nyq:
                raise ConfigError(
                    f"{name}.omega_c = {p.omega_c:.1f} rad/s is at or above the Nyquist frequency "
                    f"{nyq:.1f} rad/s of fs_hz = {self.fs_hz}; lower omega_c or raise fs_hz"
                )

    # -- derived ------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """Sample time [s]."""
        return 1.0 / self.fs_hz

    def dof(self, name: str) -> DofControllerParams:
        """Gains of DOF ``name`` (``"tau"`` or ``"phi"``)."""
        if name not in DOFS:
            raise ConfigError(f"DOF must be 'tau' or 'phi'; found {name!r}")
        return getattr(self, name)

    def replace(self, **changes: Any) -> "ControllerConfig":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- JSON ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form with ``schema`` and ``schema_version``."""
        d = dataclasses.asdict(self)
        d["force_constant_n_per_a"] = list(self.force_constant_n_per_a)
        return {"schema": "esu.ControllerConfig", "schema_version": SCHEMA_VERSION, **d}

    def to_json(self, **kwargs: Any) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=kwargs.pop("indent", 2), **kwargs)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ControllerConfig":
        """Inverse of :meth:`to_dict`; checks the document against :data:`CONTROLLER_SCHEMA` first.

        Refuses another kind of file (its ``schema`` key), another schema major version, unknown
        keys, wrong types and values outside :mod:`esu.core.limits`, each with one message naming
        the field.
        """
        if isinstance(d, Mapping):
            kf = d.get("force_constant_n_per_a")
            if isinstance(kf, (int, float)) and not isinstance(kf, bool):
                d = {**d, "force_constant_n_per_a": [kf, kf]}
        check_document(d, CONTROLLER_SCHEMA, "controller config", ConfigError,
                       "Re-create it with this toolkit version (esu tune)")
        body = {k: v for k, v in d.items() if k not in ("schema", "schema_version")}
        for dof in DOFS:
            body[dof] = DofControllerParams.from_dict(body[dof])
        if isinstance(body.get("force_constant_n_per_a"), list):
            body["force_constant_n_per_a"] = tuple(body["force_constant_n_per_a"])
        return cls(**body)

    @classmethod
    def from_json(cls, text: str) -> "ControllerConfig":
        """Parse JSON text written by :meth:`to_json`."""
        return cls.from_dict(loads_object(text, "controller", ConfigError, "ControllerConfig.to_json"))
