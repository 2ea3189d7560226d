"""Zero-power control: design, law, MIMO loop, statics, and the nonlinear car under it."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from magguide.control.analysis import controller_closed_loop, mimo_closed_loop, mimo_margins
from magguide.control.design import (
    design_controller,
    held_integrator_poles,
    zero_power_design_loads,
)
from magguide.control.holding import holding_equilibrium
from magguide.control.law import LinearController
from magguide.errors import ConfigError, DesignError
from magguide.model.carbody import Load
from magguide.model.equilibrium import StaticModel, zero_current_equilibrium, zero_power_limits
from magguide.sim.scenarios import load_scenario
from magguide.sim.simulation import prepare, run_setup, simulate

EN81 = (0.175, 0.15, -1.3)  # width/8, depth/8 on the floor


def nominal(mass=630.0):
    return [Load(mass, EN81)]


def zp_params(params, **controller):
    return params.with_overrides({"controller": {"zero_power": True, **controller}})


def engine_controller(design):
    return LinearController.from_feedback(design.feedback, design.topology)


# -- design -----------------------------------------------------------------------------------


def test_gap_integral_design_unchanged_when_zero_power_is_off(params):
    for rate, delay in ((None, False), (10e3, False), (10e3, True)):
        base = design_controller(params, sample_rate=rate, delay=delay)
        off = design_controller(params, sample_rate=rate, delay=delay, zero_power=False)
        np.testing.assert_array_equal(base.gains, off.gains)
        assert not base.zero_power and base.loads == ()
        a = LinearController.from_feedback(base.feedback, base.topology)
        assert a.state_limit is None and a.packed.shape[1] == a.n_states + 18 + 6


@pytest.mark.parametrize(("rate", "delay"), [(None, False), (10e3, False), (10e3, True)])
@pytest.mark.parametrize("method", ["paper", "lqr", "poles"])
def test_every_method_designs_on_the_current_integral(params, method, rate, delay):
    poles = {c: [-30.0, -45.0, -60.0, -90.0] for c in ("x", "y", "alpha", "beta", "gamma")}
    poles["phi"] = [-40.0, -90.0, -5.8 + 122.9j, -5.8 - 122.9j]
    d = design_controller(
        params, method=method, sample_rate=rate, delay=delay, zero_power=True,
        poles=poles if method == "poles" else None,
    )  # fmt: skip
    assert d.zero_power and d.loads == zero_power_design_loads(params)
    for cd in d.coordinates:
        A = np.asarray(cd.model.A)
        assert cd.model.state_labels[0] == "int_theta"
        # the integrator integrates Θ̃ (column 3), not q̃ (column 1)
        if rate is None:
            assert A[0].tolist() == [0.0, 0.0, 0.0, 1.0]
        else:
            assert A[0, :4].tolist() == [1.0, 0.0, 0.0, 1e-4]
        held = held_integrator_poles(cd.model, cd.gains)
        assert np.all(np.abs(held) < 1.0) if rate else np.all(held.real < 0)
        if method == "poles" and rate is None:
            want = np.sort_complex(
                np.array(
                    [complex(*p) if isinstance(p, tuple) else p for p in poles[cd.coordinate]]
                )
            )
            np.testing.assert_allclose(np.sort_complex(cd.closed_loop_poles), want, rtol=1e-6)


def test_paper_rule_on_the_zero_power_model(params):
    p = zp_params(params, zero_power_design_load=0.0)
    d = design_controller(p)
    gap = design_controller(params)
    for cd, cg in zip(d.coordinates, gap.coordinates, strict=True):
        # same plant (empty car), same rule: the same closed-loop poles, other gains
        np.testing.assert_allclose(
            np.sort(cd.closed_loop_poles.real), np.sort(cg.closed_loop_poles.real), rtol=1e-9
        )
        assert cd.gains[0] != cg.gains[0]


def test_zero_power_is_refused_where_it_cannot_be_provided(params):
    from magguide.model.linear import dof_coefficients
    from magguide.model.topology import Actuator, Topology, default_topology

    # the torsion's structure exactly cancels the magnets' negative stiffness: no current-
    # free pose can be steered to (the current integral is not reachable)
    co = dof_coefficients(params, "phi")
    flat = params.with_overrides({"torsion": {"stiffness": co.c * co.lin.negative_stiffness}})
    with pytest.raises(DesignError, match=r"controller\.zero_power: phi .*not reachable"):
        design_controller(flat, zero_power=True)
    # seven pairs: the offset limit needs one pair per coordinate
    acts = list(default_topology().actuators) + [
        Actuator("P5+x", "P5", (0.0, 0.65, 0.0), (1.0, 0.0, 0.0), 6, 1),
        Actuator("P5-x", "P5", (0.0, 0.65, 0.0), (-1.0, 0.0, 0.0), 6, -1),
    ]
    with pytest.raises(DesignError, match="7 pairs"):
        design_controller(params, zero_power=True, topology=Topology(tuple(acts)))
    # the comfort method is no zero-power method: refused, not silently ignored, whether
    # asked for by the argument or by the parameters
    for kw, pp in (({"zero_power": True}, params), ({}, zp_params(params))):
        with pytest.raises(DesignError, match="method 'comfort' cannot provide zero-power"):
            design_controller(pp, method="comfort", **kw)
    # a gap-integral controller handed to a zero-power run
    with pytest.raises(DesignError, match="cannot provide zero-power"):
        simulate("wall-impact", params=zp_params(params), controller=design_controller(params))


def test_min_gap_limit_must_lie_between_backup_and_nominal(params):
    with pytest.raises(ConfigError, match="zero_power_min_gap"):
        params.with_overrides({"controller": {"zero_power_min_gap": 0.4e-3}})
    with pytest.raises(ConfigError, match="zero_power_min_gap"):
        params.with_overrides({"controller": {"zero_power_min_gap": 3e-3}})


# -- the law in the engine's form ---------------------------------------------------------------


@pytest.mark.parametrize(("rate", "delay"), [(None, False), (10e3, False), (10e3, True)])
def test_offset_states_are_the_same_linear_law(params, rate, delay):
    d = design_controller(params, sample_rate=rate, delay=delay, zero_power=True)
    c = engine_controller(d)
    assert c.state_labels[:6] == tuple(f"offset_pair{k}" for k in range(1, 7))
    assert np.all(c.state_limit[:6] == pytest.approx(1.5e-3))
    assert np.all(np.isinf(c.state_limit[6:]))
    # the similarity transform leaves the closed loop of the full car unchanged
    a = np.sort_complex(controller_closed_loop(params, c))
    b = np.sort_complex(mimo_closed_loop(d, ()).poles)
    fin = np.isfinite(b.real)
    np.testing.assert_allclose(a[fin], b[fin], rtol=1e-8)
    if rate is not None and not delay:
        assert np.array_equal(c.Ac, np.eye(6))  # the integrator stays exact


def test_offset_state_of_the_current_free_pose_is_its_pair_offset(params):
    """In steady state U = 0 and Θ̃ = 0, so w = J diag(−k_z/k_q) z equals s = J q."""
    d = design_controller(params, zero_power=True)
    eq = holding_equilibrium(params, engine_controller(d), nominal())
    assert eq.limited_pairs == () and eq.holding_power < 1e-20
    ref = zero_current_equilibrium(params, nominal())
    np.testing.assert_allclose(eq.q, ref.q, atol=1e-14)


# -- the MIMO loop ------------------------------------------------------------------------------


@pytest.mark.parametrize("rate", [None, 10e3])
def test_full_mimo_loop_is_stable_with_margins(params, rate):
    d = design_controller(params, sample_rate=rate, zero_power=True)
    c = engine_controller(d)
    for loads in ((), nominal(), nominal(1000.0), [Load(1000.0, (0.0, 0.0, -1.3))]):
        assert mimo_closed_loop(d, loads).stable
    m = mimo_margins(params, c)
    assert m.gain_lower < 0.35 and m.gain_upper > 100.0
    assert m.return_difference > 0.6  # guaranteed ±37° per channel, 0.6 … 2.7 in gain
    lo, hi = m.guaranteed_gain
    assert lo < 0.65 and hi > 2.5 and m.guaranteed_phase_deg > 36.0
    # the margins' gain range is where the eigenvalues cross: just outside it, unstable
    A = c.Dc
    scaled = replace(c, Cc=c.Cc * m.gain_lower * 0.98, Dc=A * m.gain_lower * 0.98)
    pol = controller_closed_loop(params, scaled)
    assert np.max(pol[np.isfinite(pol.real)].real) > 0


def test_loop_stays_stable_with_any_set_of_offsets_held(params):
    c = engine_controller(design_controller(params, sample_rate=10e3, zero_power=True))
    for r in range(1, 7):
        for held in itertools.combinations(range(6), r):
            p = controller_closed_loop(params, c, held=held)
            assert np.max(p[np.isfinite(p.real)].real) < -4.0, held


def test_empty_car_design_loses_the_loaded_car(params):
    """Why zero-power designs carry a payload: designed for the empty car, the paper's rule
    is unstable with the nominal load aboard; designed for 1000 kg it is not."""
    light = design_controller(zp_params(params, zero_power_design_load=0.0))
    assert mimo_closed_loop(light, ()).stable
    assert not mimo_closed_loop(light, nominal()).stable
    assert mimo_closed_loop(design_controller(zp_params(params)), nominal()).stable


# -- statics ------------------------------------------------------------------------------------


def test_static_force_is_the_engines_at_rest(params):
    """The root solve's force balance is the simulation's right-hand side at rest."""
    setup = prepare("wall-impact", params=params, duration=0.01)
    eng = setup.engine
    model = StaticModel.from_params(params)
    q = np.array([2e-4, -3e-4, 4e-4, -2e-4, 3e-4, 1e-4])
    theta = np.linspace(-300.0, 300.0, 12)
    X = eng.initial_state()
    X[:6] = q
    X[12:24] = eng.plant.magnet.flux(model.gaps(q), theta)
    dX = eng.derivative(X, t=0.0)  # before the impact: no external force
    Q_engine = eng.segments.M[0] @ dX[6:12]
    np.testing.assert_allclose(model.force(q, theta), Q_engine, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(model.force(np.zeros(6)), 0.0, atol=1e-10)  # rounding of 450 N


def test_no_current_free_pose_beyond_the_magnets_pull(params):
    from magguide.errors import SimulationError

    with pytest.raises(SimulationError, match="no current-free equilibrium"):
        zero_current_equilibrium(params, nominal(2000.0))


def test_equilibrium_balances_the_load_and_keeps_the_gap(params):
    eq = zero_current_equilibrium(params, nominal())
    assert eq.residual < 1e-9 and eq.within_limit and not eq.touchdown
    assert eq.min_gap == pytest.approx(1.6956e-3, abs=1e-7)
    # the car moves against the load (negative stiffness): roll +, pitch −
    assert eq.q[2] > 0 > eq.q[3]
    # only the weight's moment matters: half the mass at twice the offset, same pose
    twice = zero_current_equilibrium(params, [Load(315.0, (0.35, 0.3, -1.3))])
    np.testing.assert_allclose(twice.q, eq.q, atol=1e-15)


def test_limits_sit_exactly_on_the_gap_limit(params):
    lim = zero_power_limits(params, 630.0)
    assert lim.boundary.min_gap == pytest.approx(1.5e-3, abs=1e-12)
    assert lim.max_mass == pytest.approx(739.14, abs=0.05)
    assert lim.max_eccentricity == pytest.approx(lim.max_mass / 630.0, rel=1e-12)
    beyond = zero_current_equilibrium(params, nominal(lim.max_mass * 1.01))
    assert not beyond.within_limit
    # the same moment along the same direction: the limit scales with the lever
    far = zero_power_limits(params, 630.0, (0.35, 0.3))
    assert far.max_mass == pytest.approx(lim.max_mass / 2, rel=1e-9)
    with pytest.raises(ConfigError, match="centre"):
        zero_power_limits(params, 630.0, (0.0, 0.0))


# -- the nonlinear car --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def zp_settled(params):
    """630 kg at the EN 81-20 eccentricity, 4 s, digital zero-power controller."""
    p = zp_params(params)
    setup = prepare("eccentric-load", params=p, duration=4.0)
    return setup, run_setup(setup)


def test_long_settling_reaches_the_root_solve(params, zp_settled):
    setup, res = zp_settled
    eq = zero_current_equilibrium(params, nominal())
    np.testing.assert_allclose(res.q[-1], eq.q, atol=2e-12)
    np.testing.assert_allclose(res.gaps[-1], eq.gaps, atol=2e-12)
    assert np.max(np.abs(res.qd[-1])) < 1e-10


def test_currents_vanish_in_steady_state(params, zp_settled):
    _, res = zp_settled
    assert np.max(np.abs(res.currents[-1])) < 1e-6
    m = res.metrics()
    assert m.power.holding < 1e-9
    assert m.offset_limit is not None and not m.offset_limit.active
    np.testing.assert_allclose(
        m.offset_limit.pair_offsets, zero_current_equilibrium(params, nominal()).pair_offsets,
        atol=1e-12,
    )  # fmt: skip


def test_nominal_load_requirements(params, zp_settled):
    """Issue 13: ≤ 1 % of the paper controller's holding power, gaps ≥ 1.5 mm, no touchdown."""
    _, res = zp_settled
    paper = simulate("eccentric-load", params=params, duration=4.0)
    held = paper.metrics().power.holding
    assert held == pytest.approx(147.6, abs=0.1)
    m = res.metrics()
    assert m.power.holding <= 0.01 * held
    assert m.min_gap >= 1.5e-3 and not m.touchdown


def test_beyond_the_limit_the_offset_is_held_and_current_carries_the_rest(params):
    p = zp_params(params)
    sc = load_scenario("eccentric-load")
    sc = replace(sc, loads=(replace(sc.loads[0], mass=1000.0),), duration=5.0)
    res = simulate(sc, params=p)
    m = res.metrics()
    assert m.offset_limit.active and m.offset_limit.limited_pairs == (5, 6)
    assert m.min_gap >= 1.5e-3 and not m.touchdown
    eq = holding_equilibrium(
        p, engine_controller(design_controller(p, sample_rate=10e3)), nominal(1000.0)
    )
    assert eq.limited_pairs == (4, 5)  # 0-based
    assert m.power.holding == pytest.approx(eq.holding_power, rel=1e-6)
    np.testing.assert_allclose(res.q[-1], eq.q, atol=1e-11)
    assert eq.min_gap >= 1.5e-3
    # the digital clamp holds the offsets exactly at the limit
    assert np.max(np.abs(m.offset_limit.pair_offsets)) == pytest.approx(1.5e-3, rel=1e-15)


def test_holding_equilibrium_predicts_the_paper_controllers_power(params):
    d = design_controller(params, sample_rate=10e3)
    eq = holding_equilibrium(params, engine_controller(d), nominal())
    res = simulate("eccentric-load", params=params, duration=4.0)
    assert eq.holding_power == pytest.approx(res.metrics().power.holding, rel=1e-6)
    # the loaded car's slowest mode (−4 ± 24j rad/s) has decayed to 4e-7 after 3.9 s
    np.testing.assert_allclose(np.abs(eq.currents), np.abs(res.currents[-1]), rtol=2e-6)


@pytest.mark.parametrize("controller", ["digital", "continuous"])
def test_wall_impact_empty_and_loaded(params, controller):
    """Issue 13: no touchdown, back within 1 s (2 % settling of every coordinate)."""
    from magguide.sim.results import settling

    p = zp_params(params)
    empty = simulate("wall-impact", params=p, controller=controller, duration=1.3)
    m = empty.metrics()
    assert not m.touchdown and m.completed
    assert all(
        c.settling_time is not None and c.settling_time < 1.0 for c in m.coordinates.values()
    )
    wall = load_scenario("wall-impact")
    ecc = load_scenario("eccentric-load")
    loaded = replace(
        wall, loads=(replace(ecc.loads[0], start=0.0),),
        forces=(replace(wall.forces[0], start=3.0),), duration=4.3,
    )  # fmt: skip
    res = simulate(loaded, params=p, controller=controller)
    assert not res.metrics().touchdown
    k = int(np.searchsorted(res.time, 3.0))
    for i in range(6):
        s = settling(res.time[k:], res.q[k:, i] - res.q[k, i], 3.0).settling_time
        assert s is not None and s < 1.0


def test_continuous_clamp_stops_at_the_limit(params):
    p = zp_params(params)
    sc = load_scenario("eccentric-load")
    sc = replace(sc, loads=(replace(sc.loads[0], mass=1000.0),), duration=3.0)
    res = simulate(sc, params=p, controller="continuous")
    w = np.abs(res.metrics().offset_limit.pair_offsets)
    assert np.max(w) <= 1.5e-3 and np.max(w) == pytest.approx(1.5e-3, rel=1e-15)
    assert res.metrics().offset_limit.limited_pairs == (5, 6)


def test_held_loop_check_refuses_gains_that_need_the_integrator(params):
    """The check behind the offset limit: gains whose loop is stable only through the
    integrator (here a flipped position gain) are refused. For a stable design of a rigid
    coordinate it cannot fire (Routh: the held loop inherits c3·c2 > c1 from the full one),
    so it is exercised with such gains directly."""
    from magguide.control.design import _check_held_loop

    cd = design_controller(params, zero_power=True)["x"]
    K = np.array(cd.gains, dtype=float)
    _check_held_loop(cd.model, K, "x")  # the design's own gains pass
    K[1] = -K[1]
    with pytest.raises(DesignError, match="integrator held"):
        _check_held_loop(cd.model, K, "x")
    K[1] = 0.0
    with pytest.raises(DesignError, match="position gain"):
        _check_held_loop(cd.model, K, "x")
