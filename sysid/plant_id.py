"""Two-DOF identification from an ESU stabilizer frame (or a log) to a :class:`PlantModel`."""

from __future__ import annotations

import math
import warnings
from typing import Any, Mapping

import numpy as np

from esu.core.dofs import DOFS
from esu.core.modes import IDENT_MODES, Mode
from esu.core.rigconfig import (
    DEFAULT_ACTUATOR_ARM_M,
    DEFAULT_D_M,
    DEFAULT_FORCE_CONSTANT_N_PER_A,
    rig_config,
)
from sysid.coordinates import currents_to_dof_forces, sensors_to_dof
from sysid.errors import SysidError, SysidWarning
from sysid.identify import DofIdentifier
from sysid.model import PlantModel, PlatformMode, Provenance

__all__ = ["PlantIdentifier", "coupling_warning", "dof_signals", "excitation_for", "ident_rows", "identify_log", "dof_summary",
           "summary", "DOFS", "COUPLING_HALF_WIDTHS"]

#: the other DOF's mode closer than this many half-power half-widths (zeta f) biases the platform estimate
COUPLING_HALF_WIDTHS = 1.5



def dof_signals(frame, *, d_m: float, actuator_arm_m: float, force_constant_n_per_a,
                current: str = "i_des") -> dict[str, np.ndarray]:
    """DOF coordinates of a stabilizer frame: ``tau, phi`` (eq. 2), ``u_tau, u_phi`` and excitations ``r_tau, r_phi``.

    Parameters
    ----------
    frame : pandas.DataFrame or mapping of arrays
        Columns ``x_l, x_r, i_des_l, i_des_r`` (or ``i_meas_*``), optionally ``exc_l, exc_r``.
    d_m, actuator_arm_m : float
        Sensor spacing and actuator arm [m].
    force_constant_n_per_a : float or (float, float)
        Force constants [N/A].
    current : {"i_des", "i_meas"}
        Which current is the input (desired currents are noise-free; measured ones include the
        current loop).
    """
    need = ["x_l", "x_r", f"{current}_l", f"{current}_r"]
    missing = [c for c in need if c not in frame]
    if missing:
        raise SysidError(f"the stabilizer data lacks columns {missing}; found {list(frame.keys())}. "
                         "Expected the /esu/stabilizer channel of docs/interfaces.md")
    tau, phi = sensors_to_dof(np.asarray(frame["x_l"], float), np.asarray(frame["x_r"], float), d_m)
    u_tau, u_phi = currents_to_dof_forces(np.asarray(frame[f"{current}_l"], float),
                                          np.asarray(frame[f"{current}_r"], float), actuator_arm_m,
                                          force_constant_n_per_a)
    out = {"tau": tau, "phi": phi, "u_tau": u_tau, "u_phi": u_phi}
    if "exc_l" in frame and "exc_r" in frame:
        out["r_tau"], out["r_phi"] = currents_to_dof_forces(np.asarray(frame["exc_l"], float),
                                                            np.asarray(frame["exc_r"], float), actuator_arm_m,
                                                            force_constant_n_per_a)
    return out


def coupling_warning(own: PlatformMode, other: PlatformMode) -> str:
    """A warning when the other DOF's platform mode lies inside this platform mode's resonance, else ``""``.

    The spring layout decouples ``tau`` and ``phi`` only to first order: each DOF's response carries
    the other DOF's mode as a pole-zero pair whose pole and zero are ~0.01-0.05 % apart (too close
    to be fitted or reported), yet inside this DOF's own resonance, where the SNR is highest, it
    shifts the fitted platform f and zeta by far more than their standard deviations. On the
    truth rig (150 open-loop runs) 65 % of the platform estimates with the other mode within one
    half-power half-width ``zeta f`` were off by more than 3 sigma, 10-20 % beyond that; the test is
    ``|f_other - f| < COUPLING_HALF_WIDTHS zeta f``.
    """
    half_width = own.zeta * own.f_hz
    dist = abs(other.f_hz - own.f_hz)
    if not (half_width > 0 and dist < COUPLING_HALF_WIDTHS * half_width):
        return ""
    return (f"the other DOF's mode at {other.f_hz:.3f} Hz lies {dist / half_width:.2f} half-power half-widths "
            f"(zeta f = {half_width:.3f} Hz) from this platform mode at {own.f_hz:.3f} Hz: its coupling (a "
            "pole-zero pair too close to fit) can bias the platform f and zeta beyond their standard deviations")


def excitation_for(excitation: Mapping[str, Any] | None, dof: str) -> dict[str, Any] | None:
    """The excitation description that applies to ``dof``.

    Accepts one description for both DOF (has ``kind``) or ``{"tau": {...}, "phi": {...}}``.
    """
    if not excitation:
        return None
    if "kind" in excitation:
        return dict(excitation)
    sub = excitation.get(dof)
    return dict(sub) if sub else None


class PlantIdentifier:
    """Identify both DOF of the unit from stabilizer data.

    Parameters
    ----------
    band_hz : (float, float)
        Fit band [Hz] for both DOF.
    current : {"i_des", "i_meas"}
        Current used as input.
    closed_loop : bool or None
        ``None``: decide from the frame's ``mode`` column (3 = ``ident_closed``).
    **dof_params
        Passed to :class:`DofIdentifier` (``n_pairs``, ``max_pairs``, ``estimator``, ``settle_s``...).

    Attributes
    ----------
    model_ : PlantModel
    dof_ : dict of str to DofIdentifier
        The fitted per-DOF identifiers (FRFs, candidate fits, validation, warnings).
    warnings_ : list of str
    """

    def __init__(self, *, band_hz: tuple[float, float] = (4.0, 60.0), current: str = "i_des",
                 closed_loop: bool | None = None, **dof_params: Any) -> None:
        self.band_hz = band_hz
        self.current = current
        self.closed_loop = closed_loop
        self.dof_params = dof_params

    def fit(self, frame, *, fs_hz: float, d_m: float = DEFAULT_D_M, actuator_arm_m: float = DEFAULT_ACTUATOR_ARM_M,
            force_constant_n_per_a=DEFAULT_FORCE_CONSTANT_N_PER_A, excitation: Mapping[str, Any] | None = None,
            controller_frf: Mapping[str, Any] | None = None, sources: tuple[str, ...] = ()) -> "PlantIdentifier":
        """Fit both DOF.

        Parameters
        ----------
        frame : pandas.DataFrame or mapping of arrays
            The 5 kHz stabilizer samples (columns of ``/esu/stabilizer``).
        fs_hz : float
            Sample rate [Hz].
        excitation : dict, optional
            Excitation description (one for both DOF, or per DOF under ``tau``/``phi``).
        controller_frf : dict, optional
            Per DOF the known controller response (for ``estimator="indirect"``).
        sources : tuple of str
            Names of the data (for the provenance).
        """
        sig = dof_signals(frame, d_m=d_m, actuator_arm_m=actuator_arm_m, force_constant_n_per_a=force_constant_n_per_a,
                          current=self.current)
        closed = self.closed_loop
        if closed is None:
            modes = np.asarray(frame["mode"]) if "mode" in frame else np.zeros(0)
            closed = bool(modes.size and np.mean(modes == Mode.ident_closed) > 0.5)
        self.closed_loop_ = closed
        self.dof_: dict[str, DofIdentifier] = {}
        self.warnings_: list[str] = []
        models = {}
        for dof in DOFS:
            exc = excitation_for(excitation, dof)
            r = sig.get(f"r_{dof}")
            if r is not None and not np.any(r):
                r = None
            if closed and r is None:
                raise SysidError(f"closed-loop data but no excitation in exc_l/exc_r for {dof}: the closed-loop "
                                 "estimators need the injected excitation")
            params = dict(self.dof_params)
            idf = DofIdentifier(band_hz=self.band_hz, **params)
            try:
                idf.fit(sig[f"u_{dof}"], sig[dof], fs_hz, excitation=exc, r=r if closed else None,
                        controller_frf=(controller_frf or {}).get(dof))
            except SysidError as exc_:
                raise SysidError(f"{dof}: {exc_}") from exc_
            self.dof_[dof] = idf
            self.warnings_ += [f"{dof}: {w}" for w in idf.warnings_]
            models[dof] = idf.model_
        t, p = self.dof_["tau"], self.dof_["phi"]
        for own, other in ((t, p), (p, t)):
            msg = coupling_warning(own.model_.platform, other.model_.platform)
            if msg:
                own.warnings_.append(msg)
                warnings.warn(f"{'tau' if own is t else 'phi'}: {msg}", SysidWarning, stacklevel=2)
                self.warnings_.append(f"{'tau' if own is t else 'phi'}: {msg}")
        nr = [d.validation_.nrmse_percent for d in (t, p) if d.validation_ is not None]
        prov = Provenance(
            sources=tuple(sources),
            band_hz=(min(t.band_hz_[0], p.band_hz_[0]), max(t.band_hz_[1], p.band_hz_[1])),
            method=f"{t.estimator_} FRF + SK start + ML fit ({'closed' if closed else 'open'} loop)",
            order=int(max(t.order_, p.order_)),
            order_reason=f"tau: {t.order_reason_} | phi: {p.order_reason_}",
            fit_nrmse_percent=float(max(nr)) if nr else math.nan,
            notes=tuple(self.warnings_),
        )
        self.model_ = PlantModel(models["tau"], models["phi"], prov)
        return self


def ident_rows(frame) -> slice:
    """The longest contiguous run of identification samples (mode 2 or 3); everything if no ``mode`` column."""
    if "mode" not in frame:
        return slice(0, len(frame))
    m = np.isin(np.asarray(frame["mode"]), IDENT_MODES)
    if not m.any():
        raise SysidError(
            "the log has no identification samples (mode ident_open = 2 or ident_closed = 3); found modes "
            f"{sorted(set(int(x) for x in np.unique(np.asarray(frame['mode']))))}. Record an identification run."
        )
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m.astype(np.int8), [0]])))
    starts, ends = edges[::2], edges[1::2]
    i = int(np.argmax(ends - starts))
    return slice(int(starts[i]), int(ends[i]))


def identify_log(log, *, name: str | None = None, **params: Any) -> PlantIdentifier:
    """Identify both DOF from a ``logging_io.Log`` (its ``stabilizer`` frame and ``config``).

    Uses ``config["fs_hz"]``, ``d_m``, ``actuator_arm_m``, ``force_constant_n_per_a`` and
    ``excitation``; only the longest run of identification samples is used. In closed loop the
    known controller from ``config["controller"]`` makes ``auto`` use the indirect estimator.
    """
    rig = rig_config(log, error=SysidError)
    cfg = rig.extra
    frame = log.stabilizer
    rows = ident_rows(frame)
    part = frame.iloc[rows] if hasattr(frame, "iloc") else {k: np.asarray(v)[rows] for k, v in frame.items()}
    ctrl = None
    est = params.get("estimator", "auto")
    if est == "indirect" and not cfg.get("controller"):
        raise SysidError("estimator 'indirect' needs the controller that ran (esu.config 'controller'); none found")
    if est in ("indirect", "auto") and cfg.get("controller"):
        from sysid.controller_frf import controller_frf  # the known controller (used in closed loop only)

        ctrl = {dof: controller_frf(cfg["controller"], dof) for dof in DOFS}
    pid = PlantIdentifier(**params)
    return pid.fit(part, fs_hz=rig.fs_hz, d_m=rig.d_m, actuator_arm_m=rig.actuator_arm_m,
                   force_constant_n_per_a=rig.force_constant_n_per_a, excitation=cfg.get("excitation"),
                   controller_frf=ctrl, sources=(name or str(getattr(log, "path", "log")),))


def summary(pid: PlantIdentifier) -> dict[str, Any]:
    """The ``esu identify --json`` view: per DOF platform, robot pairs (with std), order, validation, warnings."""
    out: dict[str, Any] = {dof: dof_summary(pid.dof_[dof]) for dof in DOFS}
    out["closed_loop"] = pid.closed_loop_
    return out


def dof_summary(idf: DofIdentifier) -> dict[str, Any]:
    """One DOF's part of :func:`summary` (also ``esu identify --input ... --output-channel ...``)."""
    m = idf.model_
    v = idf.validation_
    return {
        "platform": {"f_hz": m.platform.f_hz, "zeta": m.platform.zeta, "f_hz_std": m.platform.f_hz_std,
                     "zeta_std": m.platform.zeta_std, "gain": m.platform.gain, "gain_std": m.platform.gain_std},
        "robot_pairs": [
            {"pole_f_hz": r.pole_f_hz, "pole_zeta": r.pole_zeta, "zero_f_hz": r.zero_f_hz,
             "zero_zeta": r.zero_zeta, "pole_f_hz_std": r.pole_f_hz_std, "zero_f_hz_std": r.zero_f_hz_std,
             "pole_zeta_std": r.pole_zeta_std, "zero_zeta_std": r.zero_zeta_std}
            for r in m.robot_pairs
        ],
        "delay_s": m.delay_s,
        "delay_s_std": m.delay_s_std,
        "order": idf.order_,
        "order_reason": idf.order_reason_,
        "estimator": idf.estimator_,
        "excitation": {k: idf.excitation_.get(k) for k in ("kind", "period_samples", "n_periods", "source")
                       if k in idf.excitation_} or None,
        "band_hz": list(idf.band_hz_),
        "n_lines": int(idf.frf_.f_hz.size),
        "n_averages": int(idf.frf_.n_avg),
        "reduced_chi2": idf.fits_[idf.order_].reduced_chi2,
        "validation": None if v is None else {
            "nrmse_percent": v.nrmse_percent, "fit_percent": v.fit_percent, "n_samples": v.n_samples,
            "residual_autocorr_outside_99": v.frac_auto_outside,
            "input_crosscorr_outside_99": v.frac_cross_outside,
        },
        "subspace_check": idf.subspace_diff_ or None,
        "warnings": list(idf.warnings_),
    }
