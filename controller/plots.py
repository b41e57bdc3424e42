"""Figures of the loop analysis (matplotlib, Agg backend, written to files)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from controller.config import ControllerConfig
from controller.fig4 import Fig4Case
from controller.loop import LoopResponse

__all__ = ["plot_fig4", "plot_loop"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fig4(
    cases: Sequence[Fig4Case], f_hz: np.ndarray, G: dict[str, np.ndarray], path: str | Path, *, title: str = "",
    dof: str = "tau",
) -> Path:
    """Magnitude and phase of ``tau / tau_d`` for the Fig. 4 cases (P + I without PPF drawn dashed)."""
    plt = _plt()
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(8, 6.5))
    for c in cases:
        g = G[c.name]
        style = "--" if c.name.startswith("P + I") else "-"
        label = f"{c.name}: peak {c.peak_db:.0f} dB at {c.peak_hz:.0f} Hz" + (
            "" if c.stable_implemented else " (implemented loop UNSTABLE)"
        )
        ax_m.semilogx(f_hz, 20 * np.log10(np.abs(g)), style, label=label, lw=1.2)
        ax_p.semilogx(f_hz, np.degrees(np.unwrap(np.angle(g))), style, lw=1.2)
    ax_m.set_ylabel(f"|{dof} / {dof}_d| [dB]")
    ax_m.set_ylim(-60, 70)
    ax_m.grid(True, which="both", alpha=0.3)
    ax_m.legend(fontsize=7, loc="upper left", framealpha=0.9)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_p.grid(True, which="both", alpha=0.3)
    ax_m.set_title(title or f"Closed loop {dof}/{dof}_d (continuous design loop, cf. paper Fig. 4)")
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def plot_loop(r: LoopResponse, config: ControllerConfig, path: str | Path, *, title: str = "") -> Path:
    """Loop |L| and phase, S and T, robot-motion -> error and noise -> error, Nyquist near -1."""
    plt = _plt()
    f = r.f_hz
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    a = ax[0, 0]
    a.semilogx(f, 20 * np.log10(np.abs(r.L)), label="|L|")
    a.axhline(0, color="k", lw=0.6)
    a.set_ylabel("|L| [dB]")
    a2 = a.twinx()
    a2.semilogx(f, np.degrees(np.angle(r.L)), color="tab:orange", lw=0.8, label="phase L")
    a2.axhline(-180, color="tab:orange", lw=0.5, ls=":")
    a2.axhline(180, color="tab:orange", lw=0.5, ls=":")
    a2.set_ylabel("phase L [deg]")
    a.set_title("loop transfer function L = (C_pi - C_ppf) P")
    a.grid(True, which="both", alpha=0.3)
    a = ax[0, 1]
    a.semilogx(f, 20 * np.log10(np.abs(r.S)), label="S")
    a.semilogx(f, 20 * np.log10(np.abs(r.T)), label="T = noise -> error")
    a.set_ylabel("[dB]")
    a.set_title("sensitivity and complementary sensitivity")
    a.legend(fontsize=8)
    a.grid(True, which="both", alpha=0.3)
    a = ax[1, 0]
    a.semilogx(f, 20 * np.log10(np.abs(r.robot_to_error)), label="robot motion -> tool error")
    a.set_ylabel("[dB]")
    a.set_xlabel("frequency [Hz]")
    a.set_title("transmissibility (closed loop)")
    a.legend(fontsize=8)
    a.grid(True, which="both", alpha=0.3)
    a = ax[1, 1]
    a.plot(r.L.real, r.L.imag, lw=0.8)
    a.plot([-1], [0], "r+", ms=12)
    th = np.linspace(0, 2 * np.pi, 200)
    mm = float(np.min(np.abs(1 + r.L)))
    a.plot(-1 + mm * np.cos(th), mm * np.sin(th), "r:", lw=0.8, label=f"modulus margin {mm:.3f}")
    a.set_xlim(-3, 1)
    a.set_ylim(-2, 2)
    a.set_aspect("equal")
    a.set_title("Nyquist (near -1)")
    a.legend(fontsize=8)
    a.grid(True, alpha=0.3)
    fig.suptitle(title or f"loop at {config.fs_hz:.0f} Hz, delay {config.delay_samples} sample(s)")
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p
