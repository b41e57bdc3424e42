"""Run a scenario through the truth simulator and produce the log frames, config and truth.

One sample ``k`` (``fs_hz``, 5 kHz):

1. the sensors sample the state at ``t_k``: ``x = quantize(x_true + noise)``;
2. the stabilizer (``controller.Stabilizer``, its one-sample computation delay inside) turns them
   into ``i_des[k]``; the excitation current is added (identification modes);
3. the drives receive ``i_des[k]`` and hold it until ``t_{k+1}``; the plant is integrated over
   the sample (RK4, ``substeps`` steps).

The log's ``i_meas`` is the drive current at ``t_k``; ``/esu/truth`` holds the noise-free tool
error and the flange motion at ``t_k``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from datasets import _kernel as K
from datasets import physics as ph
from datasets.disturbances import gear_noise, push_force, sensor_noise
from datasets.errors import DatasetError, SimulationError
from datasets.kinematics import pose_q
from datasets.params import RigConfig, TruthParams
from datasets.plant import plant_fit_error, plant_model_from_linear
from datasets.scenarios import Scenario, get_scenario
from esu.core.dofs import DOFS

__all__ = ["SimResult", "simulate", "truth_plant", "nominal_controller", "SIMULATOR_VERSION"]

SIMULATOR_VERSION = "1.1"  # 1.1: Rayleigh joint damping (alpha M_rr + beta_j K_j) on the deflection rates
#: gear noise while a joint stands still, as a fraction of the moving level
GEAR_NOISE_STANDSTILL = 0.2
#: joint speed at which the gear noise reaches its full level [rad/s]
GEAR_NOISE_FULL_SPEED = 0.3
#: stroke fraction of the phi multisine in open-loop identification (tau: 0.25; see ``_excitation``)
PHI_STROKE_FRACTION = 0.1
#: resolution of the stored truth channel [m] and [rad]
TRUTH_RESOLUTION_M = 2.0**-32
TRUTH_RESOLUTION_RAD = 2.0**-28


@dataclass(frozen=True, eq=False)
class SimResult:
    """Result of :func:`simulate`: the three log channels as DataFrames, config and truth dicts.

    Attributes
    ----------
    stabilizer, robot, truth_samples : pandas.DataFrame
        Frames in the column layout of ``docs/interfaces.md`` (``log_time_ns`` first).
    config : dict
        The ``esu.config`` record.
    truth : dict
        The ``esu.truth`` record (``params``, ``plant``, ``plant_model`` and more).
    states : ndarray, shape (n, NX)
        Full simulator state at every logged sample (not written to the log).
    """

    stabilizer: pd.DataFrame
    robot: pd.DataFrame
    truth_samples: pd.DataFrame
    config: dict
    truth: dict
    states: np.ndarray = field(repr=False)

    def write(self, path: str | Path, *, zstd_level: int | None = None) -> Path:
        """Write the run as an ESU MCAP log through :class:`logging_io.LogWriter`.

        ``zstd_level`` sets the chunk compression (default: the writer's own default).
        """
        from logging_io import LogWriter

        path = Path(path)
        kwargs = {} if zstd_level is None else {"zstd_level": int(zstd_level)}
        with LogWriter(path, self.config, self.truth, **kwargs) as w:
            w.write_stabilizer(self.stabilizer)
            w.write_robot_state(self.robot)
            w.write_truth(self.truth_samples)
        return path


def _quantize(x: np.ndarray, lsb: float) -> np.ndarray:
    """Round to a multiple of ``lsb`` (``q = lsb round(x / lsb)``)."""
    return np.round(np.asarray(x) / lsb) * lsb


@functools.lru_cache(maxsize=4)
def nominal_controller(rig: RigConfig):
    """The stabilizer configuration ``controller.tune`` gives for the nominal plant on this rig (cached)."""
    from controller import ControllerConfig, DofControllerParams, tune
    from sysid import PlantModel

    placeholder = DofControllerParams(kp=0.0)
    base = ControllerConfig(tau=placeholder, phi=placeholder, fs_hz=rig.fs_hz, d_m=rig.d_m,
                            actuator_arm_m=rig.actuator_arm_m,
                            force_constant_n_per_a=(rig.force_constant_n_per_a, rig.force_constant_n_per_a),
                            f_peak_n=rig.f_peak_n, delay_samples=1)
    return tune(PlantModel.nominal(), base=base).config


def truth_plant(truth: TruthParams, rig: RigConfig, q_cmd: np.ndarray):
    """Exact linearized plant at the commanded joint angles: ``(PlantModel, LinearModel, fit error)``."""
    p = ph.pack_params(truth, rig, blocked=False)
    eq = ph.equilibrium(q_cmd, p)
    lin = ph.linearize(eq, p, rig.force_constant_n_per_a)
    model = plant_model_from_linear(lin, truth.current_time_constant_s)
    return model, lin, plant_fit_error(model, lin)


def _plant_summary(model) -> dict[str, Any]:
    """Per-DOF ``platform: {f_hz, zeta}``, ``robot_pairs: [...]`` (the keys of ``esu identify --json``)."""
    out = {}
    for dof in DOFS:
        m = model.dof(dof)
        out[dof] = {
            "platform": {"f_hz": m.platform.f_hz, "zeta": m.platform.zeta},
            "gain": m.platform.gain,
            "robot_pairs": [{"pole_f_hz": r.pole_f_hz, "pole_zeta": r.pole_zeta,
                             "zero_f_hz": r.zero_f_hz, "zero_zeta": r.zero_zeta} for r in m.robot_pairs],
            "delay_s": m.delay_s,
        }
    return out


def _excitation(sc: Scenario, rig: RigConfig, n_total: int) -> tuple[np.ndarray, dict | None]:
    """Excitation currents (n_total, 2) [A] and their description (per DOF, sysid format)."""
    if not sc.excited:
        return np.zeros((n_total, 2)), None
    from sysid import PlantModel, multisine, scale_to_limits

    fs = rig.fs_hz
    N = int(round(sc.excitation_period_s * fs))
    n_per = int(math.ceil(n_total / N))
    lo, hi = sc.excitation_band_hz
    df = fs / N
    nominal = PlantModel.nominal()
    ra = rig.actuator_arm_m
    forces = {}
    desc = {}
    for dof, offset in (("tau", 0.0), ("phi", df)):
        # tau on even lines, phi on the odd ones in between (both DOF excited at once, separable)
        exc = multisine(fs, sc.excitation_period_s, n_per, 2 * df * math.ceil(lo / (2 * df)) + offset, hi,
                        line_step=2, unit="N" if dof == "tau" else "N m")
        if sc.excitation_peak_n > 0:
            scale = sc.excitation_peak_n * (1.0 if dof == "tau" else ra) / np.max(np.abs(exc.signal))
            exc = type(exc)(exc.signal * scale, {**exc.description, "amplitude": float(np.max(np.abs(exc.signal * scale))),
                                                 "rms": float(np.sqrt(np.mean((exc.signal * scale) ** 2)))})
        else:
            stroke = rig.stroke_m if dof == "tau" else rig.stroke_m / ra
            limit = 8.0 if dof == "tau" else 8.0 * ra
            # phi at 10 % of the stroke, tau at 25 %: the sensor plane (hs below the platform centre) turns
            # with psi, so the tau output holds hs (1 - cos psi) ~ hs psi^2 / 2, a tone at twice the 22 Hz
            # rotation mode that psi x psi puts on the even (tau) lines; at 25 % it biased |P_tau| by ~4 %
            # at 44 Hz and sysid fitted an extra pair there. The phi platform mode needs far less (open loop)
            fraction = 0.25 if dof == "tau" else PHI_STROKE_FRACTION
            exc = scale_to_limits(exc, nominal.dof(dof), force_limit=limit, stroke_m=stroke, stroke_fraction=fraction)
        forces[dof] = exc.signal[:n_total]
        desc[dof] = exc.description
    kf = rig.force_constant_n_per_a
    # allocation (docs/interfaces.md): F_l = u_tau/2 + u_phi/(2 r_a), F_r = u_tau/2 - u_phi/(2 r_a); i = F / k_f
    i_l = (forces["tau"] / 2 + forces["phi"] / (2 * ra)) / kf
    i_r = (forces["tau"] / 2 - forces["phi"] / (2 * ra)) / kf
    # the excitation current passes the same DAC as the controller's command (still exactly periodic)
    lsb = rig.current_lsb_a
    return _quantize(np.column_stack([i_l, i_r]), lsb), desc


def _robot_frame(t: np.ndarray, X: np.ndarray, p: np.ndarray, every: int, t0_ns: int, fs: float) -> pd.DataFrame:
    """``/robot/state`` at ``fs / every``: the motor-side joint angles (what the robot's own control sees)
    in UR's order and sign (base, shoulder, elbow, wrist 1-3) and the TCP computed from them."""
    idx = np.arange(0, X.shape[0], every)
    th = X[idx, 5:8]
    n = idx.size
    q = np.zeros((n, 6))
    q[:, 1:4] = -th              # UR joints turn the other way round the horizontal axis
    q[:, 3] -= math.pi / 2       # UR wrist-1 zero: tool down at q1 + q2 + q3 = -pi/2 (planar) <-> -pi/2 offset
    q[:, 4] = -math.pi / 2
    a1 = th[:, 0]
    a2 = a1 + th[:, 1]
    a3 = a2 + th[:, 2]
    xf = p[K.P_.L1] * np.cos(a1) + p[K.P_.L2] * np.cos(a2) + p[K.P_.LW] * np.cos(a3)
    zf = p[K.P_.SY] + p[K.P_.L1] * np.sin(a1) + p[K.P_.L2] * np.sin(a2) + p[K.P_.LW] * np.sin(a3)
    tilt = a3 + math.pi / 2
    tcp = np.zeros((n, 6))
    tcp[:, 0], tcp[:, 2] = xf, zf
    # orientation as a rotation vector: tool down (rx = pi) tilted by `tilt` about the base y axis
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_euler("y", -tilt[:, None]) * Rotation.from_euler("x", math.pi)
    tcp[:, 3:6] = rot.as_rotvec()
    frame = {"log_time_ns": t0_ns + np.round(t[idx] * 1e9).astype(np.int64), "controller_time": t[idx]}
    for j in range(6):
        frame[f"q_{j}"] = q[:, j]
    for j in range(6):
        frame[f"tcp_pose_{j}"] = tcp[:, j]
    return pd.DataFrame(frame)


def simulate(
    scenario: str | Scenario,
    seed: int,
    *,
    truth: TruthParams | None = None,
    truth_seed: int | None = None,
    rig: RigConfig | None = None,
    controller_config: Any = None,
    duration_s: float | None = None,
    start_time_ns: int = 1_700_000_000_000_000_000,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Simulate ``scenario`` with truth parameters drawn from ``seed``.

    Parameters
    ----------
    scenario : str or Scenario
        A name from :data:`datasets.scenarios.SCENARIOS` or a :class:`Scenario`.
    seed : int
        Seed of every random draw (truth parameters, gear noise, sensor noise): same seed, same
        log, bit for bit.
    truth : TruthParams, optional
        Use these instead of drawing them (e.g. :meth:`TruthParams.nominal`).
    truth_seed : int, optional
        Draw the truth parameters from this seed instead of ``seed`` (one physical rig, several
        runs with their own noise: the shipped datasets share one ``truth_seed``).
    rig : RigConfig, optional
        Rig configuration (default :class:`RigConfig`).
    controller_config : controller.ControllerConfig, optional
        Stabilizer for the controlled modes; default: ``controller.tune`` on the nominal plant.
    duration_s : float, optional
        Override the scenario's logged duration [s] (shorter runs for tests).
    start_time_ns : int
        Acquisition time of the first logged sample [ns].
    progress : callable, optional
        Called with the fraction done (0..1) now and then.
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(sc, Scenario):
        raise DatasetError(f"scenario must be a name or a Scenario; found {type(sc).__name__}")
    for name, value in (("seed", seed), ("truth_seed", 0 if truth_seed is None else truth_seed)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
            raise DatasetError(f"{name} must be a non-negative integer; found {value!r}")
    rig = rig or RigConfig()
    seq = np.random.SeedSequence(int(seed))
    rng_params, rng_gear, rng_sensor = (np.random.default_rng(s) for s in seq.spawn(3))
    if truth_seed is not None:
        rng_params = np.random.default_rng(np.random.SeedSequence(int(truth_seed)).spawn(3)[0])
    truth = truth if truth is not None else TruthParams.draw(rng_params)
    fs = rig.fs_hz
    dt = 1.0 / fs
    duration = float(duration_s if duration_s is not None else sc.duration_s)
    n_pre = int(round(sc.preroll_s * fs))
    n_log = int(round(duration * fs))
    n = n_pre + n_log
    t_all = (np.arange(n) - n_pre) * dt  # logged time starts at 0 after the pre-roll
    blocked = sc.mode == "blocked"
    p = ph.pack_params(truth, rig, blocked=blocked)

    # robot reference: the trajectory (or standing at the pose) and the inverse-dynamics feedforward
    if sc.trajectory is not None:
        ref = sc.trajectory.joint_reference(np.clip(t_all, 0.0, None))
        q_ref, qd_ref, qdd_ref = ref.q, ref.qd, ref.qdd
    else:
        q_ref = np.tile(pose_q(sc.pose), (n, 1))
        qd_ref = np.zeros((n, 3))
        qdd_ref = np.zeros((n, 3))
    U = np.zeros((n, K.NU))
    U[:, 0:3], U[:, 3:6] = q_ref, qd_ref
    U[:, 6:9] = ph.rigid_feedforward(q_ref, qd_ref, qdd_ref, p)
    if sc.gear_noise:
        level = GEAR_NOISE_STANDSTILL + (1 - GEAR_NOISE_STANDSTILL) * np.clip(np.abs(qd_ref) / GEAR_NOISE_FULL_SPEED, 0, 1)
        U[:, 9:12] = gear_noise(rng_gear, n, fs, truth.gear_noise_nm) * level
    if sc.push_force_n > 0:
        U[:, 12] = push_force(t_all, sc.push_force_n)
    exc, exc_desc = _excitation(sc, rig, n)

    eq = ph.equilibrium(q_ref[0], p)
    x = eq.x.copy()
    yl0, yr0 = K.sensor_points(x[0:5], p, False)
    fl0, fr0 = K.sensor_points(x[0:5], p, True)
    gap = np.array([yl0, yr0, fl0, fr0])  # calibration: readings are 0 at the start pose
    noise = sensor_noise(rng_sensor, n, fs, truth.sensor_white_noise_m, truth.sensor_coloured_noise_m,
                         rig.sensor_coloured_corner_hz)
    lsb = rig.sensor_lsb_m
    ilsb = rig.current_lsb_a
    X = np.empty((n, K.NX))
    meas = np.empty((n, 2))
    ctrl_cfg = None
    if sc.controlled:
        from controller import Stabilizer

        ctrl_cfg = controller_config if controller_config is not None else nominal_controller(rig)
        stab = Stabilizer(ctrl_cfg)
        block = max(1, n // 50)
        for k in range(n):
            X[k] = x
            yl, yr = K.sensor_points(x[0:5], p, False)
            xl = round((yl - gap[0] + noise[k, 0]) / lsb) * lsb
            xr = round((yr - gap[1] + noise[k, 1]) / lsb) * lsb
            meas[k, 0], meas[k, 1] = xl, xr
            il, ir = stab.step(xl, xr)
            # the analog current command passes a DAC of resolution current_lsb_a
            U[k, 13] = round((il + exc[k, 0]) / ilsb) * ilsb
            U[k, 14] = round((ir + exc[k, 1]) / ilsb) * ilsb
            K.advance(x, U[k:k + 1], p, dt, rig.substeps)
            if progress is not None and k % block == 0:
                progress(k / n)
            if not np.isfinite(x[0]):
                raise SimulationError(f"simulation diverged at t = {t_all[k]:.4f} s in scenario {sc.name!r}")
    else:
        U[:, 13:15] = exc
        K.run(x, U, p, dt, rig.substeps, X)
    if not np.all(np.isfinite(X)):
        raise SimulationError(f"simulation diverged in scenario {sc.name!r} (non-finite state)")
    readings = np.empty((n, 4))
    K.tool_readings(X, p, gap, readings)
    if not sc.controlled:
        meas = _quantize(readings[:, 0:2] + noise, lsb)
    if progress is not None:
        progress(1.0)

    # keep the logged part
    s = slice(n_pre, n)
    t = t_all[s]
    Xl = X[s]
    rd = readings[s]
    d = rig.d_m
    log_ns = start_time_ns + np.round(t * 1e9).astype(np.int64)
    from logging_io import Mode

    stab_frame = pd.DataFrame({
        "log_time_ns": log_ns,
        "counter": np.arange(n_log, dtype=np.uint64),
        "x_l": meas[s, 0], "x_r": meas[s, 1],
        "i_des_l": U[s, 13], "i_des_r": U[s, 14],
        "i_meas_l": _quantize(Xl[:, 16], ilsb), "i_meas_r": _quantize(Xl[:, 17], ilsb),
        "tau_d": np.zeros(n_log), "phi_d": np.zeros(n_log),
        "exc_l": exc[s, 0], "exc_r": exc[s, 1],
        "mode": np.full(n_log, int(Mode[sc.mode]), dtype=np.uint8),
    })
    # e = setpoint - true DOF (setpoints 0); flange = readings of the rigidly attached tool
    # stored to TRUTH_RESOLUTION_M (2^-32 m ~ 0.23 nm) / TRUTH_RESOLUTION_RAD: binary rounding far below
    # any error of interest that lets the chunk compressor drop the meaningless mantissa bits
    truth_frame = pd.DataFrame({
        "log_time_ns": log_ns,
        "e_tau": _quantize(-(rd[:, 0] + rd[:, 1]) / 2, TRUTH_RESOLUTION_M),
        "e_phi": _quantize(-(rd[:, 0] - rd[:, 1]) / d, TRUTH_RESOLUTION_RAD),
        "flange_tau": _quantize((rd[:, 2] + rd[:, 3]) / 2, TRUTH_RESOLUTION_M),
        "flange_phi": _quantize((rd[:, 2] - rd[:, 3]) / d, TRUTH_RESOLUTION_RAD),
    })
    every = int(round(fs / rig.robot_state_rate_hz))
    robot_frame = _robot_frame(t, Xl, p, every, start_time_ns, fs)

    model, lin, fit_err = truth_plant(truth, rig, q_ref[n_pre])
    robot_modes = ph.modes(ph.linearize(ph.equilibrium(q_ref[n_pre], ph.pack_params(truth, rig, blocked=True)),
                                        ph.pack_params(truth, rig, blocked=True), rig.force_constant_n_per_a).A)
    e_tau, e_phi = truth_frame["e_tau"].to_numpy(), truth_frame["e_phi"].to_numpy()
    config = {
        "schema_version": "1.0",
        "fs_hz": fs,
        "d_m": rig.d_m,
        "actuator_arm_m": rig.actuator_arm_m,
        "force_constant_n_per_a": [rig.force_constant_n_per_a, rig.force_constant_n_per_a],
        "f_peak_n": rig.f_peak_n,
        "stroke_m": rig.stroke_m,
        "mode": sc.mode,
        "source": "simulator",
        "start_time_ns": int(start_time_ns),
        "scenario": sc.name,
        "seed": int(seed),
        "truth_seed": None if truth_seed is None else int(truth_seed),
        "simulator_version": SIMULATOR_VERSION,
        "sensor_calibration": {"lsb_m": lsb, "zero": "readings are 0 at the start pose (static equilibrium)"},
        "clocks": {"stabilizer": {"offset_ns": 0}, "robot": {"offset_ns": 0}},
        "rig": rig.to_dict(),
        "scenario_settings": {**sc.to_dict(), "duration_s": duration},
    }
    if ctrl_cfg is not None:
        config["controller"] = ctrl_cfg.to_dict()
    if exc_desc is not None:
        config["excitation"] = exc_desc
    truth_rec = {
        "schema_version": "1.0",
        "params": truth.to_dict(),
        "plant": _plant_summary(model),
        "plant_model": model.to_dict(),
        "plant_fit": fit_err.to_dict(),
        "pose": {"wrist_x_m": float(ref.x_wrist_m[n_pre]) if sc.trajectory is not None else None,
                 "name": None if sc.trajectory is not None else sc.pose,
                 "q_rad": [float(v) for v in q_ref[n_pre]],
                 "note": "the plant is linearized at the run's first logged pose (static equilibrium)"},
        "robot_modes": {"f_hz": robot_modes.f_hz[:3].tolist(), "zeta": robot_modes.zeta[:3].tolist(),
                        "note": "first three modes of the robot with the unit blocked, at the plant's pose"},
        "summary": {
            "e_tau_max_abs_m": float(np.max(np.abs(e_tau))),
            "e_phi_max_abs_rad": float(np.max(np.abs(e_phi))),
            "e_tau_rms_m": float(np.sqrt(np.mean(e_tau**2))),
            "e_phi_rms_rad": float(np.sqrt(np.mean(e_phi**2))),
            "flange_tau_min_m": float(truth_frame["flange_tau"].min()),
            "stroke_max_m": float(np.max(np.abs(Xl[:, 3]) + rig.actuator_arm_m * np.abs(Xl[:, 4]))),
        },
    }
    return SimResult(stab_frame, robot_frame, truth_frame, config, truth_rec, Xl)
