"""Random plants of shapes other than the ESU's (test and benchmark data for :mod:`sysid.family_fit`).

:func:`draw_foreign_plant` draws 1-4 lightly damped modes, complex zero pairs between some of them,
a random gain sign, a relative degree of 0-2 (a displacement, velocity or acceleration output, and
possibly a real pole: a drive lag or filter), one non-minimum-phase real zero and a delay of 0-3
whole samples at a sample rate of 1-10 kHz; :func:`foreign_data` excites it with white noise, a
single logarithmic sweep or a periodic multisine and adds 1-10 % white output noise.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.excitation import log_chirp, multisine
from sysid.family import FamilyModel, Structure

__all__ = ["draw_foreign_plant", "foreign_data", "z_scores", "EXCITATIONS"]

EXCITATIONS = ("white", "sweep", "multisine")


def draw_foreign_plant(rng: np.random.Generator, *, max_modes: int = 4) -> tuple[FamilyModel, tuple[float, float]]:
    """A random family member and the band [Hz] that holds its dynamics.

    Returns
    -------
    model : FamilyModel
        The truth (``cov`` zero).
    band_hz : (float, float)
    """
    fs = float(np.exp(rng.uniform(math.log(1000.0), math.log(10000.0))))
    n_modes = int(rng.integers(1, max_modes + 1))
    f_lo, f_hi = fs / 150.0, fs / 8.0
    # mode frequencies log-spaced at least 30 % apart
    while True:
        f = np.sort(np.exp(rng.uniform(math.log(f_lo), math.log(f_hi), n_modes)))
        if n_modes == 1 or np.min(f[1:] / f[:-1]) > 1.3:
            break
    zeta = rng.uniform(0.005, 0.05, n_modes)
    # complex zeros between neighbouring modes (an antiresonance), on about half of the gaps
    gaps = [k for k in range(n_modes - 1) if rng.uniform() < 0.5]
    zf = [math.sqrt(f[k] * f[k + 1]) * float(rng.uniform(0.97, 1.03)) for k in gaps]
    zz = list(rng.uniform(0.005, 0.05, len(zf)))
    n_real = int(rng.integers(0, 2))
    real_f = [float(np.exp(rng.uniform(math.log(f[0]), math.log(3.0 * f[-1]))))] if n_real else []
    rhp_f = [float(np.exp(rng.uniform(math.log(0.7 * f[-1]), math.log(2.0 * f[-1]))))]  # inside the band
    rd_target = int(rng.integers(0, 3))
    n_diff = 2 * n_modes + n_real - 2 * len(zf) - 1 - rd_target
    if n_diff < 0 or n_diff > 2:
        n_diff = int(np.clip(n_diff, 0, 2))
    st = Structure(n_modes=n_modes, n_zero_pairs=len(zf), n_real_poles=n_real, n_rhp_zeros=1, n_diff=n_diff,
                   sign=int(rng.choice([-1, 1])))
    delay = float(rng.integers(0, 4))
    th = [math.log(float(np.exp(rng.uniform(-3, 3))))]
    for a, b in zip(f, zeta):
        th += [math.log(a), math.log(b)]
    for a, b in zip(zf, zz):
        th += [math.log(a), float(b)]
    th += [math.log(x) for x in real_f] + [math.log(x) for x in rhp_f] + [delay]
    band = (0.5 * f[0], min(2.0 * f[-1], 0.4 * fs))
    return FamilyModel(st, np.asarray(th), np.zeros((len(th), len(th))), fs), band


def foreign_data(truth: FamilyModel, band_hz: tuple[float, float], kind: str, rng: np.random.Generator, *,
                 duration_s: float | None = None, noise_fraction: float | None = None):
    """Input, noisy output and the excitation description (``None`` unless periodic).

    The record holds about 200 periods of the lowest mode (at least 4 s, at most 3000 lines of
    ``1 / T`` in the excited band: the LPM FRF keeps every line); the noise is white with a
    standard deviation of ``noise_fraction`` (default drawn in 1-10 %) of the noise-free output's.
    """
    fs = truth.fs_hz
    f1 = truth.modes[0, 0]
    lo, hi = band_hz[0] * 0.8, min(band_hz[1] * 1.2, 0.45 * fs)
    # about 200 periods of the lowest mode, at most ~3000 record lines in the excited band
    T = duration_s if duration_s is not None else min(max(4.0, 200.0 / f1), 3000.0 / (hi - lo))
    if kind == "white":
        u, desc = rng.standard_normal(int(T * fs)), None
    elif kind == "sweep":
        e = log_chirp(fs, T, lo, hi)
        u, desc = e.signal, None
    elif kind == "multisine":
        period = max(20.0 / band_hz[0], 0.25)
        n_per = max(6, int(T / period))
        e = multisine(fs, period, n_per, lo, hi, phase="random", rng=rng)
        u, desc = e.signal / np.std(e.signal), e.description
    else:
        raise ValueError(f"kind must be one of {EXCITATIONS}; found {kind!r}")
    y0 = truth.simulate(u)
    frac = noise_fraction if noise_fraction is not None else float(rng.uniform(0.01, 0.10))
    y = y0 + frac * np.std(y0) * rng.standard_normal(y0.size)
    return u, y, desc


def z_scores(truth: FamilyModel, model: FamilyModel) -> list[float]:
    """``(estimate - truth) / sigma`` of the modes (f, zeta), the complex zeros (f, when as many as
    the truth's) and the right-half-plane real zero (f, when exactly one); same number of modes assumed."""
    m = model
    z = list((m.modes[:, 0] - truth.modes[:, 0]) / m.modes[:, 2]) + list(
        (m.modes[:, 1] - truth.modes[:, 1]) / m.modes[:, 3])
    if m.zero_pairs.shape == truth.zero_pairs.shape:
        z += list((m.zero_pairs[:, 0] - truth.zero_pairs[:, 0]) / m.zero_pairs[:, 2])
    rz = m.real_zeros_hz
    rz = rz[rz[:, 0] > 0]
    if rz.shape[0] == 1:
        z.append((rz[0, 0] - truth.real_zeros_hz[0, 0]) / rz[0, 1])
    return z
