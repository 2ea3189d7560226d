"""Ride comfort: ISO 2631-1 W_d weighting, peak-to-peak, A95, rms and jerk of a run.

W_d (horizontal vibration, ISO 2631-1 / ISO 8041) is the product of

- a band-limiting 2nd-order Butterworth high pass, f1 = 0.4 Hz, Q1 = 1/√2:
  ``H_h(s) = s² / (s² + ω1/Q1·s + ω1²)``;
- a band-limiting 2nd-order Butterworth low pass, f2 = 100 Hz, Q2 = 1/√2:
  ``H_l(s) = ω2² / (s² + ω2/Q2·s + ω2²)``;
- the acceleration–velocity transition, f3 = f4 = 2 Hz, Q4 = 0.63:
  ``H_t(s) = (1 + s/ω3) / (1 + s/(Q4·ω4) + s²/ω4²)``;
- no upward step and gain K = 1.

These parameters are those of ISO 8041 as reproduced in the Larson Davis HVM200 reference
manual, Table 3.1 ("Parameters and transfer functions of the frequency weightings, source:
ISO 8041"). The analog |W_d| matches the weighting factors of ISO 2631-1 Table 3 (as
transcribed in laghbani/Road-Condition-Analysis-Tool-V2, ``iso_weighting.py``) at the exact
one-third-octave centres 10^(n/10) Hz, 0.1–80 Hz, within their 3-digit rounding (tested).
The digital filter is the bilinear transform of each section with its corner
frequencies pre-warped, applied as second-order sections (:func:`scipy.signal.sosfilt`,
causal, zero initial state).

Metrics (in the style of ISO 18738-1). For one weighted axis signal a(t) in a window:

- *half-cycles* are the runs of samples between successive zero crossings (a sign change
  of a; a sample that is exactly 0 counts as positive); the first and last runs of the
  window, which the window's ends cut, are discarded;
- the *peak* of a half-cycle is its largest |a|;
- the *peak-to-peak values* are the sums of the peaks of every two adjacent half-cycles
  (these have opposite signs, so each is ``|p_i − p_{i+1}|``), overlapping: n half-cycles
  give n − 1 values;
- *max peak-to-peak* is the largest of them, *A95* the smallest value that at least 95 % of
  them do not exceed (``numpy.quantile(..., 0.95, method="inverted_cdf")``). A window with
  fewer than two complete half-cycles falls back to max(a) − min(a) for both;
- *rms* is the root mean square of the weighted signal over the window;
- *jerk* is the largest |da/dt| of the **unweighted** acceleration after a zero-phase
  4th-order Butterworth low pass at ``jerk_lowpass`` (10 Hz by default).

Values are quoted in milli-g, 1 mg = 9.80665e-3 m/s² (jerk in m/s³). The metrics are given
over the whole signal and over the run's constant-speed phase.

Examples
--------
>>> import numpy as np
>>> from magguide.ride.comfort import wd_magnitude, comfort_metrics
>>> round(float(wd_magnitude(1.0)), 3), round(float(wd_magnitude(8.0)), 3)
(1.011, 0.253)
>>> fs = 1000.0
>>> t = np.arange(0, 20, 1 / fs)
>>> a = np.column_stack([0.01 * np.sin(2 * np.pi * 2 * t), np.zeros_like(t)])
>>> m = comfort_metrics(t, a, constant_speed=(5.0, 15.0))
>>> expected = 2 * 0.01 * float(wd_magnitude(2.0)) / 9.80665e-3
>>> bool(abs(m.constant_speed.x.max_peak_to_peak_mg - expected) < 0.01 * expected)
True
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import signal

from ..errors import ConfigError
from ..model.iso2631 import (  # noqa: F401  (re-exported: their home until round 2)
    WD_PARAMETERS,
    wd_analog_sections,
    wd_magnitude,
    wd_response,
    wd_sos,
)
from ..model.topology import displacement_jacobian
from ..params import GRAVITY, Params

MILLI_G = GRAVITY * 1e-3
"""One milli-g [m/s²]."""


def weight_wd(acceleration: ArrayLike, sample_rate: float, axis: int = 0) -> np.ndarray:
    """W_d-weighted accelerations [m/s²] of uniformly sampled ones [m/s²] along ``axis``."""
    return signal.sosfilt(wd_sos(sample_rate), np.asarray(acceleration, float), axis=axis)


def passenger_point(params: Params) -> tuple[float, float, float]:
    """``comfort.passenger_point`` or, by default, the floor centre (0, 0, floor) [m]."""
    pt = params.comfort.passenger_point
    return tuple(pt) if pt is not None else (0.0, 0.0, params.geometry.floor_height)


def passenger_acceleration(
    qdd: ArrayLike, point: ArrayLike, half: int | None = None
) -> np.ndarray:
    """Acceleration [m/s²] of car point r from q̈ (shape (n, 6)), shape (n, 3).

    ``half`` is +1 for a point on the top half of the car, −1 on the bottom half (the
    floor); by default the sign of r_z (z = 0 counts as top, as for actuators).
    """
    r = np.asarray(point, dtype=float)
    h = half if half is not None else (1 if r[2] >= 0 else -1)
    # einsum, not ``qdd @ J.T``: on a travel's 2e5 rows the BLAS product of a (n, 6) by a
    # (6, 3) took 30–80 ms (its threads start for a product this thin), einsum 8 ms
    J = displacement_jacobian(r, h)
    return np.einsum("nk,ik->ni", np.atleast_2d(np.asarray(qdd, dtype=float)), J)


def peak_to_peak_values(a: ArrayLike) -> np.ndarray:
    """Peak-to-peak values [same unit as a] of adjacent complete half-cycles of a signal."""
    a = np.asarray(a, dtype=float)
    if a.size < 3:
        return np.empty(0)
    positive = ~np.signbit(a) | (a == 0.0)
    starts = np.flatnonzero(positive[1:] != positive[:-1]) + 1
    if starts.size < 3:  # fewer than two complete half-cycles
        return np.empty(0)
    peaks = np.maximum.reduceat(np.abs(a), starts)[:-1]  # the last run is cut by the end
    return peaks[:-1] + peaks[1:]


@dataclass(frozen=True)
class AxisMetrics:
    """Comfort values of one horizontal axis in one window.

    Attributes
    ----------
    max_peak_to_peak_mg, a95_mg, rms_mg : float
        Of the W_d-weighted acceleration [mg].
    max_jerk : float
        Largest |da/dt| of the low-passed unweighted acceleration [m/s³].
    n_peak_to_peak : int
        Number of peak-to-peak values the A95 was taken from.
    """

    max_peak_to_peak_mg: float
    a95_mg: float
    rms_mg: float
    max_jerk: float
    n_peak_to_peak: int


@dataclass(frozen=True)
class WindowMetrics:
    """Comfort values of x and y over the time window ``[start, end]`` [s]."""

    start: float
    end: float
    x: AxisMetrics
    y: AxisMetrics


@dataclass(frozen=True)
class ComfortMetrics:
    """Ride-comfort metrics of one run (one guide type and setting).

    Attributes
    ----------
    label : str
        Free text naming the guide type and setting.
    whole_run : WindowMetrics
        Over all samples given.
    constant_speed : WindowMetrics or None
        Over the constant-speed phase (None when the run has none).
    """

    label: str
    whole_run: WindowMetrics
    constant_speed: WindowMetrics | None

    @property
    def headline(self) -> WindowMetrics:
        """The constant-speed window when there is one, else the whole run."""
        return self.constant_speed if self.constant_speed is not None else self.whole_run

    def to_dict(self) -> dict:
        """Plain nested dict (floats, ints, strings, None), suitable for JSON."""
        return asdict(self)


def comfort_metrics(
    t: ArrayLike,
    acceleration: ArrayLike,
    constant_speed: tuple[float, float] | None = None,
    label: str = "",
    jerk_lowpass: float = 10.0,
) -> ComfortMetrics:
    """ComfortMetrics of horizontal accelerations sampled uniformly at times t.

    Parameters
    ----------
    t : array_like, shape (n,)
        Uniform sample times [s].
    acceleration : array_like, shape (n, 2) or (n, 3)
        Unweighted accelerations (x, y[, z]) at the passenger point [m/s²]; only x, y are used.
    constant_speed : (float, float), optional
        Start and end of the constant-speed phase [s] (e.g.
        ``TravelProfile.constant_speed``); a zero-length phase gives None.
    label : str
        Name stored in the result.
    jerk_lowpass : float
        Corner of the low pass before differentiating for jerk [Hz].
    """
    t = np.asarray(t, dtype=float)
    acc = np.asarray(acceleration, dtype=float)
    if t.ndim != 1 or t.size < 8:
        raise ConfigError("comfort: need at least 8 samples of a 1-D time array [s]")
    if acc.ndim != 2 or acc.shape[0] != t.size or acc.shape[1] < 2:
        raise ConfigError(f"comfort: acceleration must have shape ({t.size}, 2 or 3) [m/s²]")
    fs = _sample_rate(t)
    weighted = weight_wd(acc[:, :2], fs)
    nyquist_safe = min(jerk_lowpass, 0.45 * fs)
    lp = signal.butter(4, nyquist_safe, fs=fs, output="sos")
    smooth = signal.sosfiltfilt(lp, acc[:, :2], axis=0)
    jerk = np.gradient(smooth, 1.0 / fs, axis=0)
    whole = _window(t, weighted, jerk, t[0], t[-1])
    cs = None
    if constant_speed is not None and constant_speed[1] > constant_speed[0]:
        cs = _window(t, weighted, jerk, *constant_speed)
    return ComfortMetrics(label, whole, cs)


def _sample_rate(t: np.ndarray) -> float:
    dt = np.diff(t)
    step = float(np.median(dt))
    if not step > 0 or np.max(np.abs(dt - step)) > 1e-6 * step + 1e-12:
        raise ConfigError("comfort: sample times must be uniformly spaced and increasing [s]")
    return 1.0 / step


def _window(t, weighted, jerk, start: float, end: float) -> WindowMetrics:
    inside = (t >= start) & (t <= end)
    axes = [_axis(weighted[inside, k], jerk[inside, k]) for k in range(2)]
    return WindowMetrics(float(start), float(end), *axes)


def _axis(aw: np.ndarray, jerk: np.ndarray) -> AxisMetrics:
    if aw.size == 0:
        nan = float("nan")
        return AxisMetrics(nan, nan, nan, nan, 0)
    p2p = peak_to_peak_values(aw)
    if p2p.size:
        mx = float(p2p.max())
        a95 = float(np.quantile(p2p, 0.95, method="inverted_cdf"))
    else:
        mx = a95 = float(aw.max() - aw.min())
    return AxisMetrics(
        mx / MILLI_G,
        a95 / MILLI_G,
        float(np.sqrt(np.mean(aw**2))) / MILLI_G,
        float(np.max(np.abs(jerk))),
        int(p2p.size),
    )
