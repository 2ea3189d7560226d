"""The step kernel's magnet loop over the magnets as columns (structure of arrays)."""

from __future__ import annotations

import numpy as np

from magguide.model.topology import Topology
from magguide.sim._kernels import rhs_once
from magguide.sim.plant import plant_model
from magguide.sim.simulation import prepare

_W_DELTA, _W_DDELTA = 0, 1


def test_columns_follow_the_packed_layout(params, topology):
    order = np.random.default_rng(3).permutation(topology.n_actuators)
    for topo in (topology, Topology(tuple(topology.actuators[k] for k in order))):
        p = plant_model(params, topo)
        geo, mag, _, _ = p.packed
        cols = p.columns
        assert cols.shape == (8, p.n_magnets) and cols.flags.c_contiguous
        ax = mag[:, 0].astype(int)
        pt = geo[ax, 3].astype(int)
        np.testing.assert_array_equal(cols[0:3].T, geo[pt, :3])
        np.testing.assert_array_equal(cols[3], geo[pt, 3])
        np.testing.assert_array_equal(cols[4:7].T, geo[ax, :3] * mag[:, 1:2])
        np.testing.assert_array_equal(cols[7], 0.0)


def _gaps_and_rates(engine, X):
    ts = np.zeros((1, 3))
    inputs = engine._stage_inputs(
        ts, np.zeros(10, dtype=np.int64), np.zeros((1, engine.n_measurements)), False,
        np.zeros((1, 1)),
    )  # fmt: skip
    U = np.zeros(engine.plant.n_pairs)
    _, wm, _ = rhs_once(engine.continuous, engine.kernel_model(), X, inputs, U, 0, 0.0)
    return wm[_W_DELTA].copy(), wm[_W_DDELTA].copy()


def test_gap_rates_are_the_derivative_of_the_gaps_along_the_motion():
    # the kernel forms each gap's rate as −G·q̇ with G = nᵀ ∂u/∂q at the pose: it must be
    # the derivative of the exact gaps along q̇ (central differences, O(ε²))
    engine = prepare("wall-impact", controller="digital", duration=0.01).engine
    rng = np.random.default_rng(5)
    X = engine.initial_state()
    X[0:2] = rng.uniform(-1e-3, 1e-3, 2)
    X[2:6] = rng.uniform(-2e-3, 2e-3, 4)  # α, β, γ, φ [rad]
    qd = rng.normal(size=6) * np.array([1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2])
    X[6:12] = qd
    _, rate = _gaps_and_rates(engine, X)
    eps = 1e-3
    Xp, Xm = X.copy(), X.copy()
    Xp[0:6] += eps * qd
    Xm[0:6] -= eps * qd
    dp, _ = _gaps_and_rates(engine, Xp)
    dm, _ = _gaps_and_rates(engine, Xm)
    fd = (dp - dm) / (2 * eps)
    assert np.max(np.abs(rate)) > 1e-4  # a motion that moves every gap noticeably
    np.testing.assert_allclose(rate, fd, rtol=0, atol=1e-9 * np.max(np.abs(rate)) + 1e-13)
