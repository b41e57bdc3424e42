"""The plant model in other tools' forms: scipy, python-control, MATLAB (.mat), num/den and zpk.

Continuous forms carry the input-output delay as a Padé approximant of stated order ``n``
(``exp(-s T) ~ Q(-sT)/Q(sT)``, ``Q(x) = sum_k c_k x^k``, ``c_k = (2n-k)! n! / ((2n)! k! (n-k)!)``;
its phase error at ``omega T`` grows like ``(omega T)^(2n+1)``, so order 6 is exact to < 1e-6 in
magnitude and < 0.01 degree up to ``omega T = 1.5``). Discrete forms are exact: zero-order hold with
the fractional delay (:func:`esu.core.lti.zoh_with_delay`). Everything stays in state space; only
:func:`dof_tf` / :func:`dof_zpk` give polynomials or roots, of the *continuous, delay-free* plant,
built from its factored second-order sections (exact, no ``ss2tf``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from esu.core.dofs import DOFS
from esu.core.errors import EsuDependencyError, EsuIOError, ModelError
from esu.core.lti import StateSpaceArrays, block_diag_ss

if TYPE_CHECKING:  # pragma: no cover
    from esu.core.plant import DofModel, PlantModel

__all__ = ["PADE_ORDER", "pade_coefficients", "pade_ss", "dof_continuous_ss", "dof_tf", "dof_zpk", "plant_ss",
           "to_scipy", "to_control", "save_mat", "import_control"]

#: Default order of the Padé approximant of the delay in continuous conversions.
PADE_ORDER = 6


def pade_coefficients(order: int) -> np.ndarray:
    """``c_0 .. c_n`` of ``Q(x)``; ``exp(-x) ~ Q(-x) / Q(x)`` (``c_0 = 1``)."""
    if not (isinstance(order, int) and not isinstance(order, bool) and 1 <= order <= 20):
        raise ModelError(f"pade_order must be an integer in 1..20; found {order!r}")
    n = order
    return np.array([math.factorial(2 * n - k) * math.factorial(n)
                     / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k)) for k in range(n + 1)])


def pade_ss(delay_s: float, order: int = PADE_ORDER) -> StateSpaceArrays:
    """Continuous state space of the Padé approximant of ``exp(-s delay_s)`` (``order`` states).

    Realised in ``sigma = s T`` (coefficients of order 1) and scaled: ``A = A_sigma / T``,
    ``B = B_sigma / T``, so the realisation stays well conditioned for ``T`` of a fraction of a ms.
    """
    if not (math.isfinite(delay_s) and delay_s > 0):
        raise ModelError(f"a Padé approximant needs a delay > 0 s; found {delay_s!r}")
    c = pade_coefficients(order)
    num = (c * (-1.0) ** np.arange(order + 1))[::-1]  # highest power first
    den = c[::-1]
    import scipy.signal

    A, B, C, D = scipy.signal.tf2ss(num / den[0], den / den[0])
    return StateSpaceArrays(A / delay_s, B / delay_s, C, D, None)


def dof_continuous_ss(dof: "DofModel", pade_order: int | None = PADE_ORDER) -> StateSpaceArrays:
    """Continuous state space of one DOF, the delay as a Padé approximant (``pade_order=None``: no delay).

    States: the plant's (:meth:`DofModel.to_state_space`), then the approximant's.
    """
    ss = dof.to_state_space()
    if pade_order is None or dof.delay_s == 0.0:
        return ss
    d = pade_ss(dof.delay_s, pade_order)
    n, m = ss.A.shape[0], d.A.shape[0]
    A = np.zeros((n + m, n + m))
    A[:n, :n] = ss.A
    A[:n, n:] = ss.B @ d.C  # u -> delay -> plant
    A[n:, n:] = d.A
    B = np.vstack([ss.B @ d.D, d.B])
    C = np.hstack([ss.C, ss.D @ d.C])
    return StateSpaceArrays(A, B, C, ss.D @ d.D, None)


def _sections(dof: "DofModel") -> tuple[list[np.ndarray], list[np.ndarray], float]:
    """Numerator and denominator quadratics (in s, highest power first) and the gain of the factored form."""
    p = dof.platform
    w = p.omega
    nums, dens = [], [np.array([1.0, 2 * p.zeta * w, w**2])]
    k = p.gain * w**2
    for r in dof.robot_pairs:
        wp, wz = 2 * math.pi * r.pole_f_hz, 2 * math.pi * r.zero_f_hz
        nums.append(np.array([1.0, 2 * r.zero_zeta * wz, wz**2]))
        dens.append(np.array([1.0, 2 * r.pole_zeta * wp, wp**2]))
        k *= wp**2 / wz**2
    return nums, dens, k


def dof_tf(dof: "DofModel") -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` of the continuous, delay-free plant in ``s`` (highest power first, ``den`` monic).

    The delay ``dof.delay_s`` is not in the polynomials: multiply by ``exp(-s delay_s)``.
    """
    nums, dens, k = _sections(dof)
    num = np.array([k])
    for q in nums:
        num = np.polymul(num, q)
    den = np.array([1.0])
    for q in dens:
        den = np.polymul(den, q)
    return num, den


def dof_zpk(dof: "DofModel") -> tuple[np.ndarray, np.ndarray, float]:
    """``(zeros, poles, gain)`` [rad/s] of the continuous, delay-free plant (roots of each section)."""
    nums, dens, k = _sections(dof)
    zeros = np.concatenate([np.roots(q) for q in nums]) if nums else np.zeros(0, complex)
    poles = np.concatenate([np.roots(q) for q in dens])
    return zeros.astype(complex), poles.astype(complex), float(k)


def plant_ss(model: "PlantModel", fs_hz: float | None = None, *, pade_order: int | None = PADE_ORDER
             ) -> StateSpaceArrays:
    """Both DOF side by side: inputs ``[u_tau, u_phi]``, outputs ``[tau, phi]``.

    Continuous (delay as Padé of ``pade_order``) when ``fs_hz`` is None, else exact ZOH at ``fs_hz``.
    """
    parts = [dof_continuous_ss(model.dof(d), pade_order) if fs_hz is None else model.dof(d).to_discrete(fs_hz)
             for d in DOFS]
    return block_diag_ss(*parts)


def to_scipy(ss: StateSpaceArrays):
    """A :class:`scipy.signal.StateSpace` (discrete when ``ss.dt`` is set)."""
    import scipy.signal  # on use: importing scipy.signal costs about 1.3 s of CPU

    if ss.dt is None:
        return scipy.signal.StateSpace(ss.A, ss.B, ss.C, ss.D)
    return scipy.signal.StateSpace(ss.A, ss.B, ss.C, ss.D, dt=ss.dt)


def import_control() -> Any:
    """The ``control`` module, or :class:`EsuDependencyError` saying how to install it."""
    try:
        import control
    except ImportError as exc:
        raise EsuDependencyError(
            "this conversion needs python-control, which is not installed; "
            "install it with: pip install 'esu-toolkit[interop]' (or pip install control)"
        ) from exc
    return control


def to_control(dof: "DofModel", fs_hz: float | None = None, *, pade_order: int | None = PADE_ORDER):
    """One DOF as a ``control.StateSpace``; the continuous delay via ``control.pade(delay_s, pade_order)``."""
    control = import_control()
    if fs_hz is not None:
        d = dof.to_discrete(fs_hz)
        return control.ss(d.A, d.B, d.C, d.D, d.dt)
    ss = dof.to_state_space()
    sys = control.ss(ss.A, ss.B, ss.C, ss.D)
    if pade_order is None or dof.delay_s == 0.0:
        return sys
    num, den = control.pade(dof.delay_s, pade_order)
    return control.series(control.ss(control.tf(num, den)), sys)


def save_mat(model: "PlantModel", path: str | Path, fs_hz: float | None = None, *,
             pade_order: int = PADE_ORDER) -> Path:
    """Write the model as a MATLAB ``.mat`` file (``scipy.io.savemat``, MATLAB 5 format).

    One struct per DOF (``tau``, ``phi``) with ``A, B, C, D`` (continuous, delay-free), ``delay_s``
    (use ``ss(A, B, C, D, 'InputDelay', delay_s)`` in MATLAB), ``num, den`` and ``z, p, k`` of the
    delay-free plant, ``A_pade, B_pade, C_pade, D_pade`` (continuous with the delay as a Padé
    approximant of order ``pade_order``, stored as ``pade_order``) and, with ``fs_hz``, the exact
    discrete ``Ad, Bd, Cd, Dd`` and ``Ts`` [s].
    """
    import scipy.io

    out: dict[str, Any] = {"schema": "esu.PlantModel", "fs_hz": float(fs_hz) if fs_hz is not None else np.nan}
    for name in DOFS:
        dof = model.dof(name)
        ss = dof.to_state_space()
        pade = dof_continuous_ss(dof, pade_order)
        num, den = dof_tf(dof)
        zeros, poles, gain = dof_zpk(dof)
        s: dict[str, Any] = {"A": ss.A, "B": ss.B, "C": ss.C, "D": ss.D, "delay_s": dof.delay_s,
                             "num": num, "den": den, "z": zeros.reshape(-1, 1), "p": poles.reshape(-1, 1), "k": gain,
                             "A_pade": pade.A, "B_pade": pade.B, "C_pade": pade.C, "D_pade": pade.D,
                             "pade_order": pade_order}
        if fs_hz is not None:
            d = dof.to_discrete(fs_hz)
            s.update(Ad=d.A, Bd=d.B, Cd=d.C, Dd=d.D, Ts=d.dt)
        out[name] = s
    target = Path(path)
    try:
        scipy.io.savemat(target, out, oned_as="column")
    except OSError as exc:
        raise EsuIOError(f"cannot write {target}: {exc.strerror or exc}; choose a writable path") from exc
    return target
