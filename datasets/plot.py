"""Figure of a log: tool error (true where the log has a truth channel), tilt, currents, mode.

Used by ``esu plot``. Works on any ESU log (rig logs have no ``/esu/truth``: then the measured
``tau`` and ``phi`` are shown). Returns the :class:`matplotlib.figure.Figure`; the caller saves it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from esu.core.text import mpl_literal

from datasets.errors import DatasetError
from esu.core.rigconfig import rig_config

__all__ = ["plot_log", "error_traces"]


def error_traces(log: Any) -> dict[str, np.ndarray]:
    """The traces plotted: ``t`` [s], ``tau``/``phi`` (true errors, or measured DOF) and more.

    Returns a dict with ``t``, ``e_tau`` [m], ``e_phi`` [rad], ``flange_tau`` [m] and
    ``flange_phi`` [rad] (NaN without a truth channel), ``tau_meas`` [m], ``phi_meas`` [rad],
    ``i_l``, ``i_r`` [A] and ``mode``.
    """
    st = log.stabilizer
    d = rig_config(log, error=DatasetError).d_m
    t = st["t"].to_numpy()
    xl, xr = st["x_l"].to_numpy(), st["x_r"].to_numpy()
    out = {
        "t": t,
        "tau_meas": (xl + xr) / 2,  # eq. 2
        "phi_meas": (xl - xr) / d,
        "i_l": st["i_des_l"].to_numpy(),
        "i_r": st["i_des_r"].to_numpy(),
        "mode": st["mode"].to_numpy(),
    }
    if "/esu/truth" in log.topics:
        tr = log.truth_samples
        out["t_truth"] = tr["t"].to_numpy()
        for k in ("e_tau", "e_phi", "flange_tau", "flange_phi"):
            out[k] = tr[k].to_numpy()
    return out


def plot_log(log: Any, *, title: str | None = None):
    """Plot a log (a :class:`logging_io.Log`); returns the figure (4 panels, shared time axis)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if "/esu/stabilizer" not in log.topics:
        raise DatasetError(f"{log.path}: plotting needs the /esu/stabilizer channel; the log has {sorted(log.topics)}")
    tr = error_traces(log)
    mode = str(log.config.get("mode", ""))
    fig, ax = plt.subplots(4, 1, figsize=(10, 9), sharex=True, gridspec_kw={"height_ratios": [3, 3, 2, 1]})
    half_d = rig_config(log, error=DatasetError).d_m / 2
    if "e_tau" in tr:
        tt = tr["t_truth"]
        ax[0].plot(tt, -tr["flange_tau"] * 1e6, color="tab:orange", lw=0.8, label="flange (springs blocked): -flange_tau")
        ax[0].plot(tt, tr["e_tau"] * 1e6, color="tab:blue", lw=0.8, label=mpl_literal(f"true tool error e_tau ({mode})"))
        ax[1].plot(tt, -tr["flange_phi"] * half_d * 1e6, color="tab:orange", lw=0.8, label="flange: -flange_phi d/2")
        ax[1].plot(tt, tr["e_phi"] * half_d * 1e6, color="tab:blue", lw=0.8, label="true e_phi d/2")
        peak = np.max(np.abs(tr["e_tau"])) * 1e6
        ax[0].set_title(f"max |e_tau| = {peak:.1f} um, max |e_phi| = {np.max(np.abs(tr['e_phi'])) * 1e6:.1f} urad")
    else:
        ax[0].plot(tr["t"], -tr["tau_meas"] * 1e6, lw=0.8, label="-tau measured")
        ax[1].plot(tr["t"], -tr["phi_meas"] * half_d * 1e6, lw=0.8, label="-phi measured d/2")
    ax[0].axhline(20, color="k", ls=":", lw=0.8)
    ax[0].axhline(-20, color="k", ls=":", lw=0.8, label="+-20 um")
    ax[0].set_ylabel("translation error [um]")
    ax[1].set_ylabel("rotation error at the\nsensor spots [um]")
    ax[2].plot(tr["t"], tr["i_l"], lw=0.6, label="i_des_l")
    ax[2].plot(tr["t"], tr["i_r"], lw=0.6, label="i_des_r")
    ax[2].set_ylabel("current [A]")
    ax[3].step(tr["t"], tr["mode"], where="post", lw=0.8)
    ax[3].set_ylabel("mode")
    ax[3].set_xlabel("time [s]")
    for a in ax[:3]:
        a.legend(loc="upper right", fontsize=8)
        a.grid(True, alpha=0.3)
    fig.suptitle(mpl_literal(title or f"{log.config.get('scenario', log.path)}"))
    fig.tight_layout()
    return fig
