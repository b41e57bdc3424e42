"""The identified-plant type shared by ``sysid``, ``controller``, ``replay`` and ``datasets`` (core layer).

Also importable as ``sysid.PlantModel`` / ``sysid.model``; it lives in the core layer so that
``controller`` and ``replay`` need not load the identification package.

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

from esu.core.dofs import DOFS
from esu.core.errors import ModelError
from esu.core.interop import PADE_ORDER, dof_continuous_ss, dof_tf, dof_zpk, import_control, plant_ss, save_mat, to_scipy
from esu.core.interop import to_control as dof_to_control
from esu.core.jsonio import Field, Schema, check_document, loads_object
from esu.core.limits import DELAY_S_RANGE, F_HZ_RANGE, GAIN_RANGE, MAX_ROBOT_PAIRS, ZETA_RANGE
from esu.core.lti import StateSpaceArrays, zoh_with_delay

__all__ = [
    "SCHEMA_VERSION",
    "PlatformMode",
    "RobotPair",
    "DofModel",
    "Provenance",
    "PlantModel",
    "StateSpaceArrays",
    "two_mass_dof",
    "PLANT_MODEL_SCHEMA",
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
        if len(pairs) > MAX_ROBOT_PAIRS:
            raise ModelError(f"expected at most {MAX_ROBOT_PAIRS} robot pairs per DOF (esu.core.limits); "
                             f"found {len(pairs)}")
        object.__setattr__(self, "robot_pairs", tuple(sorted(pairs, key=lambda p: p.pole_f_hz)))
        if not (isinstance(self.delay_s, (int, float)) and math.isfinite(self.delay_s)
                and DELAY_S_RANGE[0] <= self.delay_s <= DELAY_S_RANGE[1]):
            raise ModelError(f"delay_s must be finite, >= 0 and <= {DELAY_S_RANGE[1]:g} s; found {self.delay_s!r}")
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
        """Exact zero-order-hold sampling at ``fs_hz``, the delay included with its fractional part.

        ``x[k+1] = Ad x[k] + Bd u[k]``, ``y[k] = Cd x[k]``; the states are the plant's followed by
        ``ceil(delay_s fs_hz)`` past inputs (:func:`esu.core.lti.zoh_with_delay`, the sampling the
        controller and the replay use too). A delay of a whole number of samples is a pure shift.
        """
        _check_positive("fs_hz", fs_hz)
        return zoh_with_delay(self.to_state_space(), fs_hz, self.delay_s if include_delay else 0.0)

    def to_continuous(self, pade_order: int | None = PADE_ORDER) -> StateSpaceArrays:
        """Continuous state space with the delay as a Padé approximant of ``pade_order`` (None: no delay)."""
        return dof_continuous_ss(self, pade_order)

    def to_scipy(self, fs_hz: float | None = None, *, pade_order: int | None = PADE_ORDER):
        """A :class:`scipy.signal.StateSpace`: exact ZOH at ``fs_hz``, or continuous with the delay as Padé.

        Parameters
        ----------
        fs_hz : float, optional
            Sample rate [Hz] of the discrete form (exact, fractional delay included).
        pade_order : int or None
            Order of the delay's Padé approximant in the continuous form (default
            :data:`esu.core.interop.PADE_ORDER` = 6); ``None`` drops the delay.
        """
        return to_scipy(self.to_discrete(fs_hz) if fs_hz is not None else self.to_continuous(pade_order))

    def to_control(self, fs_hz: float | None = None, *, pade_order: int | None = PADE_ORDER):
        """A ``control.StateSpace`` (python-control, extra ``interop``): exact ZOH at ``fs_hz``, or
        continuous with the delay as ``control.pade(delay_s, pade_order)``."""
        return dof_to_control(self, fs_hz, pade_order=pade_order)

    def tf(self) -> tuple[np.ndarray, np.ndarray]:
        """``(num, den)`` in ``s`` of the continuous plant without its delay (see :func:`esu.core.interop.dof_tf`)."""
        return dof_tf(self)

    def zpk(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(zeros, poles, gain)`` [rad/s] of the continuous plant without its delay."""
        return dof_zpk(self)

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


def _num(unit: str, rng: tuple[float, float], *, lo_open: bool = True, required: bool = True) -> Field:
    return Field("number", required=required, unit=unit, lo=rng[0], hi=rng[1], lo_open=lo_open)


_STD = Field("number", required=False, nullable=True, lo=0.0)
_PLATFORM_SCHEMA = Schema({
    "f_hz": _num("Hz", F_HZ_RANGE), "zeta": _num("", ZETA_RANGE, lo_open=False), "gain": _num("", GAIN_RANGE),
    "f_hz_std": _STD, "zeta_std": _STD, "gain_std": _STD,
})
_PAIR_SCHEMA = Schema({
    "pole_f_hz": _num("Hz", F_HZ_RANGE), "pole_zeta": _num("", ZETA_RANGE, lo_open=False),
    "zero_f_hz": _num("Hz", F_HZ_RANGE), "zero_zeta": _num("", ZETA_RANGE, lo_open=False),
    "pole_f_hz_std": _STD, "pole_zeta_std": _STD, "zero_f_hz_std": _STD, "zero_zeta_std": _STD,
})
_DOF_SCHEMA = Schema({
    "platform": Field("object", schema=_PLATFORM_SCHEMA),
    "robot_pairs": Field("array", required=False, max_items=MAX_ROBOT_PAIRS, items=Field("object", schema=_PAIR_SCHEMA)),
    "delay_s": _num("s", DELAY_S_RANGE, lo_open=False, required=False),
    "delay_s_std": _STD,
})
_STRINGS = Field("array", required=False, max_items=10_000, items=Field("string"))
_PROVENANCE_SCHEMA = Schema({
    "sources": _STRINGS,
    "band_hz": Field("array", required=False, nullable=True, min_items=2, max_items=2,
                     items=Field("number", unit="Hz", lo=0.0, hi=F_HZ_RANGE[1])),
    "method": Field("string", required=False),
    "order": Field("integer", required=False, nullable=True, lo=0, hi=MAX_ROBOT_PAIRS),
    "order_reason": Field("string", required=False),
    "fit_nrmse_percent": Field("number", required=False, nullable=True),
    "notes": _STRINGS,
})
#: The keys of a plant-model JSON file (``esu identify -o model.json``), checked before anything is built.
PLANT_MODEL_SCHEMA = Schema(
    fields={
        "tau": Field("object", schema=_DOF_SCHEMA),
        "phi": Field("object", schema=_DOF_SCHEMA),
        "provenance": Field("object", required=False, nullable=True, schema=_PROVENANCE_SCHEMA),
    },
    kind="esu.PlantModel",
    version=SCHEMA_VERSION,
)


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

    # -- interop ------------------------------------------------------------------------
    def to_state_space(self, fs_hz: float | None = None, *, pade_order: int | None = PADE_ORDER
                       ) -> StateSpaceArrays:
        """Both DOF, inputs ``[u_tau, u_phi]``, outputs ``[tau, phi]``: exact ZOH at ``fs_hz``, or
        continuous with each delay as a Padé approximant of ``pade_order`` (None: delays dropped)."""
        return plant_ss(self, fs_hz, pade_order=pade_order)

    def to_scipy(self, fs_hz: float | None = None, *, pade_order: int | None = PADE_ORDER):
        """The 2-input, 2-output :class:`scipy.signal.StateSpace` of :meth:`to_state_space`."""
        return to_scipy(self.to_state_space(fs_hz, pade_order=pade_order))

    def to_control(self, fs_hz: float | None = None, *, pade_order: int | None = PADE_ORDER):
        """The 2-input, 2-output ``control.StateSpace`` (python-control, extra ``interop``), inputs
        ``u_tau, u_phi``, outputs ``tau, phi``; continuous delays via ``control.pade``."""
        control = import_control()
        parts = [dof_to_control(self.dof(d), fs_hz, pade_order=pade_order) for d in DOFS]
        sys = control.append(*parts)
        return control.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, inputs=["u_tau", "u_phi"], outputs=list(DOFS))

    def to_matlab(self, path: Any, fs_hz: float | None = None, *, pade_order: int = PADE_ORDER) -> Any:
        """Write a MATLAB ``.mat`` file (:func:`esu.core.interop.save_mat`); returns its path."""
        return save_mat(self, path, fs_hz, pade_order=pade_order)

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
        """Inverse of :meth:`to_dict`; checks the document against :data:`PLANT_MODEL_SCHEMA` first.

        Refuses another kind of file (e.g. a controller: its ``schema`` key), another schema major
        version, unknown keys, wrong types and values outside :mod:`esu.core.limits`, each with one
        message naming the field (``tau.robot_pairs[0].pole_f_hz``).
        """
        check_document(d, PLANT_MODEL_SCHEMA, "plant model", ModelError,
                       "Re-create the model with this toolkit version (esu identify)")

        def num(v: Any) -> float:
            return NAN if v is None else float(v)

        def dof(x: Mapping[str, Any]) -> DofModel:
            platform = PlatformMode(**{k: num(v) for k, v in x["platform"].items()})
            pairs = tuple(RobotPair(**{k: num(v) for k, v in r.items()}) for r in x.get("robot_pairs", ()))
            return DofModel(platform, pairs, num(x.get("delay_s", 0.0)), num(x.get("delay_s_std")))

        prov_d = dict(d.get("provenance") or {})
        if prov_d.get("band_hz") is not None:
            prov_d["band_hz"] = tuple(float(b) for b in prov_d["band_hz"])
        for k in ("sources", "notes"):
            if k in prov_d:
                prov_d[k] = tuple(prov_d[k])
        if "fit_nrmse_percent" in prov_d:
            prov_d["fit_nrmse_percent"] = num(prov_d["fit_nrmse_percent"])
        return cls(dof(d["tau"]), dof(d["phi"]), Provenance(**prov_d))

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
