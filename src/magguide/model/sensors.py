"""The digital measurement chain of the simulation: seeded noise, bias and bias drift, a
first-order sensor filter and quantisation per measurement (:class:`SensorChain`), and the
stateful stream that draws the noise of a run sample by sample (:class:`NoiseStream`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import DesignError
from ..params import Params


@dataclass(frozen=True)
class SensorChain:
    """Digital measurement path: y + bias + drift + noise → first-order filter → quantisation.

    Attributes
    ----------
    noise_rms : ndarray, shape (n_y,)
        Standard deviation of white noise added to each measurement per sample [SI].
    filter_coefficient : ndarray, shape (n_y,)
        a in ``y_f⁺ = a·y_f + (1 − a)·y`` (0: no filter); ``a = exp(−2π f_c T)``.
    quantization : ndarray, shape (n_y,)
        Quantisation step (0: none) [SI].
    seed : int
        Seed of the noise generator.
    samples : ndarray, shape (n_samples, n_y), optional
        Precomputed noise, row k added to y at sample k (instead of the generator's white
        noise); samples beyond its last row get none [SI].
    bias : ndarray, shape (n_y,), optional
        rms of a constant bias per channel, drawn once per run from its own stream
        ``default_rng([seed, 1])`` [SI].
    drift : ndarray, shape (n_y,), optional
        Bias drift: a random walk whose rms change after 1 s is ``drift`` [SI/√s], its
        increments drawn from ``default_rng([seed, 2])``.
    """

    noise_rms: np.ndarray
    filter_coefficient: np.ndarray
    quantization: np.ndarray
    seed: int = 0
    samples: np.ndarray | None = None
    bias: np.ndarray | None = field(default=None)
    drift: np.ndarray | None = field(default=None)

    @classmethod
    def ideal(cls, n_y: int) -> SensorChain:
        """No noise, no filter, no quantisation."""
        z = np.zeros(n_y)
        return cls(z, z.copy(), z.copy(), 0)

    @staticmethod
    def filter_from_bandwidth(bandwidth: float, sample_time: float) -> float:
        """Coefficient a = exp(−2π·f_c·T) of a first-order filter of bandwidth f_c [Hz]."""
        return math.exp(-2.0 * math.pi * bandwidth * sample_time)

    @property
    def n_channels(self) -> int:
        """Number of measurement channels."""
        return int(self.noise_rms.shape[0])

    @property
    def offsets(self) -> bool:
        """Whether any channel carries a bias or a bias drift."""
        return any(a is not None and bool(np.any(a > 0)) for a in (self.bias, self.drift))

    @property
    def noisy(self) -> bool:
        """Whether any measurement carries noise, bias or drift."""
        return self.samples is not None or bool(np.any(self.noise_rms > 0)) or self.offsets

    def noise_rows(self, rng: np.random.Generator, first: int, n: int) -> np.ndarray:
        """Noise (n, n_y) of samples first .. first+n−1 (draws the generator in order)."""
        if self.samples is None:
            return rng.standard_normal((n, self.noise_rms.shape[0])) * self.noise_rms
        out = np.zeros((n, self.samples.shape[1]))
        rows = self.samples[first : first + n]
        out[: rows.shape[0]] = rows
        return out

    def stream(self, sample_time: float) -> NoiseStream:
        """A fresh :class:`NoiseStream` of this chain at sample period ``sample_time`` [s].

        Examples
        --------
        >>> chain = SensorChain(np.ones(2), np.zeros(2), np.zeros(2), seed=1,
        ...                     bias=np.array([0.0, 1.0]))
        >>> s = chain.stream(1e-3)
        >>> a = s.rows(0, 4)
        >>> a.shape
        (4, 2)
        """
        return NoiseStream(self, float(sample_time))


DRIFT_STEP = 0.01
"""Knot spacing of the bias drift's random walk [s], held in between (its change over
10 ms, 0.5 µg at the default 5 µg/√s, lies far below one sample's white noise, 1.8 mg)."""

_KNOT_BLOCK = 1024
"""Drift knots drawn at a time (10 s of drift)."""


@dataclass
class NoiseStream:
    """The additive measurement errors of one run, drawn in sample order.

    A chain without ``bias`` and ``drift`` draws its white noise exactly as
    :meth:`SensorChain.noise_rows` (every channel, in order: the numbers of the observer
    cases are unchanged). A chain with them (the comfort controller's) draws white noise
    only for its noisy channels (measured: drawing all 44 channels of the extended
    measurement at 10 kHz took as long as the engine itself), the constant bias from
    ``default_rng([seed, 1])`` and the drift's random walk from ``default_rng([seed, 2])``
    on knots every :data:`DRIFT_STEP` (fixed times: the numbers do not depend on how the run
    is cut into chunks), so switching bias or drift on leaves the white
    noise unchanged.
    """

    chain: SensorChain
    sample_time: float
    _rng: np.random.Generator = field(init=False, repr=False)
    _drift_rng: np.random.Generator | None = field(init=False, repr=False)
    _bias: np.ndarray | None = field(init=False, repr=False)
    _knots: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        c = self.chain
        self._rng = np.random.default_rng(c.seed)
        self._drift_rng = None
        self._bias = None
        self._knots = np.zeros((1, c.n_channels))
        if c.bias is not None or c.drift is not None:
            # SFC64: normals 30 % faster than PCG64 (measured), and these chains are new
            self._rng = np.random.Generator(np.random.SFC64(c.seed))
            n = c.n_channels
            bias = np.zeros(n) if c.bias is None else np.asarray(c.bias, float)
            self._bias = np.random.default_rng([c.seed, 1]).standard_normal(n) * bias
            if c.drift is not None and np.any(c.drift > 0):
                self._drift_rng = np.random.default_rng([c.seed, 2])

    def offset(self, k: int) -> np.ndarray:
        """Bias (constant plus drift) of every channel at sample k [SI]."""
        out = np.zeros(self.chain.n_channels)
        if self._bias is not None:
            out += self._bias
            cols, walk = self._drift(np.array([k]))
            out[cols] += walk[0]
        return out

    def _walk(self, last_knot: int) -> np.ndarray:
        """The drift's knots 0 .. last_knot (drawn on demand), shape (≥ last_knot + 1, n_drift)."""
        c = self.chain
        cols = np.flatnonzero(np.asarray(c.drift) > 0)
        if self._knots.shape[1] != cols.size:
            self._knots = np.zeros((1, cols.size))
        while self._knots.shape[0] <= last_knot:  # whole blocks: the same sums however cut
            step = np.asarray(c.drift, float)[cols] * math.sqrt(DRIFT_STEP)
            inc = self._drift_rng.standard_normal((_KNOT_BLOCK, cols.size)) * step
            self._knots = np.vstack([self._knots, self._knots[-1] + np.cumsum(inc, axis=0)])
        return self._knots

    def _drift(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(channels, drift at samples k of those channels), held over each knot interval."""
        c = self.chain
        if self._drift_rng is None:
            return np.zeros(0, dtype=np.int64), np.zeros((k.size, 0))
        j = np.floor(k * (self.sample_time / DRIFT_STEP) + 1e-9).astype(np.int64)
        knots = self._walk(int(j.max()))
        return np.flatnonzero(np.asarray(c.drift) > 0), knots[j]

    def _add_offsets(self, out: np.ndarray, first: int) -> None:
        """out += bias + drift of samples first .. first + len(out) − 1 (drift held over each
        knot interval); slice by slice, no temporaries of the full width."""
        for a, b in _runs(np.flatnonzero(self._bias != 0)):
            out[:, a:b] += self._bias[a:b]
        if self._drift_rng is None:
            return
        per = self.sample_time / DRIFT_STEP
        j = np.floor((first + np.arange(out.shape[0])) * per + 1e-9).astype(np.int64)
        walk = self._walk(int(j[-1]))[j]
        o = 0
        for a, b in _runs(np.flatnonzero(np.asarray(self.chain.drift) > 0)):
            out[:, a:b] += walk[:, o : o + b - a]
            o += b - a

    def _buffer(self, name: str, shape: tuple[int, int], dtype) -> np.ndarray:
        """A work array of ``shape``, reused from call to call (fresh pages cost time)."""
        buf = self.__dict__.get(name)
        if buf is None or buf.shape[1] != shape[1] or buf.shape[0] < shape[0]:
            buf = np.empty(shape, dtype=dtype)
            self.__dict__[name] = buf
        return buf[: shape[0]]

    def draw(self, first: int, n: int, slot: int = 0) -> tuple | None:
        """The arguments of :func:`magguide.sim._kernels.noise_rows` for samples first ..
        first+n−1: what :meth:`rows` computes, handed to the compiled composition (the
        engine's path; the same random numbers drawn, the same errors to the bit). None
        for a chain without bias and drift (use :meth:`rows`). The arrays are work arrays:
        the output that of ``slot`` (0 or 1), which the next call with the same slot
        overwrites.
        """
        c = self.chain
        if self._bias is None:
            return None
        live, drift_cols = self._columns
        out = self._buffer(f"_out{slot}", (n, c.n_channels), np.float32)
        width = int(np.count_nonzero(live >= 0))
        white = self._buffer("_white", (n, max(width, 1)), np.float32)
        if width:
            self._rng.standard_normal(dtype=np.float32, out=white)
        per = self.sample_time / DRIFT_STEP
        if self._drift_rng is None:
            knots = np.zeros((1, 0))
        else:
            knots = self._walk(int(math.floor((first + n - 1) * per + 1e-9)))
        rms = np.ascontiguousarray(c.noise_rms, dtype=float)
        return white, live, rms, self._bias, drift_cols, knots, first, per, out

    @functools.cached_property
    def _columns(self) -> tuple[np.ndarray, np.ndarray]:
        """(column of each channel in the white-noise block or −1, the drifting channels)."""
        c = self.chain
        noisy = c.noise_rms > 0
        live = np.where(noisy, np.cumsum(noisy) - 1, -1).astype(np.int64)
        drift = np.zeros(c.n_channels) if c.drift is None else np.asarray(c.drift, float)
        return live, np.flatnonzero(drift > 0).astype(np.int64)

    def rows(self, first: int, n: int) -> np.ndarray:
        """Errors (n, n_y) of samples first .. first+n−1 (call in sample order).

        Chains with bias or drift return a view of a work array that the next call
        overwrites: use it before asking for more. In numpy slice operations, the twin of
        the engine's compiled composition (:meth:`draw`,
        :func:`magguide.sim._kernels.noise_rows`).
        """
        c = self.chain
        if self._bias is None:
            return c.noise_rows(self._rng, first, n)
        fresh = self.__dict__.get("_out") is None or self._out.shape[0] < n
        out = self._buffer("_out", (n, c.n_channels), np.float32)
        live = c.noise_rms > 0
        offset = (self._bias != 0) | (np.asarray(c.drift) > 0 if c.drift is not None else False)
        # silent channels stay 0 in the reused buffer, unless an offset is added to them
        for a, b in _runs(np.flatnonzero(~live & (offset | fresh))):
            out[:, a:b] = 0.0
        runs = _runs(np.flatnonzero(live))
        width = sum(b - a for a, b in runs)
        if width:
            white = self._rng.standard_normal(
                dtype=np.float32, out=self._buffer("_white", (n, width), np.float32)
            )
            o = 0
            for a, b in runs:  # contiguous blocks: a slice product, 3× faster than a scatter
                np.multiply(white[:, o : o + b - a], c.noise_rms[a:b], out=out[:, a:b])
                o += b - a
        self._add_offsets(out, first)
        return out


def _runs(idx: np.ndarray) -> list[tuple[int, int]]:
    """Sorted indices as contiguous half-open runs [(start, stop), ...]."""
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) != 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    stops = np.concatenate([idx[breaks] + 1, [idx[-1] + 1]])
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


# -- accelerometers ----------------------------------------------------------------------------


@dataclass(frozen=True)
class AccelerometerArray:
    """The accelerometer channels on the car and their linear measurement model (SI units).

    Channel i at car point ``r_i`` (half ``h_i``: +1 top, −1 bottom, by the sign of z) with
    horizontal sensing axis ``e_i`` reads the specific force along ``e_i``::

        m_i = e_i·ü(r_i) + g·(α·e_y − β·e_x) = (A q̈ + T q)_i

    with ``A`` the small-angle Jacobian rows ``e_iᵀ ∂u(r_i)/∂q`` and ``T`` the gravity tilt.

    Attributes
    ----------
    points : ndarray, shape (n, 3)
        Mounting points relative to O [m].
    halves : ndarray, shape (n,)
        +1 / −1 [-].
    axes : ndarray, shape (n, 3)
        Unit sensing axes [-].
    gravity : float
        g [m/s²] (0 switches the tilt off, for analysis).
    """

    points: np.ndarray
    halves: np.ndarray
    axes: np.ndarray
    gravity: float

    @property
    def n_channels(self) -> int:
        """Number of channels."""
        return int(self.points.shape[0])

    @property
    def jacobian(self) -> np.ndarray:
        """A [n × 6]: reading per generalised acceleration q̈ [m/s² per m/s² or rad/s²]."""
        from .topology import displacement_jacobian

        return np.array(
            [e @ displacement_jacobian(r, int(h)) for r, h, e in zip(self.points, self.halves,
                                                                      self.axes, strict=True)]
        )  # fmt: skip

    @property
    def tilt(self) -> np.ndarray:
        """T [n × 6]: reading per pose q from gravity, g·(e_y on α, −e_x on β) [m/s² per rad]."""
        T = np.zeros((self.n_channels, 6))
        T[:, 2] = self.gravity * self.axes[:, 1]
        T[:, 3] = -self.gravity * self.axes[:, 0]
        return T

    @property
    def packed(self) -> np.ndarray:
        """(n, 8) rows r, half, e, g: the layout of :mod:`magguide.sim._kernels`."""
        g = np.full((self.n_channels, 1), self.gravity)
        return np.ascontiguousarray(
            np.hstack([self.points, self.halves[:, None], self.axes, g]), dtype=float
        )

    def estimator(self) -> np.ndarray:
        """A⁺ = (AᵀA)⁻¹Aᵀ [6 × n]: generalised accelerations from the readings (least squares).

        Raises
        ------
        ConfigError
            If the channels do not sense all six accelerations (rank of A below 6).
        """
        from ..errors import ConfigError

        A = self.jacobian
        rank = int(np.linalg.matrix_rank(A, tol=1e-9 * max(1.0, float(np.abs(A).max()))))
        if rank < 6:
            raise ConfigError(
                f"sensors.accelerometers: the {self.n_channels} channels sense only {rank} of "
                "the 6 accelerations (x, y, α, β, γ, φ); place them on both car halves, with "
                "x and y axes at different heights and sides"
            )
        return np.linalg.solve(A.T @ A, A.T)


def accelerometer_array(params, gravity: float | None = None) -> AccelerometerArray:
    """The channels of ``params.sensors.accelerometers`` (default: x and y at each package).

    Examples
    --------
    >>> from magguide import default_params
    >>> acc = accelerometer_array(default_params())
    >>> acc.n_channels, acc.jacobian.shape
    (8, (8, 6))
    """
    from ..params import GRAVITY

    ap, g = params.sensors.accelerometers, params.geometry
    if ap.points is None:
        b, h = g.rail_half_span, g.package_half_height
        packages = [(0.0, b, h), (0.0, -b, h), (0.0, b, -h), (0.0, -b, -h)]
        points = [p for p in packages for _ in range(2)]
        axes = [a for _ in packages for a in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))]
    else:
        points, axes = list(ap.points), list(ap.axes or ())
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    halves = np.where(pts[:, 2] >= 0, 1.0, -1.0)
    ax = np.asarray(axes, dtype=float).reshape(-1, 3)
    return AccelerometerArray(pts, halves, ax, GRAVITY if gravity is None else float(gravity))


@dataclass(frozen=True)
class SensorModel:
    """Per-channel sensor arrays for ``y = (s [pairs], ṡ [pairs], Θd [pairs])`` (SI units).

    Attributes
    ----------
    noise_rms : ndarray, shape (3·n_pairs,)
        White noise added per sample [m, m/s, A].
    filter_coefficient : ndarray, shape (3·n_pairs,)
        a of the first-order filter ``y_f⁺ = a·y_f + (1 − a)·y`` (0: none) [-].
    quantization : ndarray, shape (3·n_pairs,)
        Quantisation step (0: none) [m, m/s, A].
    """

    noise_rms: np.ndarray
    filter_coefficient: np.ndarray
    quantization: np.ndarray

    def chain(self, seed: int = 0):
        """The engine's :class:`~magguide.sim.engine.SensorChain` with these arrays and ``seed``."""
        return SensorChain(self.noise_rms, self.filter_coefficient, self.quantization, seed)


def sensor_model(
    params: Params, sample_time: float, n_pairs: int = 6, noise: bool = True
) -> SensorModel:
    """Gap and current sensors of ``params.sensors`` sampled every ``sample_time`` [s].

    Parameters
    ----------
    params : Params
        Uses ``sensors`` and ``coil.turns``.
    sample_time : float
        Controller sample period T [s].
    n_pairs : int
        Number of opposed pairs (gap sensors).
    noise : bool
        False switches the random noise off (filter and quantisation stay).

    Examples
    --------
    >>> from magguide import default_params
    >>> s = sensor_model(default_params(), 1e-4)
    >>> float(s.noise_rms[0]), round(float(s.filter_coefficient[0]), 4)
    (2e-06, 0.0432)
    >>> round(float(s.noise_rms[12]), 4), float(s.quantization[12])
    (2.8284, 0.2)
    """
    if not sample_time > 0:
        raise DesignError(f"sample time = {sample_time!r}: must be > 0 s")
    sp, turns = params.sensors, params.coil.turns
    zeros = np.zeros(n_pairs)
    gap_a = math.exp(-2.0 * math.pi * sp.gap_bandwidth * sample_time)
    scale = 1.0 if noise else 0.0
    return SensorModel(
        noise_rms=np.concatenate(
            [
                np.full(n_pairs, scale * sp.gap_noise_rms),
                zeros,
                np.full(n_pairs, scale * math.sqrt(2.0) * turns * sp.current_noise_rms),
            ]
        ),
        filter_coefficient=np.concatenate([np.full(n_pairs, gap_a), zeros, zeros]),
        quantization=np.concatenate(
            [
                np.full(n_pairs, sp.gap_resolution),
                zeros,
                np.full(n_pairs, turns * sp.current_resolution),
            ]
        ),
    )
