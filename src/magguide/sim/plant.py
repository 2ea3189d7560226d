"""The plant packed as arrays for the kernels: magnets, amplifiers, backup guides,
structure (:class:`PlantModel`) and the piecewise-constant mass of joining loads
(:class:`MassSegments`). SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .._cache import Memo
from ..errors import SimulationError
from ..model.carbody import (
    Load,
    half_bodies,
    mass_matrix_from_halves,
    structural_damping,
    structural_stiffness,
)
from ..model.magnet import HybridMagnet
from ..model.topology import Topology, displacement_jacobian
from ..params import MU0, Params, section_key
from . import layout
from .layout import CURRENT_LIMIT_BAND

# ---------------------------------------------------------------------------------------------
# model data
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantModel:
    """Arrays describing magnets, amplifiers, backup guides and structure (SI units).

    Build with :func:`plant_model`.
    """

    points: np.ndarray  # (n_pts, 3) distinct magnet positions relative to O [m]
    point_half: np.ndarray  # (n_pts,) +1 top / −1 bottom, float
    mag_point: np.ndarray  # (nm,) index into points
    mag_normal: np.ndarray  # (nm, 3) unit pull direction
    mag_pair: np.ndarray  # (nm,) pair index
    mag_sign: np.ndarray  # (nm,) ±1.0
    pair_pos: np.ndarray  # (np,) magnet index of each pair's positive magnet
    pair_neg: np.ndarray  # (np,) magnet index of each pair's negative magnet
    consts: np.ndarray  # (layout._N_CONST,)
    Ks: np.ndarray  # (6, 6) structural stiffness
    Cs: np.ndarray  # (6, 6) structural damping
    names: tuple[str, ...]
    magnet: HybridMagnet
    flux0: float  # Φ at δ0, Θ = 0 [Wb]

    @property
    def n_magnets(self) -> int:
        """Number of magnets."""
        return int(self.mag_normal.shape[0])

    @cached_property
    def columns(self) -> np.ndarray:
        """(8, n_magnets) the magnets as columns (structure of arrays, so that the kernel's
        magnet loop vectorises): point r_x, r_y, r_z [m], half (±1), pull direction n_x,
        n_y, n_z, 0."""
        out = np.zeros((8, self.n_magnets))
        out[0:3] = self.points[self.mag_point].T
        out[3] = self.point_half[self.mag_point]
        out[4:7] = self.mag_normal.T
        return np.ascontiguousarray(out, dtype=float)

    @cached_property
    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(geo, mag, pairs, snz) in the kernels' layouts (see the kernel section)."""
        npts = self.points.shape[0]
        axes: list[tuple[float, float, float, int]] = []
        mag_axis, mag_axis_sign = [], []
        for j in range(self.n_magnets):
            n = tuple(float(v) for v in self.mag_normal[j])
            p = int(self.mag_point[j])
            neg = tuple(-v for v in n)
            if (*n, p) in axes:
                mag_axis.append(axes.index((*n, p)))
                mag_axis_sign.append(1.0)
            elif (*neg, p) in axes:
                mag_axis.append(axes.index((*neg, p)))
                mag_axis_sign.append(-1.0)
            else:
                axes.append((*n, p))
                mag_axis.append(len(axes) - 1)
                mag_axis_sign.append(1.0)
        # number the axes point by point (the kernel loops over each point's axes)
        by_point = sorted(range(len(axes)), key=lambda k: (axes[k][3], k))
        renumber = {old: new for new, old in enumerate(by_point)}
        axes = [axes[k] for k in by_point]
        mag_axis = [renumber[k] for k in mag_axis]
        geo = np.vstack([np.column_stack([self.points, self.point_half]), np.array(axes)])
        geo = np.ascontiguousarray(geo, dtype=float)
        mag = np.column_stack(
            [np.array(mag_axis) + npts, mag_axis_sign, self.mag_pair, self.mag_sign]
        )
        mag = np.ascontiguousarray(mag, dtype=float)
        pairs = np.ascontiguousarray(np.column_stack([self.pair_pos, self.pair_neg]))
        rows, cols = np.nonzero((self.Ks != 0) | (self.Cs != 0))
        snz = np.column_stack([rows, cols, self.Ks[rows, cols], self.Cs[rows, cols]])
        snz = np.ascontiguousarray(snz.reshape(-1, 4), dtype=float)
        if snz.shape[0] == 0:
            snz = np.zeros((1, 4))
        return geo, mag, pairs.astype(np.int64), snz

    @cached_property
    def gap_rows(self) -> np.ndarray:
        """(n_magnets, 6): ``−∂δ_j/∂q`` at the working point, ``n_jᵀ ∂u(r_j)/∂q`` at q = 0."""
        return np.array(
            [
                self.mag_normal[j] @ displacement_jacobian(self.points[k], int(self.point_half[k]))
                for j, k in enumerate(self.mag_point)
            ]
        )

    def _share_geometry(self, topology: Topology) -> None:
        """Take the packed arrays of an equal plant built before (the arrays depend on the
        topology and the structural matrices only; a case of a temperature sweep would
        rebuild them in Python: ~0.2 ms)."""
        key = (topology, self.Ks.tobytes(), self.Cs.tobytes())
        packed, rows = _GEOMETRY.get(key, lambda: (self.packed, self.gap_rows))
        self.__dict__.update(packed=packed, gap_rows=rows)

    @property
    def n_pairs(self) -> int:
        """Number of opposed pairs."""
        return int(self.pair_pos.shape[0])

    @property
    def n_measurements(self) -> int:
        """Size of the measurement vector y = (s, ṡ, Θd)."""
        return 3 * self.n_pairs

    @property
    def nominal_gap(self) -> float:
        """δ0 [m]."""
        return float(self.consts[layout._C_DELTA0])


PLANT_SECTIONS = ("magnet", "coil", "amplifier", "gap", "car", "torsion")
"""The parameter sections a :class:`PlantModel` depends on (its cache key, with the topology)."""


def plant_model(params: Params, topology: Topology) -> PlantModel:
    """Collect the arrays of the plant from parameters and topology.

    The same sections (:data:`PLANT_SECTIONS`) and topology give the same (immutable)
    :class:`PlantModel`, with its packed arrays computed once.
    """
    key = (section_key(params, PLANT_SECTIONS), topology)
    return _PLANTS.get(key, lambda: _new_plant_model(params, topology))


_PLANTS: Memo[PlantModel] = Memo(64)
_GEOMETRY: Memo[tuple] = Memo(16)


def _layout_arrays(topology: Topology) -> dict[str, Any]:
    """The :class:`PlantModel` fields that depend on the topology alone."""
    keys: list[tuple[float, float, float, int]] = []
    mag_point = []
    for a in topology.actuators:
        key = (*(float(v) for v in a.position), int(a.half))
        if key not in keys:
            keys.append(key)
        mag_point.append(keys.index(key))
    n_pairs = topology.n_pairs
    return {
        "points": np.array([k[:3] for k in keys], dtype=float),
        "point_half": np.array([k[3] for k in keys], dtype=float),
        "mag_point": np.array(mag_point, dtype=np.int64),
        "mag_normal": np.array([a.direction for a in topology.actuators], dtype=float),
        "mag_pair": topology.pair_of.astype(np.int64),
        "mag_sign": topology.sign_of.astype(float),
        "pair_pos": np.array(
            [topology._pair_members(k)[0] for k in range(n_pairs)], dtype=np.int64
        ),
        "pair_neg": np.array(
            [topology._pair_members(k)[1] for k in range(n_pairs)], dtype=np.int64
        ),
        "names": tuple(a.name for a in topology.actuators),
    }


_LAYOUTS: Memo[dict[str, Any]] = Memo(16)


def _new_plant_model(params: Params, topology: Topology) -> PlantModel:
    mag = HybridMagnet.from_params(params)
    try:  # the same for every case of a sweep (measured: 0.04 of its 0.06 ms per case)
        arrays = _LAYOUTS.get(topology, lambda: _layout_arrays(topology))
    except TypeError:  # a topology that cannot be hashed
        arrays = _layout_arrays(topology)
    points = arrays["points"]
    consts = np.zeros(layout._N_CONST)
    consts[layout._C_DELTA0] = params.gap.nominal
    consts[layout._C_RM_PM] = mag.magnet_reluctance
    consts[layout._C_RM_GAP] = 2.0 / (MU0 * mag.pole_area)
    consts[layout._C_THETA_PM] = mag.magnet_mmf
    consts[layout._C_INV_MU0A] = 1.0 / (MU0 * mag.pole_area)
    consts[layout._C_TURNS] = float(mag.turns)
    consts[layout._C_RES] = mag.resistance
    consts[layout._C_UMAX] = params.amplifier.voltage_limit
    consts[layout._C_IMAX] = params.amplifier.current_limit
    # foldback slope U_max/Δi [V/A]
    consts[layout._C_SLOPE] = params.amplifier.voltage_limit / (
        CURRENT_LIMIT_BAND * params.amplifier.current_limit
    )
    consts[layout._C_BACKUP] = params.gap.backup
    consts[layout._C_KB] = params.gap.backup_stiffness
    consts[layout._C_CB] = params.gap.backup_damping
    consts[layout._C_NPTS] = points.shape[0]
    plant = PlantModel(
        **arrays,
        consts=consts,
        Ks=structural_stiffness(params),
        Cs=structural_damping(params),
        magnet=mag,
        flux0=float(mag.flux(params.gap.nominal, 0.0)),
    )
    plant._share_geometry(topology)
    return plant


@dataclass(frozen=True)
class MassSegments:
    """Piecewise-constant mass properties: segment s holds from step ``start[s]`` on.

    Attributes
    ----------
    start : ndarray of int64, shape (n_seg,)
        First step of each segment (``start[0] = 0``).
    M, Minv : ndarray, shape (n_seg, 6, 6)
        Mass matrix and its inverse.
    jump : ndarray, shape (n_seg, 6, 6)
        ``M_s⁻¹ M_{s−1}``: q̇ after a load joins (the load at rest in the shaft).
    first_moment : ndarray, shape (n_seg, 2, 3)
    inertia : ndarray, shape (n_seg, 2, 3, 3)
    loads : tuple of tuple of Load
        Loads aboard in each segment.
    """

    start: np.ndarray
    M: np.ndarray
    Minv: np.ndarray
    jump: np.ndarray
    first_moment: np.ndarray
    inertia: np.ndarray
    loads: tuple[tuple[Load, ...], ...]

    @property
    def n_segments(self) -> int:
        """Number of segments."""
        return int(self.start.shape[0])

    @cached_property
    def packed(self) -> np.ndarray:
        """(n_seg, 96): M⁻¹, S (top, bottom), I (top, bottom), jump — the kernels' layout."""
        n = self.n_segments
        return np.ascontiguousarray(
            np.hstack(
                [
                    self.Minv.reshape(n, 36),
                    self.first_moment.reshape(n, 6),
                    self.inertia.reshape(n, 18),
                    self.jump.reshape(n, 36),
                ]
            )
        )


def mass_segments(params: Params, joins: Sequence[tuple[int, Load]]) -> MassSegments:
    """Mass segments from loads joining at step indices (0 = aboard from the start).

    Cached on the car's parameters and the joins (the result is immutable).
    """
    joins = tuple((int(step), load) for step, load in joins)
    key = (section_key(params, ("car",)), joins)
    return _SEGMENTS.get(key, lambda: _new_mass_segments(params, joins))


_SEGMENTS: Memo[MassSegments] = Memo(256)


def _new_mass_segments(params: Params, joins: Sequence[tuple[int, Load]]) -> MassSegments:
    by_step: dict[int, list[Load]] = {}
    for step, load in joins:
        if step < 0:
            raise SimulationError(f"load join step {step}: must be >= 0")
        by_step.setdefault(int(step), []).append(load)
    starts = sorted(set(by_step) | {0})
    aboard: list[Load] = []
    M, Minv, S, inertia, loads, jump = [], [], [], [], [], []
    for s in starts:
        aboard = aboard + by_step.get(s, [])
        hb = half_bodies(params, aboard)
        m = mass_matrix_from_halves(hb)
        M.append(m)
        Minv.append(np.linalg.inv(m))
        S.append(hb.first_moment)
        inertia.append(hb.inertia)
        loads.append(tuple(aboard))
        jump.append(np.eye(6) if len(M) == 1 else Minv[-1] @ M[-2])
    return MassSegments(
        start=np.array(starts, dtype=np.int64),
        M=np.array(M),
        Minv=np.array(Minv),
        jump=np.array(jump),
        first_moment=np.array(S),
        inertia=np.array(inertia),
        loads=tuple(loads),
    )
