"""Random plant models from an identified model's uncertainty (the Monte Carlo's plant draws).

Every identified quantity of a :class:`sysid.PlantModel` carries a standard deviation (``*_std``;
NaN where it was not estimated). A plant draw replaces each value ``v`` with standard deviation
``s`` by ``v + s z``, ``z ~ N(0, 1)`` independent (the model stores no correlations), drawn in a
fixed order (tau then phi; platform ``f_hz, zeta, gain``; each robot pair ``pole_f_hz, pole_zeta,
zero_f_hz, zero_zeta``; the delay) so the same generator gives the same plant. Frequencies, damping
ratios and gains that a draw would push to or below zero are reflected (``|v + s z|``, floored at
1e-6 of ``v``); a delay is floored at 0.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = ["has_uncertainty", "draw_plant", "draw_dof", "n_parameters"]

_PLATFORM = ("f_hz", "zeta", "gain")
_PAIR = ("pole_f_hz", "pole_zeta", "zero_f_hz", "zero_zeta")


def _std(obj: Any, name: str) -> float:
    s = getattr(obj, name + "_std", float("nan"))
    return float(s) if isinstance(s, (int, float)) and math.isfinite(s) and s > 0 else 0.0


def has_uncertainty(model: Any) -> bool:
    """True when any parameter of either DOF has a finite standard deviation > 0."""
    for dof in (model.tau, model.phi):
        if any(_std(dof.platform, n) for n in _PLATFORM) or _std(dof, "delay_s"):
            return True
        if any(_std(r, n) for r in dof.robot_pairs for n in _PAIR):
            return True
    return False


def _jitter(obj: Any, names: tuple[str, ...], z: np.ndarray, i: int) -> tuple[Any, int]:
    changes = {}
    for name in names:
        v, s = float(getattr(obj, name)), _std(obj, name)
        zi = float(z[i])
        i += 1
        if s > 0:
            changes[name] = max(abs(v + s * zi), 1e-6 * abs(v))
    return (dataclasses.replace(obj, **changes) if changes else obj), i


def draw_dof(dof: Any, z: np.ndarray) -> Any:
    """One DOF with its parameters moved by ``std * z`` (``z`` standard normals, one per parameter
    in the module's order; see :func:`n_parameters`)."""
    platform, i = _jitter(dof.platform, _PLATFORM, z, 0)
    pairs = []
    for r in dof.robot_pairs:
        r2, i = _jitter(r, _PAIR, z, i)
        pairs.append(r2)
    delay = dof.delay_s
    s = _std(dof, "delay_s")
    if s > 0:
        delay = max(0.0, dof.delay_s + s * float(z[i]))
    return dataclasses.replace(dof, platform=platform, robot_pairs=tuple(pairs), delay_s=delay)


def n_parameters(dof: Any) -> int:
    """Number of standard normals a draw of ``dof`` takes."""
    return len(_PLATFORM) + len(_PAIR) * len(dof.robot_pairs) + 1


def draw_plant(model: Any, rng: np.random.Generator) -> Any:
    """A random :class:`sysid.PlantModel` from ``model``'s parameter standard deviations."""
    zt = rng.standard_normal(n_parameters(model.tau))
    zp = rng.standard_normal(n_parameters(model.phi))
    return dataclasses.replace(model, tau=draw_dof(model.tau, zt), phi=draw_dof(model.phi, zp))
