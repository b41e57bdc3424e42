"""What the toolkit accepts as physically and computationally sensible, in one place.

Every JSON file and run configuration is range-checked against these bounds *before* anything
is allocated from it (a delay of 10^9 samples or 200 robot pairs would otherwise ask for
gigabytes). The bounds are generous for an ESU on a robot; widen one here, with a reason, if a
real rig needs it.
"""

from __future__ import annotations

from esu.core.units import INT64_MAX

__all__ = [
    "FS_HZ_RANGE",
    "F_HZ_RANGE",
    "ZETA_RANGE",
    "GAIN_RANGE",
    "LENGTH_M_RANGE",
    "FORCE_CONSTANT_RANGE",
    "DELAY_S_RANGE",
    "MAX_DELAY_SAMPLES",
    "MAX_ROBOT_PAIRS",
    "START_TIME_NS_RANGE",
    "MAX_JSON_BYTES",
    "CONTROLLER_GAIN_MAX",
    "FORCE_N_RANGE",
    "DURATION_S_RANGE",
    "SENSOR_M_RANGE",
    "MAX_AR_ORDER",
]

#: sample rate [Hz]: from a slow importer's 1 Hz to 1 MHz
FS_HZ_RANGE = (1.0, 1.0e6)
#: a mode or filter frequency [Hz] (> 0)
F_HZ_RANGE = (0.0, 1.0e5)
#: a damping ratio [-]
ZETA_RANGE = (0.0, 10.0)
#: a static gain / compliance [m/N or rad/(N m)] (> 0)
GAIN_RANGE = (0.0, 1.0e6)
#: a length of the unit's geometry (sensor spacing, actuator arm) [m] (> 0)
LENGTH_M_RANGE = (0.0, 10.0)
#: an actuator force constant [N/A] (> 0)
FORCE_CONSTANT_RANGE = (0.0, 1.0e4)
#: an input-output delay [s]
DELAY_S_RANGE = (0.0, 0.1)
#: a delay in whole samples (shift-register states of a discrete model)
MAX_DELAY_SAMPLES = 1000
#: robot pole-zero pairs per DOF (two states each)
MAX_ROBOT_PAIRS = 16
#: a time stamp [ns since 1970] that fits MCAP's uint64 and numpy's int64
START_TIME_NS_RANGE = (0, INT64_MAX)
#: the largest JSON file the toolkit reads [bytes]
MAX_JSON_BYTES = 16 << 20
#: a controller gain (kp, ki, g; SI units of the DOF, >= 0); the rig's g is about 5e10 N/(m s^2)
CONTROLLER_GAIN_MAX = 1.0e15
#: an actuator force limit [N] (> 0)
FORCE_N_RANGE = (0.0, 1.0e4)
#: a time constant or duration in a settings file [s]
DURATION_S_RANGE = (0.0, 1.0e6)
#: a sensor noise level or quantization step [m] (>= 0)
SENSOR_M_RANGE = (0.0, 1.0)
#: order of an AR noise model
MAX_AR_ORDER = 32
