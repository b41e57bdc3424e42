"""Predict the tool's tracking error: replay a disturbance through plant, stabilizer and sensors."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from esu.core.plant import PlantModel
from replay.disturbance import Disturbance
from replay.errors import ReplayInputError
from replay.loop import LoopSignals, run_closed_loop
from replay.metrics import ErrorStats, Spec, Verdict, error_stats, verdict
from replay.montecarlo import DEFAULT_DRAWS, Draws, MonteCarlo, monte_carlo, risk_verdict
from replay.plant import loop_plant
from replay.seeding import stream_rng
from replay.sensor import SensorModel

__all__ = ["Prediction", "predict"]


@dataclass(frozen=True, eq=False)
class Prediction:
    """The outcome of one replay.

    Attributes
    ----------
    disturbance : Disturbance
        What was replayed.
    signals : LoopSignals
        The closed-loop run (whole run, including start-up).
    sensor : SensorModel
        Sensor model used in the loop.
    spec : Spec
    stats : dict of str -> ErrorStats
        ``tau_true``, ``phi_true`` (the tool's true error), ``tau_sensed``, ``phi_sensed`` (as the
        sensors show it), ``tau_unstabilized``, ``phi_unstabilized`` (robot motion at the tool:
        the error of a rigidly mounted tool), all after ``spec.settle_s``.
    peak_force_n, rms_force_n, max_continuous_rms_force_n : tuple of 2 floats
        Per actuator (left, right): peak and RMS applied force, and the thermal monitor's maximum [N].
    saturation_s : float
        Time with a commanded force clipped [s].
    reduction_factor : float
        ``max |e_tau| unstabilized / max |e_tau| true``.
    verdict : Verdict
    controller_label : str
    """

    disturbance: Disturbance
    signals: LoopSignals
    sensor: SensorModel
    spec: Spec
    stats: dict[str, ErrorStats]
    peak_force_n: tuple[float, float]
    rms_force_n: tuple[float, float]
    max_continuous_rms_force_n: tuple[float, float]
    saturation_s: float
    reduction_factor: float
    verdict: Verdict
    controller_label: str = ""
    mc: MonteCarlo | None = None
    single_verdict: Verdict | None = None

    def band(self, key: str) -> tuple[float, float, float]:
        """``(median, 5 %, 95 %)`` of a :data:`replay.montecarlo.METRICS` key over the draws; without a
        Monte Carlo the single draw's value three times."""
        if self.mc is not None:
            return self.mc.band(key)
        v = float(self._single()[key])
        return v, v, v

    def _single(self) -> dict[str, float]:
        s = self.stats
        return {
            "max_abs_e_tau_um": s["tau_true"].max_abs, "rms_e_tau_um": s["tau_true"].rms,
            "p99_e_tau_um": s["tau_true"].p99, "t_max_e_tau_s": s["tau_true"].t_max_s,
            "sensed_max_abs_e_tau_um": s["tau_sensed"].max_abs, "sensed_rms_e_tau_um": s["tau_sensed"].rms,
            "max_abs_e_phi_urad": s["phi_true"].max_abs, "peak_force_n": max(self.peak_force_n),
            "rms_force_n": max(self.rms_force_n), "max_continuous_rms_force_n": max(self.max_continuous_rms_force_n),
            "saturation_s": self.saturation_s,
        }

    def summary(self) -> dict[str, Any]:
        """Flat JSON-ready summary (the keys of ``esu replay --json``).

        With a Monte Carlo the headline numbers (``max_abs_e_tau_um``, ``rms_e_tau_um``, ...) are the
        medians over the draws, with ``*_p05``/``*_p95`` the 5-95 % band; ``nominal_draw`` holds the
        single draw the figures show (the model as identified, noise draw 0).
        """
        s = self.stats
        single = self._single()
        out: dict[str, Any] = {
            "run": self.disturbance.source,
            "verdict": self.verdict.label,
            "failed_checks": list(self.verdict.failed),
            "limits": {**self.spec.limits(), "max_risk": self.mc.max_risk if self.mc is not None else None},
        }
        if self.mc is not None:
            out["p_exceed_e_tau"] = self.mc.p_exceed("max |e_tau|") if self.spec.max_abs_e_tau_m is not None else None
            out["draws"] = self.mc.draws.total
        for key in ("max_abs_e_tau_um", "rms_e_tau_um", "p99_e_tau_um", "sensed_max_abs_e_tau_um",
                    "sensed_rms_e_tau_um", "max_abs_e_phi_urad", "peak_force_n", "rms_force_n",
                    "max_continuous_rms_force_n", "saturation_s"):
            med, lo, hi = self.band(key)
            out[key] = med
            if self.mc is not None:
                out[f"{key}_p05"], out[f"{key}_p95"] = lo, hi
        tau_max = out["max_abs_e_tau_um"]
        out.update({
            "t_max_e_tau_s": s["tau_true"].t_max_s,
            "rms_e_phi_urad": s["phi_true"].rms,
            "p99_e_phi_urad": s["phi_true"].p99,
            "sensed_max_abs_e_phi_urad": s["phi_sensed"].max_abs,
            "unstabilized_max_abs_e_tau_um": s["tau_unstabilized"].max_abs,
            "unstabilized_max_abs_e_phi_urad": s["phi_unstabilized"].max_abs,
            "reduction_factor": float(s["tau_unstabilized"].max_abs / tau_max) if tau_max and tau_max > 0 else float("inf"),
            "peak_force_lr_n": list(self.peak_force_n),
            "rms_force_lr_n": list(self.rms_force_n),
            "sensor_noise_std_um": self.sensor.noise_std_m * 1e6,
            "sensor_model": self.sensor.to_dict(),
            "sensor_model_source": self.sensor.source,
            "disturbance_from": "reference run (springs blocked)" if self.disturbance.blocked else "free-spring run (Kalman smoother)",
            "run_identity": self.disturbance.run_identity,
            "settle_s": self.spec.settle_s,
            "nominal_draw": {**single, "verdict": (self.single_verdict or self.verdict).label},
        })
        if self.mc is not None:
            out["monte_carlo"] = self.mc.summary()
        return out


def predict(
    disturbance: Disturbance,
    model: PlantModel,
    config: Any,
    *,
    sensor: SensorModel | None = None,
    spec: Spec | None = None,
    rng: np.random.Generator | None = None,
    setpoint: np.ndarray | None = None,
    seed: int = 0,
    draws: Draws | None = DEFAULT_DRAWS,
    max_risk: float = 0.05,
    workers: int | None = None,
) -> Prediction:
    """Replay ``disturbance`` through ``model`` and the stabilizer of ``config``.

    Parameters
    ----------
    disturbance : Disturbance
        Open-loop tool motion (:func:`replay.disturbance_from_log`).
    model : PlantModel
        The plant to predict with (identified, or nominal/truth when labelled so by the caller).
    config : controller.ControllerConfig
        The controller; its discrete matrices (the target's coefficients) run in the loop.
    sensor : SensorModel, optional
        Default: the model estimated from the disturbance's run.
    spec : Spec, optional
        Default :class:`Spec` (true max ``|e_tau|`` <= 20 µm, continuous force <= 20 N).
    rng : numpy.random.Generator, optional
        Sensor-noise draw; default: noise stream 0 of the run (:func:`replay.seeding.stream_rng` of
        ``disturbance.run_identity`` and ``seed``), so the draw depends only on the run and the seed.
    seed : int
        User seed of the run's random streams (>= 0).
    draws : Draws or None
        Monte Carlo draws (:mod:`replay.montecarlo`; default 10 sensor-noise x 5 plant draws, all 50
        noise draws when the model carries no uncertainty). ``None``: the single draw only, judged alone.
    max_risk : float
        The verdict fails a limit when more than this fraction of the draws exceeds it.
    workers : int, optional
        Threads for the draws (the numbers do not depend on it).
    setpoint : (N, 2), optional
        ``[tau_d, phi_d]``; zero by default.
    """
    from controller.matrices import stabilizer_matrices

    spec = spec or Spec()
    sensor = sensor or disturbance.sensor
    if abs(config.fs_hz - disturbance.fs_hz) > 1e-6 * config.fs_hz:
        raise ReplayInputError(
            f"the run was logged at {disturbance.fs_hz} Hz but the controller runs at {config.fs_hz} Hz; "
            "resample the log or tune the controller for the log's rate"
        )
    matrices = stabilizer_matrices(config)
    rng = rng if rng is not None else stream_rng(disturbance.run_identity, seed, "noise", 0)
    plant = loop_plant(model, config.fs_hz)
    sig = run_closed_loop(plant, matrices, disturbance.w, sensor, rng=rng, setpoint=setpoint)
    # t is increasing: the evaluated span t >= settle_s is a suffix, taken as views (no copies);
    # each DOF's column made contiguous once
    i0 = int(np.searchsorted(sig.t, spec.settle_s, side="left"))
    if sig.t.size - i0 < 2:
        raise ReplayInputError(f"the run ({sig.t[-1]:.3f} s) is shorter than settle_s = {spec.settle_s} s")
    t = sig.t[i0:]
    sp = None if setpoint is None else np.asarray(setpoint, dtype=float)[i0:]

    def error(y: np.ndarray, j: int) -> np.ndarray:  # e = setpoint - y
        col = y[i0:, j]
        return -col if sp is None else sp[:, j] - col

    e_true = [error(sig.y_true, j) for j in range(2)]
    e_sensed = [error(sig.y_meas, j) for j in range(2)]
    stats = {
        "tau_true": error_stats(t, e_true[0]),
        "phi_true": error_stats(t, e_true[1]),
        "tau_sensed": error_stats(t, e_sensed[0]),
        "phi_sensed": error_stats(t, e_sensed[1]),
        "tau_unstabilized": error_stats(t, np.ascontiguousarray(disturbance.d[i0:, 0])),
        "phi_unstabilized": error_stats(t, np.ascontiguousarray(disturbance.d[i0:, 1])),
    }
    f = [np.ascontiguousarray(sig.force[i0:, j]) for j in range(2)]
    cont = np.sqrt(sig.p_thermal[i0:])
    dt = 1.0 / config.fs_hz
    sat = sig.saturated[i0:]
    tau_max = stats["tau_true"].max_abs
    single = verdict(spec, t, np.c_[e_true[0], e_true[1]], cont, sat)
    mc = None
    if draws is not None:
        mc = monte_carlo(disturbance, model, matrices, sensor, spec, draws=draws, seed=seed, max_risk=max_risk,
                         setpoint=setpoint, workers=workers, plant=plant)
    return Prediction(
        disturbance=disturbance,
        signals=sig,
        sensor=sensor,
        spec=spec,
        stats=stats,
        peak_force_n=tuple(float(np.max(np.abs(fj))) for fj in f),
        rms_force_n=tuple(float(np.sqrt(np.mean(fj * fj))) for fj in f),
        max_continuous_rms_force_n=(float(cont[:, 0].max()), float(cont[:, 1].max())),
        saturation_s=float(sat.sum() * dt),
        reduction_factor=float(stats["tau_unstabilized"].max_abs / tau_max) if tau_max > 0 else float("inf"),
        verdict=single if mc is None else risk_verdict(mc),
        mc=mc,
        single_verdict=single,
    )
