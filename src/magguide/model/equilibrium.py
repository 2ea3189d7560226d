"""Static equilibria of the guided car: where the permanent magnets alone carry a load.

Under zero-power control (:mod:`magguide.control.law`) a static load settles with zero coil
current, at the pose where the permanent magnets' forces balance it. This module finds that
pose from the nonlinear magnet model, without a simulation: a root solve of the static
force balance (docs/model.md, the simulation's equations at rest)::

    Σ_j (∂u(r_j)/∂q)ᵀ n_j F_j(δ_j(q), Θ_j) − K_s q + Q_load = 0,
    δ_j = δ0 − n_j·u(r_j, q),   F_j = Φ_j²/(μ0 A),   Φ_j = (Θ_j + 2 H_c h_PM)/Rm(δ_j)

with the exact kinematics ``u(r) = t + (R − I) r`` of :mod:`magguide.model.carbody`, the
loads' weights through the small-angle Jacobian (as the simulation applies them), the
backup guides' contact stiffness where a gap is below ``gap.backup`` and Θ_j = 0 for the
current-free pose (:func:`zero_current_equilibrium`). A floor load's weight acts only
through its moments ``(−W·y, W·x)`` about the x and y axes, so the equilibrium depends on
the load through ``W·(x, y)`` alone.

Limits (:func:`zero_power_limits`): the largest load at a given floor point, and the largest
eccentricity of a given load along a direction, for which every gap stays at or above
``controller.zero_power_min_gap`` (default 1.5 mm, 1 mm above the backup guides) — found by
Brent's method on the load's moment, each evaluation a root solve.

Beyond that range the zero-power controller holds the offset at its limit and carries the
rest of the load with current: :func:`limited_equilibrium` solves the static equations of
the closed loop with the engine's controller (its state clamps included) and reports the
holding currents and copper power.

Examples
--------
>>> from magguide import default_params
>>> from magguide.model.carbody import Load
>>> from magguide.model.equilibrium import zero_current_equilibrium
>>> p = default_params()
>>> eq = zero_current_equilibrium(p, [Load(630.0, (0.175, 0.15, -1.3))])
>>> round(eq.min_gap * 1e3, 3), eq.within_limit
(1.696, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, root

from ..errors import ConfigError, SimulationError
from ..params import GRAVITY, Params, default_params
from .carbody import (
    Load,
    displacement,
    displacement_derivative,
    load_weight_force,
    structural_stiffness,
)
from .magnet import HybridMagnet
from .topology import COORDINATES, Topology, default_topology

RESIDUAL_TOL = 1e-8
"""Largest force residual [N, N·m] an equilibrium may keep (else it is not found); the
solutions reach about 4e-11, the rounding floor of the magnets' ~450 N forces."""


@dataclass(frozen=True)
class StaticModel:
    """The car at rest: magnet forces, backup-guide contacts and structure (SI units).

    Build with :meth:`from_params`; call :meth:`force` for the generalised force at a pose.
    """

    magnet: HybridMagnet
    positions: np.ndarray  # (nm, 3) magnet positions relative to O [m]
    normals: np.ndarray  # (nm, 3) pull directions
    halves: np.ndarray  # (nm,) +1 top, −1 bottom
    nominal_gap: float
    backup_gap: float
    backup_stiffness: float
    Ks: np.ndarray
    topology: Topology = field(repr=False)

    @classmethod
    def from_params(cls, params: Params, topology: Topology | None = None) -> StaticModel:
        """The static model of ``params`` on ``topology`` (default: the paper's layout)."""
        topo = topology if topology is not None else default_topology(params.geometry)
        acts = topo.actuators
        return cls(
            magnet=HybridMagnet.from_params(params),
            positions=np.array([a.position for a in acts], dtype=float),
            normals=np.array([a.direction for a in acts], dtype=float),
            halves=np.array([a.half for a in acts], dtype=int),
            nominal_gap=params.gap.nominal,
            backup_gap=params.gap.backup,
            backup_stiffness=params.gap.backup_stiffness,
            Ks=structural_stiffness(params),
            topology=topo,
        )

    def _kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u_j, n_jᵀ ∂u_j/∂q) of every magnet at pose q, with the exact kinematics of
        :func:`~magguide.model.carbody.displacement` and
        :func:`~magguide.model.carbody.displacement_derivative`, once per distinct magnet
        position (the three magnets of a package share one)."""
        keys = [
            (*r, h) for r, h in zip(self.positions.tolist(), self.halves.tolist(), strict=True)
        ]
        cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        u = np.empty_like(self.positions)
        G = np.empty((self.positions.shape[0], 6))
        for j, key in enumerate(keys):
            if key not in cache:
                r, h = np.asarray(key[:3]), int(key[3])
                cache[key] = (displacement(r, q, h), displacement_derivative(r, q, h))
            uj, Dj = cache[key]
            u[j] = uj
            G[j] = self.normals[j] @ Dj
        return u, G

    def gaps(self, q: np.ndarray) -> np.ndarray:
        """Exact gaps δ_j [m] of every magnet at pose q."""
        u = np.array(
            [displacement(r, q, h) for r, h in zip(self.positions, self.halves, strict=True)]
        )
        return self.nominal_gap - np.einsum("ji,ji->j", self.normals, u)

    def force(self, q: np.ndarray, theta: np.ndarray | None = None) -> np.ndarray:
        """Generalised force [N, N·m] of magnets, contacts and structure at pose q.

        ``theta``: current linkage Θ_j of each coil [A] (default: zero, the magnets alone).
        """
        q = np.asarray(q, dtype=float)
        u, G = self._kinematics(q)
        delta = self.nominal_gap - np.einsum("ji,ji->j", self.normals, u)
        th = np.zeros(delta.size) if theta is None else np.asarray(theta, dtype=float)
        pull = self.magnet.force(delta, th)
        contact = self.backup_stiffness * np.maximum(self.backup_gap - delta, 0.0)
        return G.T @ (pull - contact) - self.Ks @ q


@dataclass(frozen=True)
class Equilibrium:
    """A static pose of the car under a load (SI units: m, rad, N).

    Attributes
    ----------
    q : ndarray, shape (6,)
        Pose (x, y, α, β, γ, φ).
    gaps : ndarray, shape (n_magnets,)
        Gap of every magnet [m].
    pair_offsets : ndarray, shape (n_pairs,)
        s_k = δ0 − δ of each pair's positive magnet [m].
    residual : float
        Largest |force residual| [N, N·m].
    min_gap_limit : float
        The zero-power offset limit's smallest gap [m].
    magnet_names : tuple of str
    currents : ndarray or None
        Coil currents [A] (None: all zero, the current-free pose).
    coil_resistance : float
        R [Ω], for the copper power.
    limited_pairs : tuple of int
        Pairs (0-based) whose offset the controller holds at its limit (limited equilibria).
    controller_state : ndarray or None
        The controller's steady state x_c (:func:`magguide.control.holding.holding_equilibrium`
        only; None otherwise).
    """

    q: np.ndarray
    gaps: np.ndarray
    pair_offsets: np.ndarray
    residual: float
    min_gap_limit: float
    magnet_names: tuple[str, ...]
    currents: np.ndarray | None = None
    coil_resistance: float = 0.32
    backup_gap: float = 0.5e-3
    limited_pairs: tuple[int, ...] = ()
    controller_state: np.ndarray | None = None

    @property
    def min_gap(self) -> float:
        """Smallest gap [m]."""
        return float(np.min(self.gaps))

    @property
    def within_limit(self) -> bool:
        """Every gap at or above the zero-power limit (``controller.zero_power_min_gap``)."""
        return self.min_gap >= self.min_gap_limit

    @property
    def touchdown(self) -> bool:
        """A gap below the backup guides' (the car rests on them)."""
        return self.min_gap < self.backup_gap

    @property
    def holding_power(self) -> float:
        """Copper power Σ R·i² [W] needed to hold this pose."""
        if self.currents is None:
            return 0.0
        return float(self.coil_resistance * np.sum(self.currents**2))

    def to_dict(self) -> dict[str, object]:
        """Plain dict for JSON (SI units)."""
        return {
            "q": {c: float(v) for c, v in zip(COORDINATES, self.q, strict=True)},
            "gaps": {n: float(g) for n, g in zip(self.magnet_names, self.gaps, strict=True)},
            "min_gap": self.min_gap,
            "min_gap_limit": self.min_gap_limit,
            "within_limit": self.within_limit,
            "touchdown": self.touchdown,
            "holding_power": self.holding_power,
            "max_current": 0.0 if self.currents is None else float(np.max(np.abs(self.currents))),
            "limited_pairs": [k + 1 for k in self.limited_pairs],
            "residual": self.residual,
        }


def load_force(loads: Sequence[Load] = (), forces: Sequence[np.ndarray] = ()) -> np.ndarray:
    """Generalised static force [N, N·m] of the loads' weights and extra constant forces."""
    Q = np.zeros(6)
    for load in loads:
        Q += load_weight_force(load)
    for f in forces:
        Q += np.asarray(f, dtype=float)
    return Q


def zero_current_equilibrium(
    params: Params | None = None,
    loads: Sequence[Load] = (),
    *,
    forces: Sequence[np.ndarray] = (),
    topology: Topology | None = None,
    start: np.ndarray | None = None,
) -> Equilibrium:
    """The pose where the permanent magnets alone (Θ = 0) balance the static load.

    Parameters
    ----------
    params : Params, optional
        Parameter set (defaults).
    loads : sequence of Load
        Loads standing in the car (their weights' moments act).
    forces : sequence of array_like
        Further constant generalised forces [N, N·m] (6 each).
    topology : Topology, optional
        Actuator layout (default: the paper's).
    start : array_like, optional
        Initial guess of the pose (default: the linear estimate).

    Returns
    -------
    Equilibrium

    Raises
    ------
    SimulationError
        If there is no such pose before the backup guides (the load exceeds the magnets'
        pull at touchdown) or the root solve does not reach :data:`RESIDUAL_TOL`.

    Examples
    --------
    >>> eq = zero_current_equilibrium()
    >>> float(np.max(np.abs(eq.q)))
    0.0
    """
    p = params if params is not None else default_params()
    model = StaticModel.from_params(p, topology)
    Q_load = load_force(loads, forces)
    guess = _linear_guess(p, model, Q_load, start)
    try:
        q = _solve(lambda q: model.force(q) + Q_load, guess)
    except SimulationError:  # far from the working point: follow the load up in steps
        q = np.zeros(6)
        try:
            for frac in np.linspace(0.1, 1.0, 10):
                q = _solve(lambda q, f=frac: model.force(q) + f * Q_load, q)
        except SimulationError:
            raise SimulationError(
                "no current-free equilibrium: the permanent magnets cannot hold this load "
                "before the backup guides (the magnets' pull peaks at touchdown)"
            ) from None
    return _equilibrium(p, model, q, model.force(q) + Q_load)


def _linear_guess(p: Params, model: StaticModel, Q_load: np.ndarray, start) -> np.ndarray:
    if start is not None:
        return np.asarray(start, dtype=float)
    G = model.topology.gap_jacobian
    F_delta = model.magnet.linearize(p.gap.nominal).F_delta
    # stiffness of the current-free magnets at δ0: Q ≈ −F_δ Gᵀ G q − K_s q
    K = -F_delta * G.T @ G - model.Ks
    return -np.linalg.solve(K, Q_load)


def _solve(func, q0: np.ndarray) -> np.ndarray:
    """Root of ``func`` (6 → 6) to :data:`RESIDUAL_TOL`: damped Newton steps with a
    central-difference Jacobian from the linear estimate (the forces are smooth off
    contact), and MINPACK's hybrid method as a fallback start."""
    q = _newton(func, np.asarray(q0, dtype=float))
    res = float(np.max(np.abs(func(q))))
    if not (math.isfinite(res) and res <= RESIDUAL_TOL):
        sol = root(func, q0, method="hybr", options={"xtol": 1e-15, "maxfev": 2000})
        q = _newton(func, np.asarray(sol.x, dtype=float))
        res = float(np.max(np.abs(func(q))))
    if not (math.isfinite(res) and res <= RESIDUAL_TOL):
        raise SimulationError(
            f"static equilibrium not found (force residual {res:.3g}): the load is beyond "
            "what the magnets and the backup guides can hold in the model's range"
        )
    return q


def _newton(func, q: np.ndarray, iterations: int = 40) -> np.ndarray:
    """Newton's method, each step halved until the residual falls (at most 30 times)."""
    r = func(q)
    norm = float(np.max(np.abs(r)))
    for _ in range(iterations):
        if not math.isfinite(norm) or norm <= 1e-3 * RESIDUAL_TOL:
            break
        try:
            step = np.linalg.solve(_jacobian(func, q), r)
        except np.linalg.LinAlgError:
            break
        for _ in range(30):
            trial = q - step
            r_new = func(trial)
            n_new = float(np.max(np.abs(r_new)))
            if math.isfinite(n_new) and n_new < norm:
                break
            step = 0.5 * step
        else:
            break  # no decrease: at the rounding floor or stuck
        q, r, norm = trial, r_new, n_new
    return q


def _jacobian(func, q: np.ndarray, step: float = 1e-8) -> np.ndarray:
    J = np.zeros((q.size, q.size))
    for i in range(q.size):
        dq = np.zeros(q.size)
        dq[i] = step
        J[:, i] = (func(q + dq) - func(q - dq)) / (2 * step)
    return J


def _equilibrium(p: Params, model: StaticModel, q, residual, currents=None, limited=()):
    topo = model.topology
    gaps = model.gaps(q)
    pos = [topo._pair_members(k)[0] for k in range(topo.n_pairs)]
    return Equilibrium(
        q=np.asarray(q, dtype=float),
        gaps=gaps,
        pair_offsets=p.gap.nominal - gaps[pos],
        residual=float(np.max(np.abs(residual))),
        min_gap_limit=p.controller.zero_power_min_gap,
        magnet_names=tuple(a.name for a in topo.actuators),
        currents=currents,
        coil_resistance=p.coil.resistance,
        backup_gap=p.gap.backup,
        limited_pairs=tuple(limited),
    )


# -- limits -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ZeroPowerLimits:
    """How far zero-power control carries a floor load (SI units).

    Attributes
    ----------
    position : tuple of float
        The floor point of the load considered (x, y) [m].
    mass : float
        The load mass considered [kg].
    max_mass : float
        Largest mass at ``position`` whose current-free pose keeps every gap ≥ ``min_gap``.
    max_eccentricity : float
        Largest factor on ``position`` for which ``mass`` stays within the limit [-]
        (1: exactly at ``position``); the floor point is ``max_eccentricity·position``.
    min_gap : float
        The gap limit [m].
    equilibrium : Equilibrium
        The current-free pose of ``mass`` at ``position``.
    boundary : Equilibrium
        The pose at the limit (``max_mass`` at ``position``).
    """

    position: tuple[float, float]
    mass: float
    max_mass: float
    max_eccentricity: float
    min_gap: float
    equilibrium: Equilibrium
    boundary: Equilibrium

    @property
    def max_moment(self) -> float:
        """Largest moment of the load's weight about O in this direction [N·m]."""
        return self.max_mass * GRAVITY * float(np.hypot(*self.position))

    def to_dict(self) -> dict[str, object]:
        """Plain dict for JSON (SI units)."""
        return {
            "position": list(self.position),
            "mass": self.mass,
            "min_gap_limit": self.min_gap,
            "max_mass": self.max_mass,
            "max_eccentricity": self.max_eccentricity,
            "max_position": [self.max_eccentricity * c for c in self.position],
            "max_moment": self.max_moment,
            "equilibrium": self.equilibrium.to_dict(),
        }


def zero_power_limits(
    params: Params | None = None,
    mass: float = 630.0,
    position: tuple[float, float] | None = None,
    *,
    min_gap: float | None = None,
    topology: Topology | None = None,
) -> ZeroPowerLimits:
    """The largest load and eccentricity zero-power control carries within the gap limit.

    The weight of a floor load enters only through its moment ``W·(x, y)``, so both limits
    follow from one: the largest moment ``M*`` in the direction of ``position`` for which
    the current-free pose keeps every gap ≥ ``min_gap`` (Brent's method on the moment,
    each step a root solve of :func:`zero_current_equilibrium`); then
    ``max_mass = M*/(g·|r|)`` and ``max_eccentricity = M*/(m·g·|r|)``.

    Parameters
    ----------
    params : Params, optional
        Parameter set (defaults).
    mass : float
        Load mass [kg] for the eccentricity limit.
    position : (x, y), optional
        Floor point [m]; default the EN 81-20 eccentricity (+width/8, +depth/8).
    min_gap : float, optional
        Gap limit [m]; default ``controller.zero_power_min_gap``.
    topology : Topology, optional
        Actuator layout.

    Returns
    -------
    ZeroPowerLimits

    Raises
    ------
    ConfigError
        A mass ≤ 0, a position at the floor's centre, or a limit outside (gap.backup,
        gap.nominal).

    Examples
    --------
    >>> lim = zero_power_limits()
    >>> round(lim.max_mass), round(lim.max_eccentricity, 3)
    (739, 1.173)
    """
    p = params if params is not None else default_params()
    g = p.geometry
    pos = (g.car_width / 8, g.car_depth / 8) if position is None else tuple(map(float, position))
    limit = p.controller.zero_power_min_gap if min_gap is None else float(min_gap)
    if not (mass > 0 and math.isfinite(mass)):
        raise ConfigError(f"mass = {mass!r}: must be > 0 kg")
    if not (p.gap.backup < limit < p.gap.nominal):
        raise ConfigError(f"min_gap = {limit!r}: must lie between gap.backup and gap.nominal [m]")
    r = float(np.hypot(*pos))
    if not r > 0:
        raise ConfigError("position: a load at the floor's centre has no moment; give (x, y) ≠ 0")
    p = p.with_overrides({"controller": {"zero_power_min_gap": limit}})
    z = g.floor_height

    def at(m: float) -> Equilibrium:
        return zero_current_equilibrium(p, [Load(m, (pos[0], pos[1], z))], topology=topology)

    def margin(m: float) -> float:
        try:
            return at(m).min_gap - limit
        except SimulationError:
            return -limit

    hi = 100.0
    while margin(hi) > 0:
        hi *= 2.0
        if hi > 1e7:
            raise SimulationError("zero-power limit: no load reaches the gap limit")
    lo = hi / 2 if hi > 100.0 else 0.0
    m_max = brentq(margin, max(lo, 1e-9), hi, xtol=1e-9, rtol=1e-12)
    return ZeroPowerLimits(
        position=pos,
        mass=float(mass),
        max_mass=float(m_max),
        max_eccentricity=float(m_max / mass),
        min_gap=limit,
        equilibrium=at(mass),
        boundary=at(m_max),
    )


__all__ = [
    "RESIDUAL_TOL",
    "Equilibrium",
    "StaticModel",
    "ZeroPowerLimits",
    "load_force",
    "zero_current_equilibrium",
    "zero_power_limits",
]
