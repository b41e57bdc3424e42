"""Options of an import that the source file cannot tell: the unit's geometry, mode, start time."""

from __future__ import annotations

import math
from dataclasses import dataclass

from esu.core.limits import FS_HZ_RANGE, START_TIME_NS_RANGE
from esu.core.rigconfig import DEFAULT_ACTUATOR_ARM_M, DEFAULT_D_M, DEFAULT_FORCE_CONSTANT_N_PER_A
from logging_io.importers.errors import MappingError
from logging_io.modes import Mode

__all__ = ["MODE_NAMES", "ImportOptions"]

#: Unit mode names by value (docs/interfaces.md, ``logging_io.Mode``).
MODE_NAMES: tuple[str, ...] = Mode.names()


@dataclass(frozen=True)
class ImportOptions:
    """What the importer writes where the source is silent.

    Parameters
    ----------
    mode
        Unit mode name (see :data:`MODE_NAMES`) for a stabilizer channel whose source has no mode
        column; required in that case. Also the config's ``mode`` for a robot-only import
        (default ``"off"`` there).
    d_m
        Sensor spacing ``d`` [m].
    actuator_arm_m
        Actuator lever arm ``r_a`` [m].
    force_constant_n_per_a
        Force constants ``(k_l, k_r)`` [N/A].
    start_time_ns
        Absolute acquisition time [ns] of the first sample; ``None`` takes the file's start time
        if it states one, else 0.
    fs_hz
        Stabilizer sample rate [Hz] for the config; ``None`` takes the rate the file declares,
        else the median of the time column.
    fill_missing
        Fill absent optional stabilizer fields (counter from the sample index, setpoints and
        excitation 0, a missing current from its desired/measured twin or 0) and record it;
        ``False`` makes any absent field an error.
    """

    mode: str | None = None
    d_m: float = DEFAULT_D_M
    actuator_arm_m: float = DEFAULT_ACTUATOR_ARM_M
    force_constant_n_per_a: tuple[float, float] = (DEFAULT_FORCE_CONSTANT_N_PER_A, DEFAULT_FORCE_CONSTANT_N_PER_A)
    start_time_ns: int | None = None
    fs_hz: float | None = None
    fill_missing: bool = True

    def __post_init__(self) -> None:
        if self.mode is not None and self.mode not in MODE_NAMES:
            raise MappingError(f"mode must be one of {list(MODE_NAMES)}; found {self.mode!r}")
        for name in ("d_m", "actuator_arm_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise MappingError(f"{name} must be a finite positive length [m]; found {value!r}")
        kf = self.force_constant_n_per_a
        if len(kf) != 2 or not all(isinstance(k, (int, float)) and math.isfinite(k) and k > 0 for k in kf):
            raise MappingError(f"force_constant_n_per_a must be two finite positive values [N/A]; found {kf!r}")
        if self.start_time_ns is not None and (
            not isinstance(self.start_time_ns, int) or isinstance(self.start_time_ns, bool)
            or not START_TIME_NS_RANGE[0] <= self.start_time_ns <= START_TIME_NS_RANGE[1]
        ):
            raise MappingError(f"start_time_ns must be an integer >= 0 and <= {START_TIME_NS_RANGE[1]} "
                               f"[ns since 1970, UTC]; found {self.start_time_ns!r}")
        if self.fs_hz is not None and not (
            isinstance(self.fs_hz, (int, float)) and not isinstance(self.fs_hz, bool) and math.isfinite(self.fs_hz)
            and FS_HZ_RANGE[0] <= self.fs_hz <= FS_HZ_RANGE[1]
        ):
            raise MappingError(f"fs_hz must be a finite positive rate in [{FS_HZ_RANGE[0]:g}, {FS_HZ_RANGE[1]:g}] Hz; "
                               f"found {self.fs_hz!r}")
