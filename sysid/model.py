"""The identified-plant type shared by ``sysid``, ``controller``, ``replay`` and ``datasets``.

Per degree of freedom (``tau`` translation [m], ``phi`` rotation [rad]) the plant from the DOF's
generalized actuator force ``u`` (``u_tau = F_l + F_r`` [N], ``u_phi = r_a (F_l - F_r)`` [N m])
to the measured DOF is

    P(s) = K * w_p^2 / (s^2 + 2 zeta_p w_p s + w_p^2)                         (platform mode)
             * prod_k (w_k^2 / v_k^2) (s^2 + 2 zeta_zk v_k s + v_k^2)
                                      / (s^2 + 2 zeta_pk w_k s + w_k^2)       (robot pairs)
             * exp(-s T_d)                                                    (delay)

with ``K`` the static compliance [m/N or rad/(N m)], ``w_p = 2 pi f_hz`` the platform mode and
``w_k``/``v_k`` the robot pole/zero frequencies. Each robot pair has unit static gain, so ``K`` is
the plant's static gain. State space is built as a cascade of scaled second-order sections
(never through transfer-function polynomials, which are ruinous at 5 kHz).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import scipy.linalg

from esu.core.dofs import DOFS
from esu.jsonio import check_major_version, loads_object
from sysid.errors import ModelError

__all__ = [
    "SCHEMA_VERSION",
    "PlatformMode",
    "RobotPair",
    "DofModel",
    "Provenance",
    "PlantModel",
    "StateSpaceArrays",
    "two_mass_dof",
]

#: JSON schema version of :class:`PlantModel` ("major.minor"; a reader refuses another major).
SCHEMA_VERSION = "1.0"

NAN = float("nan")


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ModelError(f"{name} must be a finite positive number; found {value!r}")


def _check_damping(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise ModelError(f"{name} must be a finite damping ratio >= 0; found {value!r}")


def _check_std(name: str, value: float) -> None:
    # NaN means "not estimated"; otherwise a standard deviation is >= 0.
    if not isinstance(value, (int, float)) or (math.isfinite(value) and value < 0) or math.isinf(value):
        raise ModelError(f"{name} must be >= 0 or NaN (not estimated); found {value!r}")


@dataclass(frozen=True)
class StateSpaceArrays:
    """A plain state-space model ``x' = A x + B u, y = C x + D u`` (or its discrete form).

    Shapes: ``A (n, n)``, ``B (n, m)``, ``C (p, n)``, ``D (p, m)``. ``dt`` is the sample time
    in seconds, or ``None`` for a continuous model.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None = None

    def __iter__(self):
        return iter((self.A, self.B, self.C, self.D))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StateSpaceArrays):
            return NotImplemented
        return self.dt == other.dt and all(
            np.array_equal(a, b) for a, b in zip(self, other)
        )

    __hash__ = None  # type: ignore[assignment]


def _section(w: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Scaled second-order section ``z'' + 2 zeta w z' + w^2 z = w^2 u``.

    States ``x1 = z`` and ``x2 = z'/w`` keep both in the units of ``u``:
    ``x1' = w x2``, ``x2' = w (u - x1) - 2 zeta w x2``.
    """
    A = np.array([[0.0, w], [-w, -2.0 * zeta * w]])
    B = np.array([[0.0], [w]])
    return A, B


@dataclass(frozen=True)
class PlatformMode:
    """The platform's spring-mass mode of one DOF.

    Parameters
    ----------
    f_hz : float
        Eigenfrequency [Hz] (of the coupled platform + robot system).
    zeta : float
        Damping ratio [-].
    gain : float
        Static compliance ``K`` [m/N] for ``tau``, [rad/(N m)] for ``phi``.
    f_hz_std, zeta_std, gain_std : float
        One standard deviation of each; NaN when not estimated.
    """

    f_hz: float
    zeta: float
    gain: float
    f_hz_std: float = NAN
    zeta_std: float = NAN
    gain_std: float = NAN

    def __post_init__(self) -> None:
        _check_positive("platform f_hz", self.f_hz)
        _check_damping("platform zeta", self.zeta)
        _check_positive("platform gain", self.gain)
        for n in ("f_hz_std", "zeta_std", "gain_std"):
            _check_std(f"platform {n}", getattr(self, n))

    @property
    def omega(self) -> float:
        """Angular eigenfrequency [rad/s]."""
        return 2.0 * math.pi * self.f_hz


@dataclass(frozen=True)
class RobotPair:
    """A robot structural mode seen through the collocated actuator: a pole-zero pair.

    Frequencies in Hz, damping ratios dimensionless, standard deviations NaN when not estimated.
    """

    pole_f_hz: float
    pole_zeta: float
    zero_f_hz: float
    zero_zeta: float
    pole_f_hz_std: float = NAN
    pole_zeta_std: float = NAN
    zero_f_hz_std: float = NAN
    zero_zeta_std: float = NAN

    def __post_init__(self) -> None:
        _check_positive("robot pair pole_f_hz", self.pole_f_hz)
        _check_positive("robot pair zero_f_hz", self.zero_f_hz)
        _check_damping("robot pair pole_zeta", self.pole_zeta)
        _check_damping("robot pair zero_zeta", self.zero_zeta)
        for n in ("pole_f_hz_std", "pole_zeta_std", "zero_f_hz_std", "zero_zeta_std"):
            _check_std(f"robot pair {n}", getattr(self, n))


@dataclass(frozen=True)
class DofModel:
    """The plant of one DOF: platform mode, robot pole-zero pairs and an input-output delay.

    Parameters
    ----------
    platform : PlatformMode
    robot_pairs : tuple of RobotPair
        Any number, ordered by pole frequency.
    delay_s : float
        Pure delay [s] between actuator command and measurement (>= 0).
    delay_s_std : float
        Its standard deviation [s]; NaN when not estimated.
    """

    platform: PlatformMode
    robot_pairs: tuple[RobotPair, ...] = ()
    delay_s: float = 0.0
    delay_s_std: float = NAN

    def __post_init__(self) -> None:
        if not isinstance(self.platform, PlatformMode):
            raise ModelError(f"platform must be a PlatformMode; found {type(self.platform).__name__}")
        pairs = tuple(self.robot_pairs)
        if not all(isinstance(p, RobotPair) for p in pairs):
            raise ModelError("robot_pairs must be RobotPair instances")
        object.__setattr__(self, "robot_pairs", tuple(sorted(pairs, key=lambda p: p.pole_f_hz)))
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise ModelError(f"delay_s must be finite and >= 0 s; found {self.delay_s!r}")
        _check_std("delay_s_std", self.delay_s_std)

    # -- frequency response -------------------------------------------------------------
    def frequency_response(self, f_hz: np.ndarray, *, include_delay: bool = True) -> np.ndarray:
        """Complex frequency response ``P(j 2 pi f)``.

        Parameters
        ----------
        f_hz : array_like, shape (n,)
            Frequencies [Hz].
        include_delay : bool
            Multiply by ``exp(-j w T_d)``.

        Returns
        -------
        ndarray of complex, shape (n,)
        """
        s = 2j * math.pi * np.asarray(f_hz, dtype=float).reshape(-1)
        p = self.platform
        w = p.omega
        H = p.gain * w**2 / (s**2 + 2 * p.zeta * w * s + w**2)
        for r in self.robot_pairs:
            wp, wz = 2 * math.pi * r.pole_f_hz, 2 * math.pi * r.zero_f_hz
            H = H * (wp**2 / wz**2) * (s**2 + 2 * r.zero_zeta * wz * s + wz**2) / (
                s**2 + 2 * r.pole_zeta * wp * s + wp**2
            )
        if include_delay:
            H = H * np.exp(-s * self.delay_s)
        return H

    # -- state space --------------------------------------------------------------------
    def to_state_space(self) -> StateSpaceArrays:
        """Continuous state space of the delay-free plant, ``u`` [N or N m] -> DOF [m or rad].

        States: two per robot pair (input side first), then two for the platform. The delay is
        not included (see :meth:`to_discrete`).
        """
        C_prev = np.zeros((1, 0))
        D_prev = np.ones((1, 1))
        A = np.zeros((0, 0))
        B = np.zeros((0, 1))
        # Cascade: u -> pair_1 -> ... -> pair_k -> platform -> y.
        # A pair (s^2+a1 s+a0)/(s^2+b1 s+b0) * b0/a0 = (b0/a0) [1 + ((a1-b1) s + (a0-b0))/(s^2+b1 s+b0)];
        # with the scaled section (x1 = z, x2 = z'/w, z'' + b1 z' + b0 z = b0 u) the strictly
        # proper part is (a0-b0)/b0 x1 + (a1-b1)/w x2.
        sections: list[tuple[float, float, np.ndarray, float]] = []
        for r in self.robot_pairs:
            wp, wz = 2 * math.pi * r.pole_f_hz, 2 * math.pi * r.zero_f_hz
            a1, a0 = 2 * r.zero_zeta * wz, wz**2
            b1, b0 = 2 * r.pole_zeta * wp, wp**2
            K = b0 / a0
            Cs = K * np.array([[(a0 - b0) / b0, (a1 - b1) / wp]])
            sections.append((wp, r.pole_zeta, Cs, K))
        p = self.platform
        sections.append((p.omega, p.zeta, np.array([[p.gain, 0.0]]), 0.0))
        for w, zeta, Cs, Ds in sections:
            As, Bs = _section(w, zeta)
            n = A.shape[0]
            # series connection: the section's input is the previous output y_prev = C_prev x + D_prev u
            A_new = np.zeros((n + 2, n + 2))
            A_new[:n, :n] = A
            A_new[n:, :n] = Bs @ C_prev
            A_new[n:, n:] = As
            B_new = np.vstack([B, Bs @ D_prev])
            C_new = np.hstack([Ds * C_prev, Cs])
            D_new = Ds * D_prev
            A, B, C_prev, D_prev = A_new, B_new, C_new, D_new
        return StateSpaceArrays(A, B, C_prev, D_prev, None)

    def delay_samples(self, fs_hz: float) -> int:
        """The delay rounded to whole samples at ``fs_hz``."""
        _check_positive("fs_hz", fs_hz)
        return int(round(self.delay_s * fs_hz))

    def to_discrete(self, fs_hz: float, *, include_delay: bool = True) -> StateSpaceArrays:
        """Zero-order-hold discretization at ``fs_hz``, the delay as whole samples of shift register.

        ``x[k+1] = Ad x[k] + Bd u[k]``, ``y[k] = Cd x[k] + Dd u[k]``.
        """
        ss = self.to_state_space()
        dt = 1.0 / fs_hz
        n, m = ss.B.shape
        # exact ZOH: expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]
        M = np.zeros((n + m, n + m))
        M[:n, :n] = ss.A * dt
        M[:n, n:] = ss.B * dt
        E = scipy.linalg.expm(M)
        Ad, Bd, Cd, Dd = E[:n, :n], E[:n, n:], ss.C.copy(), ss.D.copy()
        nd = self.delay_samples(fs_hz) if include_delay else 0
        if nd:
            # input shift register q[k+1] = [u[k], q_1..q_{nd-1}]; the plant sees q_nd
            N = n + nd
            A2 = np.zeros((N, N))
            A2[:n, :n] = Ad
            A2[:n, n + nd - 1 : n + nd] = Bd
            for i in range(1, nd):
                A2[n + i, n + i - 1] = 1.0
            B2 = np.zeros((N, m))
            B2[n, 0] = 1.0
            C2 = np.hstack([Cd, np.zeros((1, nd))])
            D2 = np.zeros((1, m))
            return StateSpaceArrays(A2, B2, C2, D2, dt)
        return StateSpaceArrays(Ad, Bd, Cd, Dd, dt)

    def to_scipy(self, fs_hz: float | None = None):
        """A :class:`scipy.signal.StateSpace` (continuous, or discrete ZOH at ``fs_hz``)."""
        import scipy.signal

        ss = self.to_state_space() if fs_hz is None else self.to_discrete(fs_hz)
        if ss.dt is None:
            return scipy.signal.StateSpace(ss.A, ss.B, ss.C, ss.D)
        return scipy.signal.StateSpace(ss.A, ss.B, ss.C, ss.D, dt=ss.dt)

    def to_control(self, fs_hz: float | None = None):
        """A ``control.StateSpace`` (python-control must be installed)."""
        import control

        ss = self.to_state_space() if fs_hz is None else self.to_discrete(fs_hz)
        return control.ss(ss.A, ss.B, ss.C, ss.D, 0 if ss.dt is None else ss.dt)

    @property
    def mass(self) -> float:
        """High-frequency mass (inertia) the actuator sees: ``lim s^2 P(s)`` inverted [kg or kg m^2]."""
        hf = self.platform.gain * self.platform.omega**2
        for r in self.robot_pairs:
            hf *= (r.pole_f_hz / r.zero_f_hz) ** 2
        return 1.0 / hf


@dataclass(frozen=True)
class Provenance:
    """Where a model came from: data, band, method, chosen order and its validation fit."""

    sources: tuple[str, ...] = ()
    band_hz: tuple[float, float] | None = None
    method: str = ""
    order: int | None = None
    order_reason: str = ""
    fit_nrmse_percent: float = NAN
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class PlantModel:
    """The two-DOF plant of the stabilization unit (decoupled ``tau`` and ``phi``).

    Parameters
    ----------
    tau, phi : DofModel
        Translation (input [N], output [m]) and rotation (input [N m], output [rad]).
    provenance : Provenance
        Where the model came from.
    """

    tau: DofModel
    phi: DofModel
    provenance: Provenance = field(default_factory=Provenance)

    def __post_init__(self) -> None:
        for name in DOFS:
            if not isinstance(getattr(self, name), DofModel):
                raise ModelError(f"{name} must be a DofModel; found {type(getattr(self, name)).__name__}")

    def dof(self, name: str) -> DofModel:
        """The model of DOF ``name`` (``"tau"`` or ``"phi"``)."""
        if name not in DOFS:
            raise ModelError(f"DOF must be 'tau' or 'phi'; found {name!r}")
        return getattr(self, name)

    # -- JSON ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form with ``schema_version`` (NaN standard deviations become ``None``)."""

        def clean(v: Any) -> Any:
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            return v

        d = clean(dataclasses.asdict(self))
        return {"schema": "esu.PlantModel", "schema_version": SCHEMA_VERSION, **d}

    def to_json(self, **kwargs: Any) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=kwargs.pop("indent", 2), **kwargs)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "PlantModel":
        """Inverse of :meth:`to_dict`; refuses another schema major version."""
        check_major_version(d, SCHEMA_VERSION, "plant model", ModelError,
                            "Re-create the model with this toolkit version (esu identify).")

        def num(v: Any) -> float:
            return NAN if v is None else float(v)

        def dof(x: Mapping[str, Any]) -> DofModel:
            try:
                p = x["platform"]
                platform = PlatformMode(**{k: num(v) for k, v in p.items()})
                pairs = tuple(RobotPair(**{k: num(v) for k, v in r.items()}) for r in x.get("robot_pairs", ()))
                return DofModel(platform, pairs, num(x.get("delay_s", 0.0)), num(x.get("delay_s_std")))
            except (KeyError, TypeError) as exc:
                raise ModelError(f"plant model JSON is missing or has an unknown field: {exc}") from exc

        try:
            prov_d = dict(d.get("provenance") or {})
            if prov_d.get("band_hz") is not None:
                prov_d["band_hz"] = tuple(float(b) for b in prov_d["band_hz"])
            for k in ("sources", "notes"):
                if k in prov_d:
                    prov_d[k] = tuple(prov_d[k])
            if "fit_nrmse_percent" in prov_d:
                prov_d["fit_nrmse_percent"] = num(prov_d["fit_nrmse_percent"])
            prov = Provenance(**prov_d)
            return cls(dof(d["tau"]), dof(d["phi"]), prov)
        except KeyError as exc:
            raise ModelError(f"plant model JSON lacks {exc}; expected keys 'tau', 'phi'") from exc
        except TypeError as exc:
            raise ModelError(f"plant model JSON has an unknown field: {exc}") from exc

    @classmethod
    def from_json(cls, text: str) -> "PlantModel":
        """Parse JSON text written by :meth:`to_json`."""
        return cls.from_dict(loads_object(text, "plant model", ModelError, "with keys 'tau' and 'phi'"))

    # -- reference plant ----------------------------------------------------------------
    @classmethod
    def nominal(cls) -> "PlantModel":
        """The paper's nominal unit: 0.2 kg at 22 Hz, damping 0.005, one robot mode near 14 Hz.

        Built from a two-mass model (platform ``m`` on spring ``k`` against a robot modal mass
        ``M`` on ``K``): ``x_p/F = (M s^2 + K) / ((m s^2 + k)(M s^2 + K + k) - k^2)`` (undamped
        form), so the zero sits at ``sqrt(K/M)`` = 14 Hz and the coupled poles are computed.
        The rotation uses the same construction with platform inertia 2e-4 kg m^2.
        """
        return cls(
            tau=two_mass_dof(m=0.2, f_platform_hz=22.0, zeta_platform=0.005, M=8.0, f_robot_hz=14.0, zeta_robot=0.02),
            phi=two_mass_dof(m=2.0e-4, f_platform_hz=22.0, zeta_platform=0.005, M=8.0e-3, f_robot_hz=14.0, zeta_robot=0.02),
            provenance=Provenance(method="nominal (paper values, two-mass robot model)"),
        )


def two_mass_dof(
    m: float, f_platform_hz: float, zeta_platform: float, M: float, f_robot_hz: float, zeta_robot: float
) -> DofModel:
    """DOF model of a platform (``m``, uncoupled ``f_platform_hz``) on a robot mode (``M``, ``f_robot_hz``).

    The coupled poles are the roots of ``m M s^4 + (m (K + k) + M k) s^2 + k K`` (undamped);
    damping ratios are carried over from the uncoupled modes (adequate for light damping).
    The zero of ``x_p / F`` is the robot's own mode ``sqrt(K/M)``; the static gain is ``1/k``.
    """
    k = m * (2 * math.pi * f_platform_hz) ** 2
    K = M * (2 * math.pi * f_robot_hz) ** 2
    lam = np.roots([m * M, m * (K + k) + M * k, k * K])  # roots in s^2 (both negative)
    w = np.sort(np.sqrt(-lam.real))
    return DofModel(
        platform=PlatformMode(f_hz=float(w[1] / (2 * math.pi)), zeta=zeta_platform, gain=1.0 / k),
        robot_pairs=(
            RobotPair(
                pole_f_hz=float(w[0] / (2 * math.pi)), pole_zeta=zeta_robot,
                zero_f_hz=f_robot_hz, zero_zeta=zeta_robot,
            ),
        ),
    )
