"""How a controller holds a static load: the closed loop's steady state, solved directly.

:func:`holding_equilibrium` finds the pose, the coil currents and the controller state the
closed loop settles to under constant loads, from the nonlinear static force balance of
:mod:`magguide.model.equilibrium` and the steady state of the engine's controller
(:class:`~magguide.control.law.LinearController`, its state limits included) — a root solve,
not a simulation. In steady state each pair's coils carry opposite currents
``i_pos = −i_neg = Θd/(2N)`` (the common mode has decayed) and the amplifier delivers
``U_k = R·i_pos``, so the unknowns are the pose q (6), the pair current linkages Θd and the
controller state x_c, and the equations are

- the force balance (6);
- the controller's output equals the coils' steady voltage: ``Cc x_c + Dc y = R·Θd/(2N)``;
- each controller state at rest: ``Ac x_c + Bc y = 0`` (continuous) or ``x_c = Ac x_c + Bc y``
  (digital), except states held at their limit, ``x_c,m = ±limit_m``,

with ``y = (s(q), 0, Θd)``. Which states sit at their limits is found by an active-set
iteration (a state goes to its limit when its free solution lies beyond it, and leaves it
when its rate there points back inside).

For the paper's gap-integral controller this gives the pose q = 0 and the holding current
of a static load; for the zero-power controller the current-free pose of
:func:`~magguide.model.equilibrium.zero_current_equilibrium` while the load is within the
offset limit, and beyond it the limited pose with the current that carries the rest.

Examples
--------
>>> from magguide import default_params
>>> from magguide.control.design import design_controller
>>> from magguide.control.law import LinearController
>>> from magguide.model.carbody import Load
>>> from magguide.model.topology import default_topology
>>> p = default_params()
>>> ctrl = LinearController.from_feedback(design_controller(p).feedback, default_topology())
>>> eq = holding_equilibrium(p, ctrl, [Load(630.0, (0.175, 0.15, -1.3))])
>>> round(eq.holding_power, 1)
147.6
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from scipy.optimize import root

from ..errors import SimulationError
from ..model.carbody import Load
from ..model.equilibrium import (
    Equilibrium,
    StaticModel,
    _equilibrium,
    load_force,
    zero_current_equilibrium,
)
from ..model.topology import Topology
from ..params import Params, default_params
from .law import LinearController

_Q_SCALE = 1e-3  # m, rad
_F_SCALE = 100.0  # N, N·m


def holding_equilibrium(
    params: Params | None,
    controller: LinearController,
    loads: Sequence[Load] = (),
    *,
    forces: Sequence[np.ndarray] = (),
    topology: Topology | None = None,
) -> Equilibrium:
    """The steady state the closed loop holds constant loads in (see the module docstring).

    Parameters
    ----------
    params : Params or None
        Parameter set (None: defaults).
    controller : LinearController
        The engine's controller (ideal measurements: ``y = (s, ṡ, Θd)``).
    loads : sequence of Load
        Loads standing in the car.
    forces : sequence of array_like
        Further constant generalised forces [N, N·m].
    topology : Topology, optional
        Actuator layout.

    Returns
    -------
    Equilibrium
        With ``currents`` (per magnet [A]), ``limited_pairs`` (states at their limit) and
        ``controller_state`` (x_c).

    Raises
    ------
    SimulationError
        If no steady state is found (residual above tolerance, or no consistent set of
        limited states).
    """
    p = params if params is not None else default_params()
    model = StaticModel.from_params(p, topology)
    topo = model.topology
    Q_load = load_force(loads, forces)
    sys = _StaticLoop(p, model, controller, Q_load)
    try:
        q0 = zero_current_equilibrium(p, loads, forces=forces, topology=topo).q
    except SimulationError:
        q0 = np.zeros(6)
    held: dict[int, float] = {}
    x = np.concatenate([q0 / _Q_SCALE, np.zeros(sys.npair), np.zeros(sys.nxc)])
    for _ in range(2 * sys.nxc + 2):
        x = sys.solve(x, held)
        q, thd, xc = sys.split(x)
        change = False
        lim = sys.limit
        for m in range(sys.nxc):
            if m in held:
                rate = sys.state_rate(q, thd, xc)[m]
                if rate * held[m] < 0:  # would move back inside: release
                    del held[m]
                    change = True
            elif np.isfinite(lim[m]) and abs(xc[m]) > lim[m] * (1 + 1e-12):
                held[m] = float(np.sign(xc[m]) * lim[m])
                change = True
        if not change:
            break
    else:
        raise SimulationError("holding equilibrium: no consistent set of limited states")
    q, thd, xc = sys.split(x)
    currents = sys.currents(thd)
    residual = np.concatenate([sys.forces(q, thd), sys.controller_residual(q, thd, xc, held)])
    pairs = tuple(sorted(m for m in held if m < topo.n_pairs))
    eq = _equilibrium(p, model, q, residual, currents=currents, limited=pairs)
    return replace(eq, controller_state=xc)


class _StaticLoop:
    """The static equations of plant and controller (SI units, scaled unknowns)."""

    def __init__(self, p: Params, model: StaticModel, ctrl: LinearController, Q_load):
        topo = model.topology
        self.model, self.ctrl, self.Q_load = model, ctrl, Q_load
        self.npair = topo.n_pairs
        self.nxc = ctrl.n_states
        self.pos = np.array([topo._pair_members(k)[0] for k in range(self.npair)])
        self.neg = np.array([topo._pair_members(k)[1] for k in range(self.npair)])
        self.N = p.coil.turns
        self.R = p.coil.resistance
        self.d0 = p.gap.nominal
        self.limit = (
            np.full(self.nxc, np.inf)
            if ctrl.state_limit is None
            else np.asarray(ctrl.state_limit, float)
        )
        self.theta_scale = self.N * 1.0  # 1 A of coil current
        self.x_scale = _state_scales(ctrl)

    def split(self, x):
        n = self.npair
        q = x[:6] * _Q_SCALE
        thd = x[6 : 6 + n] * self.theta_scale
        xc = x[6 + n :] * self.x_scale
        return q, thd, xc

    def currents(self, thd: np.ndarray) -> np.ndarray:
        th = np.zeros(self.model.positions.shape[0])
        th[self.pos] = 0.5 * thd
        th[self.neg] = -0.5 * thd
        return th / self.N

    def measurement(self, q, thd) -> np.ndarray:
        s = self.d0 - self.model.gaps(q)[self.pos]
        return np.concatenate([s, np.zeros(self.npair), thd])

    def forces(self, q, thd) -> np.ndarray:
        return self.model.force(q, self.currents(thd) * self.N) + self.Q_load

    def state_rate(self, q, thd, xc) -> np.ndarray:
        c = self.ctrl
        rate = c.Ac @ xc + c.Bc @ self.measurement(q, thd)
        return rate - xc if c.digital else rate

    def controller_residual(self, q, thd, xc, held) -> np.ndarray:
        c = self.ctrl
        y = self.measurement(q, thd)
        out = c.Cc @ xc + c.Dc @ y - self.R * thd / (2 * self.N)
        rate = self.state_rate(q, thd, xc)
        for m, v in held.items():
            rate[m] = xc[m] - v
        return np.concatenate([out, rate])

    def residual(self, x, held) -> np.ndarray:
        q, thd, xc = self.split(x)
        r_ctrl = self.controller_residual(q, thd, xc, held)
        scale = np.concatenate([np.ones(self.npair), 1.0 / self.x_scale])
        return np.concatenate([self.forces(q, thd) / _F_SCALE, r_ctrl * scale])

    def solve(self, x0, held) -> np.ndarray:
        sol = root(self.residual, x0, args=(held,), method="hybr", options={"xtol": 1e-14})
        x = sol.x
        for _ in range(6):  # Newton polish
            r = self.residual(x, held)
            if np.max(np.abs(r)) < 1e-13:
                break
            J = np.zeros((x.size, x.size))
            for i in range(x.size):
                dx = np.zeros(x.size)
                dx[i] = 1e-7
                J[:, i] = (self.residual(x + dx, held) - self.residual(x - dx, held)) / 2e-7
            try:
                x = x - np.linalg.solve(J, r)
            except np.linalg.LinAlgError:
                break
        res = float(np.max(np.abs(self.residual(x, held))))
        if not (np.isfinite(res) and res < 1e-9):
            raise SimulationError(
                f"holding equilibrium not found (scaled residual {res:.3g}): the load may be "
                "beyond what the controller can hold"
            )
        return x


def _state_scales(ctrl: LinearController) -> np.ndarray:
    """A typical size per controller state: the change that moves the output by 1 V (1 for
    states the output does not see)."""
    gain = np.max(np.abs(ctrl.Cc), axis=0)
    return np.where(gain > 0, 1.0 / np.where(gain > 0, gain, 1.0), 1.0)


__all__ = ["holding_equilibrium"]
