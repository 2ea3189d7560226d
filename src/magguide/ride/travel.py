"""Jerk-limited run profile z(t) of the car along the shaft.

The linear motor imposes the car's height ``z(t)`` (docs/model.md §1); this module gives the
classical seven-segment S-curve: jerk ``+j, 0, −j`` while accelerating, constant speed,
``−j, 0, +j`` while decelerating. The acceleration and deceleration are mirror images.

A short run that never reaches the rated speed (or even the rated acceleration) is
handled exactly: the peak speed ``v_p`` solves ``H = v_p·(v_p/a + a/j)`` when the rated
acceleration is still reached (``v_p ≥ a²/j``) and ``H = 2·v_p^{3/2}/√j`` when it is not.
The motion lasts ``T = 4·t_j + 2·t_a + t_c`` with ``t_j`` the jerk time, ``t_a`` the time at
constant acceleration and ``t_c`` at constant speed; for a run that reaches both rated
values this is ``T = H/v + v/a + a/j``.

Times ``t`` count from the beginning of the standstill ``dwell`` before the start; the
motion occupies ``[dwell, dwell + T]``.

Examples
--------
>>> from magguide.ride.travel import TravelProfile
>>> run = TravelProfile(height=60.0, speed=4.0, acceleration=1.0, jerk=1.5)
>>> round(run.motion_time, 4)
19.6667
>>> [(p.name, round(p.start, 3), round(p.end, 3)) for p in run.phases]
[('accelerating', 0.0, 4.667), ('constant speed', 4.667, 15.0), ('decelerating', 15.0, 19.667)]
>>> z, v, a, j = run.state([0.0, run.duration / 2, run.duration])
>>> [round(float(x), 3) for x in z]
[0.0, 30.0, 60.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError
from ..params import TravelParams

PHASE_NAMES: tuple[str, ...] = ("accelerating", "constant speed", "decelerating")


@dataclass(frozen=True)
class Phase:
    """A named time interval of a run [s]."""

    name: str
    start: float
    end: float

    @property
    def duration(self) -> float:
        """Length of the interval [s]."""
        return self.end - self.start

    def contains(self, t: ArrayLike) -> np.ndarray:
        """Boolean mask of the times inside ``[start, end]``."""
        t = np.asarray(t, dtype=float)
        return (t >= self.start) & (t <= self.end)


@dataclass(frozen=True)
class TravelProfile:
    """Jerk-limited run over ``height`` at rated ``speed``, ``acceleration`` and ``jerk``.

    Parameters
    ----------
    height : float
        Travel distance H, in (0, 500] m.
    speed, acceleration, jerk : float
        Rated values v_max [m/s] (≤ 10), a_max [m/s²] and j_max [m/s³], all > 0.
    start : float
        Shaft height of the car reference point O at the start [m].
    direction : int
        +1 travels up (+z), −1 down.
    dwell : float
        Standstill before the start and after the stop [s].
    """

    height: float
    speed: float = 4.0
    acceleration: float = 1.0
    jerk: float = 1.5
    start: float = 0.0
    direction: int = 1
    dwell: float = 0.0
    _segments: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check("height", self.height, 0.0, 500.0, "m")
        _check("speed", self.speed, 0.0, 10.0, "m/s")
        _check("acceleration", self.acceleration, 0.0, 5.0, "m/s²")
        _check("jerk", self.jerk, 0.0, 50.0, "m/s³")
        if self.direction not in (1, -1):
            raise ConfigError(
                f"travel.direction = {self.direction!r}: must be +1 (up) or -1 (down)"
            )
        if not (math.isfinite(self.dwell) and self.dwell >= 0):
            raise ConfigError(f"travel.dwell = {self.dwell!r}: must be >= 0 s")
        if not math.isfinite(self.start):
            raise ConfigError(f"travel.start = {self.start!r}: must be a finite height [m]")
        object.__setattr__(self, "_segments", self._build_segments())

    @classmethod
    def from_params(cls, travel: TravelParams) -> TravelProfile:
        """Profile of a ``[travel]`` parameter section."""
        return cls(
            height=travel.height,
            speed=travel.speed,
            acceleration=travel.acceleration,
            jerk=travel.jerk,
            start=travel.start,
            direction=travel.direction,
            dwell=travel.dwell,
        )

    # -- construction ------------------------------------------------------------------

    @cached_property
    def _times(self) -> tuple[float, float, float, float]:
        """(t_j, t_a, t_c, v_peak): jerk time, constant-acceleration time, cruise, peak speed."""
        H, v, a, j = self.height, self.speed, self.acceleration, self.jerk
        if v * j >= a * a:
            tj, ta = a / j, v / a - a / j
        else:
            tj, ta = math.sqrt(v / j), 0.0
        accel_distance = v * (2.0 * tj + ta) / 2.0  # symmetric S-curve: mean speed v/2
        if 2.0 * accel_distance <= H:
            return tj, ta, (H - 2.0 * accel_distance) / v, v
        # rated speed not reached: v_p·(2 t_j + t_a) = H
        vp = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * H / a))
        if vp >= a * a / j:
            return a / j, vp / a - a / j, 0.0, vp
        vp = (H * math.sqrt(j) / 2.0) ** (2.0 / 3.0)
        return math.sqrt(vp / j), 0.0, 0.0, vp

    def _build_segments(self) -> tuple[np.ndarray, np.ndarray]:
        tj, ta, tc, _ = self._times
        durations = np.array([tj, ta, tj, tc, tj, ta, tj])
        jerks = self.direction * self.jerk * np.array([1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0])
        knots = self.dwell + np.concatenate([[0.0], np.cumsum(durations)])
        return knots, jerks

    @cached_property
    def _knot_states(self) -> np.ndarray:
        """(z, v, a) at the start of each of the 7 segments and at the end [8×3]."""
        knots, jerks = self._segments
        out = np.zeros((8, 3))
        out[0] = (self.start, 0.0, 0.0)
        for k in range(7):
            z, v, a = out[k]
            T, J = knots[k + 1] - knots[k], jerks[k]
            out[k + 1] = (
                z + v * T + a * T**2 / 2 + J * T**3 / 6,
                v + a * T + J * T**2 / 2,
                a + J * T,
            )
        return out

    # -- derived numbers ---------------------------------------------------------------

    @property
    def peak_speed(self) -> float:
        """Highest speed reached [m/s] (below ``speed`` on a short run)."""
        return self._times[3]

    @property
    def peak_acceleration(self) -> float:
        """Highest acceleration reached [m/s²]."""
        tj, ta, _, _ = self._times
        return min(self.acceleration, self.jerk * tj) if ta == 0.0 else self.acceleration

    @property
    def motion_time(self) -> float:
        """Duration of the motion T = 4·t_j + 2·t_a + t_c [s]."""
        tj, ta, tc, _ = self._times
        return 4.0 * tj + 2.0 * ta + tc

    @property
    def t_start(self) -> float:
        """Time the motion starts [s] (= ``dwell``)."""
        return self.dwell

    @property
    def t_stop(self) -> float:
        """Time the motion stops [s]."""
        return self.dwell + self.motion_time

    @property
    def duration(self) -> float:
        """Whole run including both standstills [s]."""
        return self.motion_time + 2.0 * self.dwell

    @property
    def end(self) -> float:
        """Shaft height of O at the stop [m]."""
        return self.start + self.direction * self.height

    @property
    def z_range(self) -> tuple[float, float]:
        """Lowest and highest height of O during the run [m]."""
        return (min(self.start, self.end), max(self.start, self.end))

    @property
    def phases(self) -> tuple[Phase, Phase, Phase]:
        """Accelerating, constant speed (zero length on a short run) and decelerating."""
        knots, _ = self._segments
        return (
            Phase(PHASE_NAMES[0], float(knots[0]), float(knots[3])),
            Phase(PHASE_NAMES[1], float(knots[3]), float(knots[4])),
            Phase(PHASE_NAMES[2], float(knots[4]), float(knots[7])),
        )

    @property
    def constant_speed(self) -> Phase:
        """The constant-speed phase (comfort metrics are quoted over it)."""
        return self.phases[1]

    # -- evaluation --------------------------------------------------------------------

    def state(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position z [m], speed ż [m/s], acceleration z̈ [m/s²] and jerk [m/s³] at times t.

        Exact piecewise-polynomial evaluation, vectorised over any array shape of ``t``;
        before the start and after the stop the car stands still.
        """
        from ..sim._kernels import profile_state

        t = np.asarray(t, dtype=float)
        knots, jerks = self._segments
        flat = np.ascontiguousarray(t).reshape(-1)
        out = np.empty((4, flat.size))
        profile_state(knots, jerks, self._knot_states, flat, out[0], out[1], out[2], out[3])
        return tuple(o.reshape(t.shape) for o in out)  # type: ignore[return-value]

    def _state_numpy(self, t: ArrayLike) -> tuple[np.ndarray, ...]:
        """:meth:`state` in numpy: the twin of :func:`~magguide.sim._kernels.profile_state`
        (for the tests)."""
        t = np.asarray(t, dtype=float)
        knots, jerks = self._segments
        k = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, 6)
        tau = np.clip(t - knots[k], 0.0, knots[k + 1] - knots[k])
        z0, v0, a0 = (self._knot_states[k, i] for i in range(3))
        J = jerks[k]
        moving = (t >= knots[0]) & (t < knots[7])
        z = z0 + v0 * tau + a0 * tau**2 / 2 + J * tau**3 / 6
        v = v0 + a0 * tau + J * tau**2 / 2
        a = a0 + J * tau
        return z, v, np.where(moving, a, 0.0), np.where(moving, J, 0.0)

    def position(self, t: ArrayLike) -> np.ndarray:
        """Shaft height z(t) of O [m]."""
        return self.state(t)[0]

    def velocity(self, t: ArrayLike) -> np.ndarray:
        """Speed ż(t) [m/s]."""
        return self.state(t)[1]

    def times(self, sample_rate: float) -> np.ndarray:
        """Uniform sample times from 0 to :attr:`duration` (inclusive) at ``sample_rate`` [s]."""
        if not sample_rate > 0:
            raise ConfigError(f"sample_rate = {sample_rate!r}: must be > 0 Hz")
        n = int(math.floor(self.duration * sample_rate + 1e-9)) + 1
        return np.arange(n) / sample_rate


def _check(name: str, value: float, low: float, high: float, unit: str) -> None:
    if not (math.isfinite(value) and low < value <= high):
        raise ConfigError(f"travel.{name} = {value!r}: must be in ({low:g}, {high:g}] {unit}")
