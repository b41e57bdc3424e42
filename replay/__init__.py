"""Replay of logged robot motion through the identified plant, the stabilizer and a Kalman-filtered
sensor model: predicted tracking error, verdict, validation and reports.

Typical use::

    dist = disturbance_from_log(read_log("reference.mcap"), model)
    pred = predict(dist, model, controller_config)          # -> Prediction (.summary(), .verdict)
    val = validate_prediction(pred, read_log("stabilized.mcap"))
    write_report("out/", [RunResult("run", pred, val)], model, controller_config)
"""

from replay.disturbance import Disturbance, disturbance_from_log, extract_disturbance, quiet_segment
from replay.errors import ReplayDataError, ReplayError, ReplayInputError
from replay.kalman import (
    KalmanModel,
    SteadyState,
    fit_process_noise,
    fixed_gain_filter,
    fixed_gain_smoother,
    kalman_model,
    steady_state,
    tool_motion,
)
from replay.loop import LoopSignals, run_closed_loop, simulate_linear
from replay.metrics import Check, ErrorStats, Spec, Verdict, error_stats, verdict
from replay.plant import LoopPlant, loop_plant, transmissibility_discrete, transmissibility_ss
from replay.predict import Prediction, predict
from replay.report import RunResult, verdict_text, write_report
from replay.sensor import NoiseDraw, SensorModel, fit_slow_component
from replay.validation import Validation, tolerance_um, validate_prediction

__all__ = [
    "Check",
    "Disturbance",
    "ErrorStats",
    "KalmanModel",
    "LoopPlant",
    "LoopSignals",
    "NoiseDraw",
    "Prediction",
    "ReplayDataError",
    "ReplayError",
    "ReplayInputError",
    "RunResult",
    "SensorModel",
    "Spec",
    "SteadyState",
    "Validation",
    "Verdict",
    "disturbance_from_log",
    "error_stats",
    "extract_disturbance",
    "fit_process_noise",
    "fit_slow_component",
    "fixed_gain_filter",
    "fixed_gain_smoother",
    "kalman_model",
    "loop_plant",
    "predict",
    "quiet_segment",
    "run_closed_loop",
    "simulate_linear",
    "steady_state",
    "tolerance_um",
    "tool_motion",
    "transmissibility_discrete",
    "transmissibility_ss",
    "validate_prediction",
    "verdict",
    "verdict_text",
    "write_report",
]
