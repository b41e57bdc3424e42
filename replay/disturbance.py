"""The disturbance a replay needs: the open-loop tool motion ``w = T d`` per DOF (see
:mod:`replay.plant`), taken from a logged run.

* Reference run (springs blocked, mode ``blocked``): the sensors read the robot motion ``d`` at the
  tool plus noise; a fixed-gain Kalman smoother (:mod:`replay.kalman`) removes the noise and
  runs ``d`` through ``T``.
* Stabilized run (or any run with free springs): the sensors read ``y = P u + w + n`` with ``u``
  from the measured currents; ``P u`` is removed and the smoother estimates ``w`` (and ``d``) with
  the robot motion as an unknown white-jerk input. Any operating log can then be replayed under
  another controller.

The sensor noise is estimated on the way: the white level from the PSD floor (what the sensor
model keeps), the smoother's noise level from its residuals (the innovations), and the process
noise ``q`` of the robot-motion model by maximum likelihood of the innovations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np

from esu.core.geometry import currents_to_dof_forces
from esu.core.modes import Mode
from esu.core.plant import PlantModel
from esu.core.rigconfig import rig_config
from replay.errors import ReplayDataError
from replay.kalman import SCALE, fit_process_noise, fixed_gain_smoother, kalman_model, steady_state, tool_motion
from replay.loop import simulate_linear
from replay.plant import discrete_plant
from replay.seeding import content_hash
from replay.noise_model import fit_noise, noise_records, quiet_intervals
from replay.sensor import SensorModel, ar_fit, estimate_quantization, noise_floor_std

__all__ = ["Disturbance", "extract_disturbance", "disturbance_from_log", "run_geometry", "quiet_segment"]

@dataclass(frozen=True, eq=False)
class Disturbance:
    """Open-loop tool motion of a logged run, ready to replay.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time since the run's start [s].
    w : ndarray, shape (N, 2)
        Open-loop tool motion ``[tau, phi]`` [m, rad].
    d : ndarray, shape (N, 2)
        Estimated robot motion at the tool ``[tau, phi]`` [m, rad].
    fs_hz : float
    blocked : bool
        Taken from a reference run (springs blocked).
    sensor : SensorModel
        The sensor model estimated from this run.
    q : tuple of float
        Fitted white-jerk intensities per DOF [µm^2, µrad^2 per sample].
    source : str
        Name of the run it came from (for reports).
    tool : ndarray, shape (N, 2), optional
        The smoother's estimate of the tool's true ``[tau, phi]`` during the logged run
        (``P u + w`` with free springs, ``d`` with blocked springs) [m, rad].
    identity : str
        SHA-256 of the run's content (sensor readings, actuator input, springs blocked or not, rate;
        :func:`replay.seeding.content_hash`): the run's random streams are derived from it.
    u : ndarray, shape (N, 2), optional
        Generalized actuator forces ``[u_tau, u_phi]`` of a free-spring run [N, N m] (``None`` for a
        reference run); plant draws of the Monte Carlo remove ``(P_draw - P) u`` from ``w``.
    """

    t: np.ndarray
    w: np.ndarray
    d: np.ndarray
    fs_hz: float
    blocked: bool
    sensor: SensorModel
    q: tuple[float, float]
    source: str = ""
    tool: np.ndarray | None = None
    identity: str = ""
    u: np.ndarray | None = None

    @property
    def run_identity(self) -> str:
        """:attr:`identity`, or for a disturbance built by hand the hash of ``w`` and the rate."""
        return self.identity or content_hash(self.w, tag=f"w;fs={self.fs_hz!r}")


def _dof_noise_var(sigma: float, d_m: float) -> tuple[float, float]:
    # independent sensors: var(tau) = sigma^2 / 2, var(phi) = 2 sigma^2 / d^2
    return sigma**2 / 2.0, 2.0 * sigma**2 / d_m**2


def extract_disturbance(
    x: np.ndarray,
    fs_hz: float,
    model: PlantModel,
    *,
    d_m: float,
    blocked: bool,
    u: np.ndarray | None = None,
    sensor: SensorModel | None = None,
    fit_seconds: float = 5.0,
    source: str = "",
) -> Disturbance:
    """Open-loop tool motion from sensor readings.

    Parameters
    ----------
    x : ndarray, shape (N, 2)
        Sensor readings ``[x_l, x_r]`` [m].
    fs_hz : float
        Sample rate [Hz].
    model : PlantModel
        Identified plant (its platform modes give ``T``, its ``P`` removes the actuator response).
    d_m : float
        Sensor spacing [m].
    blocked : bool
        Reference run with blocked springs.
    u : ndarray, shape (N, 2), optional
        Generalized actuator forces ``[u_tau, u_phi]`` [N, N m] (free springs only; zero if absent).
    sensor : SensorModel, optional
        Known sensor model; else estimated from the run.
    fit_seconds : float
        Total length of the five segments, spread over the run, on which the process noise is
        fitted [s] (the whole run is smoothed).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 2 or x.shape[0] < 512:
        raise ReplayDataError(f"sensor readings of shape (N, 2) with N >= 512 expected; found {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ReplayDataError("sensor readings hold NaN or inf; cut or fill the gaps (esu info shows them)")
    n = x.shape[0]
    y = np.c_[0.5 * (x[:, 0] + x[:, 1]), (x[:, 0] - x[:, 1]) / d_m]  # eq. (2)
    y_u = np.zeros((n, 2))  # actuator response P u
    if not blocked:
        if u is None:
            u = np.zeros((n, 2))
        u = np.asarray(u, dtype=float)
        if u.shape != (n, 2) or not np.all(np.isfinite(u)):
            raise ReplayDataError(f"actuator forces of shape ({n}, 2), finite, expected; found {u.shape}")
        for j, dof in enumerate((model.tau, model.phi)):
            P = discrete_plant(dof, fs_hz)
            y_u[:, j] = simulate_linear(P.A, P.B, P.C, P.D, u[:, j : j + 1])[:, 0]
        y = y - y_u
    if sensor is None:
        sigma0 = float(np.mean([noise_floor_std(x[:, i], fs_hz) for i in range(2)]))
        sensor = SensorModel(noise_std_m=sigma0, quantization_m=estimate_quantization(x), source="PSD floor")
        passes = 2
    else:
        passes = 1
    n_seg = max(256, int(fit_seconds * fs_hz / 5))
    starts = np.linspace(0, max(n - n_seg, 0), 5).astype(int) if n > 5 * n_seg else np.array([0])
    seg_len = n_seg if starts.size > 1 else n
    w = np.empty((n, 2))
    dd = np.empty((n, 2))
    q = [0.0, 0.0]
    sigma_fit = 0.0
    for p in range(passes):
        r = _dof_noise_var(max(sensor.noise_std_m, 1e-9), d_m)
        refit = abs(sensor.noise_std_m / sigma_fit - 1.0) > 0.05 if sigma_fit > 0 else True
        sigma_fit = sensor.noise_std_m if refit else sigma_fit
        resid = np.empty((n, 2))
        for j, dof in enumerate((model.tau, model.phi)):
            ys = y[:, j] * SCALE
            r_s = r[j] * SCALE**2
            if refit:
                segs = [ys[s0 : s0 + seg_len] for s0 in starts]
                q[j] = fit_process_noise(dof, fs_hz, segs, r_s, blocked=blocked)
            km = kalman_model(dof, fs_hz, q[j], r_s, blocked=blocked)
            z = fixed_gain_smoother(km, steady_state(km), ys)
            w[:, j] = tool_motion(km, z) / SCALE
            dd[:, j] = z @ km.d_row[0] / SCALE
            resid[:, j] = y[:, j] - z @ km.H[0] / SCALE
        if p == passes - 1 and passes == 1:
            break
        # residuals per sensor: n_l = n_tau + n_phi d/2, n_r = n_tau - n_phi d/2
        nl = resid[:, 0] + resid[:, 1] * d_m / 2
        nr = resid[:, 0] - resid[:, 1] * d_m / 2
        ar_l, s_l = ar_fit(nl, 2)
        ar_r, s_r = ar_fit(nr, 2)
        sensor = replace(
            sensor,
            noise_std_m=float(math.sqrt(0.5 * (s_l**2 + s_r**2))),
            noise_ar=tuple(0.5 * (a + b) for a, b in zip(ar_l, ar_r)),
            source="innovations (smoother residuals)",
        )
    if passes == 2:
        # the sensor model keeps the white level of the PSD floor (1.5-2.4 kHz at 5 kHz, where the tool's
        # motion has rolled off): the smoother's residuals also hold what the white-jerk robot model
        # misses (an AR fit to them put the predicted sensed RMS 16 % high on the 0.03 m/s run)
        sensor = replace(sensor, noise_std_m=sigma0, noise_ar=(),
                         source="white level from the PSD floor (smoother noise level from its residuals)")
    t = np.arange(n) / fs_hz
    tool = dd.copy() if blocked else y_u + w
    identity = content_hash(x, u, tag=f"blocked={bool(blocked)};fs={float(fs_hz)!r}")
    return Disturbance(t, w, dd, float(fs_hz), bool(blocked), sensor, (float(q[0]), float(q[1])), source, tool,
                       identity, None if blocked else np.ascontiguousarray(u))


def run_geometry(log_or_config: Any) -> dict[str, Any]:
    """Sample rate, sensor spacing, actuator arm and force constants of a run (a read log or its config).

    Read from the log's :class:`esu.core.RigConfig` (validated once, defaults defined there).
    """
    rig = rig_config(log_or_config, error=ReplayDataError)
    return {**rig.geometry, "force_constant_n_per_a": list(rig.force_constant_n_per_a)}


def quiet_segment(robot: Any, *, max_speed_m_s: float = 1e-3, min_s: float = 0.2, margin_s: float = 0.05,
                  ring_s: float = 1.0) -> tuple[float, float] | None:
    """A still interval ``(t0, t1)`` [s] of the robot's TCP (speed below ``max_speed_m_s``).

    The interval at the start of the run (before any motion) is preferred; otherwise the longest
    one (:func:`replay.noise_model.quiet_intervals`). ``None`` when no interval of at least ``min_s`` remains.
    """
    iv = quiet_intervals(robot, max_speed_m_s=max_speed_m_s, min_s=min_s, margin_s=margin_s, ring_s=ring_s)
    if not iv:
        return None
    t_start = float(np.asarray(robot["t"], dtype=float)[0])
    if abs(iv[0][0] - (t_start + margin_s)) < 1e-9:
        return iv[0]
    return max(iv, key=lambda ab: ab[1] - ab[0])


def sensor_from_noise_logs(base: SensorModel, logs: Sequence[tuple[str, Any]], model: PlantModel,
                          fs_hz: float) -> SensorModel:
    """``base`` (white level, quantization) with white and slow part fitted jointly to every noise record
    of ``logs`` (``(name, log)`` pairs; :mod:`replay.noise_model`), each with its standard deviation.
    ``base`` unchanged (and said so in its source) when the logs hold no record."""
    recs = [r for name, lg in logs for r in noise_records(lg, model, source=name)]
    if not recs:
        return replace(base, source=f"{base.source}; no quiet stretch: no slow part")
    fit = fit_noise(recs, fs_hz, white_guess_m=base.noise_std_m)
    return replace(base, noise_std_m=fit.white_std_m, noise_ar=(), coloured_std_m=fit.coloured_std_m,
                   coloured_corner_hz=fit.corner_hz, noise_std_m_std=fit.white_std_m_std,
                   coloured_std_m_std=fit.coloured_std_m_std, coloured_corner_hz_std=fit.corner_hz_std,
                   source=f"Whittle fit of white + slow part to {len(recs)} quiet record(s), {fit.seconds:.1f} s: "
                          + "; ".join(fit.sources))


def disturbance_from_log(
    log: Any,
    model: PlantModel,
    *,
    sensor: SensorModel | None = None,
    source: str = "",
    progress: Callable[[str], None] | None = None,
    noise_logs: Sequence[tuple[str, Any]] = (),
) -> Disturbance:
    """The open-loop tool motion of a read log (:class:`logging_io.Log`).

    A run whose stabilizer samples are all in mode ``blocked`` is a reference run; any other run
    is treated as free springs with the measured currents (``i_meas_*``, else ``i_des_*``) as the
    actuator input. A run that mixes blocked and free samples is refused.

    Without a given ``sensor``, the noise is estimated (see :func:`extract_disturbance`); for a
    reference run, white level and slow part are fitted jointly (:func:`sensor_from_noise_logs`) to
    the run's own stillness at its start and to every noise record of ``noise_logs`` (``(name, log)``
    pairs, e.g. the open-loop identification runs of the same rig). In a stabilized run the controller hides the slow part
    from its own sensors, so it is not estimated there: pass the reference run's sensor model.
    """
    df = log.stabilizer
    geo = run_geometry(log)
    modes = np.asarray(df["mode"]) if "mode" in df else np.zeros(len(df), dtype=int)
    blocked_frac = float(np.mean(modes == Mode.blocked)) if len(modes) else 0.0
    if 0.0 < blocked_frac < 1.0:
        raise ReplayDataError(
            f"the run mixes blocked-spring samples ({blocked_frac:.0%}) with free ones; expected one kind. "
            "Cut the log to one segment (logging_io.read_log(start=..., end=...))"
        )
    blocked = blocked_frac == 1.0
    if "counter" in df and len(df) > 1:
        step = np.diff(np.asarray(df["counter"], dtype=np.int64))
        bad = np.flatnonzero(step != 1)
        if bad.size:
            t_bad = float(np.asarray(df["t"])[bad[0]])
            raise ReplayDataError(
                f"{source or 'the run'}: the sample counter jumps at {bad.size} place(s) (first after t = "
                f"{t_bad:.4f} s, by {int(step[bad[0]])}); the replay needs gap-free 5 kHz samples. Cut the log "
                "to a gap-free segment (logging_io.read_log(start=..., end=...)); esu info lists the gaps"
            )
    x = np.c_[np.asarray(df["x_l"], dtype=float), np.asarray(df["x_r"], dtype=float)]
    u = None
    if not blocked:
        cols = ("i_meas_l", "i_meas_r") if {"i_meas_l", "i_meas_r"} <= set(df.columns) else ("i_des_l", "i_des_r")
        if not set(cols) <= set(df.columns):
            raise ReplayDataError(f"a free-spring run needs the currents {cols}; the log has {list(df.columns)}")
        u = np.c_[currents_to_dof_forces(df[cols[0]], df[cols[1]], geo["actuator_arm_m"],
                                         geo["force_constant_n_per_a"], ReplayDataError)]
    if progress:
        progress(f"disturbance: {'reference (blocked)' if blocked else 'free-spring'} run {source}, "
                 f"{len(df)} samples, Kalman smoother")
    dist = extract_disturbance(x, geo["fs_hz"], model, d_m=geo["d_m"], blocked=blocked, u=u, sensor=sensor,
                               source=source)
    if sensor is None and (blocked or noise_logs):
        own = [(source or "run", log)] if blocked and "/robot/state" in getattr(log, "topics", {}) else []
        dist = replace(dist, sensor=sensor_from_noise_logs(dist.sensor, own + list(noise_logs), model, geo["fs_hz"]))
    return dist
