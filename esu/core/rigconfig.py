"""The run configuration of a log (``esu.config``), typed, validated once, with its defaults defined once.

A log's ``esu.config`` metadata record is a JSON object. :meth:`RigConfig.from_config` checks it
field by field (types, finite values, ranges) and returns a frozen :class:`RigConfig`; the keys it
does not model (``excitation``, ``controller``, ``scenario``, ``clocks``, ...) are kept unchanged in
:attr:`RigConfig.extra`. Every package reads the geometry and the sample rate from here instead of
re-parsing the dict with its own defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from esu.core.errors import ModeError, RigConfigError
from esu.core.jsonio import Field, Schema, check_document
from esu.core.limits import FORCE_CONSTANT_RANGE, FS_HZ_RANGE, LENGTH_M_RANGE, START_TIME_NS_RANGE
from esu.core.modes import Mode

__all__ = [
    "SOURCES",
    "DEFAULT_FS_HZ",
    "DEFAULT_D_M",
    "DEFAULT_ACTUATOR_ARM_M",
    "DEFAULT_FORCE_CONSTANT_N_PER_A",
    "RIG_CONFIG_SCHEMA",
    "RigConfig",
    "rig_config",
]

#: Where a log comes from.
SOURCES = ("simulator", "rig", "import")
#: The controller's sample rate on the real-time target [Hz].
DEFAULT_FS_HZ = 5000.0
#: Sensor spacing ``d`` of eq. 2 [m] (``phi = (x_l - x_r) / d``).
DEFAULT_D_M = 0.06
#: Lever arm of the actuators about the rotation axis [m] (``u_phi = r_a (F_l - F_r)``).
DEFAULT_ACTUATOR_ARM_M = 0.03
#: Force constant of each Lorentz actuator [N/A].
DEFAULT_FORCE_CONSTANT_N_PER_A = 10.0

_HINT = "Fix the log's esu.config record (or re-convert the log with `esu convert`)"

#: The modelled keys of ``esu.config`` (others are kept in :attr:`RigConfig.extra`).
RIG_CONFIG_SCHEMA = Schema(
    fields={
        "schema_version": Field("string", required=False),
        "fs_hz": Field("number", unit="Hz", lo=FS_HZ_RANGE[0], hi=FS_HZ_RANGE[1]),
        "source": Field("string", choices=SOURCES),
        "d_m": Field("number", required=False, unit="m", lo=LENGTH_M_RANGE[0], hi=LENGTH_M_RANGE[1], lo_open=True),
        "actuator_arm_m": Field("number", required=False, unit="m", lo=LENGTH_M_RANGE[0], hi=LENGTH_M_RANGE[1],
                                lo_open=True),
        "force_constant_n_per_a": Field(
            "array", required=False, min_items=2, max_items=2,
            items=Field("number", unit="N/A", lo=FORCE_CONSTANT_RANGE[0], hi=FORCE_CONSTANT_RANGE[1], lo_open=True)),
        "mode": Field("string", required=False, choices=Mode.names()),
        "start_time_ns": Field("integer", required=False, unit="ns since 1970, UTC",
                               lo=START_TIME_NS_RANGE[0], hi=START_TIME_NS_RANGE[1]),
    },
    open=True,
)

_MODELLED = tuple(RIG_CONFIG_SCHEMA.fields)


@dataclass(frozen=True)
class RigConfig:
    """The typed run configuration of one log.

    Parameters
    ----------
    fs_hz : float
        Sample rate of the stabilizer channel [Hz].
    source : {"simulator", "rig", "import"}
        Where the log comes from.
    d_m : float
        Sensor spacing [m] (eq. 2).
    actuator_arm_m : float
        Actuator lever arm about the rotation axis [m].
    force_constant_n_per_a : (float, float)
        Force constants of the left and right actuator [N/A].
    mode : Mode or None
        The unit's mode for the whole run, when the config states one.
    start_time_ns : int or None
        Time origin of the run [ns since 1970, UTC], when stated.
    schema_version : str or None
        The log schema version the config was written with (checked by :mod:`logging_io`).
    extra : mapping
        Every other key of the config, unchanged (``excitation``, ``controller``, ``scenario``, ...);
        its values are the parsed JSON values (shared, not copied: treat them as read-only).
    """

    fs_hz: float
    source: str
    d_m: float = DEFAULT_D_M
    actuator_arm_m: float = DEFAULT_ACTUATOR_ARM_M
    force_constant_n_per_a: tuple[float, float] = (DEFAULT_FORCE_CONSTANT_N_PER_A, DEFAULT_FORCE_CONSTANT_N_PER_A)
    mode: Mode | None = None
    start_time_ns: int | None = None
    schema_version: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        kf = self.force_constant_n_per_a
        if isinstance(kf, (int, float)) and not isinstance(kf, bool):
            object.__setattr__(self, "force_constant_n_per_a", (float(kf), float(kf)))
        check_document(self._modelled(), RIG_CONFIG_SCHEMA, "run config", RigConfigError, _HINT)
        clash = sorted(set(self.extra) & set(_MODELLED))
        if clash:
            raise RigConfigError(f"run config: extra keys {clash} are modelled fields; pass them as arguments")
        object.__setattr__(self, "fs_hz", float(self.fs_hz))
        object.__setattr__(self, "d_m", float(self.d_m))
        object.__setattr__(self, "actuator_arm_m", float(self.actuator_arm_m))
        object.__setattr__(self, "force_constant_n_per_a", tuple(float(k) for k in self.force_constant_n_per_a))
        if self.mode is not None:
            object.__setattr__(self, "mode", Mode.parse(self.mode, RigConfigError))
        if self.start_time_ns is not None:
            object.__setattr__(self, "start_time_ns", int(self.start_time_ns))

    def _modelled(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "fs_hz": self.fs_hz, "source": self.source, "d_m": self.d_m, "actuator_arm_m": self.actuator_arm_m,
            "force_constant_n_per_a": (list(self.force_constant_n_per_a)
                                       if isinstance(self.force_constant_n_per_a, (tuple, list))
                                       else self.force_constant_n_per_a),
        }
        if self.mode is not None:
            d["mode"] = self.mode.name if isinstance(self.mode, Mode) else self.mode
        if self.start_time_ns is not None:
            d["start_time_ns"] = self.start_time_ns
        if self.schema_version is not None:
            d["schema_version"] = self.schema_version
        return d

    @classmethod
    def from_config(cls, config: Any, *, what: str = "run config",
                    error: type[Exception] = RigConfigError) -> "RigConfig":
        """Validate a log's ``esu.config`` dict and return its typed form.

        Parameters
        ----------
        config : mapping
            The parsed record. ``fs_hz`` and ``source`` are required; ``force_constant_n_per_a``
            may be one number (both actuators) or two; ``mode`` a name or number.
        what : str
            Names the config in messages (e.g. ``"run.mcap: run config"``).
        error : type of Exception
            Raised, once, for the first invalid field (default :class:`RigConfigError`).
        """
        if not isinstance(config, Mapping):
            raise error(f"{what}: expected a JSON object (key -> value); found {type(config).__name__}. {_HINT}")
        d = dict(config)
        kf = d.get("force_constant_n_per_a")
        if isinstance(kf, (int, float)) and not isinstance(kf, bool):
            d["force_constant_n_per_a"] = [kf, kf]
        if "mode" in d and isinstance(d["mode"], int) and not isinstance(d["mode"], bool):
            try:
                d["mode"] = Mode.parse(d["mode"]).name
            except ModeError as exc:
                raise error(f"{what}: mode: {exc} {_HINT}") from None
        check_document(d, RIG_CONFIG_SCHEMA, what, error, _HINT)
        extra = {k: v for k, v in d.items() if k not in _MODELLED}
        try:
            return cls(fs_hz=d["fs_hz"], source=d["source"],
                       d_m=d.get("d_m", DEFAULT_D_M), actuator_arm_m=d.get("actuator_arm_m", DEFAULT_ACTUATOR_ARM_M),
                       force_constant_n_per_a=tuple(d.get("force_constant_n_per_a",
                                                          (DEFAULT_FORCE_CONSTANT_N_PER_A,) * 2)),
                       mode=d.get("mode"), start_time_ns=d.get("start_time_ns"),
                       schema_version=d.get("schema_version"), extra=extra)
        except RigConfigError as exc:  # pragma: no cover - the document check above covers the same fields
            raise error(str(exc)) from None

    def to_config(self) -> dict[str, Any]:
        """The plain ``esu.config`` dict (defaults filled, ``mode`` as its name, extra keys unchanged)."""
        d = self._modelled()
        d["force_constant_n_per_a"] = list(self.force_constant_n_per_a)
        return {**d, **self.extra}

    @property
    def dt_s(self) -> float:
        """Sample time ``1 / fs_hz`` [s]."""
        return 1.0 / self.fs_hz

    @property
    def geometry(self) -> dict[str, Any]:
        """``fs_hz``, ``d_m``, ``actuator_arm_m`` and ``force_constant_n_per_a`` as keyword arguments."""
        return {"fs_hz": self.fs_hz, "d_m": self.d_m, "actuator_arm_m": self.actuator_arm_m,
                "force_constant_n_per_a": self.force_constant_n_per_a}

    def get(self, key: str, default: Any = None) -> Any:
        """A key of the config as the dict had it (modelled fields or :attr:`extra`)."""
        if key in _MODELLED:
            return self._modelled().get(key, default)
        return self.extra.get(key, default)


def rig_config(log_or_config: Any, *, error: type[Exception] = RigConfigError) -> RigConfig:
    """The :class:`RigConfig` of a read log (its ``rig``, else its ``config``), of a config dict, or itself.

    Parameters
    ----------
    log_or_config : logging_io.Log, mapping or RigConfig
    error : type of Exception
        Raised when the configuration is missing or invalid.
    """
    if isinstance(log_or_config, RigConfig):
        return log_or_config
    rig = getattr(log_or_config, "rig", None)
    if isinstance(rig, RigConfig):
        return rig
    config = getattr(log_or_config, "config", log_or_config)
    if not config:
        raise error("the log has no run configuration (esu.config); expected at least fs_hz [Hz] and source. "
                    "Convert the log with `esu convert`, which writes one")
    return RigConfig.from_config(config, error=error)
