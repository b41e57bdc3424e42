"""Monte Carlo prediction: the predicted error as a distribution over sensor-noise and plant draws.

``N`` sensor-noise draws x ``M`` model draws (the plant from the identified model's parameter standard
deviations, :mod:`replay.uncertainty`, and the sensor-noise parameters from theirs,
:meth:`replay.SensorModel.drawn`) are replayed through the compiled loop, in parallel over
draws (threads; the kernels release the GIL). Draw ``i = m N + n`` uses noise stream ``n`` and plant
stream ``m`` of the run (:mod:`replay.seeding`), so every draw depends only on the run's content,
the user seed and its indices: the same numbers for any number of threads and any processing order.

Per draw: max, RMS and p99 of the true ``|e_tau|``, the sensed max and RMS, max ``|e_phi|``, peak and
RMS force, the continuous RMS force, the time in saturation, and when each spec limit is first
exceeded. Summaries: median and 5-95 % band of each, the probability of exceeding each limit
(fraction of draws), which draws fail and when, and a min/max envelope of ``|e_tau|`` over time
(max per time bucket, its 5/50/95 % over draws) for the figures.

A plant draw changes the open-loop tool motion too: ``w_m = w + (T_m - T) d`` for a reference run
(``T`` the transmissibility) and ``w_m = w + (P - P_m) u`` for a free-spring run (the reconstruction
removed ``P u``).
"""

from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from replay.errors import ReplayInputError
from replay.kernel import closed_loop_kernel, draw_metrics_kernel
from replay.loop import _kernel_arrays, simulate_linear
from replay.metrics import Spec
from replay.plant import LoopPlant, discrete_plant, loop_plant, transmissibility_discrete
from replay.seeding import stream_rng
from replay.sensor import SensorModel
from replay.uncertainty import draw_plant, has_uncertainty

__all__ = ["Draws", "DEFAULT_DRAWS", "MonteCarlo", "monte_carlo", "METRICS", "default_workers"]

#: metrics per draw: key -> (unit, description)
METRICS: dict[str, tuple[str, str]] = {
    "max_abs_e_tau_um": ("µm", "max |e_tau| (true)"),
    "rms_e_tau_um": ("µm", "RMS e_tau (true)"),
    "p99_e_tau_um": ("µm", "99th percentile of |e_tau| (true)"),
    "sensed_max_abs_e_tau_um": ("µm", "max |e_tau| as the sensors show it"),
    "sensed_rms_e_tau_um": ("µm", "RMS e_tau as the sensors show it"),
    "max_abs_e_phi_urad": ("µrad", "max |e_phi| (true)"),
    "peak_force_n": ("N", "peak actuator force (max over the two)"),
    "rms_force_n": ("N", "RMS actuator force (max over the two)"),
    "max_continuous_rms_force_n": ("N", "max of the thermal monitor's continuous RMS force"),
    "saturation_s": ("s", "time with a commanded force clipped"),
    "t_max_e_tau_s": ("s", "time of max |e_tau|"),
}

N_ENVELOPE = 200


def default_workers() -> int:
    """Threads for the draws: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Draws:
    """How many draws: ``noise`` sensor-noise draws x ``plant`` plant draws (``plant = 1``: the
    model as identified, no plant variation)."""

    noise: int = 10
    plant: int = 5

    def __post_init__(self) -> None:
        for name in ("noise", "plant"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise ReplayInputError(f"draws: {name} must be an integer >= 1; found {v!r}")

    @property
    def total(self) -> int:
        return int(self.noise) * int(self.plant)

    @classmethod
    def parse(cls, text: str | int, *, plant_uncertain: bool = True) -> "Draws":
        """``"50"`` (total: 5 plant draws when the model has uncertainty, else all noise draws),
        ``"10x5"`` (noise x plant) or an int."""
        s = str(text).strip().lower()
        try:
            if "x" in s:
                a, b = s.split("x", 1)
                return cls(int(a), int(b))
            total = int(s)
        except ValueError:
            raise ReplayInputError(f"--draws expects a count (e.g. 50) or NOISExPLANT (e.g. 10x5); found {text!r}") from None
        if total < 1:
            raise ReplayInputError(f"--draws must be >= 1; found {total}")
        plant = 5 if plant_uncertain and total >= 10 else 1
        return cls(-(-total // plant), plant)

    def label(self) -> str:
        return f"{self.noise} sensor-noise x {self.plant} plant draws" if self.plant > 1 else f"{self.noise} sensor-noise draws"


#: default: N * M = 50 draws
DEFAULT_DRAWS = Draws(10, 5)


@dataclass(frozen=True, eq=False)
class MonteCarlo:
    """The draws of one Monte Carlo prediction.

    Attributes
    ----------
    draws : Draws
        Effective numbers (``plant = 1`` when the model carries no uncertainty).
    noise_index, plant_index : ndarray of int, shape (D,)
        Streams of each draw.
    values : dict of str -> ndarray, shape (D,)
        The :data:`METRICS` of each draw (NaN/inf where a draw diverged).
    first_violation_s : dict of str -> ndarray, shape (D,)
        Per spec check (``"max |e_tau|"``, ``"max |e_phi|"``, ``"continuous RMS force"``,
        ``"time in saturation"``): when the draw first exceeded the limit [s] (NaN: never).
    failed : dict of str -> ndarray of bool, shape (D,)
        Per spec check: the draw exceeds the limit.
    spec : Spec
    max_risk : float
        Largest acceptable probability of exceeding a limit.
    env_t : ndarray, shape (K,)
        Centre times of the envelope buckets [s].
    env_abs_e_tau_um : ndarray, shape (D, K)
        Max ``|e_tau|`` of each draw in each bucket [µm].
    seed : int
    identity : str
        The run's content hash the streams were derived from.
    """

    draws: Draws
    noise_index: np.ndarray
    plant_index: np.ndarray
    values: dict[str, np.ndarray]
    first_violation_s: dict[str, np.ndarray]
    failed: dict[str, np.ndarray]
    spec: Spec
    max_risk: float
    env_t: np.ndarray
    env_abs_e_tau_um: np.ndarray
    seed: int = 0
    identity: str = ""

    def band(self, key: str) -> tuple[float, float, float]:
        """``(median, 5 %, 95 %)`` of metric ``key`` over the draws (a diverged draw counts as +inf)."""
        v = np.nan_to_num(self.values[key], nan=np.inf)
        p05, med, p95 = np.percentile(v, [5.0, 50.0, 95.0])
        return float(med), float(p05), float(p95)

    def p_exceed(self, check: str) -> float:
        """Fraction of draws exceeding the limit of ``check`` (0 when the check is off)."""
        f = self.failed.get(check)
        return float(np.mean(f)) if f is not None else 0.0

    @property
    def any_failed(self) -> np.ndarray:
        out = np.zeros(self.noise_index.size, dtype=bool)
        for f in self.failed.values():
            out |= f
        return out

    def failing_draws(self) -> list[dict[str, Any]]:
        """Every draw that exceeds a limit: its index, streams, which checks and when first."""
        rows = []
        for i in np.flatnonzero(self.any_failed):
            checks = {c: _finite_or_none(self.first_violation_s[c][i]) for c, f in self.failed.items() if f[i]}
            rows.append({"draw": int(i), "noise_draw": int(self.noise_index[i]), "plant_draw": int(self.plant_index[i]),
                         "max_abs_e_tau_um": _finite_or_none(self.values["max_abs_e_tau_um"][i]),
                         "first_violation_s": checks})
        return rows

    def envelope_band(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t, median, 5 %, 95 %)`` over draws of the per-bucket max ``|e_tau|`` [s, µm]."""
        env = np.nan_to_num(self.env_abs_e_tau_um, nan=np.inf, posinf=np.inf)
        p05, med, p95 = np.percentile(env, [5.0, 50.0, 95.0], axis=0)
        return self.env_t, med, p05, p95

    def summary(self) -> dict[str, Any]:
        """JSON-ready: bands of every metric, probabilities of exceeding, failing draws."""
        bands = {}
        for key in METRICS:
            med, lo, hi = self.band(key)
            bands[key] = {"median": _finite_or_none(med), "p05": _finite_or_none(lo), "p95": _finite_or_none(hi)}
        return {
            "draws": {"noise": self.draws.noise, "plant": self.draws.plant, "total": self.draws.total,
                      "seed": self.seed, "run_identity": self.identity},
            "bands": bands,
            "p_exceed": {c: self.p_exceed(c) for c in self.failed},
            "max_risk": self.max_risk,
            "failing_draws": self.failing_draws(),
        }


def _finite_or_none(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass(frozen=True, eq=False)
class _PlantCase:
    arrays: tuple  # closed_loop_kernel plant/controller arguments
    w: np.ndarray
    sensor: SensorModel


def _pad(arrs: tuple[np.ndarray, np.ndarray, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A, b, c = arrs
    m = A.shape[1]
    if m == n:
        return arrs
    A2 = np.zeros((2, n, n)); A2[:, :m, :m] = A
    b2 = np.zeros((2, n)); b2[:, :m] = b
    c2 = np.zeros((2, n)); c2[:, :m] = c
    return A2, b2, c2


def simulate_from_rest(ss: Any, u: np.ndarray) -> np.ndarray:
    """SISO discrete response from rest, ``u (N, 1) -> y (N,)``."""
    return simulate_linear(ss.A, ss.B, ss.C, ss.D, u)[:, 0]


def _drawn_w(disturbance: Any, nominal: Any, drawn: Any, fs_hz: float) -> np.ndarray:
    """Open-loop tool motion under a plant draw (see the module docstring)."""
    w = np.array(disturbance.w, dtype=float, copy=True)
    for j, name in enumerate(("tau", "phi")):
        d0, d1 = nominal.dof(name), drawn.dof(name)
        if disturbance.blocked:
            s0, s1 = transmissibility_discrete(d0, fs_hz), transmissibility_discrete(d1, fs_hz)
            x = np.ascontiguousarray(disturbance.d[:, j : j + 1])
            w[:, j] += simulate_from_rest(s1, x) - simulate_from_rest(s0, x)
        elif disturbance.u is not None:
            s0, s1 = discrete_plant(d0, fs_hz), discrete_plant(d1, fs_hz)
            x = np.ascontiguousarray(disturbance.u[:, j : j + 1])
            w[:, j] += simulate_from_rest(s0, x) - simulate_from_rest(s1, x)
    return w


def _limits(spec: Spec) -> tuple[float, float, float]:
    return (spec.max_abs_e_tau_m or 0.0, spec.max_abs_e_phi_rad or 0.0, spec.rms_force_n or 0.0)


def monte_carlo(
    disturbance: Any,
    model: Any,
    matrices: Any,
    sensor: SensorModel,
    spec: Spec,
    *,
    draws: Draws = DEFAULT_DRAWS,
    seed: int = 0,
    max_risk: float = 0.05,
    setpoint: np.ndarray | None = None,
    workers: int | None = None,
    plant: LoopPlant | None = None,
) -> MonteCarlo:
    """Replay ``draws.noise x draws.plant`` draws of the run and summarise them.

    Parameters
    ----------
    disturbance : replay.Disturbance
    model : sysid.PlantModel
        The identified model; its parameter standard deviations give the plant draws.
    matrices : controller.StabilizerMatrices
    sensor : SensorModel
    spec : Spec
    draws : Draws
        ``plant`` is reduced to 1 when neither the model nor the sensor model has uncertainty.
    seed : int
        User seed (the streams also depend on ``disturbance.run_identity``).
    max_risk : float
        Largest acceptable probability of exceeding a limit, in ``[0, 1)``.
    setpoint : (N, 2), optional
    workers : int, optional
        Threads (default: :func:`default_workers`); the result does not depend on it.
    plant : LoopPlant, optional
        ``loop_plant(model, fs)`` if already built.
    """
    if not (isinstance(max_risk, (int, float)) and 0.0 <= max_risk < 1.0):
        raise ReplayInputError(f"max_risk must be a probability in [0, 1); found {max_risk!r}")
    fs = float(disturbance.fs_hz)
    plant_unc, sensor_unc = has_uncertainty(model), bool(getattr(sensor, "uncertain", False))
    if not (plant_unc or sensor_unc) and draws.plant > 1:
        draws = Draws(draws.total, 1)
    identity = disturbance.run_identity
    n = disturbance.w.shape[0]
    dt = 1.0 / fs
    i0 = int(math.ceil(spec.settle_s * fs - 1e-9))
    if n - i0 < 2:
        raise ReplayInputError(f"the run ({n * dt:.3f} s) is shorter than settle_s = {spec.settle_s} s")
    # model cases: the model itself, or M draws of the plant and of the sensor-noise parameters
    models, sensors = [model], [sensor]
    if draws.plant > 1:
        models, sensors = [], []
        for m in range(draws.plant):
            rng = stream_rng(identity, seed, "plant", m)
            models.append(draw_plant(model, rng) if plant_unc else model)
            sensors.append(sensor.drawn(rng) if sensor_unc else sensor)
    built: dict[int, LoopPlant] = {} if plant is None else {id(model): plant}  # one per distinct model
    lps = []
    for mdl in models:
        if id(mdl) not in built:
            built[id(mdl)] = loop_plant(mdl, fs)
        lps.append(built[id(mdl)])
    n_p = max(lp.kernel_arrays[0].shape[1] for lp in lps)
    cases = []
    for mdl, lp, sen in zip(models, lps, sensors):
        args = _kernel_arrays(lp, matrices)
        args = (*_pad(args[:3], n_p), *args[3:])
        w = disturbance.w if mdl is model else _drawn_w(disturbance, model, mdl, fs)
        cases.append(_PlantCase(args, np.ascontiguousarray(w, dtype=float), sen))
    kernel = closed_loop_kernel(n_p, cases[0].arrays[3].shape[1])
    sp = np.zeros((0, 2)) if setpoint is None else np.ascontiguousarray(np.asarray(setpoint, dtype=float))
    lim_tau, lim_phi, lim_f = _limits(spec)
    D = draws.total
    K = min(N_ENVELOPE, n - i0)
    out = np.empty((D, 16))
    env = np.empty((D, K))
    local = threading.local()

    def run(i: int) -> None:
        bufs = getattr(local, "bufs", None)
        if bufs is None:
            bufs = local.bufs = (np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)),
                                 np.empty(n, dtype=np.bool_), np.empty(n - i0))
        y_true, y_meas, force, p_th, sat, scratch = bufs
        m, k = divmod(i, draws.noise)
        case = cases[m]
        sen = case.sensor
        nd = sen.draw(n, stream_rng(identity, seed, "noise", k), fs)
        kernel(*case.arrays, case.w, nd.white, float(nd.white_gain), nd.slow, float(nd.slow_b), float(nd.slow_gain),
               nd.slow_c0, sp, float(sen.quantization_m), int(sen.delay_samples), y_true, y_meas, force, p_th, sat)
        draw_metrics_kernel(y_true, y_meas, force, p_th, sat, sp, i0, lim_tau, lim_phi, lim_f, env[i], scratch, out[i])

    n_workers = max(1, min(int(workers or default_workers()), D))
    if n_workers == 1:
        for i in range(D):
            run(i)
    else:
        with ThreadPoolExecutor(max_workers=n_workers) as ex:
            list(ex.map(run, range(D)))
    return _collect(out, env, draws, spec, max_risk, i0, n, dt, seed, identity)


def _collect(out: np.ndarray, env: np.ndarray, draws: Draws, spec: Spec, max_risk: float, i0: int, n: int, dt: float,
             seed: int, identity: str) -> MonteCarlo:
    m = n - i0
    with np.errstate(invalid="ignore", over="ignore"):
        values = {
            "max_abs_e_tau_um": out[:, 0] * 1e6,
            "rms_e_tau_um": np.sqrt(out[:, 2] / m) * 1e6,
            "p99_e_tau_um": out[:, 15] * 1e6,
            "sensed_max_abs_e_tau_um": out[:, 3] * 1e6,
            "sensed_rms_e_tau_um": np.sqrt(out[:, 4] / m) * 1e6,
            "max_abs_e_phi_urad": out[:, 5] * 1e6,
            "peak_force_n": np.maximum(out[:, 6], out[:, 7]),
            "rms_force_n": np.sqrt(np.maximum(out[:, 8], out[:, 9]) / m),
            "max_continuous_rms_force_n": out[:, 10],
            "saturation_s": out[:, 11] * dt,
            "t_max_e_tau_s": out[:, 1] * dt,
        }
    # a diverged draw (NaN) exceeds every limit
    bad = ~np.isfinite(out[:, 0])
    first: dict[str, np.ndarray] = {}
    failed: dict[str, np.ndarray] = {}

    def add(name: str, col: int, limit: float | None) -> None:
        if limit is None:
            return
        idx = out[:, col]
        f = (idx >= 0) | bad
        failed[name] = f
        first[name] = np.where(idx >= 0, idx * dt, np.nan)

    add("max |e_tau|", 12, spec.max_abs_e_tau_m)
    add("max |e_phi|", 13, spec.max_abs_e_phi_rad)
    add("continuous RMS force", 14, spec.rms_force_n)
    if spec.max_saturation_s is not None:
        failed["time in saturation"] = (values["saturation_s"] > spec.max_saturation_s) | bad
        first["time in saturation"] = np.full(out.shape[0], np.nan)
    K = env.shape[1]
    edges = i0 - (-(np.arange(K + 1) * m) // K)  # first sample of each bucket: ceil(b m / K)
    env_t = 0.5 * (edges[:-1] + edges[1:] - 1) * dt
    ni = np.arange(draws.total) % draws.noise
    pi = np.arange(draws.total) // draws.noise
    return MonteCarlo(draws, ni, pi, values, first, failed, spec, float(max_risk), env_t, env * 1e6, int(seed), identity)


_CHECK_METRIC = {"max |e_tau|": ("max_abs_e_tau_um", "µm", 1e6, "max_abs_e_tau_m"),
                 "max |e_phi|": ("max_abs_e_phi_urad", "µrad", 1e6, "max_abs_e_phi_rad"),
                 "continuous RMS force": ("max_continuous_rms_force_n", "N", 1.0, "rms_force_n"),
                 "time in saturation": ("saturation_s", "s", 1.0, "max_saturation_s")}


def risk_verdict(mc: MonteCarlo) -> Any:
    """The verdict to gate on: a limit fails when more than ``max_risk`` of the draws exceed it.

    Each :class:`replay.Check` carries the probability of exceeding as ``value`` and ``max_risk`` as
    ``limit``; ``first_violation_s`` is the earliest first violation over the failing draws.
    """
    from replay.metrics import Check, Verdict, fmt_num

    checks = []
    D = mc.draws.total
    for name, failed in mc.failed.items():
        key, unit, scale, field_name = _CHECK_METRIC[name]
        limit = getattr(mc.spec, field_name) * scale
        p = float(np.mean(failed))
        med, _, p95 = mc.band(key)
        passed = p <= mc.max_risk
        times = mc.first_violation_s[name][failed]
        times = times[np.isfinite(times)]
        first = float(times.min()) if times.size else None
        when = ""
        if failed.any():
            i_first = int(np.flatnonzero(failed)[np.nanargmin(np.where(np.isfinite(mc.first_violation_s[name][failed]),
                                                                         mc.first_violation_s[name][failed], np.inf))])
            when = f"; first at t = {first:.3f} s (draw {i_first})" if first is not None else ""
        word = "within" if passed else "exceeds"
        detail = (f"{name} > {fmt_num(limit)} {unit} in {int(failed.sum())} of {D} draws: P = {p:.3g} {word} "
                  f"max risk {fmt_num(mc.max_risk)} (median {med:.4g} {unit}, 95 % {p95:.4g} {unit}{when})")
        checks.append(Check(f"P({name} > {fmt_num(limit)} {unit})", p, float(mc.max_risk), "", passed, first, 0.0, detail))
    return Verdict(all(c.passed for c in checks), tuple(checks))
