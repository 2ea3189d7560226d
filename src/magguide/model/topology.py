"""Guide topology: actuators as data, the Jacobians, local ↔ global transformations.

Conventions (docs/model.md §1–2): generalised coordinates ``q = (x, y, α, β, γ, φ)`` of the car
reference point O; a car point ``r`` moves by ``u(r) = t + θ × r`` with
``θ = (α, β, γ + σ·φ/2)``, σ = +1 above O (top half) and −1 below. A magnet pulls the car
along its unit direction ``n``; its gap is ``δ = δ0 − n·u(r)``.

Magnets come in opposed pairs, one gap sensor per pair. ``s_k`` is the car's displacement
along pair k's positive direction at the pair's location, so ``s = J q``; the per-magnet
gaps are ``δ = δ0 − G q`` with G the 12×6 gap Jacobian. Both are computed from the actuator
data, never typed in.

Examples
--------
>>> from magguide import default_params
>>> from magguide.model.topology import default_topology
>>> topo = default_topology(default_params().geometry)
>>> topo.n_actuators, topo.n_pairs
(12, 6)
>>> import numpy as np
>>> np.round(topo.c, 4).tolist()
[4.0, 2.0, 3.92, 7.84, 1.69, 0.4225]
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from numpy.typing import ArrayLike

from ..conventions import COORDINATE_UNITS, COORDINATES  # noqa: F401  (re-exported)
from ..errors import TopologyError
from ..params import GeometryParams
from ..validation import check_type


@dataclass(frozen=True)
class Actuator:
    """One U-core magnet mounted on the car.

    Parameters
    ----------
    name : str
        Label, for example ``"P1+x"``.
    package : str
        Guide package it belongs to, for example ``"P1"``.
    position : tuple of float
        Pole-face centre relative to O [m].
    direction : tuple of float
        Unit vector of the pull on the car (towards the rail face it faces) [-].
    pair : int
        Index of its opposed pair (0-based).
    sign : int
        +1 for the pair's positive magnet, −1 for the negative one.
    half : int
        +1 if mounted on the top half of the car, −1 on the bottom half (torsion φ).
        Defaults to the sign of ``position[2]``.

    Examples
    --------
    >>> from magguide import default_topology
    >>> a = default_topology().actuators[0]
    >>> a.name, a.package, a.direction
    ('P1+x', 'P1', (1.0, 0.0, 0.0))
    """

    name: str
    package: str
    position: tuple[float, float, float]
    direction: tuple[float, float, float]
    pair: int
    sign: int
    half: int = 0

    def __post_init__(self) -> None:
        n = np.asarray(self.direction, dtype=float)
        if n.shape != (3,) or not np.isclose(np.linalg.norm(n), 1.0, atol=1e-9):
            raise TopologyError(f"actuator {self.name}: direction must be a unit 3-vector")
        if self.sign not in (1, -1):
            raise TopologyError(f"actuator {self.name}: sign must be +1 or -1")
        if self.pair < 0:
            raise TopologyError(f"actuator {self.name}: pair index must be >= 0")
        if self.half == 0:
            object.__setattr__(self, "half", 1 if self.position[2] >= 0 else -1)
        if self.half not in (1, -1):
            raise TopologyError(f"actuator {self.name}: half must be +1 (top) or -1 (bottom)")


def displacement_jacobian(position: ArrayLike, half: int) -> np.ndarray:
    """∂u(r)/∂q [3×6]: displacement of car point r per generalised coordinate.

    Parameters
    ----------
    position : array_like
        Car point r relative to O [m].
    half : int
        +1 for a point on the top half, −1 on the bottom half (sign of φ's share).

    Examples
    --------
    >>> displacement_jacobian([0.0, 0.65, 1.4], +1)[0].tolist()
    [1.0, 0.0, 0.0, 1.4, -0.65, -0.325]
    """
    rx, ry, rz = (float(v) for v in position)
    # θ × r with θ = (α, β, γ + half·φ/2)
    rot = np.array([[0.0, rz, -ry], [-rz, 0.0, rx], [ry, -rx, 0.0]])
    return np.column_stack([np.eye(3)[:, :2], rot, 0.5 * half * rot[:, 2]])


@dataclass(frozen=True)
class Topology:
    """A set of actuators arranged in opposed pairs, one gap sensor per pair.

    The pair Jacobian must have full column rank 6, otherwise some coordinate cannot be
    controlled and :class:`~magguide.errors.TopologyError` is raised.

    Examples
    --------
    >>> from magguide import default_topology
    >>> topo = default_topology()
    >>> topo.n_actuators, topo.J.shape
    (12, (6, 6))
    """

    actuators: tuple[Actuator, ...]

    def __hash__(self) -> int:  # computed once: topologies key the caches of designs and plants
        try:
            return self.__dict__["_hash"]
        except KeyError:
            h = self.__dict__["_hash"] = hash(self.actuators)
            return h

    def __getstate__(self) -> dict:
        # string hashes differ between processes: a pickled topology recomputes its own
        return {k: v for k, v in self.__dict__.items() if k != "_hash"}

    def __post_init__(self) -> None:
        pairs = sorted({a.pair for a in self.actuators})
        if pairs != list(range(len(pairs))):
            raise TopologyError(f"pair indices must be 0..n-1 without holes, got {pairs}")
        for k in pairs:
            signs = sorted(a.sign for a in self.actuators if a.pair == k)
            if signs != [-1, 1]:
                raise TopologyError(
                    f"pair {k} must hold exactly one positive and one negative magnet"
                )
        rows = self.gap_jacobian
        for k in pairs:
            pos, neg = self._pair_members(k)
            if not np.allclose(rows[pos], -rows[neg], atol=1e-12):
                raise TopologyError(
                    f"pair {k}: magnets {self.actuators[pos].name} and {self.actuators[neg].name} "
                    "do not act along one line of action"
                )
        rank = np.linalg.matrix_rank(self.J)
        if rank < 6:
            raise TopologyError(
                f"layout controls only {rank} of the 6 coordinates (x, y, α, β, γ, φ): "
                f"the pair Jacobian J must have rank 6"
            )

    def _pair_members(self, k: int) -> tuple[int, int]:
        pos = next(i for i, a in enumerate(self.actuators) if a.pair == k and a.sign == 1)
        neg = next(i for i, a in enumerate(self.actuators) if a.pair == k and a.sign == -1)
        return pos, neg

    @property
    def n_actuators(self) -> int:
        """Number of magnets."""
        return len(self.actuators)

    @property
    def n_pairs(self) -> int:
        """Number of opposed pairs (= gap sensors = positioning forces)."""
        return 1 + max(a.pair for a in self.actuators)

    @cached_property
    def gap_jacobian(self) -> np.ndarray:
        """G [n_actuators × 6]: ``δ = δ0 − G q`` (row j = n_jᵀ ∂u(r_j)/∂q)."""
        return _read_only(
            np.array(
                [
                    np.asarray(a.direction) @ displacement_jacobian(a.position, a.half)
                    for a in self.actuators
                ]
            )
        )

    @cached_property
    def J(self) -> np.ndarray:
        """Pair Jacobian [n_pairs × 6]: ``s = J q`` (the positive magnets' rows of G)."""
        return _read_only(
            np.array([self.gap_jacobian[self._pair_members(k)[0]] for k in range(self.n_pairs)])
        )

    @cached_property
    def JtJ(self) -> np.ndarray:
        """JᵀJ [6×6]; diagonal for layouts whose coordinates decouple."""
        return _read_only(self.J.T @ self.J)

    @property
    def c(self) -> np.ndarray:
        """Diagonal of JᵀJ [6]: the per-DOF force gain factors c_i of docs/model.md §5."""
        return np.diag(self.JtJ).copy()

    @property
    def decoupled(self) -> bool:
        """Whether JᵀJ is diagonal (the six DOFs decouple in the linear model)."""
        off = self.JtJ - np.diag(np.diag(self.JtJ))
        return bool(np.max(np.abs(off)) <= 1e-12 * np.max(np.abs(self.JtJ)))

    @cached_property
    def J_pinv(self) -> np.ndarray:
        """Left inverse (JᵀJ)⁻¹Jᵀ [6 × n_pairs]; J⁻¹ for a square layout."""
        return _read_only(np.linalg.solve(self.JtJ, self.J.T))

    @cached_property
    def pair_of(self) -> np.ndarray:
        """Pair index of each actuator [n_actuators]."""
        return _read_only(np.array([a.pair for a in self.actuators], dtype=np.int64))

    @cached_property
    def sign_of(self) -> np.ndarray:
        """+1/−1 of each actuator within its pair [n_actuators]."""
        return _read_only(np.array([a.sign for a in self.actuators], dtype=np.int64))

    @cached_property
    def pair_matrix(self) -> np.ndarray:
        """S [n_pairs × n_actuators]: pair differential of per-magnet values, ``Θd = S Θ``."""
        s = np.zeros((self.n_pairs, self.n_actuators))
        s[self.pair_of, np.arange(self.n_actuators)] = self.sign_of
        return _read_only(s)

    # -- transformations ------------------------------------------------------------------

    def local_to_global(self, local: ArrayLike) -> np.ndarray:
        """Per-pair values (gaps s, differential linkages Θd) → global ``J⁻¹ local``."""
        return self.J_pinv @ np.asarray(local, dtype=float)

    def global_to_local(self, glob: ArrayLike) -> np.ndarray:
        """Global values (q, Θ̃, Ũ) → per-pair ``J · glob`` (for voltages: U = J Ũ)."""
        return self.J @ np.asarray(glob, dtype=float)

    def magnet_voltages(self, pair_voltages: ArrayLike) -> np.ndarray:
        """Differential drive: the positive magnet gets +U_k, the negative one −U_k [V]."""
        return self.pair_matrix.T @ np.asarray(pair_voltages, dtype=float)

    def gaps(self, q: ArrayLike, nominal: float) -> np.ndarray:
        """Linearised per-magnet gaps δ = δ0 − G q [m] for a pose q."""
        return nominal - self.gap_jacobian @ np.asarray(q, dtype=float)

    def table(self) -> list[dict[str, object]]:
        """One dict per actuator (name, package, pair, sign, position [m], direction).

        ``pair`` is the pair's number as in the paper, 1–6 (``Actuator.pair`` + 1), as in
        the gap sensors ``s1 … s6`` and every table and report.
        """
        return [
            {
                "name": a.name,
                "package": a.package,
                "pair": a.pair + 1,
                "sign": a.sign,
                "position": list(a.position),
                "direction": list(a.direction),
                "half": a.half,
            }
            for a in self.actuators
        ]


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a``, write-protected: a topology is shared (:func:`default_topology` caches it)."""
    a.setflags(write=False)
    return a


def package_actuators(
    package: str, position: ArrayLike, rail_side: int, x_pair: int, y_pair: int, y_sign: int
) -> list[Actuator]:
    """The three magnets of one guide package at ``position`` facing a rail at ``rail_side·b``.

    Two magnets on either side of the rail blade pull towards +x and −x (pair ``x_pair``);
    one facing the blade tip pulls towards its rail (pair ``y_pair``, sign ``y_sign``).
    """
    r = tuple(float(v) for v in position)
    return [
        Actuator(f"{package}+x", package, r, (1.0, 0.0, 0.0), x_pair, +1),
        Actuator(f"{package}-x", package, r, (-1.0, 0.0, 0.0), x_pair, -1),
        Actuator(
            f"{package}{'+' if rail_side > 0 else '-'}y",
            package,
            r,
            (0.0, float(rail_side), 0.0),
            y_pair,
            y_sign,
        ),
    ]


def default_topology(geometry: GeometryParams | None = None) -> Topology:
    """The paper's layout: 12 magnets in 4 packages P1..P4 at (0, ±b, ±h), 6 pairs.

    Pairs 0–3 (the paper's 1–4) are the x pairs of P1–P4, pair 4 the two top y magnets
    (P1 positive), pair 5 the two bottom ones (P3 positive). The same geometry gives the
    same (immutable) :class:`Topology` object: building and checking one takes ~1 ms.

    Parameters
    ----------
    geometry : GeometryParams, optional
        Rail half span b and package half height h [m] (default: the defaults of
        docs/model.md §7).

    Returns
    -------
    Topology
        The actuators, pair Jacobian ``J`` (s = J q) and ``c = diag(JᵀJ)``.

    Raises
    ------
    TopologyError
        If the geometry leaves a coordinate uncontrollable (the pair Jacobian loses rank).

    Examples
    --------
    >>> from magguide import default_topology
    >>> topo = default_topology()
    >>> [round(float(v), 2) for v in topo.c]
    [4.0, 2.0, 3.92, 7.84, 1.69, 0.42]
    """
    if geometry is not None:
        check_type(
            geometry, GeometryParams, "geometry", "a magguide GeometryParams (params.geometry)"
        )
    g = geometry if geometry is not None else GeometryParams()
    return _default_topology(g.rail_half_span, g.package_half_height)


@lru_cache(maxsize=64)
def _default_topology(b: float, h: float) -> Topology:
    acts: list[Actuator] = []
    acts += package_actuators("P1", (0.0, +b, +h), +1, 0, 4, +1)
    acts += package_actuators("P2", (0.0, -b, +h), -1, 1, 4, -1)
    acts += package_actuators("P3", (0.0, +b, -h), +1, 2, 5, +1)
    acts += package_actuators("P4", (0.0, -b, -h), -1, 3, 5, -1)
    return Topology(tuple(acts))
