"""Disturbance-rejection tuning: the paper's free choices picked to minimise robot motion -> tool error.

The paper fixes the structure (P to a closed-loop resonance, PPF near it, g for damping, a small
I part) but leaves the numbers free. Here they are chosen by a search, per DOF, on the loop as
implemented (discrete, ZOH plant, computation delay):

    target resonance f_t  (kp from the paper's step 1)
    PPF frequency omega_c = nu 2 pi f_t,  damping zeta_c
    PPF ratio  rho = g / ((k + kp) omega_c^2)        (single-mode PPF condition rho < 1)
    integral corner f_i:  ki = kp 2 pi f_i

minimising the weighted peak transmissibility from robot (flange) motion to tool error

    J = max_{f in band} w(f) |e / z_f|(f),   e / z_f = -S T_p  (controller.loop),
    w = robot_weight inside the robot band (around the plant's robot poles), 1 elsewhere,

subject to: closed loop stable and GM, PM, modulus margin >= the stated minima on the plant AND on
the plant with ``robust_delay_s`` of extra input delay (a current loop the model may omit); a
conditionally stable loop must also stand a gain reduction of ``min_gain_reduction_margin_db``
(force saturation lowers the effective loop gain).

The search vectorises over (rho, f_i) for each (f_t, nu, zeta_c): loop responses come from the
controller's unit-gain discretization scaled by the gains (every part of the controller is
linear in kp, ki, g). The objective of every grid design is evaluated first, on the band's
frequencies only; the designs are then taken in order of it, and only those reached get the grid
margin checks (in blocks, on the margin grid), stability (batched eigenvalues of the closed-loop
state matrices) and the exact check, until one passes: the same design as evaluating the whole grid
first (``LoopSearch.evaluate``), at a fraction of the work. The chosen design is refined by a small
pattern search and verified by :func:`controller.margins`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from controller.config import DofControllerParams
from controller.discretize import discretize_dof
from controller.loop import LoopSpec, _closed_A, _series, _shift_register, _transmissibility, loop_response
from controller.response import PlantLike, discrete_plant, ss_response
from esu.core.plant import DofModel, StateSpaceArrays

__all__ = ["robot_band_hz", "band_weights", "robot_attenuation", "DesignPoint", "LoopSearch", "with_extra_delay", "search_design",
           "search_design_reference"]


def robot_band_hz(plant: PlantLike, default: tuple[float, float] = (12.0, 18.0)) -> tuple[float, float]:
    """Band around the plant's robot poles [Hz]: ``[0.85 min f_pole, 1.2 max f_pole]`` (``default`` if none)."""
    if isinstance(plant, DofModel) and plant.robot_pairs:
        f = [r.pole_f_hz for r in plant.robot_pairs]
        return 0.85 * min(f), 1.2 * max(f)
    return default


def band_weights(f_hz: np.ndarray, robot_band: tuple[float, float], robot_weight: float) -> np.ndarray:
    """``w(f)``: ``robot_weight`` inside ``robot_band`` [Hz], 1 elsewhere; shape like ``f_hz``."""
    f = np.asarray(f_hz, dtype=float)
    return np.where((f >= robot_band[0]) & (f <= robot_band[1]), float(robot_weight), 1.0)


def robot_attenuation(spec: LoopSpec, f_lo_hz: float = 14.0, f_hi_hz: float = 16.0, n: int = 41) -> float:
    """Worst-case attenuation of robot motion in ``[f_lo_hz, f_hi_hz]``: ``1 / max |e / z_f|`` [-]."""
    f = np.linspace(f_lo_hz, f_hi_hz, n)
    return float(1.0 / np.abs(loop_response(spec, f).robot_to_error).max())


def with_extra_delay(plant: DofModel, extra_s: float) -> DofModel:
    """The same plant with ``extra_s`` more input delay [s] (e.g. a current loop the model omits)."""
    return dataclasses.replace(plant, delay_s=plant.delay_s + float(extra_s))


@dataclass(frozen=True)
class DesignPoint:
    """One candidate: gains, its search coordinates and its (grid-approximate) figures."""

    params: DofControllerParams
    target_hz: float
    nu: float
    rho: float
    f_i_hz: float
    cost: float
    modulus_margin: float


def _resp2(ss: StateSpaceArrays, z: np.ndarray) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` of a SISO 2-state model on ``z`` (adjugate form, vectorised)."""
    (a, b), (c, d) = ss.A
    det = (z - a) * (z - d) - b * c
    B, C = ss.B[:, 0], ss.C[0]
    # (zI - A)^-1 = [[z - d, b], [c, z - a]] / det
    x0 = ((z - d) * B[0] + b * B[1]) / det
    x1 = (c * B[0] + (z - a) * B[1]) / det
    return C[0] * x0 + C[1] * x1 + ss.D[0, 0]


class LoopSearch:
    """Fast evaluation of many PI + PPF gain sets on one plant (and its delayed variants).

    Parameters
    ----------
    plants : sequence of DofModel or StateSpaceArrays
        The plant first, then the variants the margins must also hold on.
    fs_hz, delay_samples, method
        Implementation of the loop (as :class:`controller.LoopSpec`).
    band_hz : (float, float)
        Vibration band of the objective [Hz].
    robot_band : (float, float)
        Weighted band [Hz]; ``robot_weight`` its weight.
    min_modulus_margin : float
        Grid pre-check of ``min |1 + L|``; candidates below are dropped before the stability test.
    """

    def __init__(self, plants: Sequence[PlantLike], fs_hz: float, delay_samples: int, method: str,
                 band_hz: tuple[float, float], robot_band: tuple[float, float], robot_weight: float,
                 min_modulus_margin: float, min_gain_margin_db: float = 0.0, min_phase_margin_deg: float = 0.0,
                 min_gain_reduction_margin_db: float = 0.0, n_margin: int = 1000, n_band: int = 120) -> None:
        self.plants = tuple(plants)
        self.fs_hz, self.dt = float(fs_hz), 1.0 / float(fs_hz)
        self.delay_samples, self.method = int(delay_samples), method
        self.min_mm = float(min_modulus_margin)
        self.min_gm = 10.0 ** (float(min_gain_margin_db) / 20.0)
        self.min_gr = 10.0 ** (max(float(min_gain_reduction_margin_db), float(min_gain_margin_db)) / 20.0)
        self.min_pm = math.radians(float(min_phase_margin_deg))
        nyq = 0.5 * self.fs_hz
        self.f_m = np.logspace(math.log10(min(1.0, band_hz[0])), math.log10(0.999 * nyq), n_margin)
        self.f_b = np.linspace(band_hz[0], band_hz[1], n_band)
        self.w_b = band_weights(self.f_b, robot_band, robot_weight)
        self.in_robot = (self.f_b >= robot_band[0]) & (self.f_b <= robot_band[1])
        f_all = np.concatenate([self.f_m, self.f_b])
        self.z = np.exp(1j * 2 * math.pi * f_all * self.dt)
        n_m = self.f_m.size
        # P z^-n per plant on both grids
        self.Pn = [ss_response(discrete_plant(p, self.fs_hz), f_all) * self.z ** (-self.delay_samples)
                   for p in self.plants]
        self.Pn_m = [P[:n_m] for P in self.Pn]
        self.Pn_b = self.Pn[0][n_m:]
        self.Tp_b = _transmissibility(self.plants[0], self.f_b)
        self.n_m = n_m
        # sampled plants with the computation delay, for the closed-loop state matrices
        self.G = []
        for p in self.plants:
            G = discrete_plant(p, self.fs_hz)
            if self.delay_samples:
                G = _series(_shift_register(self.delay_samples, G.dt), G)
            self.G.append(G)
        unit = discretize_dof(DofControllerParams(kp=0.0, ki=1.0), self.fs_hz, self.method)
        self.I_of = ss_response(unit, f_all, input=0)  # ki = 1: T / (z - 1)
        self._unit_ppf: dict[tuple[float, float], tuple[StateSpaceArrays, np.ndarray]] = {}

    def unit_ppf(self, wc: float, zc: float) -> tuple[StateSpaceArrays, np.ndarray]:
        """Discrete controller with ``g = 1`` (kp = ki = 0) at ``(omega_c, zeta_c)`` and its PPF response."""
        key = (float(wc), float(zc))
        if key not in self._unit_ppf:
            ss = discretize_dof(DofControllerParams(kp=0.0, g=1.0, omega_c=wc, zeta_c=zc), self.fs_hz, self.method)
            ppf = StateSpaceArrays(ss.A[1:, 1:], ss.B[1:, 1:2], ss.C[:, 1:], ss.D[:, 1:2], ss.dt)
            self._unit_ppf[key] = (ss, _resp2(ppf, self.z))
            if len(self._unit_ppf) > 256:
                self._unit_ppf.pop(next(iter(self._unit_ppf)))
        return self._unit_ppf[key]

    def controller_ss(self, kp: float, ki: float, g: float, wc: float, zc: float) -> StateSpaceArrays:
        """Discrete controller of the gains, scaled from the unit discretization (equals discretize_dof)."""
        u, _ = self.unit_ppf(wc, zc)
        A = u.A.copy()
        B = u.B.copy()
        B[0] = [self.dt * ki, -self.dt * ki]
        B[1:, 1] *= g
        C = u.C.copy()
        D = np.array([[kp, -kp + g * u.D[0, 1]]])
        return StateSpaceArrays(A, B, C, D, u.dt)

    def evaluate(self, kp: float, wc: float, zc: float, rho: np.ndarray, f_i: np.ndarray, k: float):
        """Figures of the gain grid ``rho x f_i`` (shapes (a,), (b,)) at ``kp, omega_c, zeta_c``.

        Returns ``cost (a, b)`` (inf when a grid margin check fails; stability is left to :meth:`stable`), ``mm (a, b)``
        (smallest grid modulus margin over the plants) and ``att (a, b)`` (1 / max |e/z_f| in the robot band).
        The grid margins are approximate (crossovers interpolated linearly); the tuner verifies the
        chosen design with :func:`controller.margins`.
        """
        rho = np.asarray(rho, dtype=float)[:, None, None]
        f_i = np.asarray(f_i, dtype=float)[None, :, None]
        _, Cu = self.unit_ppf(wc, zc)
        g = rho * (k + kp) * wc**2
        ki = kp * 2 * math.pi * f_i
        H = kp + ki * self.I_of - g * Cu  # C_pi - C_ppf, (a, b, n)
        n_m = self.n_m
        mm = np.full(H.shape[:2], np.inf)
        ok = np.ones(H.shape[:2], dtype=bool)
        for P in self.Pn_m:
            L = H[..., :n_m] * P
            mm = np.minimum(mm, np.abs(1.0 + L).min(axis=-1))
            ok &= self._gm_pm_ok(L)
        Lb = H[..., n_m:] * self.Pn_b
        Te = np.abs(self.Tp_b / (1.0 + Lb))
        cost = (Te * self.w_b).max(axis=-1)
        att = 1.0 / Te[..., self.in_robot].max(axis=-1)
        ok &= mm >= self.min_mm
        cost = np.where(ok, cost, np.inf)
        return cost, mm, att

    def _gm_pm_ok(self, L: np.ndarray) -> np.ndarray:
        """Grid check of |PM| >= min at every gain crossover and, at every phase crossover, a gain-increase
        margin >= ``min_gm`` or a gain-reduction margin <= ``1 / min_gr``.

        ``L`` has shape (..., n) (frequency last); crossovers are located between grid points and
        interpolated linearly. Returns a bool array of the leading shape.
        """
        ok = np.ones(L.shape[:-1], dtype=bool)
        m = np.abs(L) - 1.0
        # gain crossovers |L| = 1: PM = |angle(-L)| there
        *lead, n = np.nonzero(m[..., :-1] * m[..., 1:] < 0)
        t = m[(*lead, n)] / (m[(*lead, n)] - m[(*lead, n + 1)])
        Lc = L[(*lead, n)] + t * (L[(*lead, n + 1)] - L[(*lead, n)])
        bad = np.abs(np.angle(-Lc)) < self.min_pm
        ok[tuple(ix[bad] for ix in lead)] = False
        # phase crossovers Im L = 0 with Re L < 0: GM = -1 / Re L
        im = L.imag
        *lead, n = np.nonzero(im[..., :-1] * im[..., 1:] < 0)
        t = im[(*lead, n)] / (im[(*lead, n)] - im[(*lead, n + 1)])
        re = L.real[(*lead, n)] + t * (L.real[(*lead, n + 1)] - L.real[(*lead, n)])
        neg = re < 0
        gm = -1.0 / re[neg]
        # a gain increase must be >= min_gm, a gain reduction (conditional stability) <= 1 / min_gr
        bad = np.where(gm >= 1.0, np.log(gm) < math.log(self.min_gm), -np.log(gm) < math.log(self.min_gr))
        ok[tuple(ix[neg][bad] for ix in lead)] = False
        return ok

    def band_cost(self, kp: float, wc: float, zc: float, rho: np.ndarray, f_i: np.ndarray, k: float) -> np.ndarray:
        """The objective of the gain grid ``rho x f_i`` (shapes (a,), (b,)) without the margin checks: (a, b).

        Equals :meth:`evaluate`'s cost wherever its grid margin checks pass (the same operations on
        the band's part of the frequency grid only); :func:`search_design` orders the grid by it
        and checks the margins (:meth:`margin_check`) only of the candidates it reaches.
        """
        rho = np.asarray(rho, dtype=float)[:, None, None]
        f_i = np.asarray(f_i, dtype=float)[None, :, None]
        _, Cu = self.unit_ppf(wc, zc)
        g = rho * (k + kp) * wc**2
        ki = kp * 2 * math.pi * f_i
        Hb = kp + ki * self.I_of[self.n_m:] - g * Cu[self.n_m:]
        Te = np.abs(self.Tp_b / (1.0 + Hb * self.Pn_b))
        return (Te * self.w_b).max(axis=-1)

    def margin_check(self, kp: float, wc: float, zc: float, rho: np.ndarray, f_i: np.ndarray,
                     k: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`evaluate`'s grid margin checks for candidates ``(rho[c], f_i[c])`` (shapes (c,)).

        Returns ``ok (c,)`` (grid GM/PM and modulus margin pass on every plant) and ``mm (c,)``
        (smallest grid modulus margin over the plants), element for element as :meth:`evaluate`.
        """
        rho = np.asarray(rho, dtype=float)[:, None]
        f_i = np.asarray(f_i, dtype=float)[:, None]
        _, Cu = self.unit_ppf(wc, zc)
        g = rho * (k + kp) * wc**2
        ki = kp * 2 * math.pi * f_i
        Hm = kp + ki * self.I_of[:self.n_m] - g * Cu[:self.n_m]
        mm = np.full(Hm.shape[:1], np.inf)
        ok = np.ones(Hm.shape[:1], dtype=bool)
        for P in self.Pn_m:
            L = Hm * P
            mm = np.minimum(mm, np.abs(1.0 + L).min(axis=-1))
            ok &= self._gm_pm_ok(L)
        return ok & (mm >= self.min_mm), mm

    def stable(self, p: DofControllerParams) -> bool:
        """Closed loop stable on every plant (eigenvalues of the sampled closed-loop state matrix)."""
        return bool(self.stable_many([p])[0])

    def stable_many(self, params: Sequence[DofControllerParams]) -> np.ndarray:
        """:meth:`stable` of several gain sets at once (one batched eigenvalue call per plant); shape (c,)."""
        ctrls = [self.controller_ss(p.kp, p.ki, p.g, p.omega_c, p.zeta_c) for p in params]
        ok = np.ones(len(ctrls), dtype=bool)
        for G in self.G:
            if not ok.any():
                break
            idx = np.nonzero(ok)[0]
            A = np.stack([_closed_A(G, ctrls[i]) for i in idx])
            ok[idx] = np.all(np.abs(np.linalg.eigvals(A)) < 1.0, axis=-1)
        return ok

    def figures(self, p: DofControllerParams, k: float) -> tuple[float, float, float]:
        """``(cost, grid modulus margin, robot-band attenuation)`` of one gain set (inf cost: grid margins fail)."""
        rho = p.g / ((k + p.kp) * p.omega_c**2)
        f_i = p.ki / (2 * math.pi * p.kp)
        c, mm, att = self.evaluate(p.kp, p.omega_c, p.zeta_c, np.array([rho]), np.array([f_i]), k)
        return float(c[0, 0]), float(mm[0, 0]), float(att[0, 0])


def _params(kp: float, k: float, wc: float, zc: float, rho: float, f_i: float) -> DofControllerParams:
    # g = rho (k + kp) omega_c^2,  ki = kp 2 pi f_i
    return DofControllerParams(kp=kp, ki=kp * 2 * math.pi * f_i, g=rho * (k + kp) * wc**2, omega_c=wc, zeta_c=zc)


def _grid_combos(ls: LoopSearch, p_gains: dict[float, tuple[float, float]], nus: Sequence[float],
                 zetas: Sequence[float]) -> list[tuple[float, float, float, float, float, float]]:
    """``(f_t, kp, f_res, nu, zeta_c, omega_c)`` of the grid, in search order; PPF frequencies at or
    above 0.9 Nyquist are left out."""
    out = []
    for f_t, (kp, f_res) in p_gains.items():
        for nu in nus:
            for zc in zetas:
                wc = 2 * math.pi * f_res * nu
                if wc * ls.dt < 0.9 * math.pi:
                    out.append((f_t, kp, f_res, nu, zc, wc))
    return out


def search_design(
    ls: LoopSearch,
    k: float,
    p_gains: dict[float, tuple[float, float]],
    nus: Sequence[float],
    zetas: Sequence[float],
    rhos: np.ndarray,
    f_is: np.ndarray,
    verify: Callable[[DofControllerParams], bool],
    max_verified: int = 40,
    block: int = 256,
) -> tuple[DesignPoint | None, int]:
    """Grid search, then pattern-search refinement, of the least-cost design that ``verify`` accepts.

    Parameters
    ----------
    ls : LoopSearch
    k : float
        Plant stiffness ``1 / P(0)``.
    p_gains : dict
        Target resonance [Hz] -> ``(kp, P-only closed-loop resonance [Hz])`` (the paper's step 1).
    nus, zetas : sequences
        PPF frequency ratios ``omega_c / (2 pi f_res)`` and PPF damping ratios to try.
    rhos, f_is : arrays
        PPF ratios and integral corners [Hz] to try.
    verify : callable
        Exact acceptance test of a gain set (stability and margins on every plant).
    max_verified : int
        Stable candidates given to ``verify`` before giving up.
    block : int
        Candidates whose grid margins are checked at once (in order of their objective).

    Returns
    -------
    (DesignPoint or None, number of candidates evaluated on the grid)
    """
    # the objective of every grid design first (cheap: the band's frequencies only) ...
    combos = _grid_combos(ls, p_gains, nus, zetas)
    costs = [ls.band_cost(kp, wc, zc, rhos, f_is, k).ravel() for _, kp, _, _, zc, wc in combos]
    n_eval = sum(c.size for c in costs)
    if not costs:
        return None, 0
    cost = np.concatenate(costs)
    per = rhos.size * f_is.size
    order = np.argsort(cost, kind="stable")  # grid order among equal costs, as a stable sort of the list
    order = order[np.isfinite(cost[order])]
    # ... then, in that order, the grid margins (in blocks), stability and the exact check
    best = None
    n_checked = 0
    for start in range(0, order.size, block):
        idx = order[start:start + block]
        ok = np.zeros(idx.size, dtype=bool)
        mm = np.zeros(idx.size)
        for c in np.unique(idx // per):
            sel = np.nonzero(idx // per == c)[0]
            i, j = np.divmod(idx[sel] % per, f_is.size)
            f_t, kp, f_res, nu, zc, wc = combos[c]
            ok[sel], mm[sel] = ls.margin_check(kp, wc, zc, rhos[i], f_is[j], k)
        passed = np.nonzero(ok)[0]
        found = []
        for n_c in passed:
            c, (i, j) = idx[n_c] // per, divmod(idx[n_c] % per, f_is.size)
            f_t, kp, f_res, nu, zc, wc = combos[c]
            found.append((n_c, f_t, nu, int(i), int(j), _params(kp, k, 2 * math.pi * f_res * nu, zc,
                                                                 float(rhos[i]), float(f_is[j]))))
        stable = ls.stable_many([f[-1] for f in found]) if found else np.zeros(0, dtype=bool)
        for (n_c, f_t, nu, i, j, p), is_stable in zip(found, stable):
            if not is_stable:
                continue
            n_checked += 1
            if verify(p):
                best = DesignPoint(p, f_t, nu, float(rhos[i]), float(f_is[j]), float(cost[idx[n_c]]), float(mm[n_c]))
                break
            if n_checked >= max_verified:
                break
        if best is not None or n_checked >= max_verified:
            break
    if best is None:
        return None, n_eval
    return _refine(ls, k, best, verify), n_eval


def search_design_reference(ls: LoopSearch, k: float, p_gains: dict[float, tuple[float, float]], nus: Sequence[float],
                            zetas: Sequence[float], rhos: np.ndarray, f_is: np.ndarray,
                            verify: Callable[[DofControllerParams], bool],
                            max_verified: int = 40) -> tuple[DesignPoint | None, int]:
    """:func:`search_design` the straightforward way, to check it against: every grid design with its
    margins first (:meth:`LoopSearch.evaluate`), sorted by cost, then stability matrix by matrix
    (same parameters and result)."""
    cands, n_eval = [], 0
    for f_t, kp, f_res, nu, zc, wc in _grid_combos(ls, p_gains, nus, zetas):
        cost, mm, _ = ls.evaluate(kp, wc, zc, rhos, f_is, k)
        n_eval += cost.size
        cands += [(float(cost[i, j]), f_t, kp, f_res, nu, zc, float(rhos[i]), float(f_is[j]), float(mm[i, j]))
                  for i, j in np.argwhere(np.isfinite(cost))]
    cands.sort(key=lambda c: c[0])
    n_checked = 0
    for cost, f_t, kp, f_res, nu, zc, rho, f_i, mm in cands:
        p = _params(kp, k, 2 * math.pi * f_res * nu, zc, rho, f_i)
        ss = ls.controller_ss(p.kp, p.ki, p.g, p.omega_c, p.zeta_c)
        if not all(bool(np.all(np.abs(np.linalg.eigvals(_closed_A(G, ss))) < 1.0)) for G in ls.G):
            continue
        n_checked += 1
        if verify(p):
            return _refine(ls, k, DesignPoint(p, f_t, nu, rho, f_i, cost, mm), verify), n_eval
        if n_checked >= max_verified:
            break
    return None, n_eval


def _refine(ls: LoopSearch, k: float, start: DesignPoint, verify: Callable[[DofControllerParams], bool],
            rounds: int = 4) -> DesignPoint:
    """Coordinate pattern search on ``(rho, ln f_i, nu, zeta_c)`` at fixed kp; halves the steps each round."""
    kp, f_res = start.params.kp, start.params.omega_c / (2 * math.pi * start.nu)
    x = np.array([start.rho, math.log(start.f_i_hz), start.nu, start.params.zeta_c])
    step = np.array([0.04, 0.25, 0.1, 0.1])
    lo = np.array([0.005, math.log(0.05), 0.5, 0.05])
    hi = np.array([0.995, math.log(0.45 * ls.fs_hz / 10), 0.9 * ls.fs_hz / (2 * f_res), 3.0])

    def point(v: np.ndarray) -> DesignPoint | None:
        p = _params(kp, k, 2 * math.pi * f_res * v[2], v[3], v[0], math.exp(v[1]))
        cost, mm, _ = ls.figures(p, k)
        if not math.isfinite(cost) or not ls.stable(p):
            return None
        return DesignPoint(p, start.target_hz, float(v[2]), float(v[0]), float(math.exp(v[1])), cost, mm)

    cur, x0 = start, x.copy()
    for _ in range(rounds):
        improved = True
        while improved:
            improved = False
            for d in range(x.size):
                for sgn in (1.0, -1.0):
                    v = x.copy()
                    v[d] = min(max(v[d] + sgn * step[d], lo[d]), hi[d])
                    cand = point(v)
                    if cand is not None and cand.cost < cur.cost * (1 - 1e-4):
                        x, cur, improved = v, cand, True
        step = step / 2.0
    if cur is start:
        return start
    # the grid margins are approximate: step back towards the verified start until verified
    for t in (1.0, 0.5, 0.25):
        cand = cur if t == 1.0 else point(x0 + t * (x - x0))
        if cand is not None and verify(cand.params):
            return cand
    return start
