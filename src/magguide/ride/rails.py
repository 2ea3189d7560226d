"""Guide-rail irregularities and the gap offsets they cause at each magnet or roller.

Faces and offsets
-----------------
Two rails stand at ``y = ±b``; each has three faces that guides act on: the two sides of
the blade, ``xp`` (the side facing +x) and ``xn`` (facing −x), and the blade ``tip``
(facing the car, across y). A face's *offset* ``e(z)`` [m] is the displacement of that
surface from its nominal position at shaft height z, measured along +x for the blade
sides and along +y for the tips (a shaft-frame sign, the same for both rails).

A guide (magnet or roller) pulling or pressing along its unit direction ``n`` faces the
surface that lies along ``n`` from it: ``n = +x`` faces the blade's ``xn`` side,
``n = −x`` its ``xp`` side, ``n = ±y`` the tip of the rail at ``y = ±b``. Its gap is

    δ_j = δ0 − n_j·u(r_j) + d_j,      d_j(t) = (n_j·a_f) · e_f(z(t) + r_j,z)

with ``a_f`` the face's axis (x̂ or ŷ) and ``z(t)`` the car's height: a face that moves
towards the guide makes ``d_j`` negative (the gap closes), one that moves away makes it
positive. ``ḋ_j = (n_j·a_f) · e_f'(z)·ż(t)``.

Random rails
------------
Each face offset is the sum of

- the blade's straightness (common to both blade sides of a rail; the tip has its own):
  a Gaussian random profile with PSD ∝ k^−p in the wavenumber band
  ``[1/wavelength_max, 1/wavelength_min]`` (default flat over 1–10 m), scaled so that
  its peak over the generated length is ``straightness_amplitude`` (default ±0.3 mm);
- a blade-thickness variation ``w(z)`` (same band, peak ``thickness_amplitude``), which
  moves the two blade sides apart: ``xp += w/2``, ``xn −= w/2``;
- rail-joint steps every ``joint_spacing`` (5 m) at the same heights on both rails: at each
  joint the blade (both sides together) and the tip step, each by ``±joint_step`` with an
  independent random sign, passed over ``joint_transition`` with a C¹ smoothstep (the
  length over which a pole face or a roller's contact averages the step). The steps
  accumulate along the rail (a random walk of the pieces' offsets);
- a gauge variation ``g(z)`` (band 20–100 m, peak ``gauge_amplitude``) split over the two
  tips: ``tip(+b) += g/2``, ``tip(−b) −= g/2``. The gauge, the distance between the two
  tips, is ``2·b_tip + e_tip(+b) − e_tip(−b)`` and so also varies with the two tips'
  independent straightness.

Installation tolerance: ``tolerance`` (0.6 mm) peak-to-peak within any
``tolerance_length`` (5 m) of each face. With ``enforce_tolerance`` the random
straightness is scaled down by the largest factor in (0, 1] for which every face is in
tolerance; the factor is found by bisection (the worst window's peak-to-peak is convex in
the factor) on a grid of ``grid_step``, aiming 0.1 % below the tolerance to leave room for
the interpolation between grid points. The factor is kept in
:attr:`RailSet.straightness_scale` and :meth:`RailSet.tolerance_report` reports the worst
window of each face. If the steps, gauge and thickness alone break the tolerance, a
:class:`~magguide.errors.ConfigError` says so.

Every random component draws from its own stream of ``numpy.random.default_rng([seed,
component])``: the same seed, parameters and height range give the same rails.

Measured rails
--------------
:meth:`RailSet.from_csv` reads a CSV with a header ``z`` plus the six columns of
:data:`CSV_COLUMNS` (offsets in metres, shaft-frame signs as above), ``z`` strictly
increasing; ``#`` starts a comment line. Between samples the profile is a monotone cubic
(PCHIP) interpolant.

Examples
--------
>>> from magguide import default_params
>>> from magguide.ride.rails import RailSet
>>> rails = RailSet.random(default_params().rails, -5.0, 65.0, seed=1)
>>> e = rails.offsets([0.0, 10.0, 20.0])
>>> e.shape
(2, 3, 3)
>>> bool(abs(e).max() < 0.6e-3)
True
>>> bool(rails.tolerance_report().max() <= 0.6e-3 + 1e-12)
True
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline, PchipInterpolator, PPoly
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from ..errors import ConfigError
from ..model.faces import FACES, RAIL_SIDES, FaceMap, face_map  # noqa: F401 (re-exported)
from ..model.topology import Topology
from ..params import Params, RailParams
from ..validation import read_csv_text
from .travel import TravelProfile

CSV_COLUMNS: tuple[str, ...] = ("pos_xp", "pos_xn", "pos_tip", "neg_xp", "neg_xn", "neg_tip")
"""Offset columns of a measured-rail CSV (pos: rail at y = +b, neg: at y = −b) [m]."""

_FACE_AXIS = {"xp": 0, "xn": 0, "tip": 1}


@dataclass(frozen=True)
class JointSteps:
    """Steps of a face at rail joints, each passed over ``transition`` with a smoothstep.

    Parameters
    ----------
    positions : ndarray
        Heights of the joints, strictly increasing [m].
    steps : ndarray
        Step of the offset at each joint (after minus before) [m].
    transition : float
        Length over which a step is passed [m].
    """

    positions: np.ndarray
    steps: np.ndarray
    transition: float

    def evaluate(self, z: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Offset [m] and its slope de/dz [-] at heights z."""
        z = np.asarray(z, dtype=float)
        if self.positions.size == 0:
            return np.zeros_like(z), np.zeros_like(z)
        w = self.transition
        k = np.searchsorted(self.positions, z + w / 2, side="right") - 1
        before = np.concatenate([[0.0], np.cumsum(self.steps)])  # offset before joint k
        kk = np.clip(k, 0, self.positions.size - 1)
        s = np.clip((z - self.positions[kk]) / w + 0.5, 0.0, 1.0)
        smooth = s * s * (3.0 - 2.0 * s)
        dsmooth = 6.0 * s * (1.0 - s) / w
        active = k >= 0
        value = np.where(active, before[kk] + self.steps[kk] * smooth, 0.0)
        slope = np.where(active, self.steps[kk] * dsmooth, 0.0)
        return value, slope


@dataclass(frozen=True)
class FaceProfile:
    """Offset e(z) of one face [m]: a smooth piecewise polynomial plus joint steps."""

    smooth: PPoly
    joints: JointSteps | None = None

    def evaluate(self, z: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Offset e [m] and slope de/dz [-] at heights z."""
        z = np.asarray(z, dtype=float)
        e = self.smooth(z)
        de = self.smooth(z, 1)
        if self.joints is not None:
            js, djs = self.joints.evaluate(z)
            e, de = e + js, de + djs
        return e, de


@dataclass(frozen=True)
class RailSet:
    """The two rails' six face profiles over the height range ``[z_min, z_max]``.

    Parameters
    ----------
    faces : tuple of FaceProfile
        Six profiles in the order of :data:`CSV_COLUMNS` (rail +b: xp, xn, tip; rail −b).
    z_min, z_max : float
        Heights the profiles cover [m]; evaluating outside raises ConfigError.
    straightness_scale : float
        Factor applied to the random straightness to meet the tolerance (1 if untouched).
    tolerance, tolerance_length : float
        Installation tolerance [m] per length [m] used by :meth:`tolerance_report`.
    """

    faces: tuple[FaceProfile, ...]
    z_min: float
    z_max: float
    straightness_scale: float = 1.0
    tolerance: float = 0.6e-3
    tolerance_length: float = 5.0

    def __post_init__(self) -> None:
        if len(self.faces) != 6:
            raise ConfigError(f"a rail set needs 6 face profiles, got {len(self.faces)}")
        if not self.z_min < self.z_max:
            raise ConfigError("rail profiles: z_min must be below z_max [m]")

    # -- construction ------------------------------------------------------------------

    @classmethod
    def from_samples(cls, z: ArrayLike, offsets: ArrayLike, **kwargs) -> RailSet:
        """Rails from sampled offsets [6 × n] (order :data:`CSV_COLUMNS`) at heights z [m].

        The samples are interpolated by a cubic spline (natural ends).
        """
        z = np.asarray(z, dtype=float)
        e = np.asarray(offsets, dtype=float)
        if e.shape != (6, z.size):
            raise ConfigError(f"rail offsets must have shape (6, {z.size}), got {e.shape}")
        faces = tuple(FaceProfile(CubicSpline(z, row, bc_type="natural")) for row in e)
        return cls(faces, float(z[0]), float(z[-1]), **kwargs)

    @classmethod
    def flat(cls, z_min: float, z_max: float) -> RailSet:
        """Perfect rails (all offsets zero) over ``[z_min, z_max]`` [m]."""
        return cls.from_samples([z_min, z_max], np.zeros((6, 2)))

    @classmethod
    def from_params(cls, params: Params, z_min: float, z_max: float) -> RailSet:
        """Rails of ``params.rails``: measured (``csv``) or random with its seed.

        The random rails use ``rails.seed`` or, when that is None, ``simulation.seed``.
        """
        rp = params.rails
        if rp.csv is not None:
            rails = cls.from_csv(rp.csv)
            rails.check_covers(z_min, z_max)
            return rails
        seed = rp.seed if rp.seed is not None else params.simulation.seed
        return cls.random(rp, z_min, z_max, seed=seed)

    @classmethod
    def for_travel(
        cls, params: Params, profile: TravelProfile, topology: Topology, margin: float = 1.0
    ) -> RailSet:
        """Rails covering every guide's height during ``profile`` (plus ``margin`` [m])."""
        lo, hi = _guide_height_range(profile, topology)
        return cls.from_params(params, lo - margin, hi + margin)

    @classmethod
    def random(cls, rp: RailParams, z_min: float, z_max: float, seed: int = 0) -> RailSet:
        """Seeded random rails over ``[z_min, z_max]`` [m] (see the module docstring)."""
        if not z_min < z_max:
            raise ConfigError(f"rail range: z_min = {z_min!r} must be below z_max = {z_max!r} m")
        if seed < 0:
            raise ConfigError(f"rails.seed = {seed!r}: must be >= 0")
        dz = rp.grid_step
        n = int(math.ceil((z_max - z_min) / dz)) + 1
        z = z_min + dz * np.arange(n)
        band = (1.0 / rp.wavelength_max, 1.0 / rp.wavelength_min)
        gauge_band = (1.0 / rp.gauge_wavelength_max, 1.0 / rp.gauge_wavelength_min)

        def component(index: int, k_band: tuple[float, float], peak: float, p: float):
            rng = np.random.default_rng([seed, index])
            return peak * _band_limited(z, k_band, p, rng)

        straight = np.array(
            [component(i, band, rp.straightness_amplitude, rp.psd_exponent) for i in range(4)]
        )  # blade +b, tip +b, blade −b, tip −b
        thick = np.array(
            [component(4 + i, band, rp.thickness_amplitude, rp.psd_exponent) for i in range(2)]
        )
        gauge = component(6, gauge_band, rp.gauge_amplitude, 0.0)
        joints = _joint_steps(rp, z_min, z_max, seed)

        def smooth_rows(scale: float) -> np.ndarray:
            rows = []
            for r, side in enumerate(RAIL_SIDES):
                blade, tip = scale * straight[2 * r], scale * straight[2 * r + 1]
                rows += [blade + thick[r] / 2, blade - thick[r] / 2, tip + side * gauge / 2]
            return np.array(rows)

        step_rows = np.array(
            [joints[2 * (i // 3) + (i % 3 == 2)].evaluate(z)[0] for i in range(6)]
        )
        scale = 1.0
        if rp.enforce_tolerance:
            scale = _tolerance_scale(smooth_rows, step_rows, dz, rp.tolerance, rp.tolerance_length)
        rows = smooth_rows(scale)
        faces = tuple(
            FaceProfile(CubicSpline(z, rows[i]), joints[2 * (i // 3) + (i % 3 == 2)])
            for i in range(6)
        )
        return cls(faces, float(z[0]), float(z[-1]), scale, rp.tolerance, rp.tolerance_length)

    @classmethod
    def from_csv(cls, path: str | Path) -> RailSet:
        """Measured rails from a CSV file (header ``z`` + :data:`CSV_COLUMNS`, metres)."""
        z, e = read_rail_csv(path)
        faces = tuple(FaceProfile(PchipInterpolator(z, row)) for row in e)
        return cls(faces, float(z[0]), float(z[-1]))

    # -- evaluation --------------------------------------------------------------------

    def check_covers(self, lo: float, hi: float) -> None:
        """Raise ConfigError unless heights ``[lo, hi]`` [m] lie inside the profiles' range."""
        if lo < self.z_min - 1e-9 or hi > self.z_max + 1e-9:
            raise ConfigError(
                f"rail profiles cover z in [{self.z_min:g}, {self.z_max:g}] m but the run "
                f"needs [{lo:g}, {hi:g}] m"
            )

    def face(self, side: int, face: str) -> FaceProfile:
        """Profile of ``face`` ('xp', 'xn', 'tip') of the rail at ``y = side·b`` (side ±1)."""
        if side not in RAIL_SIDES or face not in FACES:
            raise ConfigError(
                f"rail face ({side!r}, {face!r}): side must be ±1, face one of {FACES}"
            )
        return self.faces[3 * RAIL_SIDES.index(side) + FACES.index(face)]

    def offsets(self, z: ArrayLike) -> np.ndarray:
        """Face offsets [m], shape (2, 3, *z.shape): [rail (+b, −b)][face (xp, xn, tip)]."""
        return self.offsets_and_slopes(z)[0]

    def offsets_and_slopes(self, z: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Face offsets [m] and slopes de/dz [-], each of shape (2, 3, *z.shape)."""
        z = np.asarray(z, dtype=float)
        if z.size:
            self.check_covers(float(np.min(z)), float(np.max(z)))
        pairs = [f.evaluate(z) for f in self.faces]
        e = np.array([p[0] for p in pairs]).reshape((2, 3, *z.shape))
        de = np.array([p[1] for p in pairs]).reshape((2, 3, *z.shape))
        return e, de

    def gauge(self, z: ArrayLike, nominal: float) -> np.ndarray:
        """Distance between the two blade tips [m], nominally ``nominal`` [m]."""
        e = self.offsets(z)
        return nominal + e[0, 2] - e[1, 2]

    def tolerance_report(self, step: float = 0.01) -> np.ndarray:
        """Worst peak-to-peak of each face within any :attr:`tolerance_length` [m], shape (2, 3).

        Evaluated on a grid of ``step`` [m]; compare with :attr:`tolerance`.
        """
        n = int(math.ceil((self.z_max - self.z_min) / step)) + 1
        z = np.linspace(self.z_min, self.z_max, n)
        e = self.offsets(z).reshape(6, n)
        return _window_peak_to_peak(e, z[1] - z[0], self.tolerance_length).reshape(2, 3)


@dataclass(frozen=True)
class GapDisturbance:
    """Rail-caused gap offsets of every guide over time.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times [s].
    d : ndarray, shape (n, n_guides)
        Gap offsets d_j(t) [m]; ``δ_j = δ0 − n_j·u(r_j) + d_j``.
    d_dot : ndarray, shape (n, n_guides)
        Their rates ḋ_j(t) [m/s].
    """

    t: np.ndarray
    d: np.ndarray
    d_dot: np.ndarray


def gap_offsets_at(
    rails: RailSet, topology: Topology, z: ArrayLike, v: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Gap offsets d [m] and rates ḋ [m/s], shape (n, n_guides), for car heights and speeds.

    Parameters
    ----------
    rails : RailSet
    topology : Topology
        Guides (magnets or rollers) and their directions n_j.
    z, v : array_like, shape (n,)
        Height z(t) of O [m] and its rate ż(t) [m/s].
    """
    z = np.atleast_1d(np.asarray(z, dtype=float))
    v = np.atleast_1d(np.asarray(v, dtype=float))
    fm = face_map(topology)
    d = np.empty((z.size, topology.n_actuators))
    d_dot = np.empty_like(d)
    for j in range(topology.n_actuators):
        prof = rails.faces[3 * fm.rail[j] + fm.face[j]]
        zj = z + fm.height[j]
        rails.check_covers(float(zj.min()), float(zj.max()))
        e, de = prof.evaluate(zj)
        d[:, j] = fm.sign[j] * e
        d_dot[:, j] = fm.sign[j] * de * v
    return d, d_dot


def gap_offsets(
    rails: RailSet, topology: Topology, profile: TravelProfile, t: ArrayLike
) -> GapDisturbance:
    """Gap offsets d_j(t) [m] and ḋ_j(t) [m/s] of every guide along a run, at times t [s].

    Examples
    --------
    >>> from magguide import default_params, default_topology
    >>> from magguide.ride.travel import TravelProfile
    >>> p = default_params()
    >>> topo = default_topology(p.geometry)
    >>> run = TravelProfile(height=10.0)
    >>> rails = RailSet.for_travel(p, run, topo)
    >>> g = gap_offsets(rails, topo, run, run.times(100.0))
    >>> g.d.shape == (run.times(100.0).size, 12)
    True
    """
    t = np.asarray(t, dtype=float)
    z, v, _, _ = profile.state(t)
    d, d_dot = gap_offsets_at(rails, topology, z, v)
    return GapDisturbance(t, d, d_dot)


def read_rail_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Heights z [m] and offsets [6 × n] (order :data:`CSV_COLUMNS`) from a CSV file.

    Raises
    ------
    ConfigError
        One line naming the file (and line) for a missing file, a bad header, a value that
        is not a finite number, or heights that do not strictly increase.
    """
    p = Path(path)
    text = read_csv_text(p, ConfigError, "rail profile file")
    rows = [
        (i + 1, r)
        for i, r in enumerate(csv.reader(text.splitlines()))
        if r and not r[0].lstrip().startswith("#")
    ]
    if not rows:
        raise ConfigError(
            f"{p}: empty rail profile file (need a header z,{','.join(CSV_COLUMNS)})"
        )
    header = [h.strip() for h in rows[0][1]]
    expected = ["z", *CSV_COLUMNS]
    unknown = [h for h in header if h not in expected]
    missing = [h for h in expected if h not in header]
    if unknown or missing or len(header) != len(set(header)):
        what = (
            f"unknown column '{unknown[0]}'"
            if unknown
            else (f"missing column '{missing[0]}'" if missing else "repeated column")
        )
        raise ConfigError(f"{p}: {what} (header must be z,{','.join(CSV_COLUMNS)})")
    order = [header.index(h) for h in expected]
    data = []
    for line, r in rows[1:]:
        if len(r) != len(header):
            raise ConfigError(f"{p}:{line}: {len(r)} values, expected {len(header)}")
        try:
            vals = [float(r[k]) for k in order]
        except ValueError:
            raise ConfigError(f"{p}:{line}: not a number in {r!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"{p}:{line}: values must be finite numbers")
        data.append(vals)
    if len(data) < 2:
        raise ConfigError(f"{p}: need at least 2 data rows, got {len(data)}")
    arr = np.array(data)
    dz = np.diff(arr[:, 0])
    if np.any(dz <= 0):
        bad = int(np.argmax(dz <= 0)) + 2
        raise ConfigError(f"{p}: z must strictly increase (data row {bad})")
    return arr[:, 0], arr[:, 1:].T.copy()


def write_rail_csv(path: str | Path, z: ArrayLike, offsets: ArrayLike) -> Path:
    """Write heights z [m] and offsets [6 × n] [m] in the format :func:`read_rail_csv` reads."""
    p = Path(path)
    z = np.asarray(z, dtype=float)
    e = np.asarray(offsets, dtype=float)
    with p.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["z", *CSV_COLUMNS])
        for i in range(z.size):
            w.writerow([repr(float(z[i]))] + [repr(float(x)) for x in e[:, i]])
    return p


# -- helpers -----------------------------------------------------------------------------


def _guide_height_range(profile: TravelProfile, topology: Topology) -> tuple[float, float]:
    heights = [a.position[2] for a in topology.actuators]
    lo, hi = profile.z_range
    return lo + min(heights), hi + max(heights)


def _band_limited(z: np.ndarray, band: tuple[float, float], p: float, rng) -> np.ndarray:
    """Gaussian random profile on the uniform grid z with PSD ∝ k^−p in band, peak 1."""
    dz = z[1] - z[0] if z.size > 1 else 1.0
    # periodic synthesis on a length that holds at least 8 of the longest wavelengths
    n = int(2 ** math.ceil(math.log2(max(z.size, 8.0 / (band[0] * dz), 16))))
    k = np.fft.rfftfreq(n, dz)
    inside = (k >= band[0]) & (k <= band[1])
    if not np.any(inside):
        return np.zeros_like(z)
    amp = np.zeros_like(k)
    amp[inside] = k[inside] ** (-p / 2.0)
    coef = amp * (rng.standard_normal(k.size) + 1j * rng.standard_normal(k.size))
    x = np.fft.irfft(coef, n)[: z.size]
    peak = np.max(np.abs(x))
    return x / peak if peak > 0 else x


def _joint_steps(rp: RailParams, z_min: float, z_max: float, seed: int) -> list[JointSteps]:
    """Joint steps for (blade +b, tip +b, blade −b, tip −b)."""
    first = math.ceil((z_min - rp.joint_offset) / rp.joint_spacing)
    last = math.floor((z_max - rp.joint_offset) / rp.joint_spacing)
    pos = rp.joint_offset + rp.joint_spacing * np.arange(first, last + 1)
    out = []
    for i in range(4):
        rng = np.random.default_rng([seed, 10 + i])
        signs = rng.choice([-1.0, 1.0], size=pos.size)
        out.append(JointSteps(pos.astype(float), rp.joint_step * signs, rp.joint_transition))
    return out


def _window_peak_to_peak(rows: np.ndarray, dz: float, length: float) -> np.ndarray:
    """Worst (max − min) of each row within any window of ``length`` on a grid of ``dz``."""
    size = max(2, int(round(length / dz)) + 1)
    if rows.shape[-1] <= size:
        return rows.max(axis=-1) - rows.min(axis=-1)
    hi = maximum_filter1d(rows, size, axis=-1, mode="nearest")
    lo = minimum_filter1d(rows, size, axis=-1, mode="nearest")
    half = size // 2
    valid = slice(half, rows.shape[-1] - (size - 1 - half))
    return (hi - lo)[..., valid].max(axis=-1)


def _tolerance_scale(smooth_rows, step_rows, dz, tolerance, length) -> float:
    """Largest factor in (0, 1] on the straightness that keeps every face in tolerance."""

    def worst(scale: float) -> float:
        return float(_window_peak_to_peak(smooth_rows(scale) + step_rows, dz, length).max())

    target = tolerance * (1.0 - 1e-3)  # margin for the spline between grid points
    if worst(1.0) <= target:
        return 1.0
    base = worst(0.0)
    if base > tolerance:
        raise ConfigError(
            f"rails: joint steps, gauge and thickness alone reach {base * 1e3:.3f} mm per "
            f"{length:g} m, above rails.tolerance = {tolerance * 1e3:g} mm; lower them or set "
            "rails.enforce_tolerance = false"
        )
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if worst(mid) <= target else (lo, mid)
    return lo
