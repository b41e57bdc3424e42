"""Robustness map: stabilized mass x robot modal mass -> unstable / fail / pass, with the margins.

Each cell is the sampled loop of one DOF (``controller.margins``) on a two-mass plant
(:func:`esu.core.plant.two_mass_dof`): the platform of mass ``m`` on its springs, against a robot
mode of modal mass ``M`` and frequency ``robot_f_hz``. ``same_springs=True`` (default) keeps the
springs of the design mass (platform frequency ``f_platform_hz sqrt(design_mass / m)``), as when a
heavier tool is mounted on the same unit; ``False`` keeps the frequency (springs scaled with the
mass). ``scale_gains=True`` scales ``kp, ki, g`` by ``m / design_mass`` (a design retuned to the
mass); by default the controller is used as it is.

A cell is ``unstable`` (closed-loop poles), ``fail`` (stable, but a margin below the tuning
constraint: gain margin, phase margin, modulus margin) or ``pass``.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

__all__ = ["robustness_map", "robustness_figure"]


def robustness_map(
    config: Any,
    masses_kg: Sequence[float],
    robot_masses_kg: Sequence[float],
    *,
    design_mass_kg: float = 0.2,
    f_platform_hz: float = 22.0,
    zeta_platform: float = 0.005,
    robot_f_hz: float = 14.0,
    robot_zeta: float = 0.02,
    dof: str = "tau",
    same_springs: bool = True,
    scale_gains: bool = False,
    min_gain_margin_db: float | None = None,
    min_phase_margin_deg: float | None = None,
    min_modulus_margin: float | None = None,
    n_grid: int = 3000,
) -> Any:
    """The map as a tidy table (pandas), one row per ``(mass_kg, robot_mass_kg)``.

    Parameters
    ----------
    config : controller.ControllerConfig
    masses_kg, robot_masses_kg : sequences of float > 0
        Stabilized masses and robot modal masses [kg] (for ``dof="phi"`` read inertias [kg m^2]).
    design_mass_kg : float
        The mass the springs (and, with ``scale_gains``, the gains) were designed for [kg].
    min_gain_margin_db, min_phase_margin_deg, min_modulus_margin : float, optional
        Pass thresholds; default the tuning constraints (``controller.TuningOptions``).

    Returns
    -------
    pandas.DataFrame
        ``mass_kg, robot_mass_kg, f_platform_hz, stable, gain_margin_db, phase_margin_deg,
        modulus_margin, status``.
    """
    import pandas as pd

    from controller.loop import LoopSpec, margins
    from controller.robustness import scale_params
    from controller.tuning import TuningOptions
    from esu.core.plant import two_mass_dof
    from esu.workflows.sweep.errors import StudyError

    o = TuningOptions()
    gm_min = o.min_gain_margin_db if min_gain_margin_db is None else float(min_gain_margin_db)
    pm_min = o.min_phase_margin_deg if min_phase_margin_deg is None else float(min_phase_margin_deg)
    mm_min = o.min_modulus_margin if min_modulus_margin is None else float(min_modulus_margin)
    for name, vals in (("masses_kg", masses_kg), ("robot_masses_kg", robot_masses_kg)):
        if len(vals) == 0 or not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in vals):
            raise StudyError(f"{name} must be a non-empty list of finite masses > 0 kg; found {list(vals)!r}")
    if not design_mass_kg > 0:
        raise StudyError(f"design_mass_kg must be > 0; found {design_mass_kg!r}")
    base = config.dof(dof)
    rows = []
    for m in masses_kg:
        f_p = f_platform_hz * math.sqrt(design_mass_kg / m) if same_springs else f_platform_hz
        p = scale_params(base, m / design_mass_kg) if scale_gains else base
        for M in robot_masses_kg:
            plant = two_mass_dof(m=m, f_platform_hz=f_p, zeta_platform=zeta_platform, M=M, f_robot_hz=robot_f_hz,
                                 zeta_robot=robot_zeta)
            mg = margins(LoopSpec(plant, p, config.fs_hz, config.delay_samples, config.discretization, config.fs_hz),
                         n_grid=n_grid)
            ok = mg.gain_margin_db >= gm_min and abs(mg.phase_margin_deg) >= pm_min and mg.modulus_margin >= mm_min
            status = "unstable" if not mg.stable else ("pass" if ok else "fail")
            rows.append({"mass_kg": float(m), "robot_mass_kg": float(M), "f_platform_hz": float(f_p),
                         "stable": bool(mg.stable), "gain_margin_db": float(mg.gain_margin_db),
                         "phase_margin_deg": float(mg.phase_margin_deg), "modulus_margin": float(mg.modulus_margin),
                         "status": status})
    return pd.DataFrame(rows)


def robustness_figure(table: Any, path: str, *, title: str = "") -> str:
    """The map as a PNG: status colour per cell, modulus margin written in each stable cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ms = np.sort(table["mass_kg"].unique())
    Ms = np.sort(table["robot_mass_kg"].unique())
    code = {"unstable": 0, "fail": 1, "pass": 2}
    grid = np.full((Ms.size, ms.size), np.nan)
    fig, ax = plt.subplots(figsize=(1.0 + 0.8 * ms.size, 1.0 + 0.6 * Ms.size))
    for r in table.itertuples():
        i, j = int(np.searchsorted(Ms, r.robot_mass_kg)), int(np.searchsorted(ms, r.mass_kg))
        grid[i, j] = code[r.status]
        ax.text(j, i, f"{r.modulus_margin:.2f}" if r.stable else "unst.", ha="center", va="center", fontsize=7)
    cmap = matplotlib.colors.ListedColormap(["#d9534f", "#f0ad4e", "#5cb85c"])
    ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=2.5, origin="lower", aspect="auto")
    ax.set_xticks(range(ms.size), [f"{v:g}" for v in ms])
    ax.set_yticks(range(Ms.size), [f"{v:g}" for v in Ms])
    ax.set_xlabel("stabilized mass [kg]")
    ax.set_ylabel("robot modal mass [kg]")
    ax.set_title(title or "red: unstable, orange: margins below the constraints, green: pass (modulus margin)",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)
