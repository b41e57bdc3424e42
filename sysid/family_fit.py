"""Structure and order of a plant of any shape chosen by the data: SK starts -> ML fits -> BIC.

For every derivative order ``n_diff`` (0, 1, 2), delay guess (0..3 samples) and rational degree,
a Sanathanan-Koerner fit of ``H / (j w)^n_diff`` (delay and half sample removed) proposes poles
and zeros; its roots are sorted into a :class:`sysid.family.Structure` (modes, complex zero pairs,
real poles, real zeros in either half plane, gain sign from a weighted least-squares gain). Each
distinct structure (the proposal with the lowest SK cost) is refined by the maximum-likelihood
fit of :func:`sysid.ml.ml_solve` on the exact ZOH response; the member with the lowest BIC
(``-2 ln L + p ln(2 n_lines)``) is chosen. A mode whose pole is cancelled by a zero pair within
3 sigma, or whose damping hits the bound, is reported; the caller checks the choice against the
time data (:func:`sysid.siso.identify_siso`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sysid.errors import SysidError
from sysid.family import FamilyModel, Structure, family_response_jac
from sysid.frf import Frf
from sysid.ml import ml_solve
from sysid.rational import sk_fit

__all__ = ["FamilyFit", "FamilyChoice", "fit_member", "choose_member", "structure_starts", "cancelling_pair"]

TWO_PI = 2.0 * math.pi
#: SK fits see at most this many lines (start values only; the ML fit uses every line)
SK_MAX_LINES = 300
#: screened structures refined to convergence
N_REFINE = 3


@dataclass(frozen=True, eq=False)
class FamilyFit:
    """One ML-fitted member: the model, ``chi2``/``dof``/BIC and convergence."""

    model: FamilyModel
    chi2: float
    deviance: float
    dof: int
    n_lines: int
    success: bool
    sum_r: float

    @property
    def reduced_chi2(self) -> float:
        """``chi2 / dof``."""
        return self.chi2 / max(self.dof, 1)

    @property
    def bic(self) -> float:
        """``-2 ln L + p ln(2 n_lines)`` (free parameters only)."""
        p = int(np.sum(np.isfinite(np.diag(self.model.cov))))
        return self.deviance + p * math.log(2 * self.n_lines)


@dataclass(frozen=True, eq=False)
class FamilyChoice:
    """Result of :func:`choose_member`: every fitted structure, the chosen one and why."""

    fits: dict[Structure, FamilyFit]
    chosen: Structure
    reason: str
    notes: tuple[str, ...] = field(default=())

    @property
    def model(self) -> FamilyModel:
        """The chosen member."""
        return self.fits[self.chosen].model

    @property
    def fit(self) -> FamilyFit:
        """The chosen member's fit statistics."""
        return self.fits[self.chosen]


def _bounds(st: Structure, f_lo: float, f_hi: float, fs_hz: float, max_delay: float) -> tuple[np.ndarray, np.ndarray]:
    n = st.n_params
    lo, hi = np.full(n, -40.0), np.full(n, 40.0)
    sl = st.slices()
    nyq = 0.5 * fs_hz
    # a lightly damped mode is only identifiable in (or near) the band: outside it an undamped
    # "mode" fitted to the band's edge would ring in any simulation
    for c in range(sl["modes"].start, sl["modes"].stop, 2):
        lo[c], hi[c] = math.log(0.5 * f_lo), math.log(min(2.0 * f_hi, 0.999 * nyq))
        lo[c + 1], hi[c + 1] = math.log(1e-4), math.log(2.0)
    for c in range(sl["zero_pairs"].start, sl["zero_pairs"].stop, 2):
        lo[c], hi[c] = math.log(0.1 * f_lo), math.log(min(10.0 * f_hi, 0.999 * nyq))
        lo[c + 1], hi[c + 1] = -2.0, 2.0
    for name in ("real_poles", "lhp_zeros", "rhp_zeros"):
        for c in range(sl[name].start, sl[name].stop):
            lo[c], hi[c] = math.log(0.01 * f_lo), math.log(100.0 * fs_hz)
    lo[-1], hi[-1] = -0.5, max_delay
    return lo, hi


def fit_member(frf: Frf, st: Structure, theta0: np.ndarray, *, fit_delay: bool = True,
               max_delay_samples: float = 20.0, screen: bool = False) -> FamilyFit:
    """ML fit of structure ``st`` from ``theta0`` (layout of :class:`sysid.family.Structure`).

    ``screen``: a short fit (at most 40 evaluations, Gaussian likelihood only) to rank structures.
    """
    dt = 1.0 / frf.fs_hz
    lo, hi = _bounds(st, float(frf.f_hz.min()), float(frf.f_hz.max()), frf.fs_hz, max_delay_samples)
    if screen:
        frf = replace(frf, var_dof=math.inf)
    try:
        sol = ml_solve(frf, lambda th, f, jac: family_response_jac(st, th, f, dt, jac=jac),
                       np.asarray(theta0, float), lo, hi, fit_delay=fit_delay, what=f"ML fit of {st.label}",
                       tol=1e-8 if screen else 1e-10, max_nfev=40 if screen else 200)
    except (ValueError, np.linalg.LinAlgError) as exc:  # a start on a degenerate (non-finite) response
        raise SysidError(f"ML fit of {st.label} failed: {exc}") from exc
    nu = sol.var_dof
    dev = sol.chi2 * (1.0 if math.isinf(nu) else (nu + 2.0) / nu)
    return FamilyFit(FamilyModel(st, sol.theta, sol.cov, frf.fs_hz), sol.chi2, dev, sol.dof, sol.n_lines,
                     sol.success, sol.sum_r)


def _theta_from_roots(poles: np.ndarray, zeros: np.ndarray, n_diff: int, delay: float, f_lo: float, f_hi: float
                      ) -> tuple[Structure, list[float]] | None:
    """Sort continuous roots [rad/s] into a structure and its parameters (gain placeholder ``ln K = 0``)."""
    modes, reals = [], []
    for p in poles:
        if p.real >= 0:
            return None  # unstable start: rejected
        f = abs(p) / TWO_PI
        if p.imag > 1e-9 * abs(p):
            if not (0.3 * f_lo <= f <= 3.0 * f_hi):
                return None
            modes.append((math.log(f), math.log(min(max(-p.real / abs(p), 1e-4), 0.95))))
        elif abs(p.imag) <= 1e-9 * abs(p):
            reals.append(math.log(max(f, 1e-3 * f_lo)))
    zpairs, lhp, rhp = [], [], []
    for z in zeros:
        f = abs(z) / TWO_PI
        if z.imag > 1e-9 * max(abs(z), 1.0):
            if 0.3 * f_lo <= f <= 3.0 * f_hi:
                zpairs.append((math.log(f), min(max(-z.real / abs(z), -0.95), 0.95)))
        elif abs(z.imag) <= 1e-9 * max(abs(z), 1.0):
            if f < f_lo / 30.0 or f > 30.0 * f_hi:
                continue  # a zero at the origin belongs to n_diff, one far above the band to the gain
            (rhp if z.real > 0 else lhp).append(math.log(f))
    try:
        st = Structure(n_modes=len(modes), n_zero_pairs=len(zpairs), n_real_poles=len(reals),
                       n_lhp_zeros=len(lhp), n_rhp_zeros=len(rhp), n_diff=n_diff, sign=1)
    except SysidError:
        return None
    th = [0.0] + [x for m in sorted(modes) for x in m] + [x for z in sorted(zpairs) for x in z] \
        + sorted(reals) + sorted(lhp) + sorted(rhp) + [float(delay)]
    return st, th


def _with_gain(frf: Frf, st: Structure, th: list[float]) -> tuple[Structure, np.ndarray]:
    """Weighted least-squares gain (and hence sign) for the shape ``th``."""
    theta = np.asarray(th, float)
    theta[0] = 0.0
    G = family_response_jac(st, theta, frf.f_hz, 1.0 / frf.fs_hz, jac=False)[0]
    w = 1.0 / frf.var
    K = float(np.real(np.sum(w * np.conj(G) * frf.H)) / max(np.sum(w * np.abs(G) ** 2), 1e-300))
    if K == 0 or not math.isfinite(K):
        K = 1.0
    theta[0] = math.log(abs(K))
    return Structure(st.n_modes, st.n_zero_pairs, st.n_real_poles, st.n_lhp_zeros, st.n_rhp_zeros, st.n_diff,
                     1 if K > 0 else -1), theta


def structure_starts(frf: Frf, *, max_modes: int = 4, max_real_poles: int = 2, n_diffs=(-1, 0, 1, 2),
                     delays=(0.0, 1.0, 2.0, 3.0), max_relative_degree: int = 3) -> dict[Structure, tuple[float, np.ndarray]]:
    """Start values per structure from SK fits: ``{structure: (SK cost, theta0)}`` (lowest cost kept)."""
    idx = np.unique(np.linspace(0, frf.f_hz.size - 1, min(frf.f_hz.size, SK_MAX_LINES)).round().astype(int))
    f, H = frf.f_hz[idx], frf.H[idx]
    w0 = 1.0 / np.sqrt(frf.var[idx])
    s = 2j * math.pi * f
    lo, hi = float(frf.f_hz.min()), float(frf.f_hz.max())
    best: dict[Structure, tuple[float, list[float]]] = {}

    def sk(Hc: np.ndarray, w: np.ndarray, n_num: int, n_den: int):
        try:
            return sk_fit(f, Hc, n_num, n_den, weight=w, n_iter=8)
        except (SysidError, np.linalg.LinAlgError):
            return None

    n_top = 2 * max_modes + max_real_poles
    for nd in n_diffs:
        base = H / s**nd
        w = w0 * np.abs(s) ** nd
        # the delay guess: the one whose high-order fit leaves the lowest cost
        if len(delays) > 1:
            costs = []
            for d in delays:
                fit = sk(base * np.exp(s * (d + 0.5) / frf.fs_hz), w, max(n_top - nd - 1, 0), n_top)
                costs.append(fit.cost if fit is not None else math.inf)
            d_use = [delays[int(np.argmin(costs))]]
        else:
            d_use = list(delays)
        for d in d_use:
            Hc = base * np.exp(s * (d + 0.5) / frf.fs_hz)
            for n_den in range(1, n_top + 1):
                for r in range(0, max_relative_degree + 1):
                    n_num = n_den - r - nd
                    if n_num < 0 or 2 * f.size < n_num + n_den + 2:
                        continue
                    fit = sk(Hc, w, n_num, n_den)
                    if fit is None:
                        continue
                    got = _theta_from_roots(fit.poles, fit.zeros, nd, d, lo, hi)
                    if got is None:
                        continue
                    st, th = got
                    if st.n_modes > max_modes or st.n_real_poles > max_real_poles:
                        continue
                    # SK's output-error cost with these weights is the weighted residual on H itself
                    if st not in best or fit.cost < best[st][0]:
                        best[st] = (fit.cost, th)
    scale = frf.f_hz.size / f.size
    out: dict[Structure, tuple[float, np.ndarray]] = {}
    for st, (cost, th) in best.items():
        st2, theta = _with_gain(frf, st, th)
        if st2 not in out or cost * scale < out[st2][0]:
            out[st2] = (cost * scale, theta)
    return out


def choose_member(frf: Frf, **kwargs) -> "FamilyChoice":
    """Fit the structures the SK starts propose and choose by BIC (BLAS pinned to one thread).

    Keywords as :func:`_choose_member`.
    """
    from sysid.identify import single_thread_blas

    with single_thread_blas():
        return _choose_member(frf, **kwargs)


def _choose_member(frf: Frf, *, max_modes: int = 4, max_real_poles: int = 2, n_diffs=(-1, 0, 1, 2),
                  delay_samples: float | None = None, max_fits: int = 8, max_delay_samples: float = 20.0
                  ) -> FamilyChoice:
    """Fit the structures the SK starts propose and choose by BIC.

    Parameters
    ----------
    frf : Frf
        FRF cut to the fit band, with line variances.
    max_modes, max_real_poles : int
        Largest numbers of modes / real poles considered.
    n_diffs : sequence of int
        Derivative orders considered (0 displacement, 1 velocity, 2 acceleration output).
    delay_samples : float or None
        A known delay [samples] (held fixed); ``None`` estimates it.
    max_fits : int
        At most this many structures are ML-fitted: those whose start has the lowest BIC.
    """
    starts = structure_starts(frf, max_modes=max_modes, max_real_poles=max_real_poles, n_diffs=n_diffs,
                              delays=(delay_samples,) if delay_samples is not None else (0.0, 1.0, 2.0, 3.0))
    if not starts:
        raise SysidError("no member of the model family could be started: every rational fit of the FRF had "
                         "unstable poles or modes outside the band. Check the band, the excitation and the "
                         "input/output channels")
    # rank by the start's BIC (its weighted residual + p ln(2 n)); the ML fit usually lowers the
    # residual of a right structure by far more than of a wrong one, so the best few are refined
    n2 = math.log(2 * frf.f_hz.size)
    order = sorted(starts, key=lambda st: starts[st][0] + st.n_params * n2)[:max_fits]
    fits: dict[Structure, FamilyFit] = {}
    notes: list[str] = []
    screened: dict[Structure, FamilyFit] = {}
    for st in order:
        theta0 = starts[st][1].copy()
        if delay_samples is not None:
            theta0[-1] = delay_samples
        try:
            screened[st] = fit_member(frf, st, theta0, fit_delay=delay_samples is None,
                                      max_delay_samples=max_delay_samples, screen=True)
        except SysidError as exc:
            notes.append(f"{st.label}: {exc}")
    # the best few screened fits are refined to convergence
    for st in sorted(screened, key=lambda k: screened[k].bic)[:N_REFINE]:
        try:
            fits[st] = fit_member(frf, st, screened[st].model.theta, fit_delay=delay_samples is None,
                                  max_delay_samples=max_delay_samples)
        except SysidError as exc:
            notes.append(str(exc))
    if fits:
        _local_moves(frf, fits, delay_samples, max_delay_samples, max_modes, max_real_poles, n_diffs)
    if not fits:
        raise SysidError("no member of the model family could be fitted: " + "; ".join(notes))
    bic = {st: f.bic for st, f in fits.items()}
    chosen = min(bic, key=bic.get)
    # a mode cancelled by a zero pair within 3 sigma is not supported by the data: drop both
    for _ in range(max_modes):
        pair = cancelling_pair(fits[chosen].model)
        if pair is None:
            break
        parts = _parts(chosen, fits[chosen].model.theta)
        parts["modes"].pop(pair[0])
        parts["zero_pairs"].pop(pair[1])
        got = _assemble(frf, parts)
        if got is None:
            break
        st, th = got
        if st not in fits:
            try:
                fits[st] = fit_member(frf, st, th, fit_delay=delay_samples is None,
                                      max_delay_samples=max_delay_samples)
            except SysidError:
                break
            bic[st] = fits[st].bic
        notes.append(f"{chosen.label}: a mode and a zero pair cancel within 3 sigma; dropped both")
        chosen = st
    ranked = sorted(bic, key=bic.get)
    reason = (f"{chosen.label}: BIC {bic[chosen]:.1f} (chi2/dof {fits[chosen].reduced_chi2:.2f}; lowest BIC of "
              f"{len(fits)} structures after dropping cancelling mode/zero pairs); lowest " +
              ", ".join(f"{s.label} {bic[s]:.1f}" for s in ranked[:4]))
    return FamilyChoice(fits=fits, chosen=chosen, reason=reason, notes=tuple(notes))


def _parts(st: Structure, th: np.ndarray) -> dict:
    sl = st.slices()
    pairs = lambda name: [tuple(th[c:c + 2]) for c in range(sl[name].start, sl[name].stop, 2)]  # noqa: E731
    return {"modes": pairs("modes"), "zero_pairs": pairs("zero_pairs"),
            "real_poles": list(th[sl["real_poles"]]), "lhp_zeros": list(th[sl["lhp_zeros"]]),
            "rhp_zeros": list(th[sl["rhp_zeros"]]), "n_diff": st.n_diff, "delay": float(th[-1])}


def _assemble(frf: Frf, parts: dict) -> tuple[Structure, np.ndarray] | None:
    try:
        st = Structure(n_modes=len(parts["modes"]), n_zero_pairs=len(parts["zero_pairs"]),
                       n_real_poles=len(parts["real_poles"]), n_lhp_zeros=len(parts["lhp_zeros"]),
                       n_rhp_zeros=len(parts["rhp_zeros"]), n_diff=parts["n_diff"], sign=1)
    except SysidError:
        return None
    th = [0.0] + [x for m in parts["modes"] for x in m] + [x for z in parts["zero_pairs"] for x in z] \
        + list(parts["real_poles"]) + list(parts["lhp_zeros"]) + list(parts["rhp_zeros"]) + [parts["delay"]]
    return _with_gain(frf, st, th)


def _neighbours(frf: Frf, fit: FamilyFit, max_modes: int, max_real_poles: int, n_diffs) -> list[tuple[Structure, np.ndarray]]:
    """Structures one step from ``fit``: a mode (with or without a zero pair) added at the largest
    whitened-residual peak or removed, a real pole / real zero added or removed, ``n_diff`` +-1."""
    m = fit.model
    base = _parts(m.structure, m.theta)
    f = frf.f_hz
    r = np.abs(frf.H - m.sampled_response(f)) / np.sqrt(frf.var)
    r = np.convolve(r, np.ones(3) / 3, mode="same")
    f_pk = float(f[int(np.argmax(r))])
    lf_lo, lf_hi = math.log(f.min()), math.log(f.max())
    out = []

    def add(mod):
        p = {k: (list(v) if isinstance(v, list) else v) for k, v in base.items()}
        mod(p)
        got = _assemble(frf, p)
        if got is not None:
            out.append(got)

    if len(base["modes"]) < max_modes:
        add(lambda p: p["modes"].append((math.log(f_pk), math.log(0.02))))
        add(lambda p: (p["modes"].append((math.log(f_pk * 1.03), math.log(0.02))),
                       p["zero_pairs"].append((math.log(f_pk / 1.03), 0.02))))
        add(lambda p: (p["modes"].append((math.log(f_pk / 1.03), math.log(0.02))),
                       p["zero_pairs"].append((math.log(f_pk * 1.03), 0.02))))
    for i in range(len(base["modes"])):
        add(lambda p, i=i: p["modes"].pop(i))
    for i in range(len(base["zero_pairs"])):
        add(lambda p, i=i: p["zero_pairs"].pop(i))
    for name in ("real_poles", "lhp_zeros", "rhp_zeros"):
        for i in range(len(base[name])):
            add(lambda p, i=i, name=name: p[name].pop(i))
    if len(base["real_poles"]) < max_real_poles:
        for lf in (lf_lo, 0.5 * (lf_lo + lf_hi), lf_hi):
            add(lambda p, lf=lf: p["real_poles"].append(lf))
    for name in ("lhp_zeros", "rhp_zeros"):
        for lf in (0.5 * (lf_lo + lf_hi), lf_hi):
            add(lambda p, lf=lf, name=name: p[name].append(lf))
    for dn in (-1, 1):
        if base["n_diff"] + dn in n_diffs:
            add(lambda p, dn=dn: p.__setitem__("n_diff", p["n_diff"] + dn))
    return out


#: rounds of local structure moves from the best fit
N_MOVE_ROUNDS = 3


def _local_moves(frf: Frf, fits: dict, delay_samples, max_delay_samples, max_modes, max_real_poles, n_diffs) -> None:
    """Greedy BIC descent over :func:`_neighbours` of the best fit (updates ``fits`` in place)."""
    for _ in range(N_MOVE_ROUNDS):
        best = min(fits, key=lambda k: fits[k].bic)
        cands = [(st, th) for st, th in _neighbours(frf, fits[best], max_modes, max_real_poles, n_diffs)
                 if st not in fits]
        screened = {}
        for st, th in cands:
            if delay_samples is not None:
                th[-1] = delay_samples
            try:
                screened[st] = fit_member(frf, st, th, fit_delay=delay_samples is None,
                                          max_delay_samples=max_delay_samples, screen=True)
            except SysidError:
                continue
        improved = False
        for st in sorted(screened, key=lambda k: screened[k].bic)[:2]:
            try:
                fit = fit_member(frf, st, screened[st].model.theta, fit_delay=delay_samples is None,
                                 max_delay_samples=max_delay_samples)
            except SysidError:
                continue
            fits[st] = fit
            improved |= fit.bic < fits[best].bic - 1e-9
        if not improved:
            return


def cancelling_pair(model: FamilyModel, n_sigma: float = 3.0) -> tuple[int, int] | None:
    """``(mode index, zero-pair index)`` (parameter order) of a mode that a zero pair cancels within ``n_sigma``.

    The test is on ``d = (ln f_mode - ln f_zero, zeta_mode - zeta_zero)`` with its joint covariance
    (the two are strongly correlated when close): Mahalanobis distance below the chi-square(2)
    quantile of the two-sided ``n_sigma`` level (11.8 for 3 sigma).
    """
    st, th, C = model.structure, model.theta, np.nan_to_num(model.cov)
    q = -2.0 * math.log(math.erfc(n_sigma / math.sqrt(2.0)))
    sl = st.slices()
    best = None
    for i, cm in enumerate(range(sl["modes"].start, sl["modes"].stop, 2)):
        for j, cz in enumerate(range(sl["zero_pairs"].start, sl["zero_pairs"].stop, 2)):
            zm = math.exp(th[cm + 1])
            d = np.array([th[cm] - th[cz], zm - th[cz + 1]])
            A = np.zeros((2, th.size))
            A[0, cm], A[0, cz] = 1.0, -1.0
            A[1, cm + 1], A[1, cz + 1] = zm, -1.0
            S = A @ C @ A.T
            try:
                m2 = float(d @ np.linalg.solve(S, d))
            except np.linalg.LinAlgError:
                continue
            if m2 < q and (best is None or m2 < best[0]):
                best = (m2, i, j)
    return None if best is None else (best[1], best[2])
