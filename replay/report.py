"""One self-contained HTML report (figures embedded as base64 PNG) plus the PNG files.

Every string that comes from a log, a model or a configuration is HTML-escaped.
"""

from __future__ import annotations

import datetime as _dt
import html
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from esu.core.dofs import DOFS
from esu.core.report_html import CSS as _CSS
from esu.core.report_html import png as _png_data
from esu.core.report_html import slug as _slug
from esu.core.report_html import table as _table
from replay.errors import ReplayError
from replay.metrics import fmt_num
from replay.figures import bode_figure, error_time_figure, headline, model_figure, spectra_figure
from replay.predict import Prediction
from replay.validation import Validation

__all__ = ["RunResult", "write_report", "verdict_rows", "verdict_text", "limits_text", "VERDICT_COLUMNS"]


@dataclass(frozen=True, eq=False)
class RunResult:
    """One replayed run: its name, the prediction and (optionally) its validation."""

    name: str
    prediction: Prediction
    validation: Validation | None = None

    def summary(self) -> dict[str, Any]:
        """The replay summary, with the validation keys when there is one."""
        out = {**self.prediction.summary(), "run": self.name}
        if self.validation is not None:
            out.update(self.validation.summary())
        return out


#: (key, heading, format) of the verdict table
VERDICT_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("run", "run", "s"),
    ("verdict", "verdict", "s"),
    ("max_abs_e_tau_um", "max |e_tau| true, median [µm]", ".2f"),
    ("max_abs_e_tau_um_p05", "5 % [µm]", ".2f"),
    ("max_abs_e_tau_um_p95", "95 % [µm]", ".2f"),
    ("p_exceed_e_tau", "P(> limit)", ".2f"),
    ("rms_e_tau_um", "RMS e_tau [µm]", ".2f"),
    ("p99_e_tau_um", "p99 |e_tau| [µm]", ".2f"),
    ("sensed_max_abs_e_tau_um", "max |e_tau| sensed [µm]", ".2f"),
    ("max_abs_e_phi_urad", "max |e_phi| [µrad]", ".1f"),
    ("reduction_factor", "reduction", ".1f"),
    ("peak_force_n", "peak F [N]", ".2f"),
    ("rms_force_n", "RMS F [N]", ".2f"),
    ("saturation_s", "saturated [s]", ".3f"),
    ("measured_max_abs_e_tau_um", "measured max sensed [µm]", ".2f"),
    ("measured_estimated_max_abs_e_tau_um", "measured max true, Kalman est. [µm]", ".2f"),
    ("truth_max_abs_e_tau_um", "truth max [µm]", ".2f"),
    ("prediction_deviation_percent", "pred - truth [%]", "+.1f"),
)


def _fmt(v: Any, fmt: str) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "∞" if v > 0 else "–"
        return format(v, fmt)
    return str(v)


def verdict_rows(runs: Sequence[RunResult]) -> list[list[str]]:
    """The verdict table as text cells (unescaped), one row per run."""
    rows = []
    for r in runs:
        s = r.summary()
        rows.append([_fmt(s.get(k), f) for k, _, f in VERDICT_COLUMNS])
    return rows


def verdict_text(runs: Sequence[RunResult]) -> str:
    """The verdict table as fixed-width text (what the CLI prints)."""
    head = [h for _, h, _ in VERDICT_COLUMNS]
    rows = verdict_rows(runs)
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(r) for r in rows])


def limits_text(p: Prediction) -> str:
    """The limits a prediction was judged against, as a person reads them."""
    sp = p.spec
    parts = []
    if sp.max_abs_e_tau_m is not None:
        parts.append(f"max |e_tau| <= {fmt_num(sp.max_abs_e_tau_m * 1e6)} µm")
    if sp.max_abs_e_phi_rad is not None:
        parts.append(f"max |e_phi| <= {fmt_num(sp.max_abs_e_phi_rad * 1e6)} µrad")
    if sp.rms_force_n is not None:
        parts.append(f"continuous RMS force <= {fmt_num(sp.rms_force_n)} N")
    if sp.max_saturation_s is not None:
        parts.append(f"time in saturation <= {fmt_num(sp.max_saturation_s)} s")
    text = "limits: " + ", ".join(parts or ["none"])
    if p.mc is not None:
        text += (f"; a limit fails when more than {fmt_num(p.mc.max_risk)} of the {p.mc.draws.total} draws "
                 f"({p.mc.draws.label()}) exceed it")
    return text


def _png(fig: Any, path: Path) -> str:
    """Write ``fig`` (a pyplot figure) to ``path``, close it, return the base64 PNG."""
    import matplotlib.pyplot as plt

    try:
        return _png_data(fig, path)
    finally:
        plt.close(fig)


def _pm(v: float, s: float, fmt: str = ".4g") -> str:
    return f"{v:{fmt}}" + (f" ± {s:{fmt}}" if isinstance(s, float) and math.isfinite(s) else " (σ not estimated)")


def _model_rows(model: Any) -> list[list[str]]:
    rows = []
    for name in DOFS:
        dof = model.dof(name)
        p = dof.platform
        rows.append([name, "platform", _pm(p.f_hz, p.f_hz_std), _pm(p.zeta, p.zeta_std), _pm(p.gain, p.gain_std), ""])
        for i, r in enumerate(dof.robot_pairs):
            rows.append([name, f"robot pair {i + 1} pole", _pm(r.pole_f_hz, r.pole_f_hz_std), _pm(r.pole_zeta, r.pole_zeta_std), "", ""])
            rows.append([name, f"robot pair {i + 1} zero", _pm(r.zero_f_hz, r.zero_f_hz_std), _pm(r.zero_zeta, r.zero_zeta_std), "", ""])
        rows.append([name, "delay", "", "", "", _pm(dof.delay_s * 1e3, dof.delay_s_std * 1e3) + " ms"])
    return rows


def _controller_rows(config: Any) -> list[list[str]]:
    rows = []
    for name in DOFS:
        p = config.dof(name)
        rows.append([name, f"{p.kp:.5g}", f"{p.ki:.5g}", f"{p.g:.5g}", f"{p.omega_c / (2 * math.pi):.2f}", f"{p.zeta_c:.3g}"])
    return rows


def write_report(
    directory: str | Path,
    runs: Sequence[RunResult],
    model: Any,
    config: Any,
    *,
    title: str = "ESU replay report",
    model_label: str = "",
    notes: Sequence[str] = (),
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Write ``report.html`` and the PNGs into ``directory``; returns the HTML path.

    Parameters
    ----------
    runs : sequence of RunResult
        The replayed runs (verdict table, one time and one spectrum figure each).
    model : sysid.PlantModel
        The model the predictions used (table with uncertainty and its frequency response).
    config : controller.ControllerConfig
        The controller (gains table and the loop's Bode plot).
    model_label : str
        Where the model came from (e.g. "identified from ..." or "truth plant (not identified)").
    notes : sequence of str
        Extra lines shown under the title.
    """
    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReplayError(f"cannot create the report directory {out}: {exc}") from exc
    e = html.escape
    say = progress or (lambda _m: None)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{e(title)}</h1>",
             f"<p class='note'>written {e(_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC'))}; "
             f"model: {e(model_label or getattr(getattr(model, 'provenance', None), 'method', ''))}</p>"]
    for n in notes:
        parts.append(f"<p class='note'>{e(n)}</p>")
    parts.append("<h2>Verdict</h2>")
    parts.append("<ul class='headline'>" + "".join(
        f"<li class='{'pass' if r.prediction.verdict.passed else 'fail'}'>{e(r.name)}: {e(headline(r.prediction))}</li>"
        for r in runs) + "</ul>")
    parts.append(_table([h for _, h, _ in VERDICT_COLUMNS], verdict_rows(runs), "verdict"))
    fails = [(r.name, c) for r in runs for c in r.prediction.verdict.failed]
    if fails:
        parts.append("<ul>" + "".join(f"<li>{e(n)}: {e(c)}</li>" for n, c in fails) + "</ul>")
    if runs:
        parts.append(f"<p class='note'>{e(limits_text(runs[0].prediction))}; statistics after t = "
                     f"{runs[0].prediction.spec.settle_s} s. 'true' is the tool's true error in the model; 'sensed' "
                     "is what the sensors would show (sensor noise model included). Numbers are medians over the "
                     "draws with their 5-95 % band.</p>")
    for r in runs:
        say(f"report: figures of {r.name}")
        slug = _slug(r.name)
        parts.append(f"<h2>Run {e(r.name)}</h2>")
        p = r.prediction
        parts.append(f"<p class='note'>disturbance: {e(p.summary()['disturbance_from'])}, from {e(p.disturbance.source)}; "
                     f"sensor model: σ = {p.sensor.noise_std_m * 1e6:.2f} µm, AR {e(str(p.sensor.noise_ar))}, "
                     f"q = {p.sensor.quantization_m * 1e6:.3g} µm ({e(p.sensor.source)})</p>")
        b = _png(error_time_figure(p, r.validation, title=f"{r.name}: tool error"), out / f"{slug}_error.png")
        parts.append(f"<img alt='tool error' src='data:image/png;base64,{b}'>")
        b = _png(spectra_figure(p, r.validation, title=f"{r.name}: spectra"), out / f"{slug}_spectra.png")
        parts.append(f"<img alt='spectra' src='data:image/png;base64,{b}'>")
    say("report: loop and model figures")
    parts.append("<h2>Controller and loop</h2>")
    parts.append(_table(["DOF", "kp", "ki", "g", "f_c [Hz]", "zeta_c"], _controller_rows(config)))
    b = _png(bode_figure(model, config), out / "loop_bode.png")
    parts.append(f"<img alt='loop Bode plot' src='data:image/png;base64,{b}'>")
    parts.append("<h2>Plant model</h2>")
    parts.append(_table(["DOF", "part", "f [Hz]", "zeta", "gain", "delay"], _model_rows(model)))
    b = _png(model_figure(model, label=model_label), out / "model.png")
    parts.append(f"<img alt='plant model' src='data:image/png;base64,{b}'>")
    parts.append("</body></html>")
    path = out / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
