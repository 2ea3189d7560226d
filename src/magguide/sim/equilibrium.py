"""The static equilibrium of the guided car: at rest under its static loads, with the
controller in steady state. A run can start from it instead of settling there by
simulation (the slowest mode of a loaded car, about −3.9 ± 24j rad/s, leaves 2 % of a
load's transient after 1 s of settling; the equilibrium has none).

For a controller with integral action on the gap measurements (every law of
:meth:`magguide.control.law.LinearController.from_feedback`, continuous or digital, with or
without delay) the steady state requires ``q̃ = J⁺ s = 0``, so every pair's positive magnet
sits at the nominal gap: ``δ_pos,k(q) = δ0``. That fixes the pose q (exactly 0 with
straight rails; with constant rail offsets ``d`` a Newton solve of the exact kinematics).
At rest ``dΦ/dt = 0`` makes each coil's voltage ``R·i``; the pair's two magnets get ``+U``
and ``−U``, so their currents are opposite: ``Θ_neg = −Θ_pos``. The six pair voltages then
follow from the static balance

    Σ_j F_j(δ_j, Θ_j) g_j(q) + Q_static − K_s q = 0,     g_j = (∂u_j/∂q)ᵀ n_j,

solved by Newton's method with its analytic Jacobian (F is quadratic in Θ), and the
controller's state from its linear steady-state equations (digital ``x_c = A_c x_c + B_c y``,
continuous ``A_c x_c + B_c y = 0``, with ``U = C_c x_c + D_c y``), in the least-squares
sense. The result is checked with the compiled right-hand side (accelerations and flux
rates zero to rounding) and against the amplifiers' limits; a case with no equilibrium
inside them raises :class:`~magguide.errors.SimulationError`.

Examples
--------
>>> from magguide.sim.scenarios import LoadSpec, Scenario
>>> from magguide.sim.simulation import prepare
>>> load = LoadSpec(630.0, floor_fraction=(0.125, 0.125))
>>> setup = prepare(Scenario("standing", 0.1, loads=(load,)))
>>> eq = static_equilibrium(setup.engine)
>>> bool(abs(eq.q).max() == 0.0), round(float(eq.currents.max()), 2)
(True, 8.28)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SimulationError
from ..model.carbody import displacement, displacement_derivative
from ..params import MU0
from .layout import _C_DELTA0, _C_IMAX, _C_RES, _C_TURNS, _C_UMAX, CURRENT_LIMIT_BAND, N_ACC

NEWTON_STEPS = 12
"""Most Newton steps of either solve (two to four are needed)."""


@dataclass(frozen=True)
class Equilibrium:
    """The car at rest under its static inputs, the controller in steady state (SI units).

    Attributes
    ----------
    q : ndarray (6,)
        Pose [m, rad].
    flux : ndarray (n_magnets,)
        Φ [Wb].
    gaps : ndarray (n_magnets,)
        δ [m].
    currents : ndarray (n_magnets,)
        Coil currents [A].
    pair_voltages : ndarray (n_pairs,)
        Controller output U [V] (each coil gets ±U = R·i).
    controller_state : ndarray (n_controller_states,)
        x_c.
    residual : float
        Largest |q̈| [m/s², rad/s²] of the compiled right-hand side at this state.
    flux_residual : float
        Largest |dΦ/dt| relative to Φ0 [1/s].
    """

    q: np.ndarray
    flux: np.ndarray
    gaps: np.ndarray
    currents: np.ndarray
    pair_voltages: np.ndarray
    controller_state: np.ndarray
    residual: float = 0.0
    flux_residual: float = 0.0

    def state(self, continuous: bool) -> np.ndarray:
        """The engine's state vector X at this equilibrium (energy accumulators at 0)."""
        xc = self.controller_state if continuous else np.zeros(0)
        return np.concatenate([self.q, np.zeros(6), self.flux, xc, np.zeros(N_ACC)])


def static_equilibrium(engine, t: float = 0.0, *, check: bool = True, params=None) -> Equilibrium:
    """The static equilibrium of an engine's car under its inputs at time t [s].

    Parameters
    ----------
    engine : magguide.sim.engine.Engine
        Plant, mass segments (the loads aboard at t), controller and inputs.
    t : float
        Time of the static inputs (loads' weights, constant forces, rail offsets) [s].
    check : bool
        Verify the result with the compiled right-hand side (a few µs).
    params : Params, optional
        The engine's parameter set. With it, a controller without integral action on the
        gaps (a zero-power law: it integrates the current, its offset states limited) is
        solved by :func:`magguide.control.holding.holding_equilibrium` (straight rails
        only): its current-free pose, or the limited pose with the current that carries
        the rest.

    Returns
    -------
    Equilibrium

    Raises
    ------
    SimulationError
        If the rails move at t, the Newton solves do not converge, the amplifiers cannot
        hold the load (voltage or current limit), or the controller has no steady state
        that holds it (no integral action on the gaps, and no ``params`` or rail offsets
        for the holding solve).
    """
    p, ctrl = engine.plant, engine.controller
    ts = np.full((1, 3), float(t))
    q_static = np.asarray(engine.inputs.generalized_force(ts), dtype=float)[0, 0]
    rail = engine.inputs.rail_offsets(ts)
    d = np.zeros(p.n_magnets)
    if rail is not None:
        d = np.asarray(rail[0], dtype=float)[0, 0]
        if np.any(np.asarray(rail[1], dtype=float)[0, 0] != 0.0):
            raise SimulationError("static equilibrium: the rail offsets move at this time")
    try:
        eq = _gap_held(p, ctrl, d, q_static)
    except SimulationError:
        if params is None or np.any(d):
            raise
        eq = _held(engine, params, q_static)  # no gap integral: the holding solve
    return _checked(engine, eq, t) if check else eq


def _gap_held(p, ctrl, d: np.ndarray, q_static: np.ndarray) -> Equilibrium:
    """The equilibrium of a controller with integral action on the gaps (module docstring)."""
    c = p.consts
    q = _pose(p, d)
    gaps, G = _gaps(p, q, d)
    U = _pair_voltages(p, gaps, G, q_static - p.Ks @ q)
    R, N = c[_C_RES], c[_C_TURNS]
    theta = N * p.mag_sign * U[p.mag_pair] / R
    flux = p.magnet.flux(gaps, theta)
    currents = theta / N
    _check_limits(p, U, currents)
    xc = _controller_state(ctrl, p, U)
    return Equilibrium(q, flux, gaps, currents, U, xc)


def _held(engine, params, q_static: np.ndarray) -> Equilibrium:
    """The equilibrium of a controller without gap integral, by the holding solve."""
    from ..control.holding import holding_equilibrium

    p, ctrl = engine.plant, engine.controller
    if getattr(ctrl, "extended", False):
        raise SimulationError(
            "static equilibrium: not available for controllers with extended measurements"
        )
    h = holding_equilibrium(params, ctrl, forces=[q_static])
    R, N = p.consts[_C_RES], p.consts[_C_TURNS]
    q = np.asarray(h.q, dtype=float)
    gaps = _gaps(p, q, np.zeros(p.n_magnets))[0]
    currents = np.asarray(h.currents, dtype=float)
    flux = p.magnet.flux(gaps, N * currents)
    U = R * currents[p.pair_pos]
    _check_limits(p, U, currents)
    return Equilibrium(q, flux, gaps, currents, U, np.asarray(h.controller_state, dtype=float))


def _pose(p, d: np.ndarray) -> np.ndarray:
    """q with every pair's positive magnet at the nominal gap: ``n·u(q) = d`` (exact)."""
    pos = p.pair_pos
    q = np.zeros(6)
    if not np.any(d[pos]):
        return q  # straight rails: the working point itself
    for _ in range(NEWTON_STEPS):
        u, du = _kinematics(p, q, pos)
        n = p.mag_normal[pos]
        res = np.einsum("mi,mi->m", n, u) - d[pos]
        q = q - np.linalg.solve(np.einsum("mi,mij->mj", n, du), res)
        if np.max(np.abs(res)) < 1e-15:
            return q
    raise SimulationError("static equilibrium: the pose does not converge (rail offsets)")


def _kinematics(p, q: np.ndarray, magnets) -> tuple[np.ndarray, np.ndarray]:
    """Exact displacement u (k, 3) and ∂u/∂q (k, 3, 6) of the magnets' points."""
    idx = p.mag_point[magnets]
    r, half = p.points[idx], p.point_half[idx]
    u = np.array([displacement(ri, q, int(h)) for ri, h in zip(r, half, strict=True)])
    du = np.array([displacement_derivative(ri, q, int(h)) for ri, h in zip(r, half, strict=True)])
    return u, du


def _gaps(p, q: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gaps δ (nm) and the rows g_j = n_jᵀ ∂u_j/∂q (nm, 6) at pose q."""
    if not np.any(q):  # the working point: the linear kinematics are exact there
        return p.consts[_C_DELTA0] + d, p.gap_rows
    all_magnets = np.arange(p.n_magnets)
    u, du = _kinematics(p, q, all_magnets)
    n = p.mag_normal
    gaps = p.consts[_C_DELTA0] - np.einsum("mi,mi->m", n, u) + d
    return gaps, np.einsum("mi,mij->mj", n, du)


def _pair_voltages(p, gaps: np.ndarray, G: np.ndarray, q_other: np.ndarray) -> np.ndarray:
    """Pair voltages U with ``Σ F_j g_j + q_other = 0`` (Newton, analytic Jacobian)."""
    mag, c = p.magnet, p.consts
    k_theta = c[_C_TURNS] * p.mag_sign / c[_C_RES]  # Θ_j = k_θ,j · U_pair(j)
    rm = mag.reluctance(gaps)
    inv_mu0a = 1.0 / (MU0 * mag.pole_area)
    pick = np.zeros((p.n_magnets, p.n_pairs))
    pick[np.arange(p.n_magnets), p.mag_pair] = 1.0
    U = np.zeros(p.n_pairs)
    # the size of the balance's terms (their sum cancels): rounding's floor for the residual
    scale = float(np.max(np.abs(G).T @ mag.force_from_flux(mag.magnet_mmf / rm))) + float(
        np.max(np.abs(q_other))
    )
    for _ in range(NEWTON_STEPS):
        phi = (k_theta * U[p.mag_pair] + mag.magnet_mmf) / rm
        res = G.T @ (phi * phi * inv_mu0a) + q_other
        dF = (2.0 * phi * inv_mu0a * k_theta / rm)[:, None] * pick  # ∂F_j/∂U_k
        step = np.linalg.solve(G.T @ dF, res)
        U = U - step
        if np.max(np.abs(res)) < 1e-13 * scale or np.max(np.abs(step)) < 1e-14 * (
            1.0 + np.max(np.abs(U))
        ):
            return U
    raise SimulationError("static equilibrium: the force balance does not converge")


def _check_limits(p, U: np.ndarray, currents: np.ndarray) -> None:
    c = p.consts
    umax, imax = c[_C_UMAX], c[_C_IMAX]
    if np.max(np.abs(U)) > umax:
        raise SimulationError(
            f"static equilibrium: needs {np.max(np.abs(U)):.3g} V, above the amplifiers' "
            f"{umax:g} V"
        )
    band = imax * (1.0 - CURRENT_LIMIT_BAND)
    if np.max(np.abs(currents)) > band:
        raise SimulationError(
            f"static equilibrium: needs {np.max(np.abs(currents)):.3g} A, beyond where the "
            f"amplifiers' current limit sets in ({band:.3g} A of {imax:g} A)"
        )


def _controller_state(ctrl, p, U: np.ndarray) -> np.ndarray:
    """x_c with the measurements y = (s = 0, ṡ = 0, Θd) in steady state and output U."""
    npair = p.n_pairs
    theta_d = 2.0 * p.consts[_C_TURNS] * U / p.consts[_C_RES]  # Θ_pos − Θ_neg
    y = np.concatenate([np.zeros(2 * npair), theta_d])
    n = ctrl.n_states
    if n == 0:
        return np.zeros(0)
    A = ctrl.Ac - np.eye(n) if ctrl.digital else ctrl.Ac
    lhs = np.vstack([A, ctrl.Cc])
    rhs = np.concatenate([-ctrl.Bc @ y, U - ctrl.Dc @ y])
    xc, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    miss = np.max(np.abs(lhs @ xc - rhs))
    if miss > 1e-9 * max(1.0, float(np.max(np.abs(rhs)))):
        raise SimulationError(
            "static equilibrium: the controller has no steady state that holds the car "
            f"(residual {miss:.2g}; it needs integral action on the gaps)"
        )
    return xc


def _checked(engine, eq: Equilibrium, t: float) -> Equilibrium:
    """``eq`` with the compiled right-hand side's residuals (raises if they are not zero)."""
    X = eq.state(engine.continuous)
    dX = engine.derivative(X, t, pair_voltages=eq.pair_voltages)
    nm = engine.plant.n_magnets
    acc = float(np.max(np.abs(dX[6:12])))
    flux_rate = float(np.max(np.abs(dX[12 : 12 + nm])) / engine.plant.flux0)
    if acc > 1e-9 or flux_rate > 1e-9:
        raise SimulationError(
            f"static equilibrium: the right-hand side is not at rest (|q̈| {acc:.2g}, "
            f"|dΦ/dt|/Φ0 {flux_rate:.2g} 1/s)"
        )
    return Equilibrium(
        eq.q, eq.flux, eq.gaps, eq.currents, eq.pair_voltages, eq.controller_state, acc, flux_rate
    )


__all__ = ["Equilibrium", "static_equilibrium"]
