"""Join two imports into one run: the stabilizer record of one file and the robot record of another.

Typical case: the unit's signals come from a dSPACE MAT or MDF4 export, the robot's from an
RTDE CSV recorded on another computer with its own clock. The two clocks are related by one
offset: the robot record's first sample lies ``robot_offset_ns`` after the stabilizer record's
first sample,

    log_time_robot = first_stab + (log_time_robot_src - first_robot_src) + robot_offset_ns

With ``robot_offset_ns=None`` both records must carry absolute start times (a file-stated start
or ``start_time_ns`` given for both), and the offset follows from them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from logging_io.importers.errors import MappingError
from logging_io.importers.record import ImportedLog

__all__ = ["combine"]


def _retime(frame: pd.DataFrame, log_ns: np.ndarray, start_ns: int) -> pd.DataFrame:
    out = frame.copy()
    out["log_time_ns"] = log_ns
    out["t"] = (log_ns - start_ns) / 1e9
    return out


def combine(stabilizer: ImportedLog, robot: ImportedLog, robot_offset_ns: int | None = None) -> ImportedLog:
    """One run from a stabilizer-only import and a robot-only import.

    Parameters
    ----------
    stabilizer
        An import with a stabilizer channel and no robot channel.
    robot
        An import with a robot channel and no stabilizer channel.
    robot_offset_ns
        Time of the robot record's first sample after the stabilizer record's first sample [ns]
        (negative: before). ``None`` takes it from the two records' absolute start times.

    Returns
    -------
    ImportedLog
        Both channels on the stabilizer's clock; ``start_time_ns`` is the earlier first sample.
        The config keeps the stabilizer's import record under ``"import"``, the robot's under
        ``"import_robot"``, and the alignment under ``"clocks"``.

    Raises
    ------
    MappingError
        If a record has the other's channel too, or the offset is needed and not known.
    """
    if stabilizer.stabilizer is None or stabilizer.robot is not None:
        raise MappingError(
            f"the stabilizer import ({stabilizer.record.source_file!r}) must hold only a stabilizer channel; "
            f"found {sorted(stabilizer.channels)}. Map only the unit's signals from that file"
        )
    if robot.robot is None or robot.stabilizer is not None:
        raise MappingError(
            f"the robot import ({robot.record.source_file!r}) must hold only a robot channel; found "
            f"{sorted(robot.channels)}. Map only the robot's signals from that file"
        )
    stab_ns = stabilizer.stabilizer["log_time_ns"].to_numpy()
    robot_ns = robot.robot["log_time_ns"].to_numpy()
    if robot_offset_ns is None:
        clocks = {stabilizer.record.start_time_from, robot.record.start_time_from}
        if "default" in clocks:
            raise MappingError(
                f"cannot align {robot.record.source_file!r} with {stabilizer.record.source_file!r}: expected "
                f"absolute start times in both, found start times from {stabilizer.record.start_time_from!r} "
                f"and {robot.record.start_time_from!r}. Give the clock offset (--robot-offset-s)"
            )
        robot_offset_ns = int(robot_ns[0] - stab_ns[0])
        how = "from the records' absolute start times"
    else:
        how = "given"
    # log_time_robot = first_stab + (log_time_robot_src - first_robot_src) + offset
    new_robot_ns = stab_ns[0] + (robot_ns - robot_ns[0]) + np.int64(robot_offset_ns)
    start_ns = int(min(stab_ns[0], new_robot_ns[0]))
    if start_ns < 0 and stabilizer.record.start_time_from == "default":
        # the stabilizer's clock is arbitrary (0 = its first sample): move both so the earlier starts at 0
        stab_ns, new_robot_ns, start_ns = stab_ns - start_ns, new_robot_ns - start_ns, 0
    if start_ns < 0:
        raise MappingError(
            f"the robot record would start {-start_ns} ns before the clock's zero; expected a start >= 0. "
            f"Give a start time (--start-time-ns) or a smaller negative offset"
        )
    config: dict[str, Any] = {
        **stabilizer.config,
        "start_time_ns": start_ns,
        "import_robot": robot.record.to_dict(),
        "clocks": {
            "robot_offset_ns": int(robot_offset_ns),
            "how": how,
            "stabilizer_source": stabilizer.record.source_file,
            "robot_source": robot.record.source_file,
        },
    }
    if "robot_rate_hz" in robot.config:
        config["robot_rate_hz"] = robot.config["robot_rate_hz"]
    return ImportedLog(
        stabilizer=_retime(stabilizer.stabilizer, stab_ns, start_ns),
        robot=_retime(robot.robot, new_robot_ns, start_ns),
        config=config,
        record=stabilizer.record,
    )
