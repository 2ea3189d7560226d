"""The static equilibrium against a long simulated settling, and runs that start from it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from magguide.control.law import StateFeedback
from magguide.errors import SimulationError
from magguide.model.carbody import Load
from magguide.sim.equilibrium import static_equilibrium
from magguide.sim.scenarios import LoadSpec, Scenario
from magguide.sim.simulation import (
    BatchCase,
    RailShift,
    case_setup,
    prepare,
    run_setup,
    simulate,
    simulate_batch,
)
from magguide.sweep.evaluate import _gap_offsets

ECCENTRIC = LoadSpec(630.0, floor_fraction=(0.125, 0.125))


@pytest.mark.parametrize("controller", ["digital", "continuous"])
def test_equilibrium_equals_a_long_settling(controller):
    # the loaded car's slowest mode (about -3.9 ± 24j rad/s) is gone after 20 s (e^-78)
    setup = prepare(Scenario("standing", 20.0, loads=(ECCENTRIC,)), controller=controller)
    eq = static_equilibrium(setup.engine)
    settled = run_setup(setup)  # from rest, the load set down at t = 0
    assert np.abs(settled.gaps - eq.gaps).max() > 1e-5  # it did have to settle
    assert np.abs(settled.gaps[-1] - eq.gaps).max() < 1e-9
    assert np.abs(settled.flux[-1] - eq.flux).max() < 1e-9 * eq.flux.max()
    assert np.abs(settled.currents[-1] - eq.currents).max() < 1e-6
    assert eq.residual < 1e-9 and eq.flux_residual < 1e-9
    # integral action on the gaps: the positive magnets sit at the nominal gap, q = 0
    assert np.abs(eq.q).max() == 0.0
    # started there, the car stays there
    still = run_setup(replace(setup, engine=replace(setup.engine, start=eq)))
    assert np.abs(still.gaps - eq.gaps).max() < 1e-12
    assert np.abs(still.q).max() < 1e-12


def test_equilibrium_on_shifted_rails_equals_a_long_settling(params, topology):
    # the +b blade shifted by e in +x: x = e/2, γ = −e/(2b) (exact kinematics)
    e = 0.2e-3
    setup = prepare(Scenario("standing", 20.0), controller="digital")
    offsets = _gap_offsets((e, e, 0.0, 0.0, 0.0, 0.0), topology)  # the +b blade's two faces
    engine = replace(setup.engine, inputs=RailShift(setup.inputs, offsets))
    eq = static_equilibrium(engine)
    b = params.geometry.rail_half_span
    assert eq.q[0] == pytest.approx(e / 2, rel=1e-3)
    assert eq.q[4] == pytest.approx(-e / (2 * b), rel=1e-3)
    settled = run_setup(replace(setup, engine=engine))
    assert np.abs(settled.gaps[-1] - eq.gaps).max() < 1e-9
    assert np.abs(settled.q[-1] - eq.q).max() < 1e-9


def test_no_equilibrium_beyond_the_amplifiers_or_without_integral_action():
    heavy = Scenario("heavy", 0.1, loads=(LoadSpec(2500.0, position=(0.175, 0.15)),))
    with pytest.raises(SimulationError, match=r"needs 32.9 A, beyond .* 25 A"):
        static_equilibrium(prepare(heavy).engine)
    proportional = StateFeedback(np.tile([0.0, 1e4, 300.0, 1e-3], (6, 1)), sample_rate=1e4)
    loaded = Scenario("loaded", 0.1, loads=(ECCENTRIC,))
    with pytest.raises(SimulationError, match="integral action"):
        static_equilibrium(prepare(loaded, controller=proportional).engine)


def test_batch_equals_single_runs_and_reports_failures(params):
    floor = params.geometry.floor_height
    light = Load(300.0, (0.1, -0.05, floor))
    cases = [
        BatchCase(params),
        BatchCase(params, (light,)),
        BatchCase(params, (Load(2500.0, (0.175, 0.15, floor)),)),
    ]
    empty, loaded, heavy = simulate_batch("wall-impact", cases, duration=0.4)
    np.testing.assert_array_equal(empty.q, simulate("wall-impact", duration=0.4).q)
    assert isinstance(heavy, SimulationError) and "32.9 A" in str(heavy)
    # the loaded car: at rest until the impact (0.1 s), which is its disturbance
    sc = Scenario("wall-impact", 0.4)
    one = run_setup(case_setup(sc, BatchCase(params, (light,)), "digital"))
    k = int(np.searchsorted(loaded.time, 0.1))
    assert np.abs(loaded.q[:k] - loaded.q[0]).max() < 1e-15
    assert loaded.disturbance_start == pytest.approx(0.1)
    assert loaded.metrics().coordinates["x"].peak > 4e-4
    np.testing.assert_array_equal(one.q[:k], loaded.q[:k])
    rest = simulate_batch("wall-impact", cases[1:2], duration=0.4, start="rest")[0]
    assert np.abs(rest.q[:k]).max() > 1e-5  # set down on the car at rest: a transient


@pytest.mark.parametrize("mass", [630.0, 1300.0])
def test_zero_power_equilibrium_equals_a_long_settling(params, mass):
    """The zero-power law's steady state (current-free within the offset limit; at 1300 kg
    eccentric the y offsets are limited and a current carries the rest), by the holding
    solve, against 20 s of simulated settling from rest."""
    p = params.with_overrides({"controller": {"zero_power": True}})
    load = LoadSpec(mass, floor_fraction=(0.125, 0.125))
    setup = prepare(Scenario("standing", 20.0, loads=(load,)), params=p, controller="digital")
    eq = static_equilibrium(setup.engine, params=setup.params)
    with pytest.raises(SimulationError, match="integral action"):
        static_equilibrium(setup.engine)  # without params: the gap-integral solve only
    settled = run_setup(setup)
    assert np.abs(settled.gaps[-1] - eq.gaps).max() < 1e-9
    assert np.abs(settled.currents[-1] - eq.currents).max() < 1e-6
    assert eq.residual < 1e-9 and eq.flux_residual < 1e-9
    still = run_setup(replace(setup, engine=replace(setup.engine, start=eq)))
    assert np.abs(still.gaps - eq.gaps).max() < 1e-9
