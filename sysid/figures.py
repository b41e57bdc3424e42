"""Figures of an identification (matplotlib ``Figure`` objects; the caller saves them).

No pyplot state is touched: figures are created with ``matplotlib.figure.Figure`` directly.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.identify import DofIdentifier
from sysid.ml import model_response

__all__ = ["bode_figure", "coherence_figure", "stabilization_figure", "validation_figure", "modes_table"]


def _fig(nrows: int = 1, height: float = 4.0):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, height * nrows / 1.5 if nrows > 1 else height), layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def fit_band(idf: DofIdentifier, f_hz: np.ndarray, *, n_draws: int = 200, seed: int = 0):
    """2.5 / 97.5 % percentiles of ``|P|`` and phase [deg] from parameter draws ``N(theta, cov)``."""
    fit = idf.fits_[idf.order_]
    dt = 1.0 / idf.frf_.fs_hz
    rng = np.random.default_rng(seed)
    cov = np.nan_to_num(fit.cov)
    draws = rng.multivariate_normal(fit.theta, cov, size=n_draws, method="svd")
    H = np.array([model_response(th, f_hz, dt) for th in draws])
    mag = np.abs(H)
    ph = np.degrees(np.unwrap(np.angle(H), axis=1))
    return np.percentile(mag, [2.5, 97.5], axis=0), np.percentile(ph, [2.5, 97.5], axis=0)


def bode_figure(idf: DofIdentifier, *, title: str = "", unit: str = "m/N"):
    """Bode plot: measured FRF with ±2 sigma bars, the fitted model and its 95 % confidence band.

    For ``lpm`` FRFs the points are the local polynomial estimates on disjoint windows
    (``Frf.smooth``): the fitted lines themselves scatter like single-record spectra.
    """
    frf = idf.frf_.smooth if idf.frf_.smooth is not None else idf.frf_
    fit = idf.fits_[idf.order_]
    f = np.geomspace(frf.f_hz.min(), frf.f_hz.max(), 800)
    H = model_response(fit.theta, f, 1.0 / frf.fs_hz)
    (mlo, mhi), (plo, phi_) = fit_band(idf, f)
    fig, (a1, a2) = _fig(2)
    sd = frf.std
    a1.errorbar(frf.f_hz, np.abs(frf.H), yerr=2 * sd, fmt=".", ms=3, lw=0.6, color="0.35", label="data ±2σ")
    a1.fill_between(f, mlo, mhi, color="C1", alpha=0.35, label="fit 95 % band")
    a1.plot(f, np.abs(H), "C1", lw=1.2, label=f"fit ({idf.order_} robot pair(s))")
    a1.set_yscale("log")
    a1.set_ylabel(f"|P| [{unit}]")
    a1.legend(loc="best", fontsize=8)
    a1.grid(True, which="both", alpha=0.3)
    ph_data = np.degrees(np.unwrap(np.angle(frf.H)))
    ph_fit = np.degrees(np.unwrap(np.angle(H)))
    shift = 360.0 * np.round((ph_data[0] - np.interp(frf.f_hz[0], f, ph_fit)) / 360.0)
    a2.plot(frf.f_hz, ph_data - shift, ".", ms=3, color="0.35")
    a2.fill_between(f, plo, phi_, color="C1", alpha=0.35)
    a2.plot(f, ph_fit, "C1", lw=1.2)
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [Hz]")
    a2.set_xscale("log")
    a2.grid(True, which="both", alpha=0.3)
    fig.suptitle(title or f"FRF ({idf.estimator_}) and fit")
    return fig


def coherence_figure(idf: DofIdentifier, *, title: str = ""):
    """Coherence (or its periodic-SNR equivalent) over the fit band, with the warning threshold."""
    frf = idf.frf_
    fig, (ax,) = _fig(1, 3.0)
    ax.plot(frf.f_hz, frf.coherence, ".-", ms=3, lw=0.6)
    ax.axhline(idf.min_coherence, color="C3", ls="--", lw=0.8, label=f"threshold {idf.min_coherence}")
    ax.set_xscale("log")
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("coherence" if not frf.method.endswith("periodic") else "coherence (|Y|²/(|Y|²+σ²_Y))")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title or "coherence")
    return fig


def stabilization_figure(idf: DofIdentifier, *, title: str = ""):
    """Stabilization diagram: pole frequencies per model order (filled = stable), the FRF magnitude behind."""
    sd = idf.stabilization_
    fig, (ax,) = _fig(1, 3.5)
    for n, m, st in zip(sd.orders, sd.modes, sd.stable):
        if m.size:
            ax.plot(m[~st, 0], np.full((~st).sum(), n), "o", mfc="none", color="C0", ms=5)
            ax.plot(m[st, 0], np.full(st.sum(), n), "o", color="C2", ms=5)
    m = idf.model_
    for f in [m.platform.f_hz] + [p.pole_f_hz for p in m.robot_pairs]:
        ax.axvline(f, color="C1", lw=0.8, ls="--")
    for p in m.robot_pairs:
        ax.axvline(p.zero_f_hz, color="C4", lw=0.8, ls=":")
    ax2 = ax.twinx()
    ax2.plot(idf.frf_.f_hz, np.abs(idf.frf_.H), color="0.7", lw=0.8)
    ax2.set_yscale("log")
    ax2.set_yticks([])
    ax.set_xscale("log")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("model order (denominator degree)")
    ax.set_title(title or "stabilization diagram (filled: stable in f and ζ; dashed: chosen poles, dotted: zeros)")
    ax.grid(True, which="both", alpha=0.3)
    return fig


def validation_figure(idf: DofIdentifier, *, title: str = ""):
    """Residual autocorrelation and input-residual cross-correlation with the 99 % band."""
    v = idf.validation_
    fig, (a1, a2) = _fig(2, 3.5)
    if v is None:
        a1.text(0.5, 0.5, "no held-out data", ha="center", transform=a1.transAxes)
        return fig
    for ax, x, r, name, b in ((a1, v.lags, v.autocorr, "residual autocorrelation", v.band),
                              (a2, v.xlags, v.crosscorr, "input x residual cross-correlation", v.band_cross)):
        ax.stem(x, r, basefmt=" ", markerfmt=".")
        ax.axhspan(-b, b, color="C2", alpha=0.2, label="99 % band")
        ax.set_ylabel(name, fontsize=8)
        ax.grid(True, alpha=0.3)
    a2.set_xlabel("lag [decimated samples]")
    a1.legend(fontsize=8)
    fig.suptitle(title or f"validation on held-out data: NRMSE {v.nrmse_percent:.2f} % (fit {v.fit_percent:.1f} %)")
    return fig


def _pm(x: float, s: float, digits: int = 4) -> str:
    return f"{x:.{digits}g} ± {s:.2g}" if math.isfinite(s) else f"{x:.{digits}g}"


def modes_table(models: dict) -> str:
    """Markdown table of the modes with 1-sigma uncertainty; ``models`` maps a label to a DofModel."""
    rows = ["| DOF | mode | f [Hz] | ζ [-] |", "|---|---|---|---|"]
    for label, m in models.items():
        p = m.platform
        rows.append(f"| {label} | platform | {_pm(p.f_hz, p.f_hz_std, 6)} | {_pm(p.zeta, p.zeta_std)} |")
        for i, r in enumerate(m.robot_pairs):
            rows.append(f"| {label} | robot pair {i + 1} pole | {_pm(r.pole_f_hz, r.pole_f_hz_std, 5)} | "
                        f"{_pm(r.pole_zeta, r.pole_zeta_std)} |")
            rows.append(f"| {label} | robot pair {i + 1} zero | {_pm(r.zero_f_hz, r.zero_f_hz_std, 5)} | "
                        f"{_pm(r.zero_zeta, r.zero_zeta_std)} |")
    return "\n".join(rows) + "\n"
