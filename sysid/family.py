"""A model family for plants of any shape: structure, parameters, exact ZOH response and time simulation.

One SISO member is

    P(s) = sign K s^n_diff prod_i w_i^2 / (s^2 + 2 z_i w_i s + w_i^2)        (lightly damped modes)
                   prod_k (s^2 + 2 x_k v_k s + v_k^2) / v_k^2                (complex zero pairs, x_k of
                                                                              either sign: either half plane)
                   prod_j a_j / (s + a_j)                                    (real poles: drive lag, filters)
                   prod_l (1 + s / b_l)  prod_m (1 - s / c_m)                (real zeros, left / right half plane)
                   exp(-s T_d)

sampled with a zero-order hold at ``fs`` (exact pulse response, :mod:`sysid.zoh`). ``n_diff`` = 0,
1, 2 for a displacement, velocity or acceleration output of a force input, -1 for an integrator
(a pole at the origin); ``K`` is the static gain of ``P / s^n_diff`` (``|K|``, the sign separate). The relative degree
``2 n_modes + n_real_poles - 2 n_zero_pairs - n_real_zeros - n_diff`` must be >= 0.

Parameter vector (all frequencies in Hz, log-parameterized where the sign is fixed)::

    [ln K, (ln f_i, ln z_i)_modes, (ln v_k, x_k)_zero_pairs, (ln f_a)_real_poles,
     (ln f_b)_lhp_zeros, (ln f_c)_rhp_zeros, delay_samples]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.signal

from sysid.errors import SysidError
from sysid.zoh import section_roots, zoh_response

__all__ = ["Structure", "FamilyModel", "family_response_jac"]

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Structure:
    """Shape of a family member (see the module docstring).

    Attributes
    ----------
    n_modes : int
        Complex pole pairs (lightly damped modes), >= 0.
    n_zero_pairs : int
        Complex zero pairs (either half plane).
    n_real_poles : int
        Real stable poles.
    n_lhp_zeros, n_rhp_zeros : int
        Real zeros in the left / right (non-minimum-phase) half plane.
    n_diff : int
        Zeros at ``s = 0`` (0 displacement, 1 velocity, 2 acceleration output of a force), or -1:
        one pole at ``s = 0`` (an integrator, e.g. a motor angle from a voltage command).
    sign : int
        +1 or -1.
    """

    n_modes: int = 1
    n_zero_pairs: int = 0
    n_real_poles: int = 0
    n_lhp_zeros: int = 0
    n_rhp_zeros: int = 0
    n_diff: int = 0
    sign: int = 1

    def __post_init__(self) -> None:
        for name in ("n_modes", "n_zero_pairs", "n_real_poles", "n_lhp_zeros", "n_rhp_zeros", "n_diff"):
            v = getattr(self, name)
            low = -1 if name == "n_diff" else 0
            if not (isinstance(v, (int, np.integer)) and v >= low):
                raise SysidError(f"Structure.{name} must be an integer >= {low}; found {v!r}")
        if self.sign not in (1, -1):
            raise SysidError(f"Structure.sign must be +1 or -1; found {self.sign!r}")
        if self.n_poles == 0:
            raise SysidError("a family member needs at least one pole (a mode or a real pole)")
        if self.relative_degree < 0:
            raise SysidError(f"structure {self.label} has more zeros than poles (relative degree "
                             f"{self.relative_degree}); an improper plant is not in the family")

    @property
    def n_poles(self) -> int:
        """Number of continuous poles (an integrator, ``n_diff = -1``, included)."""
        return 2 * self.n_modes + self.n_real_poles + (1 if self.n_diff < 0 else 0)

    @property
    def n_zeros(self) -> int:
        """Number of continuous zeros (including the ``n_diff`` zeros at the origin)."""
        return 2 * self.n_zero_pairs + self.n_lhp_zeros + self.n_rhp_zeros + max(self.n_diff, 0)

    @property
    def relative_degree(self) -> int:
        """Poles minus zeros."""
        return self.n_poles - self.n_zeros

    @property
    def n_params(self) -> int:
        """Length of the parameter vector (gain, roots, delay)."""
        return 2 + 2 * self.n_modes + 2 * self.n_zero_pairs + self.n_real_poles + self.n_lhp_zeros + self.n_rhp_zeros

    @property
    def label(self) -> str:
        """Short text form, e.g. ``"2 modes, 1 zero pair, 1 real pole, 1 RHP zero, s^2, sign -"``."""
        parts = [f"{self.n_modes} mode(s)"]
        for n, what in ((self.n_zero_pairs, "zero pair(s)"), (self.n_real_poles, "real pole(s)"),
                        (self.n_lhp_zeros, "LHP real zero(s)"), (self.n_rhp_zeros, "RHP real zero(s)")):
            if n:
                parts.append(f"{n} {what}")
        if self.n_diff:
            parts.append(f"s^{self.n_diff}")
        parts.append("sign " + ("+" if self.sign > 0 else "-"))
        return ", ".join(parts)

    def slices(self) -> dict[str, slice]:
        """Where each group sits in the parameter vector."""
        i = 1
        out = {}
        for name, width in (("modes", 2 * self.n_modes), ("zero_pairs", 2 * self.n_zero_pairs),
                            ("real_poles", self.n_real_poles), ("lhp_zeros", self.n_lhp_zeros),
                            ("rhp_zeros", self.n_rhp_zeros)):
            out[name] = slice(i, i + width)
            i += width
        out["delay"] = slice(i, i + 1)
        return out

    def to_dict(self) -> dict:
        """Plain dict (JSON)."""
        return {k: int(getattr(self, k)) for k in ("n_modes", "n_zero_pairs", "n_real_poles", "n_lhp_zeros",
                                                   "n_rhp_zeros", "n_diff", "sign")}


def _roots_and_derivatives(st: Structure, theta: np.ndarray):
    """Continuous poles, zeros, leading gain and their derivatives w.r.t. ``theta[:-1]``."""
    q = theta.size - 1
    sl = st.slices()
    poles, dpoles, zeros, dzeros = [], [], [], []
    dlg = np.zeros(q)
    dlg[0] = 1.0
    lng = theta[0]
    sign = float(st.sign)
    for k in range(st.n_modes):
        c = sl["modes"].start + 2 * k
        z = math.exp(theta[c + 1])
        r, d_lnf, d_z = section_roots(math.exp(theta[c]), z)
        d = np.zeros((2, q), complex)
        d[:, c], d[:, c + 1] = d_lnf, z * d_z
        poles.append(r)
        dpoles.append(d)
        lng += 2.0 * theta[c] + 2.0 * math.log(TWO_PI)
        dlg[c] = 2.0
    for k in range(st.n_zero_pairs):
        c = sl["zero_pairs"].start + 2 * k
        r, d_lnf, d_x = section_roots(math.exp(theta[c]), float(theta[c + 1]))
        d = np.zeros((2, q), complex)
        d[:, c], d[:, c + 1] = d_lnf, d_x
        zeros.append(r)
        dzeros.append(d)
        lng -= 2.0 * theta[c] + 2.0 * math.log(TWO_PI)
        dlg[c] = -2.0
    for name, side, target in (("real_poles", -1.0, "p"), ("lhp_zeros", -1.0, "z"), ("rhp_zeros", 1.0, "z")):
        for c in range(sl[name].start, sl[name].stop):
            a = TWO_PI * math.exp(theta[c])
            d = np.zeros((1, q), complex)
            d[0, c] = side * a
            if target == "p":
                poles.append(np.array([-a], complex))
                dpoles.append(d)
                lng += math.log(a)
                dlg[c] = 1.0
            else:
                zeros.append(np.array([side * a], complex))
                dzeros.append(d)
                lng -= math.log(a)
                dlg[c] = -1.0
                if side > 0:
                    sign = -sign  # (1 - s/c) = -(s - c)/c
    if st.n_diff > 0:
        zeros.append(np.zeros(st.n_diff, complex))
        dzeros.append(np.zeros((st.n_diff, q), complex))
    elif st.n_diff < 0:
        poles.append(np.zeros(1, complex))  # an integrator (position from a velocity command)
        dpoles.append(np.zeros((1, q), complex))
    cat = lambda xs, n: np.concatenate(xs) if xs else np.zeros(n, complex)  # noqa: E731
    P = cat(poles, 0)
    Z = cat(zeros, 0)
    dP = np.vstack(dpoles) if dpoles else np.zeros((0, q), complex)
    dZ = np.vstack(dzeros) if dzeros else np.zeros((0, q), complex)
    return P, dP, Z, dZ, sign * math.exp(lng), dlg


def family_response_jac(st: Structure, theta: np.ndarray, f_hz: np.ndarray, dt: float, *, jac: bool = True
                        ) -> tuple[np.ndarray, np.ndarray | None]:
    """Exact ZOH sampled response of the member ``(st, theta)`` at ``f_hz`` and ``dH/dtheta``."""
    theta = np.asarray(theta, dtype=float)
    P, dP, Z, dZ, g, dlg = _roots_and_derivatives(st, theta)
    H, J = zoh_response(P, Z, g, f_hz, dt, float(theta[-1]), dpoles=dP, dzeros=dZ, dlngain=dlg, jac=jac)
    if not jac:
        return H, None
    return H, J


@dataclass(frozen=True, eq=False)
class FamilyModel:
    """A fitted family member with its parameter covariance.

    Attributes
    ----------
    structure : Structure
    theta : ndarray, shape (p,)
    cov : ndarray, shape (p, p)
        Parameter covariance (NaN row/column for a parameter held fixed, e.g. a given delay).
    fs_hz : float
        Sample rate the delay is counted in [Hz].
    notes : tuple of str
        Corrections or widenings applied to the covariance, and why.
    """

    structure: Structure
    theta: np.ndarray
    cov: np.ndarray
    fs_hz: float
    notes: tuple[str, ...] = field(default=())

    # -- reported quantities with one sigma ------------------------------------------------------
    def _sd(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(np.nan_to_num(self.cov, nan=-1.0)), 0.0)) * np.where(
            np.isfinite(np.diag(self.cov)), 1.0, np.nan)

    @property
    def gain(self) -> tuple[float, float]:
        """Signed ``K`` and its sigma."""
        return self.structure.sign * math.exp(self.theta[0]), math.exp(self.theta[0]) * float(self._sd()[0])

    @property
    def modes(self) -> np.ndarray:
        """Rows ``(f_hz, zeta, f_hz_std, zeta_std)`` of the modes, by frequency."""
        return self._pairs("modes", log_second=True)

    @property
    def zero_pairs(self) -> np.ndarray:
        """Rows ``(f_hz, zeta, f_hz_std, zeta_std)`` of the complex zero pairs (``zeta < 0``: right half plane)."""
        return self._pairs("zero_pairs", log_second=False)

    def _pairs(self, name: str, log_second: bool) -> np.ndarray:
        sl, sd = self.structure.slices()[name], self._sd()
        rows = []
        for c in range(sl.start, sl.stop, 2):
            f = math.exp(self.theta[c])
            x = math.exp(self.theta[c + 1]) if log_second else float(self.theta[c + 1])
            rows.append((f, x, f * sd[c], (x if log_second else 1.0) * sd[c + 1]))
        out = np.asarray(rows, float).reshape(-1, 4)
        return out[np.argsort(out[:, 0])]

    @property
    def real_poles_hz(self) -> np.ndarray:
        """Rows ``(f_hz, f_hz_std)`` of the real poles ``s = -2 pi f``."""
        return self._reals("real_poles", 1.0)

    @property
    def real_zeros_hz(self) -> np.ndarray:
        """Rows ``(f_hz, f_hz_std)`` of the real zeros, signed like their location: ``s = 2 pi f`` (``f < 0``: left half plane)."""
        return np.vstack([self._reals("lhp_zeros", -1.0), self._reals("rhp_zeros", 1.0)])

    def _reals(self, name: str, sgn: float) -> np.ndarray:
        sl, sd = self.structure.slices()[name], self._sd()
        rows = [(sgn * math.exp(self.theta[c]), math.exp(self.theta[c]) * sd[c]) for c in range(sl.start, sl.stop)]
        return np.asarray(rows, float).reshape(-1, 2)

    @property
    def delay_s(self) -> tuple[float, float]:
        """Delay [s] and its sigma (NaN when given, not estimated)."""
        sd = self._sd()[-1]
        return float(self.theta[-1]) / self.fs_hz, float(sd) / self.fs_hz

    # -- responses -----------------------------------------------------------------------------
    def sampled_response(self, f_hz: np.ndarray) -> np.ndarray:
        """Exact ZOH response at ``f_hz`` (what an FRF estimate of the sampled data measures)."""
        return family_response_jac(self.structure, self.theta, np.asarray(f_hz, float), 1.0 / self.fs_hz, jac=False)[0]

    def frequency_response(self, f_hz: np.ndarray) -> np.ndarray:
        """Continuous ``P(j 2 pi f)`` with the delay."""
        P, _, Z, _, g, _ = _roots_and_derivatives(self.structure, self.theta)
        s = 2j * math.pi * np.asarray(f_hz, float)
        H = g * np.prod(s[:, None] - Z[None, :], axis=1) / np.prod(s[:, None] - P[None, :], axis=1)
        return H * np.exp(-s * self.theta[-1] / self.fs_hz)

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Output sampled at ``fs_hz`` for the held input ``u`` (from rest), the exact ZOH pulse response.

        Pole-residue form of :mod:`sysid.zoh`: per pole a first-order recursion
        ``w[k] = lambda w[k-1] + c (u[k] - u[k-1])`` (complex, conjugates summed), then the static
        part and the delay ``z^-(d+1)``.
        """
        u = np.asarray(u, dtype=float)
        P, _, Z, _, g, _ = _roots_and_derivatives(self.structure, self.theta)
        from sysid.zoh import _residues

        r, _ = _residues(P, Z, complex(g), np.zeros((P.size, 0)), np.zeros((Z.size, 0)), np.zeros(0))
        dt = 1.0 / self.fs_hz
        x = float(self.theta[-1])
        d = math.floor(x)
        eps = x - d
        y = np.zeros(u.size)
        origin = P == 0
        if np.any(origin):
            # r0 T (z^-1 / (1 - z^-1) + 1 - eps): the running sum of the earlier inputs plus (1 - eps) u[k]
            r0 = float(r[origin].sum().real)
            y += r0 * dt * (np.concatenate([[0.0], np.cumsum(u)[:-1]]) + (1.0 - eps) * u)
            P, r = P[~origin], r[~origin]
        c = r / P * np.exp(P * dt * (1.0 - eps))
        lam = np.exp(P * dt)
        y += -float(np.sum(r / P).real) * u
        du = np.diff(u, prepend=0.0).astype(complex)
        # conjugate pairs: filter the pole with Im > 0 and take twice the real part
        for i in range(P.size):
            if P[i].imag < 0:
                continue
            wi = scipy.signal.lfilter([c[i]], [1.0, -lam[i]], du)
            y += (2.0 if P[i].imag > 0 else 1.0) * wi.real
        y = _shift(y, d + 1)
        if Z.size == P.size + int(np.sum(origin)):
            y = y + g * ((1.0 - eps) * _shift(u, d) + eps * _shift(u, d + 1))
        return y

    def to_dict(self) -> dict:
        """JSON-ready summary: structure, every quantity with sigma, delay, notes."""
        K, Ks = self.gain
        dl, dls = self.delay_s
        nan = lambda v: None if not math.isfinite(v) else float(v)  # noqa: E731
        return {
            "structure": self.structure.to_dict(), "relative_degree": self.structure.relative_degree,
            "gain": K, "gain_std": nan(Ks),
            "modes": [{"f_hz": r[0], "zeta": r[1], "f_hz_std": nan(r[2]), "zeta_std": nan(r[3])} for r in self.modes],
            "zero_pairs": [{"f_hz": r[0], "zeta": r[1], "f_hz_std": nan(r[2]), "zeta_std": nan(r[3])}
                           for r in self.zero_pairs],
            "real_poles_hz": [{"f_hz": r[0], "f_hz_std": nan(r[1])} for r in self.real_poles_hz],
            "real_zeros_hz": [{"f_hz": r[0], "f_hz_std": nan(r[1])} for r in self.real_zeros_hz],
            "delay_s": dl, "delay_s_std": nan(dls), "fs_hz": self.fs_hz, "notes": list(self.notes),
        }


def _shift(x: np.ndarray, n: int) -> np.ndarray:
    """``x`` delayed by ``n`` samples (zeros in; negative ``n`` advances, zeros at the end)."""
    out = np.zeros_like(x)
    if n >= 0:
        out[n:] = x[: x.size - n] if n else x
    else:
        out[:n] = x[-n:]
    return out
