"""Reference path: the engine's equations in plain numpy, integrated by scipy ``solve_ivp``.

An independent implementation of the model of :mod:`magguide.sim.engine` (vectorised numpy,
rotation derivatives from ``∂R/∂α = Rz·Ry·Rx'`` etc. instead of the kernel's cross products)
integrated by an adaptive solver at tight tolerance, piecewise between the input edges
(force edges, loads joining; for a digital controller, every sample). It is slow and meant
for tests and benchmarks: the compiled engine must agree with it.

A continuous controller's state limit (the zero-power offset limit, ``|x_c,m| ≤ L_m``) is
integrated as the projected dynamics it states, piecewise between switching events located
by ``solve_ivp`` (:class:`_BoundEvent`): a free state runs with its rate until it reaches
its bound, a held state sits exactly on the bound with rate zero until its rate turns
inward, and each switch restarts the solver. The right-hand side is smooth on every piece;
applying the switch inside the right-hand side instead makes it discontinuous at the bound,
and whether LSODA recovers from the jump is luck: on the zero-power test it finished in
1.4–1.6 s at rtol 1e-9 and 1.5e-10 but not within 45 s at 3e-10 and 7e-11; at 1e-10 it
crept on past the bound in Adams order 1 at a constant 8.5e-13 s step, one evaluation per
step, with 0.39 s of the run left.

Examples
--------
>>> from magguide.sim.simulation import prepare
>>> from magguide.sim.reference import simulate_reference
>>> setup = prepare("wall-impact", controller="continuous", duration=0.15)
>>> ref = simulate_reference(setup, rtol=1e-8)
>>> round(float(ref.q[:, 0].max()) * 1e3, 3)
0.415
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import SimulationError
from .layout import CONTACT_DAMPING_DEPTH, N_ACC
from .plant import PlantModel


def _rot(alpha, beta, psi):
    """R = Rz(ψ)Ry(β)Rx(α) and its partial derivatives, each (..., 3, 3)."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    cb, sb = np.cos(beta), np.sin(beta)
    cp, sp = np.cos(psi), np.sin(psi)
    o, z = np.ones_like(ca), np.zeros_like(ca)
    rx = np.stack([o, z, z, z, ca, -sa, z, sa, ca], -1).reshape(ca.shape + (3, 3))
    drx = np.stack([z, z, z, z, -sa, -ca, z, ca, -sa], -1).reshape(ca.shape + (3, 3))
    ry = np.stack([cb, z, sb, z, o, z, -sb, z, cb], -1).reshape(ca.shape + (3, 3))
    dry = np.stack([-sb, z, cb, z, z, z, -cb, z, -sb], -1).reshape(ca.shape + (3, 3))
    rz = np.stack([cp, -sp, z, sp, cp, z, z, z, o], -1).reshape(ca.shape + (3, 3))
    drz = np.stack([-sp, -cp, z, cp, -sp, z, z, z, z], -1).reshape(ca.shape + (3, 3))
    R = rz @ ry @ rx
    return R, rz @ ry @ drx, rz @ dry @ rx, drz @ ry @ rx


class ReferenceModel:
    """Right-hand side of the closed loop in numpy for one prepared setup.

    Parameters
    ----------
    setup : magguide.sim.simulation.Setup
    """

    def __init__(self, setup) -> None:
        eng = setup.engine
        self.setup = setup
        self.plant: PlantModel = eng.plant
        self.ctrl = eng.controller
        self.segments = eng.segments
        self.inputs = setup.inputs
        p = self.plant
        c = p.consts
        from .layout import (
            _C_BACKUP,
            _C_CB,
            _C_DELTA0,
            _C_IMAX,
            _C_KB,
            _C_RES,
            _C_SLOPE,
            _C_TURNS,
            _C_UMAX,
        )

        self.d0 = c[_C_DELTA0]
        self.mag = p.magnet
        self.N = c[_C_TURNS]
        self.R = c[_C_RES]
        self.umax, self.imax, self.slope = c[_C_UMAX], c[_C_IMAX], c[_C_SLOPE]
        self.backup, self.kb, self.cb = c[_C_BACKUP], c[_C_KB], c[_C_CB]
        self.r = p.points[p.mag_point]  # (nm, 3)
        self.n = p.mag_normal  # (nm, 3)
        self.half = p.point_half[p.mag_point]  # (nm,)
        self.top = self.half > 0
        self.S = np.zeros((p.n_pairs, p.n_magnets))  # Θd = S Θ
        self.S[p.mag_pair, np.arange(p.n_magnets)] = p.mag_sign
        self.nm = p.n_magnets
        self.nxc = 0 if self.ctrl.digital else self.ctrl.n_states
        self.seg = 0
        limited = self.nxc and self.ctrl.limited
        self.limit = np.asarray(self.ctrl.state_limit, dtype=float) if limited else None
        self.held = np.zeros(self.nxc)  # the mode: +1 / −1 held at +L / −L, 0 free
        self.raw_rate = np.zeros(self.nxc)  # the last rhs call's unclamped state rate

    # -- pieces of the model -----------------------------------------------------------------

    def magnets(self, q, qd, t=None):
        """Exact gaps δ, rates δ̇ and ∂(n·u)/∂q (nm, 6) of every magnet (rails at time t)."""
        a, b = q[2], q[3]
        psi = np.array([q[4] + 0.5 * q[5], q[4] - 0.5 * q[5]])
        R, Ra, Rb, Rp = _rot(np.full(2, a), np.full(2, b), psi)
        h = np.where(self.top, 0, 1)
        shift = np.array([q[0], q[1], 0.0])
        u = shift + np.einsum("mij,mj->mi", R[h], self.r) - self.r
        du = np.zeros((self.nm, 3, 6))
        du[:, 0, 0] = 1.0
        du[:, 1, 1] = 1.0
        du[:, :, 2] = np.einsum("mij,mj->mi", Ra[h], self.r)
        du[:, :, 3] = np.einsum("mij,mj->mi", Rb[h], self.r)
        dpsi = np.einsum("mij,mj->mi", Rp[h], self.r)
        du[:, :, 4] = dpsi
        du[:, :, 5] = 0.5 * self.half[:, None] * dpsi
        G = np.einsum("mi,mij->mj", self.n, du)
        delta = self.d0 - np.einsum("mi,mi->m", self.n, u)
        ddelta = -G @ qd
        rail = None if t is None else self.inputs.rail_offsets(np.array([t]))
        if rail is not None:
            delta = delta + np.asarray(rail[0])[0]
            ddelta = ddelta + np.asarray(rail[1])[0]
        return delta, ddelta, G

    def amplifier(self, u, i):
        """Delivered coil voltage for command u at current i (vectorised)."""
        hi = self.R * i + self.slope * (self.imax - i)
        lo = self.R * i - self.slope * (self.imax + i)
        return np.clip(np.clip(u, lo, hi), -self.umax, self.umax)

    def gyroscopic(self, qd):
        """g(q̇) of the current mass segment (Newton–Euler per half)."""
        seg = self.segments
        g = np.zeros(6)
        for k, hs in enumerate((1.0, -1.0)):
            w = np.array([qd[2], qd[3], qd[4] + 0.5 * hs * qd[5]])
            S = seg.first_moment[self.seg, k]
            inertia = seg.inertia[self.seg, k]
            f = np.cross(w, np.cross(w, S))
            tau = np.cross(w, inertia @ w)
            g += np.array([f[0], f[1], tau[0], tau[1], tau[2], 0.5 * hs * tau[2]])
        return g

    def rhs(self, t, X, U_held=None):
        """dX/dt at time t [s]; U_held: the digital controller's pair voltages [V].

        A continuous controller state that :attr:`held` marks as held at its bound has rate
        zero; the unclamped rates are left in :attr:`raw_rate` (the switching between the
        modes is :func:`simulate_reference`'s, at located events).
        """
        nm, nxc = self.nm, self.nxc
        q, qd = X[:6], X[6:12]
        phi = X[12 : 12 + nm]
        xc = X[12 + nm : 12 + nm + nxc]
        delta, ddelta, G = self.magnets(q, qd, t)
        rail = self.inputs.rail_offsets(np.array([t]))
        dd_rail = np.zeros(nm) if rail is None else np.asarray(rail[1])[0]
        theta = phi * self.mag.reluctance(delta) - self.mag.magnet_mmf
        i = theta / self.N
        F = phi**2 / (self.mag.pole_area * 4e-7 * np.pi)
        pen = self.backup - delta
        ramp = np.clip(pen / CONTACT_DAMPING_DEPTH, 0.0, 1.0)
        Fc = np.where(pen > 0, np.maximum(self.kb * pen - self.cb * ramp * ddelta, 0.0), 0.0)
        p = self.plant
        y = np.concatenate(
            [
                self.d0 - delta[p.pair_pos],
                -ddelta[p.pair_pos],
                theta[p.pair_pos] - theta[p.pair_neg],
            ]
        )
        if self.ctrl.digital:
            U = np.asarray(U_held, dtype=float)
        else:
            U = self.ctrl.Cc @ xc + self.ctrl.Dc @ y
        u_cmd = self.S.T @ U
        u_eff = self.amplifier(u_cmd, i)
        dX = np.zeros_like(X)
        dX[12 : 12 + nm] = (u_eff - self.R * i) / self.N
        if not self.ctrl.digital:
            dU = 0.5 * (u_eff[p.pair_pos] - u_eff[p.pair_neg]) - U
            rate = self.ctrl.Ac @ xc + self.ctrl.Bc @ y + self.ctrl.Bw @ dU
            self.raw_rate = rate
            # a state held at its bound does not move (the switching: _BoundEvent)
            dX[12 + nm : 12 + nm + nxc] = np.where(self.held != 0, 0.0, rate)
        Qext = self.inputs.generalized_force(np.array(t))
        g = self.gyroscopic(qd)
        Qc = -G.T @ Fc
        Q = G.T @ F + Qc + Qext - p.Ks @ q - p.Cs @ qd - g
        dX[:6] = qd
        dX[6:12] = self.segments.Minv[self.seg] @ Q
        acc = 12 + nm + nxc
        dX[acc : acc + N_ACC] = [
            u_eff @ i,
            self.R * (i @ i),
            Qext @ qd,
            qd @ p.Cs @ qd,
            Fc @ (ddelta - dd_rail),
            g @ qd,
            F @ dd_rail,
        ]
        return dX

    def initial_state(self) -> np.ndarray:
        """Rest at the working point (as the engine)."""
        X = np.zeros(12 + self.nm + self.nxc + N_ACC)
        X[12 : 12 + self.nm] = self.plant.flux0
        return X

    def gaps(self, X: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Gaps (n, nm) [m] of states (n, nx) at times t (n,) [s]."""
        return np.array([self.magnets(x[:6], x[6:12], ti)[0] for x, ti in zip(X, t, strict=True)])


@dataclass(frozen=True)
class ReferenceRun:
    """Reference solution on the engine's output grid (SI units)."""

    time: np.ndarray
    states: np.ndarray
    q: np.ndarray
    gaps: np.ndarray
    n_rhs: int
    wall_time: float


def simulate_reference(
    setup,
    *,
    method: str = "LSODA",
    rtol: float = 1e-10,
    atol: float | np.ndarray | None = None,
    duration: float | None = None,
) -> ReferenceRun:
    """Integrate the setup's closed loop with ``solve_ivp`` between input edges.

    Parameters
    ----------
    setup : magguide.sim.simulation.Setup
    method : str
        solve_ivp method (LSODA, Radau, DOP853, ...).
    rtol : float
        Relative tolerance.
    atol : float or array, optional
        Absolute tolerance; default scaled per state (1e-13 m, 1e-11 m/s, 1e-14 Wb, ...)
        times ``rtol/1e-10``.
    duration : float, optional
        Integrate only this long [s] (default: the setup's grid).

    Returns
    -------
    ReferenceRun
    """
    model = ReferenceModel(setup)
    grid = setup.grid
    T_end = grid.duration if duration is None else min(duration, grid.duration)
    t_out = np.arange(grid.n_rows) * grid.output_every * grid.step
    t_out = t_out[t_out <= T_end + 1e-12]
    X = model.initial_state()
    if atol is None:
        nm, nxc = model.nm, model.nxc
        scale = np.concatenate(
            [
                np.full(6, 1e-13),
                np.full(6, 1e-11),
                np.full(nm, 1e-14),
                np.full(nxc, 1e-15),
                np.full(N_ACC, 1e-9),
            ]
        )
        atol = scale * (rtol / 1e-10)
    edges = {0.0, T_end}
    edges.update(e for e in setup.inputs.edges() if 0 < e < T_end)
    seg_times = [s * grid.step for s in setup.engine.segments.start[1:]]
    edges.update(seg_times)
    digital = model.ctrl.digital
    if digital:
        T = grid.sample_time
        edges.update(np.arange(0.0, T_end, T).tolist())
    edges = np.array(sorted(edges))
    # merge edges closer than a tiny fraction of a step (float noise)
    keep = np.concatenate([[True], np.diff(edges) > 1e-9 * grid.step])
    edges = edges[keep]
    out = np.zeros((len(t_out), X.size))
    filled = np.zeros(len(t_out), dtype=bool)
    xc = np.zeros(model.ctrl.n_states) if digital else None
    U = np.zeros(model.plant.n_pairs)
    n_rhs = 0
    t0 = time.perf_counter()
    seg_starts = setup.engine.segments.start
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        # loads joining at a: M q̇ conserved
        k = int(round(a / grid.step))
        while model.seg + 1 < len(seg_starts) and k >= seg_starts[model.seg + 1]:
            model.seg += 1
            X[6:12] = setup.engine.segments.jump[model.seg] @ X[6:12]
        if digital and abs(a / T - round(a / T)) < 1e-6:
            xc, U = _digital_update(model, X, xc, a)
        at_a = (np.abs(t_out - a) < 1e-12) & ~filled
        out[at_a] = X
        filled |= at_a
        inside = (t_out > a + 1e-12) & (t_out < b - 1e-12)
        t_eval = np.concatenate([t_out[inside], [b]])
        U_now = U.copy()

        def f(t, x, U_now=U_now, a=a, b=b):
            # the inputs inside the open interval (a, b): right limit at a, left limit at b
            tt = min(max(t, a + 1e-9 * (b - a)), b - 1e-9 * (b - a))
            return model.rhs(tt, x, U_now)

        Y, nfev = _solve_with_bounds(
            model, f, (a, b), X, t_eval, method=method, rtol=rtol, atol=atol
        )
        n_rhs += nfev
        out[inside] = Y[:-1]
        filled |= inside
        X = Y[-1].copy()
    at_end = (np.abs(t_out - edges[-1]) < 1e-12) & ~filled
    out[at_end] = X
    filled |= at_end
    wall = time.perf_counter() - t0
    n = int(filled.sum())
    states = out[:n]
    return ReferenceRun(
        time=t_out[:n],
        states=states,
        q=states[:, :6],
        gaps=model.gaps(states, t_out[:n]),
        n_rhs=n_rhs,
        wall_time=wall,
    )


_MAX_SWITCHES = 10_000
"""Bound switches allowed per interval between input edges (a guard against a chatter)."""


class _BoundEvent:
    """A switch of one limited controller state, as a terminal ``solve_ivp`` event.

    ``hold``: the free state ``x_m`` reaches the bound ``side·L_m`` moving outward (root of
    ``x_m − side·L_m``). ``release``: the state held at ``side·L_m`` gets a rate pointing
    inward (root of its unclamped rate, crossing from ``side`` to ``−side``).
    """

    terminal = True

    def __init__(self, model, f, m: int, side: float, hold: bool) -> None:
        self.model, self.f, self.m, self.side, self.hold = model, f, m, side, hold
        self.j = 12 + model.nm + m
        self.direction = side if hold else -side

    def __call__(self, t, x) -> float:
        if self.hold:
            return x[self.j] - self.side * self.model.limit[self.m]
        self.f(t, x)  # sets the model's unclamped rate
        return self.model.raw_rate[self.m]

    def apply(self, X: np.ndarray) -> None:
        """Switch the model's mode at the event's state X, putting x_m exactly on the bound
        (the root leaves it within the solver's tolerance; held, it stays there exactly)."""
        self.model.held[self.m] = self.side if self.hold else 0.0
        X[self.j] = self.side * self.model.limit[self.m]


def _bound_events(model, f) -> list[_BoundEvent]:
    """The switches possible from the model's current mode (none without a state limit)."""
    if model.limit is None:
        return []
    events = []
    for m in np.flatnonzero(np.isfinite(model.limit)):
        side = model.held[m]
        if side:
            events.append(_BoundEvent(model, f, m, side, hold=False))
        else:
            events += [_BoundEvent(model, f, m, s, hold=True) for s in (1.0, -1.0)]
    return events


def _settle_bounds(model, f, t: float, X: np.ndarray, released=()) -> None:
    """The mode at a (re)start at time t [s]: at an interval's start the inputs may have
    jumped, and after a switch another state may have switched with it (two symmetric pairs
    do so within the root's tolerance, and the solver reports only the first event).

    A held state whose rate no longer points outward is released. A free state on or beyond
    its bound is put onto it and held if its rate points outward, unless an event has just
    released it (its rate crosses zero there).
    """
    if model.limit is None:
        return
    f(t, X)
    j0 = 12 + model.nm
    for m in np.flatnonzero(np.isfinite(model.limit)):
        x, rate, side, lim = X[j0 + m], model.raw_rate[m], model.held[m], model.limit[m]
        if side:
            if side * rate <= 0:
                model.held[m] = 0.0
        elif abs(x) >= lim:
            X[j0 + m] = np.sign(x) * lim
            if x * rate > 0 and m not in released:
                model.held[m] = np.sign(x)


def _solve_with_bounds(model, f, span, X, t_eval, **options) -> tuple[np.ndarray, int]:
    """``solve_ivp`` over ``span``, restarted at every switch of a limited controller state.

    Parameters
    ----------
    model : ReferenceModel
    f : callable
        Right-hand side ``f(t, X)`` of the interval.
    span : tuple of float
        Interval (a, b) [s].
    X : ndarray
        State at a (modified in place by a switch at a).
    t_eval : ndarray
        Output times in (a, b], ending with b [s].
    **options
        ``method``, ``rtol``, ``atol`` of ``solve_ivp``.

    Returns
    -------
    Y : ndarray, shape (len(t_eval), nx)
        States at ``t_eval``.
    n_rhs : int
        Right-hand-side evaluations of the solver (those of the events' roots not counted).

    Raises
    ------
    SimulationError
        If the solver fails, or the state limit switches more than ``_MAX_SWITCHES`` times.
    """
    t, b = span
    Y = np.empty((len(t_eval), X.size))
    done, n_rhs = 0, 0
    _settle_bounds(model, f, t, X)
    for _ in range(_MAX_SWITCHES):
        if b - t <= 1e-12 * (b - span[0]):  # a switch at b itself
            Y[done:] = X
            return Y, n_rhs
        events = _bound_events(model, f)
        sol = solve_ivp(f, (t, b), X, t_eval=t_eval[done:], events=events or None, **options)
        if not sol.success:
            raise SimulationError(f"reference solver failed at t = {t:g} s: {sol.message}")
        n_rhs += sol.nfev
        k = len(sol.t)  # (no output time before the switch: sol.y is an empty list)
        if k:
            Y[done : done + k] = sol.y.T
        done += k
        if sol.status == 0:
            return Y, n_rhs
        # every event is terminal: the solver stops at the first root (ties: all of them)
        fired = [ev for ev, te in zip(events, sol.t_events, strict=True) if te.size]
        k = events.index(fired[0])
        t, X = sol.t_events[k][0], sol.y_events[k][0].copy()
        for ev in fired:
            ev.apply(X)
        _settle_bounds(model, f, t, X, released={ev.m for ev in fired if not ev.hold})
    raise SimulationError(
        f"reference: more than {_MAX_SWITCHES} switches of the controller's state limit "
        f"before t = {b:g} s"
    )


def _digital_update(model: ReferenceModel, X: np.ndarray, xc: np.ndarray, t: float):
    """The digital controller's sample update (ideal sensors) at state X, time t [s]."""
    p = model.plant
    nm = model.nm
    delta, ddelta, _ = model.magnets(X[:6], X[6:12], t)
    theta = X[12 : 12 + nm] * model.mag.reluctance(delta) - model.mag.magnet_mmf
    i = theta / model.N
    y = np.concatenate(
        [model.d0 - delta[p.pair_pos], -ddelta[p.pair_pos], theta[p.pair_pos] - theta[p.pair_neg]]
    )
    c = model.ctrl
    U = c.Cc @ xc + c.Dc @ y
    up = model.amplifier(U, i[p.pair_pos])
    un = model.amplifier(-U, i[p.pair_neg])
    dU = 0.5 * (up - un) - U
    xn = c.Ac @ xc + c.Bc @ y + c.Bw @ dU
    if c.limited:
        xn = np.clip(xn, -c.state_limit, c.state_limit)
    return xn, U


__all__ = ["ReferenceModel", "ReferenceRun", "simulate_reference"]
