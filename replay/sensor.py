"""The eddy-current sensor model: coloured noise, quantization and delay.

Each sensor reading is ``s[k] = x[k - n_d] + n[k] + c[k]`` quantized to ``q``, where ``n`` is an
autoregressive process (its spectrum)

    n[k] = a_1 n[k-1] + ... + a_p n[k-p] + e[k],     e ~ N(0, sigma_e^2)

scaled so that ``std(n) = noise_std_m`` (``noise_ar = ()`` is white noise), and ``c`` a slow
first-order (drift-like) component with standard deviation ``coloured_std_m`` and corner
``coloured_corner_hz``:

    c[k+1] = b c[k] + sqrt(1 - b^2) coloured_std_m v[k],   b = exp(-2 pi f_c / fs)

The slow part matters most: the stabilizer follows it, so it moves the true tool.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Mapping

import numpy as np
import scipy.linalg
import scipy.signal

from esu.core.jsonio import Field, Schema, check_document, loads_object
from esu.core.limits import F_HZ_RANGE, MAX_AR_ORDER, MAX_DELAY_SAMPLES, SENSOR_M_RANGE
from esu.core.rigconfig import DEFAULT_FS_HZ
from replay.errors import ReplayDataError, ReplayInputError

__all__ = ["SENSOR_SCHEMA_VERSION", "NoiseDraw", "SensorModel", "ar_fit", "estimate_quantization", "noise_floor_std",
           "fit_slow_component"]

SENSOR_SCHEMA_VERSION = "1.0"
_NAN = float("nan")

_SENSOR_M = Field("number", required=False, unit="m", lo=SENSOR_M_RANGE[0], hi=SENSOR_M_RANGE[1])
#: The keys of a sensor-model file (``sensor_model.json`` of ``esu replay --report``).
SENSOR_SCHEMA = Schema(
    fields={"noise_std_m": _SENSOR_M,
            "noise_ar": Field("array", required=False, max_items=MAX_AR_ORDER, items=Field("number", lo=-10, hi=10)),
            "quantization_m": _SENSOR_M,
            "delay_samples": Field("integer", required=False, lo=0, hi=MAX_DELAY_SAMPLES),
            "source": Field("string", required=False),
            "coloured_std_m": _SENSOR_M,
            "coloured_corner_hz": Field("number", required=False, unit="Hz", lo=0.0, hi=F_HZ_RANGE[1]),
            # standard deviations of the estimates (null: not estimated)
            "noise_std_m_std": Field("number", required=False, unit="m", lo=0.0, nullable=True),
            "coloured_std_m_std": Field("number", required=False, unit="m", lo=0.0, nullable=True),
            "coloured_corner_hz_std": Field("number", required=False, unit="Hz", lo=0.0, nullable=True)},
    kind="esu.SensorModel",
    version=SENSOR_SCHEMA_VERSION,
)


def _standard_normals(rng: np.random.Generator, n_samples: int) -> np.ndarray:
    """``rng.standard_normal((n_samples, 2))``: the same numbers and generator state, compiled fill."""
    from replay.kernel import standard_normal_fill

    out = np.empty((n_samples, 2))
    standard_normal_fill(rng, out)
    return out


@functools.lru_cache(maxsize=64)
def _ar_gain(ar: tuple[float, ...]) -> float:
    """``sqrt(sum h_k^2)`` of the AR(p) filter ``1 / (1 - a_1 z^-1 - ... - a_p z^-p)`` (unit-variance input)."""
    imp = np.zeros(4096)
    imp[0] = 1.0
    h = scipy.signal.lfilter([1.0], np.r_[1.0, -np.asarray(ar)], imp)
    return math.sqrt(float(np.dot(h, h)))


@dataclass(frozen=True, eq=False)
class NoiseDraw:
    """The random numbers of one sensor-noise draw and the gains that form the noise from them:

        n[k] = g_w e_w[k] + c[k],   c[k] = g_c e_c[k] + b c[k-1],   c[-1] = c0

    Attributes
    ----------
    white : ndarray, shape (N, 2)
        Standard normals ``e_w`` of the fast part (or, for AR noise, the ready fast part, ``g_w = 1``).
    white_gain : float
        ``g_w`` [m].
    slow : ndarray, shape (N, 2) or (0, 2)
        Standard normals ``e_c`` of the slow first-order part; ``(0, 2)`` when there is none.
    slow_b, slow_gain : float
        ``b = exp(-2 pi f_c / fs)`` and ``g_c = sqrt(1 - b^2) coloured_std_m`` [m].
    slow_c0 : ndarray, shape (2,)
        Stationary start ``c0`` [m].
    """

    white: np.ndarray
    white_gain: float
    slow: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    slow_b: float = 0.0
    slow_gain: float = 0.0
    slow_c0: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def noise(self) -> np.ndarray:
        """The noise ``(N, 2)`` [m], vectorised (``scipy.signal.lfilter`` on the first-order part)."""
        out = self.white * self.white_gain
        if self.slow.shape[0]:
            v = self.slow_gain * self.slow
            c, _ = scipy.signal.lfilter([1.0], [1.0, -self.slow_b], v, axis=0, zi=(self.slow_b * self.slow_c0)[None, :])
            out = out + c
        return out


@dataclass(frozen=True)
class SensorModel:
    """Noise, quantization and delay of the two eddy-current sensors (the same model for both).

    Parameters
    ----------
    noise_std_m : float
        Standard deviation of each sensor's noise [m] (the paper's floor is about 10 µm).
    noise_ar : tuple of float
        AR coefficients ``a_1..a_p`` of the noise spectrum; ``()`` for white noise.
    quantization_m : float
        Quantization step [m]; 0 for none.
    delay_samples : int
        Sensor delay in whole controller samples (>= 0).
    source : str
        Where the numbers came from (``"default"``, ``"quiet segment"``, ``"innovations"``, ...).
    coloured_std_m, coloured_corner_hz : float
        Standard deviation [m] and corner [Hz] of the slow first-order part.
    noise_std_m_std, coloured_std_m_std, coloured_corner_hz_std : float
        Standard deviations of the three estimates (NaN: not estimated); the Monte Carlo's model draws
        draw the parameters from them (:meth:`drawn`).
    """

    noise_std_m: float = 10e-6
    noise_ar: tuple[float, ...] = ()
    quantization_m: float = 0.0
    delay_samples: int = 0
    source: str = "default"
    coloured_std_m: float = 0.0
    coloured_corner_hz: float = 0.0
    noise_std_m_std: float = _NAN
    coloured_std_m_std: float = _NAN
    coloured_corner_hz_std: float = _NAN

    def __post_init__(self) -> None:
        for name in ("noise_std_m_std", "coloured_std_m_std", "coloured_corner_hz_std"):
            v = getattr(self, name)
            v = _NAN if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)
            object.__setattr__(self, name, v)  # one NaN object: models compare equal after a JSON round trip
            if not (math.isnan(v) or (math.isfinite(v) and v >= 0)):
                raise ReplayInputError(f"{name} must be a standard deviation >= 0 or NaN; found {v!r}")
        if not (math.isfinite(self.coloured_std_m) and self.coloured_std_m >= 0):
            raise ReplayInputError(f"coloured_std_m must be a finite std >= 0 in m; found {self.coloured_std_m!r}")
        if not (math.isfinite(self.coloured_corner_hz) and self.coloured_corner_hz >= 0):
            raise ReplayInputError(f"coloured_corner_hz must be >= 0 Hz; found {self.coloured_corner_hz!r}")
        if self.coloured_std_m > 0 and self.coloured_corner_hz <= 0:
            raise ReplayInputError("a coloured noise part needs coloured_corner_hz > 0")
        if not (math.isfinite(self.noise_std_m) and self.noise_std_m >= 0):
            raise ReplayInputError(f"noise_std_m must be a finite std >= 0 in m; found {self.noise_std_m!r}")
        if not (math.isfinite(self.quantization_m) and self.quantization_m >= 0):
            raise ReplayInputError(f"quantization_m must be >= 0 m; found {self.quantization_m!r}")
        if not (isinstance(self.delay_samples, (int, np.integer)) and 0 <= self.delay_samples <= MAX_DELAY_SAMPLES):
            raise ReplayInputError(f"delay_samples must be an integer >= 0 and <= {MAX_DELAY_SAMPLES}; "
                                   f"found {self.delay_samples!r}")
        ar = tuple(float(a) for a in self.noise_ar)
        object.__setattr__(self, "noise_ar", ar)
        object.__setattr__(self, "delay_samples", int(self.delay_samples))
        if ar:
            roots = np.roots(np.r_[1.0, -np.asarray(ar)])
            if np.any(np.abs(roots) >= 1.0):
                raise ReplayInputError(
                    f"noise_ar {ar} is not a stable AR process (a root has |z| >= 1); fit it again or pass ()"
                )

    # -- noise --------------------------------------------------------------------------
    def innovation_std(self) -> float:
        """``sigma_e`` so that the AR process has standard deviation ``noise_std_m``.

        ``var(n) = sigma_e^2 sum_k h_k^2`` with ``h`` the AR filter's impulse response (4096 samples;
        computed once per model).
        """
        if not self.noise_ar:
            return self.noise_std_m
        return self.noise_std_m / _ar_gain(self.noise_ar)

    def draw(self, n_samples: int, rng: np.random.Generator, fs_hz: float = DEFAULT_FS_HZ) -> "NoiseDraw":
        """The random numbers of one noise draw of both sensors (see :class:`NoiseDraw`).

        ``NoiseDraw.noise()`` forms the noise from them; the replay kernel forms the same noise
        inside its loop.
        """
        if not isinstance(rng, np.random.Generator):
            raise ReplayInputError(f"rng must be a numpy.random.Generator; found {type(rng).__name__}")
        if not self.noise_ar:
            white, gain = _standard_normals(rng, n_samples), self.noise_std_m
        else:
            burn = 2000
            e = _standard_normals(rng, n_samples + burn) * self.innovation_std()
            # AR(p) recursion n[k] = sum a_i n[k-i] + e[k] (low order, stable)
            white = scipy.signal.lfilter([1.0], np.r_[1.0, -np.asarray(self.noise_ar)], e, axis=0)[burn:]
            gain = 1.0
        if self.coloured_std_m > 0:
            b = math.exp(-2 * math.pi * self.coloured_corner_hz / fs_hz)
            g = math.sqrt(1 - b * b) * self.coloured_std_m
            slow = _standard_normals(rng, n_samples)
            c0 = rng.standard_normal(2) * self.coloured_std_m  # stationary start
            return NoiseDraw(white, gain, slow, b, g, c0)
        return NoiseDraw(white, gain)

    def noise(self, n_samples: int, rng: np.random.Generator, fs_hz: float = DEFAULT_FS_HZ) -> np.ndarray:
        """Noise of both sensors, shape ``(n_samples, 2)`` [m] (independent, stationary start)."""
        return self.draw(n_samples, rng, fs_hz).noise()

    def psd(self, f_hz: np.ndarray, fs_hz: float) -> np.ndarray:
        """One-sided noise PSD of one sensor [m^2/Hz] at ``f_hz``."""
        z = np.exp(-2j * math.pi * np.asarray(f_hz, dtype=float) / fs_hz)
        den = np.ones_like(z)
        for i, a in enumerate(self.noise_ar, start=1):
            den = den - a * z**i
        out = 2.0 * self.innovation_std() ** 2 / fs_hz / np.abs(den) ** 2
        if self.coloured_std_m > 0:
            b = math.exp(-2 * math.pi * self.coloured_corner_hz / fs_hz)
            out = out + 2.0 * (1 - b * b) * self.coloured_std_m**2 / fs_hz / np.abs(1 - b * z) ** 2
        return out

    @property
    def total_std_m(self) -> float:
        """Standard deviation of the whole noise (both parts) [m]."""
        return math.hypot(self.noise_std_m, self.coloured_std_m)

    # -- JSON ---------------------------------------------------------------------------
    @property
    def uncertain(self) -> bool:
        """True when a parameter of the slow part or the white level carries a finite std > 0."""
        return any(math.isfinite(v) and v > 0 for v in (self.noise_std_m_std, self.coloured_std_m_std,
                                                         self.coloured_corner_hz_std))

    def drawn(self, rng: np.random.Generator) -> "SensorModel":
        """A draw of the noise parameters from their standard deviations (log-normal, independent; a
        parameter without std is kept)."""
        z = rng.standard_normal(3)
        out = {}
        for zi, name in zip(z, ("noise_std_m", "coloured_std_m", "coloured_corner_hz")):
            v, sd = getattr(self, name), getattr(self, name + "_std")
            if v > 0 and math.isfinite(sd) and sd > 0:
                s_log = math.sqrt(math.log1p((sd / v) ** 2))
                out[name] = v * math.exp(s_log * float(zi) - 0.5 * s_log * s_log)
        return replace(self, **out) if out else self

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["noise_ar"] = list(self.noise_ar)
        for k in ("noise_std_m_std", "coloured_std_m_std", "coloured_corner_hz_std"):
            d[k] = None if not math.isfinite(d[k]) else d[k]
        return {"schema": "esu.SensorModel", "schema_version": SENSOR_SCHEMA_VERSION, **d}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SensorModel":
        """A sensor model from its dict; checked against :data:`SENSOR_SCHEMA` first."""
        check_document(d, SENSOR_SCHEMA, "sensor model", ReplayInputError)
        return cls(**{k: d[k] for k in SENSOR_SCHEMA.fields if k in d})

    @classmethod
    def from_json(cls, text: str) -> "SensorModel":
        return cls.from_dict(loads_object(text, "sensor model", ReplayInputError, "SensorModel.to_json"))


def ar_fit(x: np.ndarray, order: int = 2) -> tuple[tuple[float, ...], float]:
    """Yule-Walker AR fit of a noise record.

    ``r_i = sum_j a_j r_{|i-j|}`` (Toeplitz system) for ``i = 1..p``; returns ``(a, std(x))``.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Zero-mean noise samples [m].
    order : int
        AR order ``p`` (0 gives white noise).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 10 * (order + 1):
        raise ReplayDataError(f"a noise record of shape (n,) with n >= {10 * (order + 1)} expected; found {x.shape}")
    x = x - x.mean()
    std = float(x.std())
    if order == 0 or std == 0.0:
        return (), std
    n = x.size
    r = np.array([np.dot(x[: n - i], x[i:]) / n for i in range(order + 1)])
    a = scipy.linalg.solve_toeplitz(r[:order], r[1 : order + 1])
    return tuple(float(v) for v in a), std


def estimate_quantization(x: np.ndarray) -> float:
    """Quantization step of raw sensor readings [m], or 0 when they do not sit on a grid.

    The step is the smallest positive difference between distinct values; it is accepted only if
    every value lies within 1 % of a step from a multiple of it.
    """
    x = np.asarray(x, dtype=float).ravel()
    x = x[np.isfinite(x)]
    u = np.unique(x)
    if u.size < 3:
        return 0.0
    diffs = np.diff(u)
    q = float(diffs.min())
    if q <= 0 or u.size > 0.5 * x.size:
        return 0.0
    frac = np.abs(u / q - np.round(u / q))
    return q if float(frac.max()) < 0.01 else 0.0


def noise_floor_std(x: np.ndarray, fs_hz: float, band: tuple[float, float] = (0.6, 0.95)) -> float:
    """Standard deviation of white noise from the PSD floor of a record [m].

    The median Welch PSD over ``band`` (fractions of the Nyquist frequency, where the tool's motion
    has rolled off) is the white level ``S = 2 sigma^2 / fs`` (one-sided), so ``sigma = sqrt(S fs / 2)``.
    """
    import scipy.signal as sig

    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 256:
        raise ReplayDataError(f"a record of shape (n,) with n >= 256 expected for the noise floor; found {x.shape}")
    f, p = sig.welch(x - x.mean(), fs=fs_hz, nperseg=min(4096, x.size))
    nyq = fs_hz / 2.0
    sel = (f >= band[0] * nyq) & (f <= band[1] * nyq)
    return float(math.sqrt(np.median(p[sel]) * fs_hz / 2.0))


def fit_slow_component(x: np.ndarray, fs_hz: float, max_lag_s: float = 0.1) -> tuple[float, float]:
    """Slow first-order noise part from a quiet record (robot still): ``(std [m], corner [Hz])``.

    For white plus first-order noise the autocovariance is ``r(0) = s_w^2 + s_c^2`` and
    ``r(k) = s_c^2 b^k`` for ``k >= 1``; a straight-line fit of ``log r(k)`` over the lags where
    ``r(k) > 0`` gives ``s_c^2`` (intercept) and ``b`` (slope), ``f_c = -ln(b) fs / (2 pi)``.
    Returns ``(0, 0)`` when the record shows no slow part (``r(1)`` within four standard errors
    ``r(0)/sqrt(n m)`` of zero).

    Parameters
    ----------
    x : ndarray, shape (n,) or (n, m)
        Quiet readings (each column one sensor; the mean of each is removed) [m].
    """
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    if x.shape[0] < 200:
        raise ReplayDataError(f"a quiet record of at least 200 samples expected; found {x.shape[0]}")
    x = x - x.mean(axis=0)
    n = x.shape[0]
    max_lag = max(4, min(int(max_lag_s * fs_hz), n // 4))
    # autocovariance r(k) = mean over sensors of sum_i x[i] x[i+k] / n, via FFT (zero-padded)
    spec = np.fft.rfft(x, n=2 * n, axis=0)
    acov = np.fft.irfft(np.abs(spec) ** 2, axis=0)[: max_lag + 1].mean(axis=1) / n
    r = acov[1:]
    # no slow part unless r(1) stands out of the estimate's scatter (std about r(0)/sqrt(n m))
    r0 = float(np.mean(x**2))
    if r[0] < 4.0 * r0 / math.sqrt(x.size):
        return 0.0, 0.0
    # use the lags before the autocovariance first drops below 10 % of r(1)
    stop = np.argmax(r < 0.1 * r[0]) if np.any(r < 0.1 * r[0]) else r.size
    if stop < 3:
        return 0.0, 0.0
    k = np.arange(1, stop + 1)
    slope, intercept = np.polyfit(k, np.log(r[:stop]), 1)
    b = math.exp(slope)
    if not 0.0 < b < 1.0:
        return 0.0, 0.0
    var_c = min(math.exp(intercept), float(np.mean(x**2)))
    return math.sqrt(var_c), -math.log(b) * fs_hz / (2 * math.pi)
