"""The eddy-current sensor model: coloured noise, quantization and delay.

Each sensor reading is ``s[k] = x[k - n_d] + n[k]`` quantized to ``q``, where the noise is an
autoregressive process (its spectrum)

    n[k] = a_1 n[k-1] + ... + a_p n[k-p] + e[k],     e ~ N(0, sigma_e^2)

scaled so that ``std(n) = noise_std_m``. ``noise_ar = ()`` is white noise.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping

import numpy as np
import scipy.linalg
import scipy.signal

from replay.errors import ReplayDataError, ReplayInputError

__all__ = ["SENSOR_SCHEMA_VERSION", "SensorModel", "ar_fit", "estimate_quantization"]

SENSOR_SCHEMA_VERSION = "1.0"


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
    """

    noise_std_m: float = 10e-6
    noise_ar: tuple[float, ...] = ()
    quantization_m: float = 0.0
    delay_samples: int = 0
    source: str = "default"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.noise_std_m) and self.noise_std_m >= 0):
            raise ReplayInputError(f"noise_std_m must be a finite std >= 0 in m; found {self.noise_std_m!r}")
        if not (math.isfinite(self.quantization_m) and self.quantization_m >= 0):
            raise ReplayInputError(f"quantization_m must be >= 0 m; found {self.quantization_m!r}")
        if not (isinstance(self.delay_samples, (int, np.integer)) and self.delay_samples >= 0):
            raise ReplayInputError(f"delay_samples must be an integer >= 0; found {self.delay_samples!r}")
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
        """``sigma_e`` so that the AR process has standard deviation ``noise_std_m``."""
        if not self.noise_ar:
            return self.noise_std_m
        # unit-variance driving noise -> process variance from the impulse response energy
        a = np.r_[1.0, -np.asarray(self.noise_ar)]
        _, h = scipy.signal.dimpulse((np.array([1.0]), a, 1.0), n=4096)
        gain2 = float(np.sum(np.asarray(h[0]).ravel() ** 2))
        return self.noise_std_m / math.sqrt(gain2)

    def noise(self, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        """Noise of both sensors, shape ``(n_samples, 2)`` [m] (independent, stationary start)."""
        if not isinstance(rng, np.random.Generator):
            raise ReplayInputError(f"rng must be a numpy.random.Generator; found {type(rng).__name__}")
        if not self.noise_ar:
            return rng.standard_normal((n_samples, 2)) * self.noise_std_m
        burn = 2000
        e = rng.standard_normal((n_samples + burn, 2)) * self.innovation_std()
        # AR(p) recursion n[k] = sum a_i n[k-i] + e[k] (low order, stable)
        n = scipy.signal.lfilter([1.0], np.r_[1.0, -np.asarray(self.noise_ar)], e, axis=0)
        return n[burn:]

    def psd(self, f_hz: np.ndarray, fs_hz: float) -> np.ndarray:
        """One-sided noise PSD of one sensor [m^2/Hz] at ``f_hz``."""
        z = np.exp(-2j * math.pi * np.asarray(f_hz, dtype=float) / fs_hz)
        den = np.ones_like(z)
        for i, a in enumerate(self.noise_ar, start=1):
            den = den - a * z**i
        return 2.0 * self.innovation_std() ** 2 / fs_hz / np.abs(den) ** 2

    # -- JSON ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["noise_ar"] = list(self.noise_ar)
        return {"schema": "esu.SensorModel", "schema_version": SENSOR_SCHEMA_VERSION, **d}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SensorModel":
        version = str(d.get("schema_version", ""))
        if version.split(".")[0] != SENSOR_SCHEMA_VERSION.split(".")[0]:
            raise ReplayInputError(
                f"sensor model schema_version {SENSOR_SCHEMA_VERSION} expected; found {version or 'none'}"
            )
        keys = ("noise_std_m", "noise_ar", "quantization_m", "delay_samples", "source")
        return cls(**{k: d[k] for k in keys if k in d})

    @classmethod
    def from_json(cls, text: str) -> "SensorModel":
        return cls.from_dict(json.loads(text))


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
