"""The paper's Fig. 4 cases for a plant and a design, and a compact loop summary.

Fig. 4 shows ``G = tau / tau_d`` of the translational DOF for: a P controller with very low
gain (the 22 Hz platform mode and the robot's pole-zero pair near 14 Hz visible), a high P gain
(resonance pushed to ~120 Hz, very high peak), PPF added (peak damped), and PPF + PI (the final
loop). Like the paper, the curves are the continuous, delay-free design loop; each case also
states whether the loop as implemented (discrete, ZOH, computation delay) is stable. The
P + I case without PPF is listed too (the paper: unstable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.config import ControllerConfig, DofControllerParams
from controller.loop import LoopSpec, closed_loop_poles, loop_response, loop_spec, margins, noise_rms_gain
from controller.response import PlantLike, plant_response

__all__ = ["Fig4Case", "fig4_cases", "loop_summary"]


@dataclass(frozen=True)
class Fig4Case:
    """One curve of Fig. 4: gains, stability (design loop / implemented loop) and the |G| peak."""

    name: str
    params: DofControllerParams
    stable_design: bool
    stable_implemented: bool
    peak_hz: float
    peak_db: float


def fig4_cases(
    plant: PlantLike, config: ControllerConfig, dof: str = "tau", *, low_gain_fraction: float = 0.05,
    f_hz: np.ndarray | None = None,
) -> tuple[tuple[Fig4Case, ...], np.ndarray, dict[str, np.ndarray]]:
    """Cases, frequency grid [Hz] and ``G`` per case name (complex arrays) for ``dof``.

    ``low_gain_fraction`` sets the low P gain as a fraction of the plant's static stiffness ``1/P(0)``.
    """
    p = config.dof(dof)
    k = 1.0 / float(plant_response(plant, np.array([0.0]))[0].real)
    cases = {
        "low P": DofControllerParams(kp=low_gain_fraction * k),
        "high P": DofControllerParams(kp=p.kp),
        "P + I (no PPF)": DofControllerParams(kp=p.kp, ki=p.ki),
        "P + PPF": p.replace(ki=0.0),
        "PPF + PI (final)": p,
    }
    f = np.logspace(0, math.log10(0.45 * config.fs_hz), 4000) if f_hz is None else np.asarray(f_hz, dtype=float)
    out, G = [], {}
    for name, cp in cases.items():
        design = LoopSpec(plant, cp, fs_hz=None, delay_samples=0, controller_fs_hz=config.fs_hz)
        implemented = loop_spec(plant, config.replace(**{dof: cp}), dof)
        g = loop_response(design, f).G
        i = int(np.argmax(np.abs(g)))
        G[name] = g
        out.append(
            Fig4Case(
                name=name,
                params=cp,
                stable_design=closed_loop_poles(design).stable,
                stable_implemented=closed_loop_poles(implemented).stable,
                peak_hz=float(f[i]),
                peak_db=float(20 * np.log10(np.abs(g[i]))),
            )
        )
    return tuple(out), f, G


def loop_summary(plant: PlantLike, config: ControllerConfig, dof: str = "tau") -> dict:
    """Margins, resonant closed-loop poles (implemented and continuous loop) and, for the implemented
    loop, ``noise_rms_gain`` = error RMS per RMS of white noise on the measured DOF (JSON-ready)."""
    res = {}
    for label, discrete in (("implemented", True), ("continuous", False)):
        spec = loop_spec(plant, config, dof, discrete=discrete)
        m = margins(spec)
        poles = closed_loop_poles(spec).resonances(0.5, 0.5 * config.fs_hz)
        res[label] = {
            "margins": m,
            "noise_rms_gain": noise_rms_gain(spec) if discrete else None,
            "poles": [
                {"f_hz": float(f), "zeta": float(z)} for f, z in sorted(zip(poles.f_hz, poles.zeta))
            ],
        }
    return res
