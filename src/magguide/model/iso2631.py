"""The ISO 2631-1 frequency weighting W_d of horizontal whole-body vibration (the
passenger's perception model): its analog sections, response and digital form. Used by the
ride-comfort metrics (:mod:`magguide.ride.comfort`) and by the comfort controller's
design cost (:mod:`magguide.control.comfort`).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import ArrayLike
from scipy import signal

from ..errors import ConfigError

WD_PARAMETERS = {
    "f1": 0.4,
    "Q1": 1 / math.sqrt(2),
    "f2": 100.0,
    "Q2": 1 / math.sqrt(2),
    "f3": 2.0,
    "f4": 2.0,
    "Q4": 0.63,
}
"""ISO 8041 / ISO 2631-1 parameters of W_d [Hz and -]."""


def wd_analog_sections() -> list[tuple[np.ndarray, np.ndarray]]:
    """The three analog sections of W_d as (b, a) polynomials in s (descending powers).

    High pass, low pass, acceleration–velocity transition; their product is W_d(s).
    """
    p = WD_PARAMETERS
    w1, w2, w3, w4 = (2 * math.pi * p[k] for k in ("f1", "f2", "f3", "f4"))
    high = (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / p["Q1"], w1**2]))
    low = (np.array([0.0, 0.0, w2**2]), np.array([1.0, w2 / p["Q2"], w2**2]))
    trans = (np.array([0.0, 1 / w3, 1.0]), np.array([1 / w4**2, 1 / (p["Q4"] * w4), 1.0]))
    return [high, low, trans]


def wd_response(f: ArrayLike) -> np.ndarray:
    """Complex analog W_d(j·2πf) at frequencies f [Hz]."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    out = np.ones_like(s)
    for b, a in wd_analog_sections():
        out = out * np.polyval(b, s) / np.polyval(a, s)
    return out


def wd_magnitude(f: ArrayLike) -> np.ndarray:
    """|W_d| at frequencies f [Hz] (the weighting factor of ISO 2631-1 Table 3)."""
    return np.abs(wd_response(f))


WD_MIN_RATE = 500.0
"""Lowest sample rate [Hz] of the digital W_d (its band limit is 100 Hz)."""


def wd_sos(sample_rate: float) -> np.ndarray:
    """Digital W_d as second-order sections for ``sample_rate`` [Hz] (≥ 500 Hz).

    Bilinear transform of each analog section with every corner pre-warped,
    ``ω → 2·fs·tan(ω/(2·fs))``, so each section's corners sit at the right frequency.
    """
    fs = float(sample_rate)
    if not (math.isfinite(fs) and fs >= WD_MIN_RATE * (1 - 1e-9)):
        raise ConfigError(f"sample_rate = {sample_rate!r}: W_d needs at least 500 Hz")
    return _wd_sos(fs).copy()  # scipy's filters want a writable array


@functools.lru_cache(maxsize=16)
def _wd_sos(fs: float) -> np.ndarray:
    """:func:`wd_sos` at ``fs`` [Hz], made once per rate (8 ms of scipy filter design; kept
    read-only, handed out as copies)."""
    p = WD_PARAMETERS

    def warp(f: float) -> float:
        return 2.0 * fs * math.tan(math.pi * f / fs)

    w1, w2, w3, w4 = (warp(p[k]) for k in ("f1", "f2", "f3", "f4"))
    sections = [
        ([1.0, 0.0, 0.0], [1.0, w1 / p["Q1"], w1**2]),
        ([0.0, 0.0, w2**2], [1.0, w2 / p["Q2"], w2**2]),
        ([0.0, 1 / w3, 1.0], [1 / w4**2, 1 / (p["Q4"] * w4), 1.0]),
    ]
    rows = []
    for b, a in sections:
        bz, az = signal.bilinear(b, a, fs)
        bz, az = np.pad(bz, (3 - bz.size, 0)), np.pad(az, (3 - az.size, 0))
        rows.append(np.concatenate([bz / az[0], az / az[0]]))
    out = np.array(rows)
    out.flags.writeable = False
    return out
