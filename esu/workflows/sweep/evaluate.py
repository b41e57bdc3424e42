"""One case of a study: build its plant, sensor and controller, replay, and compute the loop margins.

Runs in the process that evaluates the case (a Dask worker or the caller). Read logs and their base
disturbances are cached per process, keyed by the log's SHA-256, so a worker reads each log once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from functools import lru_cache
from typing import Any, Mapping

__all__ = ["evaluate_case", "case_inputs", "ROW_METRICS"]

#: the replay metrics of a row (``replay.Prediction.summary()`` keys); with a Monte Carlo each also has
#: ``_p05`` and ``_p95`` columns (the 5-95 % band over the draws) and the value is the median
ROW_METRICS = ("max_abs_e_tau_um", "rms_e_tau_um", "p99_e_tau_um", "max_abs_e_phi_urad", "peak_force_n",
               "max_continuous_rms_force_n", "saturation_s")


@lru_cache(maxsize=16)
def _read(path: str, sha256: str) -> Any:
    from logging_io import read_log

    return read_log(path)


@lru_cache(maxsize=64)
def _base_disturbance(path: str, sha256: str, model_json: str) -> Any:
    from esu.core.plant import PlantModel
    from replay.disturbance import disturbance_from_log

    return disturbance_from_log(_read(path, sha256), PlantModel.from_json(model_json), source=path)


def _crop(dist: Any, duration_s: float | None) -> Any:
    if duration_s is None:
        return dist
    n = int(round(duration_s * dist.fs_hz))
    if n >= dist.t.size:
        return dist
    cut = {k: getattr(dist, k)[:n] for k in ("t", "w", "d", "tool", "u") if getattr(dist, k) is not None}
    ident = hashlib.sha256(f"{dist.run_identity};first {n} samples".encode()).hexdigest()
    return dataclasses.replace(dist, **cut, identity=ident)


def _scaled_mass(model: Any, mass_kg: float) -> Any:
    """Same springs, stabilized mass ``mass_kg`` (phi inertia by the same ratio): f_p scales as 1/sqrt."""
    r = mass_kg / model.tau.mass
    def dof(d: Any) -> Any:
        return dataclasses.replace(d, platform=dataclasses.replace(d.platform, f_hz=d.platform.f_hz / math.sqrt(r)))
    return dataclasses.replace(model, tau=dof(model.tau), phi=dof(model.phi))


def case_inputs(study: Any, values: Mapping[str, Any]) -> tuple[Any, Any, float]:
    """``(plant model, controller config, sensor noise scale)`` of a case."""
    from controller.rejection import with_extra_delay

    model = study.model
    if "plant.draw" in values:
        from replay.seeding import stream_rng
        from replay.uncertainty import draw_plant

        model = draw_plant(model, stream_rng(study.model_sha256, study.seed, "sweep-plant", int(values["plant.draw"])))
    if "plant.mass_kg" in values:
        model = _scaled_mass(model, float(values["plant.mass_kg"]))
    if values.get("plant.extra_delay_s"):
        x = float(values["plant.extra_delay_s"])
        model = dataclasses.replace(model, tau=with_extra_delay(model.tau, x), phi=with_extra_delay(model.phi, x))
    config = study.controller
    scales = {k.split(".", 1)[1][: -len("_scale")]: float(v) for k, v in values.items()
              if k.startswith("controller.")}
    if scales:
        dofs = {d: config.dof(d).replace(**{f: getattr(config.dof(d), f) * s for f, s in scales.items()})
                for d in ("tau", "phi")}
        config = config.replace(**dofs)
    return model, config, float(values.get("sensor.noise_scale", 1.0))


def _margins(model: Any, config: Any) -> dict[str, Any]:
    from controller.loop import LoopSpec, margins

    out: dict[str, Any] = {}
    for d in ("tau", "phi"):
        m = margins(LoopSpec(model.dof(d), config.dof(d), config.fs_hz, config.delay_samples, config.discretization,
                             config.fs_hz))
        out[f"stable_{d}"] = bool(m.stable)
        out[f"gain_margin_db_{d}"] = float(m.gain_margin_db)
        out[f"phase_margin_deg_{d}"] = float(m.phase_margin_deg)
        out[f"modulus_margin_{d}"] = float(m.modulus_margin)
    return out


def evaluate_case(study: Any, case: Any) -> dict[str, Any]:
    """The table row of ``case``: its values, input hashes, replay metrics with bands, margins, verdict.

    An unstable loop is not replayed (its error grows without bound): its metrics are NaN, its
    verdict ``"unstable"``.
    """
    from replay.predict import predict

    values = dict(case.values)
    log = values["log"]
    sha = study.log_sha256[study.logs.index(log)]
    model, config, noise_scale = case_inputs(study, values)
    row: dict[str, Any] = {"case": int(case.index), "case_id": case.case_id, **values,
                           "log_sha256": sha, "model_sha256": study.model_sha256,
                           "controller_sha256": study.controller_sha256, "seed": study.seed,
                           "draws": 1 if study.draws is None else study.draws.total}
    row.update(_margins(model, config))
    nan = float("nan")
    if not (row["stable_tau"] and row["stable_phi"]):
        for k in ROW_METRICS:
            row[k] = nan
            row[f"{k}_p05"] = row[f"{k}_p95"] = nan
        row.update(p_exceed_e_tau=nan, verdict="unstable", failed_checks="loop unstable")
        return row
    base = _base_disturbance(log, sha, study.model.to_json())
    dist = base if model is study.model else _disturbance_for(log, sha, model, base.sensor)
    dist = _crop(dist, study.duration_s)
    sensor = dist.sensor
    if noise_scale != 1.0:
        sensor = dataclasses.replace(sensor, noise_std_m=sensor.noise_std_m * noise_scale,
                                     coloured_std_m=sensor.coloured_std_m * noise_scale)
    pred = predict(dist, model, config, sensor=sensor, spec=study.spec, seed=study.seed, draws=study.draws,
                   max_risk=study.max_risk, workers=1)
    s = pred.summary()
    for k in ROW_METRICS:
        med, lo, hi = pred.band(k)
        row[k], row[f"{k}_p05"], row[f"{k}_p95"] = float(med), float(lo), float(hi)
    p = s.get("p_exceed_e_tau")
    row["p_exceed_e_tau"] = nan if p is None else float(p)
    row["verdict"] = str(s["verdict"])
    row["failed_checks"] = ", ".join(s["failed_checks"])
    return row


def _disturbance_for(log: str, sha: str, model: Any, sensor: Any) -> Any:
    """The run's disturbance under a varied plant (the transmissibility changes), base sensor model kept."""
    return _varied_disturbance(log, sha, model.to_json(), sensor.to_json())


@lru_cache(maxsize=64)
def _varied_disturbance(log: str, sha: str, model_json: str, sensor_json: str) -> Any:
    from esu.core.plant import PlantModel
    from replay.disturbance import disturbance_from_log
    from replay.sensor import SensorModel

    return disturbance_from_log(_read(log, sha), PlantModel.from_json(model_json),
                                sensor=SensorModel.from_json(sensor_json), source=log)

