"""Report figures (matplotlib, Agg backend; each function returns a Figure and never shows it)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from esu.core.dofs import DOFS
from esu.core.text import mpl_literal
from replay.metrics import fmt_num
from replay.predict import Prediction
from replay.uncertainty import draw_dof, n_parameters
from replay.validation import Validation, error_psd

__all__ = ["headline", "error_time_figure", "spectra_figure", "bode_figure", "model_figure", "envelope", "log_binned"]


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def envelope(t: np.ndarray, y: np.ndarray, n_buckets: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """Min/max envelope of a long signal (keeps every peak), ``(2 n_buckets,)`` points."""
    t = np.asarray(t)
    y = np.asarray(y)
    if y.size <= 2 * n_buckets:
        return t, y
    k = -(-y.size // n_buckets)  # ceil: the last bucket is padded with the last sample
    pad = k * n_buckets - y.size
    yb = np.r_[y, np.repeat(y[-1:], pad)].reshape(n_buckets, k)
    tb = np.r_[t, np.repeat(t[-1:], pad)].reshape(n_buckets, k)
    i_min, i_max = yb.argmin(axis=1), yb.argmax(axis=1)
    rows = np.arange(n_buckets)
    first = np.minimum(i_min, i_max)
    second = np.maximum(i_min, i_max)
    tt = np.c_[tb[rows, first], tb[rows, second]].ravel()
    yy = np.c_[yb[rows, first], yb[rows, second]].ravel()
    return tt, yy


def log_binned(f: np.ndarray, psd: np.ndarray, n_bins: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Average a PSD into log-spaced frequency bins (for plotting; drops f = 0)."""
    f, psd = np.asarray(f)[1:], np.asarray(psd)[1:]
    if f.size <= n_bins:
        return f, psd
    edges = np.logspace(np.log10(f[0]), np.log10(f[-1] * 1.0001), n_bins + 1)
    idx = np.clip(np.searchsorted(edges, f, side="right") - 1, 0, n_bins - 1)
    cnt = np.bincount(idx, minlength=n_bins)
    keep = cnt > 0
    fb = np.bincount(idx, weights=f, minlength=n_bins)[keep] / cnt[keep]
    pb = np.bincount(idx, weights=psd, minlength=n_bins)[keep] / cnt[keep]
    return fb, pb


def headline(p: Prediction) -> str:
    """The verdict and the band first: ``PASS: max |e_tau| 6.16 µm (5-95 % 5.57-7.35) vs 20 µm, P(> 20 µm) = 0``."""
    med, lo, hi = p.band("max_abs_e_tau_um")
    lim = p.spec.max_abs_e_tau_um
    text = f"{p.verdict.label.upper()}: max |e_tau| {med:.2f} µm"
    if p.mc is not None:
        text += f" (5-95 % {lo:.2f}-{hi:.2f}, {p.mc.draws.total} draws)"
    if lim is not None:
        text += f" vs {fmt_num(lim)} µm"
        if p.mc is not None:
            text += f", P(> {fmt_num(lim)} µm) = {p.mc.p_exceed('max |e_tau|'):.2g} (max risk {fmt_num(p.mc.max_risk)})"
    return text


def error_time_figure(p: Prediction, v: Validation | None = None, limit_um: float | None = None, title: str = "",
                      n_buckets: int = 600):
    """Tool error over time without and with stabilization (the paper's Figs. 5-7), verdict and band on top.

    The stabilized panel shows the Monte Carlo draws as a shaded envelope (per time bucket the max
    ``|e_tau|`` of each draw; its median and 5-95 % over the draws, mirrored to ``±``), the nominal
    draw's true error, the measured run where given, and ``±limit_um`` (default: the prediction's
    spec, ``p.spec.max_abs_e_tau_um``). Long traces are drawn as min/max envelopes of ``n_buckets``.
    """
    if limit_um is None:
        limit_um = p.spec.max_abs_e_tau_um
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5), sharex=True)
    sig, dist = p.signals, p.disturbance
    env = lambda t, y: envelope(t, y, n_buckets)  # noqa: E731
    fig.suptitle(headline(p), fontsize=10, color="tab:red" if not p.verdict.passed else "tab:green", x=0.01,
                 ha="left")
    ax = axes[0]
    ax.plot(*env(dist.t, -dist.d[:, 0] * 1e6), color="0.45", lw=0.8, label="unstabilized (robot motion at the tool)")
    ax.set_ylabel("e_tau [µm]")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(mpl_literal(title) or "tool error without and with stabilization", fontsize=10)
    ax = axes[1]
    if v is not None and v.e_truth is not None:
        ax.plot(*env(v.t_measured[: v.e_truth.size], v.e_truth * 1e6), color="k", lw=0.5, alpha=0.7,
                label="measured run, truth", zorder=2)
    elif v is not None and v.e_estimated is not None:
        ax.plot(*env(v.t_estimated, v.e_estimated * 1e6), color="tab:purple", lw=0.5, alpha=0.7,
                label="measured run, true error (Kalman estimate)", zorder=2)
    if p.mc is not None:
        t_e, med, lo, hi = p.mc.envelope_band()
        ax.fill_between(t_e, -hi, hi, color="tab:blue", alpha=0.25, lw=0, zorder=3,
                        label=f"{p.mc.draws.total} draws: 5-95 % of the max |e_tau| per {1e3 * (t_e[1] - t_e[0]):.0f} ms")
        ax.fill_between(t_e, -lo, lo, color="white", alpha=0.5, lw=0, zorder=3)
        ax.plot(t_e, med, color="tab:blue", lw=0.9, zorder=4, label="median over the draws", gid="median+")
        ax.plot(t_e, -med, color="tab:blue", lw=0.9, zorder=4, gid="median-")
    else:
        ax.plot(*env(sig.t, -sig.y_true[:, 0] * 1e6), color="tab:blue", lw=0.6, label="predicted, true tool error")
    if limit_um:
        for s in (-1, 1):
            ax.axhline(s * limit_um, color="tab:red", ls="--", lw=0.9,
                       label=f"±{fmt_num(limit_um)} µm limit" if s > 0 else None, gid=f"limit{'+' if s > 0 else '-'}")
    ax.axvline(p.spec.settle_s, color="0.6", ls=":", lw=0.8)
    ax.set_ylabel("e_tau stabilized [µm]")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    ax = axes[2]
    ax.plot(*env(sig.t, -sig.y_meas[:, 1] * 1e6), color="tab:cyan", lw=0.6, alpha=0.8, label="predicted, sensors")
    ax.plot(*env(sig.t, -sig.y_true[:, 1] * 1e6), color="tab:blue", lw=0.8, label="predicted, true")
    ax.set_ylabel("e_phi stabilized [µrad]")
    ax.set_xlabel("t [s]")
    ax.legend(loc="upper right", fontsize=8)
    for a in axes:
        a.grid(True, alpha=0.3)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.06, hspace=0.12)  # fixed: no layout pass
    return fig


def spectra_figure(p: Prediction, v: Validation | None = None, title: str = ""):
    """Amplitude spectral densities of the tool error, unstabilized and stabilized."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4.8))
    fig.subplots_adjust(left=0.08, right=0.98, top=0.92, bottom=0.11)  # fixed: no layout pass
    fs = p.disturbance.fs_hz
    keep = p.signals.t >= p.spec.settle_s
    curves = [("unstabilized", -p.disturbance.d[keep, 0], "0.45"),
              ("predicted true", -p.signals.y_true[keep, 0], "tab:blue"),
              ("predicted sensed", -p.signals.y_meas[keep, 0], "tab:cyan")]
    for label, e, color in curves:
        f, psd = log_binned(*error_psd(e, fs))
        ax.loglog(f, np.sqrt(psd) * 1e6, color=color, lw=0.9, label=label)
    if v is not None:
        f, psd = log_binned(v.f_hz, v.psd_measured_sensed)
        ax.loglog(f, np.sqrt(psd) * 1e6, color="tab:orange", lw=0.8, label="measured sensed")
        if v.psd_truth is not None:
            f, psd = log_binned(v.f_hz, v.psd_truth)
            ax.loglog(f, np.sqrt(psd) * 1e6, color="k", lw=0.8, label="measured truth")
    ax.set_xlabel("f [Hz]")
    ax.set_ylabel("ASD of e_tau [µm/√Hz] (log-binned)")
    ax.set_title(mpl_literal(title) or "spectra of the tool error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def bode_figure(model: Any, config: Any, title: str = ""):
    """Closed-loop ``tau_d -> tau`` (Fig. 4), loop gain and sensitivity of the translational DOF."""
    from controller.loop import loop_response, loop_spec

    plt = _plt()
    f = np.logspace(0, math.log10(0.45 * config.fs_hz), 800)
    r = loop_response(loop_spec(model.tau, config, "tau"), f)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    a1.loglog(f, np.abs(r.P) * np.abs(1.0 / r.P[0]), color="0.5", lw=0.9, label="plant P / P(0)")
    a1.loglog(f, np.abs(r.G), color="tab:blue", lw=1.0, label="closed loop G = tau/tau_d")
    a1.loglog(f, np.abs(r.L), color="tab:green", lw=0.8, label="loop gain L")
    a1.loglog(f, np.abs(r.S), color="tab:red", lw=0.8, label="sensitivity S")
    a1.set_ylabel("magnitude")
    a1.legend(fontsize=8)
    a1.set_title(mpl_literal(title) or "loop of the translational DOF (cf. paper Fig. 4)")
    a2.semilogx(f, np.degrees(np.unwrap(np.angle(r.G))), color="tab:blue", lw=1.0, label="G")
    a2.semilogx(f, np.degrees(np.unwrap(np.angle(r.P))), color="0.5", lw=0.9, label="P")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("f [Hz]")
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def model_figure(model: Any, label: str = "", n_draws: int = 30, seed: int = 0):
    """Frequency responses of both DOF of the plant model with a ±1 sigma band from its uncertainty."""
    plt = _plt()
    rng = np.random.default_rng(seed)
    f = np.logspace(0, math.log10(500.0), 600)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3))
    for ax, name, unit in zip(axes, DOFS, ("m/N", "rad/(N m)")):
        dof = model.dof(name)
        draws = []
        for _ in range(n_draws):
            try:
                draws.append(np.abs(draw_dof(dof, rng.standard_normal(n_parameters(dof))).frequency_response(f)))
            except Exception:  # noqa: BLE001 - an invalid draw (e.g. zero crossing) is skipped
                continue
        if draws:
            D = np.array(draws)
            lo, hi = np.percentile(D, [16, 84], axis=0)
            ax.fill_between(f, lo, hi, color="tab:blue", alpha=0.25, lw=0, label="±1σ (parameter draws)")
        ax.loglog(f, np.abs(dof.frequency_response(f)), color="tab:blue", lw=1.0, label="model")
        ax.set_title(f"{name}: |P| [{unit}]")
        ax.set_xlabel("f [Hz]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(mpl_literal(label) or "plant model")
    fig.tight_layout()
    return fig
