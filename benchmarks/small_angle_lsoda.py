"""A plain scipy baseline for the benchmarks: the small-angle car, 30 states, LSODA.

What a user would write without MagGuide's engine: the car's linear kinematics (gaps
``δ = δ0 − G q``, forces through ``Gᵀ``), the 12 nonlinear hybrid magnets with flux as
state, the paper's continuous DOF control (gains from :func:`magguide.design_controller`)
and the torsion spring, in numpy, integrated by ``scipy.integrate.solve_ivp`` (LSODA, rtol
1e-8, atol 1e-11) piecewise between the wall impact's edges. No amplifier limits, no
backup guides, no gyroscopic terms: the wall impact reaches none of them, and the
small-angle model drops the rest. States: q (6), q̇ (6), Φ (12), ∫q̃ (6).

It is deliberately not :mod:`magguide.sim.reference` (the engine's exact equations, slower
and meant for tests): this is the compact script the engine has to beat.

Usage::

    python benchmarks/small_angle_lsoda.py      # prints its time and the x peak
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

import magguide
from magguide.model.carbody import (
    generalized_force,
    mass_matrix,
    structural_damping,
    structural_stiffness,
)
from magguide.params import MU0


def small_angle_wall_impact(duration: float = 1.0, output_rate: float = 2000.0):
    """Simulate the wall impact; return (t [s], q [m, rad], gaps [m], wall time [s]).

    Set-up (design, matrices) is not timed; the wall time is the integration alone.
    """
    p = magguide.default_params()
    topo = magguide.default_topology(p.geometry)
    K = magguide.design_controller(p).feedback.gains  # continuous paper design, (6, 4)
    G = topo.gap_jacobian  # (12, 6): δ = δ0 − G q
    J, Jp = topo.J, topo.J_pinv  # pairs: s = J q, q̃ = J⁺ s
    pos = np.array([topo._pair_members(k)[0] for k in range(topo.n_pairs)])
    neg = np.array([topo._pair_members(k)[1] for k in range(topo.n_pairs)])
    sign = topo.sign_of.astype(float)  # magnet voltage = sign · pair voltage
    pair = topo.pair_of
    Minv = np.linalg.inv(mass_matrix(p))
    Ks, Cs = structural_stiffness(p), structural_damping(p)
    m = magguide.model.magnet.HybridMagnet.from_params(p)
    d0, N, R = p.gap.nominal, m.turns, m.resistance
    inv_mu0a, rm_pm, rm_gap, th_pm = (
        1 / (MU0 * m.pole_area),
        m.magnet_reluctance,
        2 / (MU0 * m.pole_area),
        m.magnet_mmf,
    )
    q_impact = generalized_force([1000.0, 0.0, 0.0], [0.7, 0.3, -0.1])

    def rhs(t, X, impact):
        q, qd, phi, z = X[:6], X[6:12], X[12:24], X[24:30]
        gap = d0 - G @ q
        gap_rate = -G @ qd
        theta = phi * (rm_pm + rm_gap * gap) - th_pm
        force = phi * phi * inv_mu0a
        s, sd, th_d = d0 - gap[pos], -gap_rate[pos], theta[pos] - theta[neg]
        qt, qtd, tht = Jp @ s, Jp @ sd, Jp @ th_d
        u_glob = -(K[:, 0] * z + K[:, 1] * qt + K[:, 2] * qtd + K[:, 3] * tht)
        u = sign * (J @ u_glob)[pair]
        Q = G.T @ force - Ks @ q - Cs @ qd + impact * q_impact
        dphi = (u - R * theta / N) / N
        return np.concatenate([qd, Minv @ Q, dphi, qt])

    X = np.zeros(30)
    X[12:24] = m.flux(d0, 0.0)
    edges = [0.0, 0.1, 0.3, duration]
    ts, xs = [], []
    t0 = time.perf_counter()
    for a, b, impact in zip(edges[:-1], edges[1:], (0.0, 1.0, 0.0), strict=True):
        t_eval = np.arange(round(a * output_rate), round(b * output_rate) + 1) / output_rate
        sol = solve_ivp(
            rhs, (a, b), X, "LSODA", t_eval=t_eval, rtol=1e-8, atol=1e-11, args=(impact,)
        )
        X = sol.y[:, -1]
        ts.append(sol.t[:-1])
        xs.append(sol.y[:, :-1])
    wall = time.perf_counter() - t0
    t = np.concatenate(ts + [sol.t[-1:]])
    Y = np.concatenate(xs + [sol.y[:, -1:]], axis=1).T
    return t, Y[:, :6], d0 - Y[:, :6] @ G.T, wall


if __name__ == "__main__":
    t, q, gaps, wall = small_angle_wall_impact()
    print(
        f"small-angle LSODA, 1 s wall impact: {wall * 1e3:.0f} ms, x peak {q[:, 0].max() * 1e3:.4f} mm"
    )
