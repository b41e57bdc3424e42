"""The validation workflow behind ``esu validate`` and ``esu demo``: identify -> tune -> replay -> compare.

It sits above the libraries (``sysid`` identifies, ``controller`` tunes, ``replay`` predicts and
validates); no library imports it, and the command line only parses its options and calls it.

Runs are sorted by their unit mode: identification runs (``ident_open``/``ident_closed``) give the
plant, reference runs (``blocked``) the disturbance, stabilized runs the measurement the
prediction is compared with. A reference run and a stabilized run belong together when their
scenario (or file stem) is the same apart from a ``reference``/``stabilized`` suffix.

Per pair three replays are made:

* ``<ref> -> measured controller``: the reference run's disturbance under the controller that ran in
  the measured stabilized run (from its ``esu.config``), compared with that run (the accuracy check);
* ``<ref> -> tuned controller``: the same disturbance under the freshly tuned controller (the verdict
  for the new design);
* ``<stab> (Kalman) -> measured controller``: the disturbance reconstructed from the stabilized run
  itself, replayed under its own controller (checks the unknown-input Kalman path).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from replay.disturbance import disturbance_from_log, run_geometry
from replay.errors import ReplayDataError
from replay.metrics import Spec
from replay.predict import predict
from replay.report import RunResult
from replay.validation import validate_prediction

__all__ = ["NamedLog", "PipelineResult", "classify", "pair_key", "identify_model", "read_named_logs", "run_pipeline",
           "tune_with_fallback", "write_pipeline_report"]


@dataclass(frozen=True, eq=False)
class NamedLog:
    """A read log (:class:`logging_io.Log`) with the name it is reported under."""

    name: str
    log: Any


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """Everything ``esu validate`` reports."""

    runs: list[RunResult]
    model: Any
    model_label: str
    config: Any
    tuning_steps: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)


def write_pipeline_report(directory: str | Path, result: PipelineResult, *, title: str = "ESU validation report",
                          progress: Callable[[str], None] | None = None) -> Path:
    """The report of a :func:`run_pipeline` result (:func:`replay.write_report`, with the run counts and
    the tuning steps as notes); returns the HTML path."""
    from replay.report import write_report

    notes = [*result.notes, *(f"tuning: {s}" for s in result.tuning_steps)]
    return write_report(directory, result.runs, result.model, result.config, title=title,
                        model_label=result.model_label, notes=notes, progress=progress)


def read_named_logs(paths: Sequence[str], progress: Callable[[str], None] | None = None) -> list[NamedLog]:
    """Read each log (:func:`logging_io.read_log`), named by its path."""
    from logging_io import read_log

    say = progress or (lambda _m: None)
    out = []
    for p in paths:
        say(f"reading {p}")
        out.append(NamedLog(str(p), read_log(p)))
    return out


def classify(log: Any) -> str:
    """``"ident"``, ``"reference"``, ``"stabilized"`` or ``"other"`` from the majority unit mode."""
    df = log.stabilizer
    if "mode" not in df or len(df) == 0:
        return "other"
    modes = np.asarray(df["mode"]).astype(int)
    m = int(np.bincount(modes).argmax())
    return {2: "ident", 3: "ident", 4: "reference", 1: "stabilized"}.get(m, "other")


def pair_key(nl: NamedLog) -> str:
    """The trajectory key of a run: its scenario (or file stem) without ``reference``/``stabilized``."""
    name = str(nl.log.config.get("scenario") or Path(nl.name).stem)
    return re.sub(r"[_-]?(reference|stabili[sz]ed|blocked)$", "", name)


def identify_model(ident: Sequence[NamedLog], *, fallback: Sequence[NamedLog] = (),
                   progress: Callable[[str], None] | None = None, choose: str = "best") -> tuple[Any, str]:
    """Identify the plant from the identification runs.

    ``choose="best"`` identifies every run and keeps the model with the lowest validation NRMSE;
    ``"first"`` keeps the first run that succeeds.

    Falls back to the truth plant stored in a simulated run (``esu.truth`` ``plant_model``) only when
    identification is impossible, and says so in the label.
    """
    from esu.core.plant import PlantModel

    say = progress or (lambda _m: None)
    reasons = []
    try:
        from sysid.plant_id import PlantIdentifier
    except ImportError as exc:  # pragma: no cover - sysid always ships PlantIdentifier now
        PlantIdentifier = None
        reasons.append(f"sysid identification unavailable ({exc})")
    found: list[tuple[float, Any, str]] = []
    if PlantIdentifier is not None:
        for nl in ident:
            if found and choose == "first":
                break
            geo = run_geometry(nl.log)
            say(f"identify: {nl.name}")
            try:
                idf = PlantIdentifier().fit(
                    nl.log.stabilizer, fs_hz=geo["fs_hz"], d_m=geo["d_m"], actuator_arm_m=geo["actuator_arm_m"],
                    force_constant_n_per_a=geo["force_constant_n_per_a"], excitation=nl.log.config.get("excitation"),
                    sources=(nl.name,),
                )
                nrmse = idf.model_.provenance.fit_nrmse_percent
                found.append((nrmse if nrmse == nrmse else float("inf"), idf.model_,
                              f"identified from {nl.name} ({idf.model_.provenance.method}, fit NRMSE {nrmse:.1f} %)"))
            except Exception as exc:  # noqa: BLE001 - try the next run, report why at the end
                reasons.append(f"{nl.name}: {type(exc).__name__}: {exc}")
    if found:
        _, model, label = min(found, key=lambda f: f[0])
        if len(found) > 1:
            label += f"; best of {len(found)} identification runs"
        return model, label
    for nl in list(ident) + list(fallback):
        truth = nl.log.truth or {}
        if "plant_model" in truth:
            why = "; ".join(reasons) if reasons else "no identification run given"
            return (PlantModel.from_dict(truth["plant_model"]),
                    f"TRUTH plant of {nl.name} (simulator), NOT identified: {why}")
    raise ReplayDataError(
        "no plant model: identification failed or no identification run was given, and no run carries a truth "
        f"plant. Give an ident_open/ident_closed run. Details: {'; '.join(reasons) or 'none'}"
    )


def tune_with_fallback(model: Any, base: Any, progress: Callable[[str], None]) -> tuple[Any, tuple[str, ...]]:
    """``controller.tune`` with its default (rejection) strategy; if no design meets the margins,
    the paper's procedure (which itself lowers its resonance target from 120 Hz down to 60 Hz),
    and say so in the steps."""
    from controller.errors import TuningError
    from controller.tuning import TuningOptions, tune

    notes: list[str] = []
    for strategy in ("rejection", "paper"):
        try:
            res = tune(model, TuningOptions(strategy=strategy), base=base)
        except TuningError as exc:
            notes.append(f"tuning with the {strategy} strategy failed: {str(exc)[:300]}")
            progress(f"tune: {notes[-1]}")
            continue
        if notes:
            notes.append(f"tuned with the {strategy} strategy instead")
        return res.config, tuple(notes) + tuple(str(s) for s in res.steps)
    raise ReplayDataError("tuning failed with every strategy: " + " | ".join(notes))


def _measured_controller(nl: NamedLog) -> Any:
    from controller.config import ControllerConfig

    c = nl.log.config.get("controller")
    if not c:
        raise ReplayDataError(f"{nl.name}: the stabilized run's esu.config has no 'controller'; "
                              "cannot replay under the controller that ran")
    return ControllerConfig.from_dict(c)


def run_pipeline(
    logs: Sequence[NamedLog],
    *,
    spec: Spec | None = None,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    ident_names: Sequence[str] | None = None,
    draws: Any = "default",
    max_risk: float = 0.05,
) -> PipelineResult:
    """Identify, tune, replay every reference (and stabilized) run and compare; see the module docstring.

    ``ident_names`` restricts identification to these runs (default: all identification runs,
    the best fit is kept). ``draws`` (:class:`replay.montecarlo.Draws`, ``None`` for one draw) and
    ``max_risk`` go to every :func:`replay.predict`; each run's draws come from its own content and
    ``seed`` (:mod:`replay.seeding`), so a run gives the same numbers whatever else is passed.
    """
    from replay.montecarlo import DEFAULT_DRAWS

    if isinstance(draws, str) and draws == "default":
        draws = DEFAULT_DRAWS
    from controller.config import ControllerConfig, DofControllerParams

    say = progress or (lambda _m: None)
    spec = spec or Spec()
    groups: dict[str, list[NamedLog]] = {"ident": [], "reference": [], "stabilized": [], "other": []}
    for nl in logs:
        groups[classify(nl.log)].append(nl)
    notes = [f"runs: {', '.join(f'{k}: {len(v)}' for k, v in groups.items() if v)}"]
    if not groups["reference"] and not groups["stabilized"]:
        raise ReplayDataError("nothing to replay: expected at least one reference (blocked) or stabilized run")
    ident = [nl for nl in groups["ident"] if ident_names is None or nl.name in ident_names]
    model, label = identify_model(ident, fallback=groups["reference"] + groups["stabilized"], progress=say)
    first = (groups["reference"] + groups["stabilized"])[0]
    geo = run_geometry(first.log)
    say("tune: PPF + PI on the plant model")
    placeholder = DofControllerParams(kp=0.0)
    base = ControllerConfig(tau=placeholder, phi=placeholder, fs_hz=geo["fs_hz"], d_m=geo["d_m"],
                            actuator_arm_m=geo["actuator_arm_m"],
                            force_constant_n_per_a=tuple(geo["force_constant_n_per_a"]))
    tuned_config, steps = tune_with_fallback(model, base, say)
    stab_by_key = {pair_key(s): s for s in groups["stabilized"]}
    runs: list[RunResult] = []
    ref_dist: dict[str, Any] = {}
    # the sensor noise of a reference run: its own stillness and the open-loop identification runs the
    # model came from (the same rig), never the other reference runs, so that a run's numbers do not
    # depend on which other runs are given
    noise_logs = [(nl.name, nl.log) for nl in ident]
    for ref in groups["reference"]:
        ref_dist[ref.name] = disturbance_from_log(ref.log, model, source=ref.name, progress=say, noise_logs=noise_logs)
    ref_by_key = {pair_key(r): r for r in groups["reference"]}
    stab_dist: dict[str, Any] = {}
    for stab in groups["stabilized"]:
        # a stabilized run hides the slow sensor noise: reuse the paired reference run's sensor model
        ref = ref_by_key.get(pair_key(stab))
        sensor = ref_dist[ref.name].sensor if ref is not None else None
        stab_dist[stab.name] = disturbance_from_log(stab.log, model, source=stab.name, sensor=sensor, progress=say)
    for ref in groups["reference"]:
        dist = ref_dist[ref.name]
        stab = stab_by_key.get(pair_key(ref))
        if stab is not None:
            measured_cfg = _measured_controller(stab)
            say(f"replay: {ref.name} under the controller of {stab.name}")
            p = predict(dist, model, measured_cfg, spec=spec, seed=seed, draws=draws, max_risk=max_risk)
            v = validate_prediction(p, stab.log, name=stab.name, measured_estimate=stab_dist[stab.name])
            runs.append(RunResult(f"{ref.name} -> measured controller", p, v))
        say(f"replay: {ref.name} under the tuned controller")
        p = predict(dist, model, tuned_config, spec=spec, seed=seed, draws=draws, max_risk=max_risk)
        runs.append(RunResult(f"{ref.name} -> tuned controller", p, None))
    for stab in groups["stabilized"]:
        dist = stab_dist[stab.name]
        cfg = _measured_controller(stab)
        say(f"replay: {stab.name} (Kalman-reconstructed disturbance) under its own controller")
        p = predict(dist, model, cfg, spec=spec, seed=seed, draws=draws, max_risk=max_risk)
        v = validate_prediction(p, stab.log, name=stab.name, measured_estimate=dist)
        runs.append(RunResult(f"{stab.name} (Kalman) -> measured controller", p, v))
        if pair_key(stab) not in ref_by_key:
            p = predict(dist, model, tuned_config, spec=spec, seed=seed, draws=draws, max_risk=max_risk)
            runs.append(RunResult(f"{stab.name} (Kalman) -> tuned controller", p, None))
    return PipelineResult(runs, model, label, tuned_config, steps, notes)
