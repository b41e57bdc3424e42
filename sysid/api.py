"""``sysid.identify(u, y, fs_hz)``: identification from arrays or DataFrames in one call."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from sysid.errors import SysidError
from sysid.identify import DofIdentifier
from sysid.input_checks import check_series
from sysid.model import DofModel

__all__ = ["identify"]


def _column(x, name: str, column: str | None, what: str) -> np.ndarray:
    """One time series out of an array, Series or DataFrame (``column`` picks a DataFrame's column)."""
    if hasattr(x, "columns"):  # pandas DataFrame
        cols = [str(c) for c in x.columns]
        if column is not None:
            if column not in x.columns:
                raise SysidError(f"{name}: no column {column!r} in the DataFrame; found columns {cols}")
            return check_series(column, x[column].to_numpy(), what=what)
        if len(cols) != 1:
            raise SysidError(f"{name} ({what}) must be one column; found {len(cols)} ({', '.join(cols[:8])}). "
                             f"Name the column ({'input' if name == 'u' else 'output'}=...)")
        return check_series(cols[0], x.iloc[:, 0].to_numpy(), what=what)
    if column is not None:
        raise SysidError(f"{name}: a column name ({column!r}) was given but {name} is not a DataFrame")
    return check_series(name, np.asarray(x.to_numpy() if hasattr(x, "to_numpy") else x), what=what)


def identify(
    u,
    y=None,
    fs_hz: float | None = None,
    *,
    input: str | None = None,  # noqa: A002 - the name users look for
    output: str | None = None,
    excitation: Mapping[str, Any] | np.ndarray | None = None,
    r=None,
    band_hz: tuple[float, float] = (4.0, 60.0),
    n_pairs: int | None = None,
    max_pairs: int = 2,
    estimator: str = "auto",
    n_periods: int | None = None,
    settle_s: float | str = 0.0,
    return_identifier: bool = False,
    **params: Any,
) -> DofModel | DofIdentifier:
    """Identify a single-input single-output plant from sampled input and output.

    Parameters
    ----------
    u : array-like, shape (n,) or (n, 1), pandas Series or DataFrame
        Input (e.g. actuator force [N]), time first. With ``y=None``, a DataFrame holding both
        the ``input`` and the ``output`` column.
    y : array-like, shape (n,) or (n, 1), Series or DataFrame, optional
        Measured output (e.g. displacement [m]), same sample times as ``u``.
    fs_hz : float
        Sample rate [Hz].
    input, output : str, optional
        Column names when ``u`` / ``y`` are DataFrames.
    excitation : dict or array-like, optional
        A description (:attr:`sysid.Excitation.description`) or the measured excitation signal,
        shape (n,), on which the period is detected. Default: detected on ``u``; periodic data go
        to period averaging, anything else to the local polynomial method (:func:`sysid.frf_lpm`).
    r : array-like, shape (n,), optional
        Closed loop: the injected excitation (``u`` then is the total actuator signal, controller
        included). The FRF is taken through it (``T_yr / T_ur``; period averaging when periodic),
        free of the bias that noise fed back through the controller gives a direct estimate.
    band_hz : (float, float)
        Fit band [Hz].
    n_pairs, max_pairs : int
        Fixed number of pole-zero pairs above the main mode, or the largest number tried.
    estimator : str
        FRF estimator (:class:`DofIdentifier`): ``auto``, ``periodic``, ``lpm``, ``H1``, ...
    n_periods : int, optional
        Whole excitation periods in the record (when the period is known but not detectable).
    settle_s : float or "auto"
        Leading time dropped as transient [s] (default 0: the local polynomial method and the
        transient test of period averaging handle it).
    return_identifier : bool
        Return the fitted :class:`DofIdentifier` (FRF, candidate fits, validation, warnings) instead
        of its model.
    **params
        Further :class:`DofIdentifier` parameters.

    Returns
    -------
    DofModel
        The identified model with a standard deviation for every quantity (``model.platform.f_hz``,
        ``model.platform.f_hz_std``, ...). Suspicious findings are issued as :class:`SysidWarning`.

    Examples
    --------
    >>> model = sysid.identify(force_n, displacement_m, fs_hz=5000.0, band_hz=(4, 60))  # doctest: +SKIP
    >>> model.platform.f_hz, model.platform.f_hz_std  # doctest: +SKIP
    """
    if y is None:
        if not hasattr(u, "columns") or input is None or output is None:
            raise SysidError("identify(frame, fs_hz=...) with one DataFrame needs input= and output= column names; "
                             "or pass u and y separately")
        frame = u
        u_arr = _column(frame, "u", input, "the input")
        y_arr = _column(frame, "y", output, "the output")
    else:
        u_arr = _column(u, "u", input, "the input")
        y_arr = _column(y, "y", output, "the output")
    if fs_hz is None or not (isinstance(fs_hz, (int, float, np.floating)) and fs_hz > 0):
        raise SysidError(f"fs_hz must be the sample rate [Hz], a positive number; found {fs_hz!r}")
    if u_arr.size != y_arr.size:
        raise SysidError(f"u and y must have the same number of samples; found {u_arr.size} and {y_arr.size}")
    desc: Mapping[str, Any] | None = None
    if isinstance(excitation, Mapping):
        desc = excitation
    elif excitation is not None:
        from sysid.measured import measured_description

        e = check_series("excitation", np.asarray(excitation), what="the measured excitation")
        if e.size != u_arr.size:
            raise SysidError(f"the excitation must have the samples of u ({u_arr.size}); found {e.size}")
        desc = measured_description(e, float(fs_hz), source="period detected on the given excitation")
        if desc is None and estimator == "periodic":
            raise SysidError("estimator 'periodic' but the given excitation is not periodic; give n_periods= or "
                             "use estimator='lpm'")
    idf = DofIdentifier(band_hz=band_hz, n_pairs=n_pairs, max_pairs=max_pairs, estimator=estimator,
                        n_periods=n_periods, settle_s=settle_s, **params)
    r_arr = None
    if r is not None:
        r_arr = _column(r, "r", None, "the excitation")
        if r_arr.size != u_arr.size:
            raise SysidError(f"r must have the samples of u ({u_arr.size}); found {r_arr.size}")
    idf.fit(u_arr, y_arr, float(fs_hz), excitation=desc, r=r_arr)
    return idf if return_identifier else idf.model_
