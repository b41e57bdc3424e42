"""Checks run on every read: drops, time order, non-finite values, physical ranges, rate jitter.

Each problem becomes a :class:`Finding`; salvage losses found by the reader are findings too
(kind ``"salvage"``). Nothing here changes the data.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

import numpy as np
import pandas as pd

from logging_io.modes import Mode
from logging_io.scatter import COMPILED_MIN_ROWS
from logging_io.schema import TOPIC_ROBOT, TOPIC_STABILIZER, TOPIC_TRUTH

__all__ = ["Finding", "ChannelStats", "CheckReport", "PLAUSIBLE_RANGES", "run_checks"]

CHECKS_SCHEMA_VERSION = "1.0"

#: |value| above which a column is implausible for an ESU (units probably wrong) [SI units].
PLAUSIBLE_RANGES: Mapping[str, Mapping[str, float]] = {
    TOPIC_STABILIZER: {
        # stroke is +-2.5 mm; a sensor reading of centimetres means mm or um were logged as m
        "x_l": 0.01, "x_r": 0.01, "tau_d": 0.01, "phi_d": 0.5,
        # 35 N peak at ~10 N/A is 3.5 A
        "i_des_l": 20.0, "i_des_r": 20.0, "i_meas_l": 20.0, "i_meas_r": 20.0, "exc_l": 20.0, "exc_r": 20.0,
    },
    TOPIC_TRUTH: {"e_tau": 0.01, "e_phi": 0.5, "flange_tau": 0.05, "flange_phi": 0.5},
    TOPIC_ROBOT: {
        **{f"q_{k}": 2 * np.pi + 0.01 for k in range(6)},  # UR joints: +-360 deg
        **{f"tcp_pose_{k}": 2.0 for k in range(3)},  # UR10 reach 1.3 m
        **{f"tcp_pose_{k}": 2 * np.pi + 0.01 for k in range(3, 6)},
    },
}

#: an interval this far from the nominal period (fraction) counts as jitter; above 1.5 a gap
JITTER_FRACTION = 0.1


@dataclass(frozen=True)
class Finding:
    """One problem found in a log.

    Parameters
    ----------
    kind : str
        ``"salvage"``, ``"drops"``, ``"counter"``, ``"time_order"``, ``"duplicate_time"``,
        ``"time_gap"``, ``"non_finite"``, ``"range"``, ``"jitter"``, ``"mode"``, ``"recorder"`` (the
        counts ``esu record`` stored in ``esu.recorder``).
    topic : str
        Channel it concerns ("" for the whole file).
    severity : str
        ``"error"`` (data lost or wrong), ``"warning"`` (suspicious), ``"info"``.
    message : str
        What was found, for a person.
    count : int
        How many samples/intervals/bytes it concerns (see ``message``).
    t_s : float or None
        Time of the first occurrence [s since the run's start].
    """

    kind: str
    topic: str
    severity: str
    message: str
    count: int = 0
    t_s: float | None = None


@dataclass(frozen=True)
class ChannelStats:
    """Rate statistics of one channel (times from ``log_time_ns``)."""

    topic: str
    n: int
    duration_s: float
    rate_hz: float  # (n - 1) / duration
    dt_median_s: float
    dt_std_s: float  # rate jitter: standard deviation of the regular intervals
    dt_max_s: float


@dataclass(frozen=True)
class CheckReport:
    """All findings of one read plus per-channel rate statistics."""

    findings: tuple[Finding, ...] = ()
    channels: tuple[ChannelStats, ...] = ()
    schema_version: str = field(default=CHECKS_SCHEMA_VERSION)

    @property
    def ok(self) -> bool:
        """True when no finding has severity ``"error"``."""
        return not any(f.severity == "error" for f in self.findings)

    def of_kind(self, kind: str) -> tuple[Finding, ...]:
        """The findings of one kind."""
        return tuple(f for f in self.findings if f.kind == kind)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (non-finite floats as ``None``)."""
        def clean(v: Any) -> Any:
            return None if isinstance(v, float) and not np.isfinite(v) else v

        return {
            "schema_version": self.schema_version,
            "ok": self.ok,
            "findings": [{k: clean(v) for k, v in asdict(f).items()} for f in self.findings],
            "channels": [{k: clean(v) for k, v in asdict(c).items()} for c in self.channels],
        }


def _step_extremes(a: np.ndarray) -> tuple[int, int]:
    """``(min, max)`` of ``np.diff(a)`` (length >= 2) without building it (int64: steps modulo
    2**64 read as int64, as ``np.diff`` gives them)."""
    if a.dtype == np.int64 and a.shape[0] >= COMPILED_MIN_ROWS:
        from logging_io._extremes import step_extremes

        lo, hi = step_extremes(a.view(np.uint64))
        return int(lo), int(hi)
    d = np.diff(a)
    return int(d.min()), int(d.max())


def _abs_max(v: np.ndarray) -> tuple[bool, float]:
    """Whether every value of a non-empty float column is finite, and its largest ``|v|``
    (meaningful only when finite)."""
    if v.dtype == np.float64 and v.shape[0] >= COMPILED_MIN_ROWS:
        from logging_io._extremes import INF_BITS, abs_max_bits

        bits = int(abs_max_bits(v.view(np.uint64)))  # |x| as the float's bits with the sign cleared
        return bits < INF_BITS, float(np.array(bits, np.uint64).view(np.float64))
    lo, hi = float(v.min()), float(v.max())
    return bool(np.isfinite(lo) and np.isfinite(hi)), max(hi, -lo)


def _first_t(t: np.ndarray, mask: np.ndarray) -> float | None:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else None


def _check_times(topic: str, df: pd.DataFrame, nominal_dt: float | None, out: list[Finding]) -> ChannelStats:
    """Time-order, gap and jitter findings of one channel, and its rate statistics.

    Works on the integer intervals ``d = diff(log_time_ns)``; each check first looks at the
    minimum and maximum (two reductions) and builds masks only when something is off.
    """
    ns = df["log_time_ns"].to_numpy()
    n = ns.shape[0]
    if n < 2:
        return ChannelStats(topic, n, 0.0, float("nan"), float("nan"), float("nan"), float("nan"))
    t1 = df["t"].to_numpy()[1:]  # interval k ends at sample k + 1
    d_min, d_max = _step_extremes(ns)
    d = None if d_min == d_max else np.diff(ns)
    med = d_min if d_min == d_max else int(np.median(d))
    ref = int(round(nominal_dt * 1e9)) if nominal_dt else med  # nominal period [ns]
    if d is None and not (d_min > 0 and (ref <= 0 or abs(d_min - ref) <= JITTER_FRACTION * ref)):
        d = np.diff(ns)  # the intervals themselves only when something is off
    if d_min < 0:
        back = d < 0
        out.append(Finding("time_order", topic, "error",
                           f"{int(back.sum())} log times go backwards (largest step back {-d_min * 1e-9:.6g} s)",
                           int(back.sum()), _first_t(t1, back)))
    if d_min <= 0 <= d_max:
        dup = d == 0
        if dup.any():
            out.append(Finding("duplicate_time", topic, "error", f"{int(dup.sum())} duplicated log times",
                               int(dup.sum()), _first_t(t1, dup)))
    regular_only = ref > 0 and d_min > 0.5 * ref and d_max <= 1.5 * ref
    if ref > 0 and d_max > 1.5 * ref:
        gap = d > 1.5 * ref
        missing = int(np.round(d[gap] / ref).sum() - gap.sum())
        out.append(Finding("time_gap", topic, "warning",
                           f"{int(gap.sum())} gaps longer than 1.5 sample periods ({ref * 1e-3:.4g} us), "
                           f"about {missing} samples missing; longest {d_max * 1e-9:.6g} s",
                           missing, _first_t(t1, gap)))
    if ref > 0:
        regular = None if regular_only else (d > 0.5 * ref) & (d <= 1.5 * ref)
        dr = d if regular is None else d[regular]
        # std from integer ns deviations, so a perfectly regular stream gives exactly 0
        if d_min == d_max:  # every interval equal (and regular): the deviations are all 0
            std_s = 0.0
        else:
            std_s = float((dr - med).std()) * 1e-9 if dr.size else float("nan")
        tol = JITTER_FRACTION * ref
        if not (d_min >= ref - tol and d_max <= ref + tol):
            jit = np.abs(d - ref) > tol
            if regular is not None:
                jit &= regular
            if jit.any():
                out.append(Finding("jitter", topic, "warning",
                                   f"{int(jit.sum())} of {dr.size} sample intervals deviate more than "
                                   f"{JITTER_FRACTION:.0%} from {ref * 1e-3:.4g} us (std {std_s * 1e6:.3g} us)",
                                   int(jit.sum()), _first_t(t1, jit)))
    else:
        std_s = float("nan")
    duration = float(ns[-1] - ns[0]) * 1e-9
    return ChannelStats(
        topic=topic,
        n=n,
        duration_s=duration,
        rate_hz=(n - 1) / duration if duration > 0 else float("nan"),
        dt_median_s=med * 1e-9,
        dt_std_s=std_s,
        dt_max_s=d_max * 1e-9,
    )


def _check_values(topic: str, df: pd.DataFrame, out: list[Finding]) -> None:
    t = df["t"].to_numpy()
    ranges = PLAUSIBLE_RANGES.get(topic, {})
    for col in df.columns:
        if col in ("t", "log_time_ns", "stamp_ns") or df[col].dtype.kind != "f":
            continue
        v = df[col].to_numpy()
        if v.size == 0:
            continue
        finite, abs_max = _abs_max(v)  # one reduction, no temporaries: the common case
        bad = None
        if not finite:
            bad = ~np.isfinite(v)
            out.append(Finding("non_finite", topic, "error", f"{col}: {int(bad.sum())} NaN/inf values",
                               int(bad.sum()), _first_t(t, bad)))
        limit = ranges.get(col)
        if limit is not None and not (finite and abs_max <= limit):
            over = np.abs(v if bad is None else np.where(bad, 0.0, v)) > limit
            if over.any():
                out.append(Finding("range", topic, "error",
                                   f"{col}: {int(over.sum())} values beyond +-{limit:g} (max |{col}| = "
                                   f"{np.nanmax(np.abs(v[over])):.6g}); wrong units? (expected SI: m, A, rad)",
                                   int(over.sum()), _first_t(t, over)))


def _check_stabilizer(df: pd.DataFrame, out: list[Finding]) -> None:
    topic = TOPIC_STABILIZER
    t = df["t"].to_numpy()
    if "counter" in df and len(df) > 1:
        # uint64 differences modulo 2**64 read as int64 are the signed steps (no int64 copy)
        counter = df["counter"].to_numpy()
        if counter.dtype.itemsize == 8:
            d_min, d_max = _step_extremes(counter.view(np.int64))  # stepping by 1 everywhere: no masks
            d = np.diff(counter).view(np.int64) if d_min < 1 or d_max > 1 else None
        else:
            d = np.diff(counter).view(np.int64)
            d_min, d_max = int(d.min()), int(d.max())
        gaps = d > 1 if d_max > 1 else None
        if gaps is not None:
            dropped = int((d[gaps] - 1).sum())
            out.append(Finding("drops", topic, "error",
                               f"{dropped} samples dropped in {int(gaps.sum())} counter gaps (largest {d_max - 1})",
                               dropped, _first_t(t[1:], gaps)))
        bad = d < 1 if d_min < 1 else None
        if bad is not None:
            out.append(Finding("counter", topic, "error",
                               f"{int(bad.sum())} counter steps repeat or go backwards", int(bad.sum()),
                               _first_t(t[1:], bad)))
    if "mode" in df and len(df):
        m = df["mode"].to_numpy()
        known = [x.value for x in Mode]
        unknown = ~np.isin(m, known) if int(m.max()) > max(known) or int(m.min()) < min(known) else None
        if unknown is not None and unknown.any():
            out.append(Finding("mode", topic, "error",
                               f"{int(unknown.sum())} samples with unknown mode values {np.unique(m[unknown]).tolist()}",
                               int(unknown.sum()), _first_t(t, unknown)))


def run_checks(topics: Mapping[str, pd.DataFrame], config: Mapping[str, Any],
               extra: tuple[Finding, ...] = ()) -> CheckReport:
    """Check every topic and return the report (``extra`` findings, e.g. salvage, come first).

    The nominal sample period of ``/esu/stabilizer`` and ``/esu/truth`` is ``1 / config['fs_hz']``
    when the config has it; other channels use their median interval.
    """
    findings = list(extra)
    stats = []
    fs = config.get("fs_hz")
    for topic, df in topics.items():
        nominal = 1.0 / fs if fs and topic in (TOPIC_STABILIZER, TOPIC_TRUTH) else None
        stats.append(_check_times(topic, df, nominal, findings))
        _check_values(topic, df, findings)
        if topic == TOPIC_STABILIZER:
            _check_stabilizer(df, findings)
    return CheckReport(findings=tuple(findings), channels=tuple(stats))
