"""Truth parameters of the simulated rig: nominal values, documented ranges, drawing per seed.

Every physical value that identification or replay is meant to find is drawn per dataset from a
range around its nominal value (a :class:`numpy.random.Generator` comes in), so no method can be
tuned to one number. The fixed rig configuration (sample rate, geometry, limits) is
:class:`RigConfig`; it goes into the log's ``esu.config`` metadata, the drawn values into
``esu.truth``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from datasets.errors import DatasetError
from esu.core.rigconfig import DEFAULT_ACTUATOR_ARM_M, DEFAULT_D_M, DEFAULT_FORCE_CONSTANT_N_PER_A, DEFAULT_FS_HZ
from esu.jsonio import check_major_version

__all__ = ["SCHEMA_VERSION", "TruthParams", "RigConfig", "PARAM_RANGES", "JOINT_STIFFNESS_NM_PER_RAD",
           "JOINT_DAMPING_S", "JOINT_DAMPING_ALPHA_PER_S"]

#: nominal joint (gear + lumped link/bearing) stiffnesses of shoulder, elbow, wrist-1 [N m/rad]. Shoulder and
#: elbow set the first mode: ~14 Hz at pose b and 8.7-21.6 Hz over :data:`datasets.kinematics.WORKSPACE`. The
#: elbow must be stiff enough that its own mode (forearm + wrist about the elbow: an inertia that hardly changes
#: with the pose) lies above ~22 Hz; with 3.4e4 it capped the first mode at 16-18 Hz at retracted poses. The
#: shoulder's value also lumps the bending of the 0.61 m upper-arm tube, hence not stiffer than the elbow.
JOINT_STIFFNESS_NM_PER_RAD: tuple[float, float, float] = (6.85e4, 7.0e4, 1.3e4)

#: Rayleigh damping of the joint flexibility, ``tau_d = (alpha M_rr(q) + diag(beta_j K_j)) (thetadot - qdot)``:
#: modal ``zeta_i ~ alpha / (2 omega_i) + beta omega_i / 2`` plus the motor loop's share (which grows with
#: frequency too: ~2.4 % of the ~90 Hz wrist mode), flat over 9-110 Hz. Fitted (minimax, LP on the linearized
#: modes) with the critically damped motor loop: modes 1-3 2.05-2.91 % on x = 0.5-1.0 m (unit blocked and
#: free), 2.04-2.97 % over the workspace with 0-5 kg payload. Per-joint betas alone cannot do it (modes 1 and 2
#: share shoulder and elbow at full reach, zeta_2 / zeta_1 ~ f_2 / f_1).
JOINT_DAMPING_ALPHA_PER_S: float = 3.12
#: stiffness-proportional part ``beta_j`` [s] per joint (``D_j = beta_j K_j``)
JOINT_DAMPING_S: tuple[float, float, float] = (3.8e-5, 1.9e-5, 2.1e-5)

# 1.2: joint_damping_alpha_per_s (absent in 1.0/1.1 files: read as 0, what they were simulated with)
# 1.1: joint_damping_s per joint (1.0 files hold one scalar; read as all three)
SCHEMA_VERSION = "1.2"

#: name -> (nominal, low, high, kind, note). ``kind`` is ``"abs"`` (drawn in ``[low, high]``),
#: ``"scale"`` (nominal times a factor drawn in ``[low, high]``; vectors draw each element) or
#: ``"common_scale"`` (a vector times ONE factor drawn in ``[low, high]``).
PARAM_RANGES: dict[str, tuple[Any, float, float, str, str]] = {
    "platform_mass_kg": (0.2, 0.196, 0.204, "abs", "paper: 0.2 kg stabilized mass (+-2 %)"),
    "platform_inertia_kg_m2": (2.0e-4, 1.9e-4, 2.1e-4, "abs", "chosen, as sysid.PlantModel.nominal() (+-5 %)"),
    "platform_f_hz_tau": (22.0, 21.0, 23.0, "abs", "paper: 22 Hz per DOF (uncoupled spring-mass)"),
    "platform_f_hz_phi": (22.0, 21.0, 23.0, "abs", "paper: 22 Hz per DOF (uncoupled spring-mass)"),
    "platform_zeta_tau": (0.005, 0.005, 0.02, "abs", "design assumption: very low, 0.005-0.02"),
    "platform_zeta_phi": (0.005, 0.005, 0.02, "abs", "design assumption: very low, 0.005-0.02"),
    "joint_stiffness_nm_per_rad": (JOINT_STIFFNESS_NM_PER_RAD, 0.85, 1.15, "scale",
                                   "scale per joint; first mode ~14 Hz at pose b, 8.7-21.6 Hz over the workspace"),
    "joint_damping_s": (JOINT_DAMPING_S, 0.8, 1.2, "common_scale",
                        "stiffness-proportional joint damping D_j = beta_j K_j (one scale for all joints)"),
    "joint_damping_alpha_per_s": (JOINT_DAMPING_ALPHA_PER_S, 0.8, 1.2, "scale",
                                  "mass-proportional joint damping alpha M_rr(q) on the deflection rates; with the "
                                  "betas: modes 1-3 zeta 2.05-2.91 % on x = 0.5-1.0 m, 2.04-2.97 % over the workspace"),
    "force_constant_n_per_a": ((10.0, 10.0), 9.5, 10.5, "abs", "chosen ~10 N/A per actuator"),
    "current_time_constant_s": (8.0e-5, 0.8, 1.2, "scale", "10 kHz PI drive ~ first-order lag, ~2 kHz bandwidth (scale)"),
    "sensor_white_noise_m": (2.0e-6, 0.8, 1.2, "scale", "white part, ~10 um peak total (scale)"),
    "sensor_coloured_noise_m": (1.5e-6, 0.8, 1.2, "scale", "first-order low-pass part (scale)"),
    "gear_noise_nm": (0.4, 0.7, 1.3, "scale", "rms broadband gear torque per joint (scale)"),
}


def _vec(x: Any, n: int, name: str) -> tuple[float, ...]:
    t = tuple(float(v) for v in np.atleast_1d(np.asarray(x, dtype=float)))
    if len(t) != n:
        raise DatasetError(f"{name} needs {n} values; found {len(t)}")
    return t


@dataclass(frozen=True)
class TruthParams:
    """The drawn physical truth of one simulated run (SI units; see :data:`PARAM_RANGES`).

    Parameters
    ----------
    platform_mass_kg : float
        Stabilized mass (platform + dummy tool) [kg].
    platform_inertia_kg_m2 : float
        Its inertia about the rotation axis ``z`` [kg m^2].
    platform_f_hz_tau, platform_f_hz_phi : float
        Uncoupled spring-mass eigenfrequencies of the unit on a rigid flange [Hz].
    platform_zeta_tau, platform_zeta_phi : float
        Their damping ratios [-].
    joint_stiffness_nm_per_rad : tuple of 3 float
        Gear stiffness of shoulder, elbow, wrist-1 [N m/rad].
    joint_damping_s : tuple of 3 float
        Stiffness-proportional joint damping ``beta_j`` of shoulder, elbow, wrist-1: ``D_j = beta_j K_j`` [s].
        A single number (schema 1.0 files) is accepted and used for all three joints.
    joint_damping_alpha_per_s : float
        Mass-proportional joint damping ``alpha`` [1/s]: the damper torque on the joint deflection rates
        is ``(alpha M_rr(q) + diag(D_j)) (thetadot - qdot)`` (classical Rayleigh damping of the joint
        flexibility; ``M_rr`` the robot's link-side mass matrix). Missing in schema 1.0/1.1 files: 0.
    force_constant_n_per_a : tuple of 2 float
        Actuator force constants left/right [N/A].
    current_time_constant_s : float
        First-order lag of the current drives [s] (equivalent of their 10 kHz PI loop).
    sensor_white_noise_m, sensor_coloured_noise_m : float
        Standard deviations of the white and the low-pass part of each sensor's noise [m].
    gear_noise_nm : float
        RMS of the broadband gear torque noise on each joint [N m].
    """

    platform_mass_kg: float = 0.2
    platform_inertia_kg_m2: float = 2.0e-4
    platform_f_hz_tau: float = 22.0
    platform_f_hz_phi: float = 22.0
    platform_zeta_tau: float = 0.005
    platform_zeta_phi: float = 0.005
    joint_stiffness_nm_per_rad: tuple[float, float, float] = JOINT_STIFFNESS_NM_PER_RAD
    joint_damping_s: tuple[float, float, float] = JOINT_DAMPING_S
    joint_damping_alpha_per_s: float = JOINT_DAMPING_ALPHA_PER_S
    force_constant_n_per_a: tuple[float, float] = (10.0, 10.0)
    current_time_constant_s: float = 8.0e-5
    sensor_white_noise_m: float = 2.0e-6
    sensor_coloured_noise_m: float = 1.5e-6
    gear_noise_nm: float = 0.4

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint_stiffness_nm_per_rad", _vec(self.joint_stiffness_nm_per_rad, 3, "joint_stiffness_nm_per_rad"))
        beta = self.joint_damping_s
        if isinstance(beta, (int, float)) and not isinstance(beta, bool):
            beta = (beta,) * 3  # schema 1.0: one coefficient for every joint
        object.__setattr__(self, "joint_damping_s", _vec(beta, 3, "joint_damping_s"))
        object.__setattr__(self, "force_constant_n_per_a", _vec(self.force_constant_n_per_a, 2, "force_constant_n_per_a"))
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            for x in vals:
                if not (isinstance(x, (int, float)) and math.isfinite(x) and x >= 0):
                    raise DatasetError(f"truth parameter {f.name} must be finite and >= 0; found {v!r}")
            positive = f.name not in ("sensor_white_noise_m", "sensor_coloured_noise_m", "gear_noise_nm", "joint_damping_s",
                                      "joint_damping_alpha_per_s",
                                      "platform_zeta_tau", "platform_zeta_phi")
            if positive and min(vals) <= 0:
                raise DatasetError(f"truth parameter {f.name} must be > 0; found {v!r}")

    # -- construction -----------------------------------------------------------------
    @classmethod
    def nominal(cls) -> "TruthParams":
        """The nominal values (consistent with :meth:`sysid.PlantModel.nominal`)."""
        return cls()

    @classmethod
    def draw(cls, rng: np.random.Generator) -> "TruthParams":
        """Draw every parameter uniformly from its range in :data:`PARAM_RANGES`.

        ``"abs"`` entries are drawn in ``[low, high]``; ``"scale"`` entries are the nominal value
        times a factor drawn in ``[low, high]`` (per element); ``"common_scale"`` vectors are the
        nominal times one factor. The order of draws is the order of the table, so
        a seed always gives the same parameters.
        """
        if not isinstance(rng, np.random.Generator):
            raise DatasetError(f"rng must be a numpy.random.Generator; found {type(rng).__name__}. "
                               "Use numpy.random.default_rng(seed).")
        values: dict[str, Any] = {}
        for name, (nom, lo, hi, kind, _note) in PARAM_RANGES.items():
            noms = nom if isinstance(nom, tuple) else (nom,)
            if kind == "common_scale":
                scale = float(rng.uniform(lo, hi))
                drawn = tuple(scale * n for n in noms)
            else:
                drawn = tuple(float(rng.uniform(lo, hi)) * (n if kind == "scale" else 1.0) for n in noms)
            values[name] = drawn if isinstance(nom, tuple) else drawn[0]
        return cls(**values)

    # -- derived ------------------------------------------------------------------------
    @property
    def k_tau_n_per_m(self) -> float:
        """Translational spring stiffness ``k = m (2 pi f)^2`` [N/m]."""
        return self.platform_mass_kg * (2 * math.pi * self.platform_f_hz_tau) ** 2

    @property
    def k_phi_nm_per_rad(self) -> float:
        """Rotational spring stiffness ``k = J (2 pi f)^2`` [N m/rad]."""
        return self.platform_inertia_kg_m2 * (2 * math.pi * self.platform_f_hz_phi) ** 2

    # -- JSON -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain dict with ``schema_version``; tuples become lists."""
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}
        return {"schema": "esu.datasets.TruthParams", "schema_version": SCHEMA_VERSION, **d}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "TruthParams":
        """Inverse of :meth:`to_dict` (refuses another schema major version)."""
        _check_version(d, "TruthParams")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names - {"schema", "schema_version"}
        if unknown:
            raise DatasetError(f"unknown truth parameter(s) {sorted(unknown)}; expected a subset of {sorted(names)}")
        values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names}
        # schema < 1.2 had no mass-proportional joint damper: those runs were simulated with alpha = 0
        values.setdefault("joint_damping_alpha_per_s", 0.0)
        return cls(**values)


def _check_version(d: Mapping[str, Any], what: str) -> None:
    check_major_version(d, SCHEMA_VERSION, what, DatasetError, "Regenerate the file with this toolkit version.")


@dataclass(frozen=True)
class RigConfig:
    """Fixed configuration of the simulated rig (known to the user; stored in ``esu.config``).

    Parameters
    ----------
    fs_hz : float
        Controller, drive-command and sensor sample rate [Hz].
    substeps : int
        Integrator steps per sample (the integrator runs at ``fs_hz * substeps``).
    d_m : float
        Sensor spacing [m].
    actuator_arm_m : float
        Actuators at ``+-actuator_arm_m`` from the platform centre [m].
    force_constant_n_per_a : float
        Nominal (datasheet) force constant used by the controller [N/A].
    f_peak_n : float
        Actuator peak force [N]; the drives limit the current to ``f_peak_n / force constant``.
    stroke_m : float
        Free stroke of each actuator point before the hard stop [m].
    stop_stiffness_n_per_m, stop_damping_n_s_per_m : float
        Hard-stop contact stiffness and damping [N/m, N s/m].
    sensor_lsb_m : float
        Sensor quantization step [m] (binary: 2^-23 m ~ 0.12 um, a 16-bit ADC over ~7.8 mm).
    current_lsb_a : float
        Quantization of the desired current (the analog command's DAC) and of the drives'
        measured current (their ADC) [A] (2^-13 A ~ 0.12 mA).
    sensor_coloured_corner_hz : float
        Corner frequency of the coloured sensor noise [Hz].
    platform_offset_m : float
        Flange -> platform centre along the tool axis [m].
    sensor_offset_m : float
        Platform centre -> sensor plane along the tool axis [m].
    robot_state_rate_hz : float
        Rate of the ``/robot/state`` channel [Hz] (e-Series RTDE: 500).
    motor_bandwidth_hz, motor_damping : float
        Motor-side PD position loop of each joint: ``Kp = B w^2``, ``Kd = 2 zeta B w``; critically
        damped (``zeta = 1``: no overshoot of the motor position, the usual servo tuning). Its damping
        reaches the link modes through the gear spring (~2.4 % of the ~90 Hz wrist mode), which the
        joint damping in :class:`TruthParams` is fitted around.
    payload_kg : float
        Extra payload rigidly on the wrist body besides the unit [kg] (>= 0; the robot's
        controller knows it). The first robot mode drops to 8.7 Hz at 1.05 m reach with 5 kg.
    """

    fs_hz: float = DEFAULT_FS_HZ
    substeps: int = 4
    d_m: float = DEFAULT_D_M
    actuator_arm_m: float = DEFAULT_ACTUATOR_ARM_M
    force_constant_n_per_a: float = DEFAULT_FORCE_CONSTANT_N_PER_A
    f_peak_n: float = 35.0
    stroke_m: float = 2.5e-3
    stop_stiffness_n_per_m: float = 2.0e6
    stop_damping_n_s_per_m: float = 200.0
    sensor_lsb_m: float = 2.0**-23
    current_lsb_a: float = 2.0**-13
    sensor_coloured_corner_hz: float = 5.0
    platform_offset_m: float = 0.06
    sensor_offset_m: float = 0.03
    robot_state_rate_hz: float = 500.0
    motor_bandwidth_hz: float = 150.0
    motor_damping: float = 1.0
    payload_kg: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "payload_kg" and isinstance(v, (int, float)) and math.isfinite(v) and v == 0:
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise DatasetError(f"rig setting {f.name} must be a finite positive number; found {v!r}")
        if int(self.substeps) != self.substeps:
            raise DatasetError(f"substeps must be a whole number; found {self.substeps!r}")
        ratio = self.fs_hz / self.robot_state_rate_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise DatasetError(f"robot_state_rate_hz must divide fs_hz; found {self.robot_state_rate_hz} and {self.fs_hz}")

    def to_dict(self) -> dict[str, Any]:
        return {"schema": "esu.datasets.RigConfig", "schema_version": SCHEMA_VERSION, **dataclasses.asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "RigConfig":
        _check_version(d, "RigConfig")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names - {"schema", "schema_version"}
        if unknown:
            raise DatasetError(f"unknown rig setting(s) {sorted(unknown)}; expected a subset of {sorted(names)}")
        return cls(**{k: v for k, v in d.items() if k in names})
