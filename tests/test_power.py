"""The power block of every run: against the engine's accumulators, an energy balance,
the budget event."""

from __future__ import annotations

import numpy as np
import pytest

from magguide.errors import ConfigError
from magguide.sim.layout import ACCUMULATORS
from magguide.sim.simulation import prepare, run_setup


@pytest.fixture(scope="module")
def eccentric(params):
    """The paper's controller holding 630 kg (continuous, so the controller is in the state)."""
    p = params.with_overrides({"power": {"budget": 100.0}})
    setup = prepare("eccentric-load", params=p, controller="continuous", duration=1.2)
    return setup, run_setup(setup)


def _acc(res, name):
    return res.energy[:, ACCUMULATORS.index(name)]


def test_totals_are_the_engines_accumulators(eccentric):
    _, res = eccentric
    pw = res.power()
    assert pw.energy == _acc(res, "coil_loss")[-1]
    assert pw.amplifier_energy == _acc(res, "electrical_input")[-1]
    assert pw.duration == pytest.approx(1.2)
    assert pw.mean == pytest.approx(pw.energy / 1.2, rel=1e-15)
    assert pw.amplifier_mean == pytest.approx(pw.amplifier_energy / 1.2, rel=1e-15)
    # the holding window is the accumulator's increase over the last 0.2 s
    k = int(np.searchsorted(res.time, res.time[-1] - 0.2 - 1e-12))
    e = _acc(res, "coil_loss")
    assert pw.holding == pytest.approx((e[-1] - e[k]) / 0.2, rel=1e-12)
    assert pw.peak == pytest.approx(np.max(res.copper_power))
    assert pw.peak >= pw.holding > 0
    np.testing.assert_array_equal(res.columns()["copper_power [W]"], res.copper_power)
    np.testing.assert_allclose(res.copper_power, res.coil_power.sum(axis=1), rtol=1e-15)


def test_accumulated_copper_energy_is_the_integral_of_the_samples(eccentric):
    _, res = eccentric
    pw = res.power()
    per = pw.per_magnet
    assert set(per) == set(res.magnet_names)
    total = sum(v["energy"] for v in per.values())
    # trapezoid over the 2 kHz samples against RK4 quadrature at 10 kHz
    assert total == pytest.approx(pw.energy, rel=2e-4)
    assert sum(v["holding"] for v in per.values()) == pytest.approx(pw.holding, rel=1e-6)
    for j, name in enumerate(res.magnet_names):
        assert per[name]["peak"] == pytest.approx(
            res.coil_resistance * res.step_max_current[j] ** 2, rel=1e-12
        )
        assert per[name]["peak"] >= np.max(res.coil_power[:, j]) * (1 - 1e-12)


@pytest.mark.parametrize("zero_power", [False, True])
def test_amplifier_energy_balances_copper_field_and_mechanical_work(params, zero_power):
    """∫ΣU·i = ∫ΣR·i² + ΔW_field + work of the magnets on the car (U·i = R·i² + dW/dt − F·δ̇),
    the car's side from the other accumulators: ΔE_kin + ΔE_torsion − external − contact
    + structural + gyroscopic − rail work."""
    p = params.with_overrides({"controller": {"zero_power": zero_power}})
    setup = prepare("eccentric-load", params=p, controller="continuous", duration=1.2)
    res = run_setup(setup)
    pw = res.power()
    mag = setup.engine.plant.magnet
    field = np.sum(0.5 * mag.reluctance(res.gaps) * res.flux**2 - mag.magnet_mmf * res.flux, 1)
    M = setup.engine.segments.M[-1]
    kinetic = 0.5 * res.qd[-1] @ M @ res.qd[-1]
    torsion = 0.5 * res.q[-1] @ setup.engine.plant.Ks @ res.q[-1]
    car = (
        kinetic
        + torsion
        - _acc(res, "external_work")[-1]
        - _acc(res, "contact_work")[-1]
        + _acc(res, "structural_dissipation")[-1]
        + _acc(res, "gyroscopic_work")[-1]
        - _acc(res, "rail_work")[-1]
    )
    electrical = pw.amplifier_energy - pw.energy - (field[-1] - field[0])
    # the load did work on the car (zero-power: it moves the car against the load)
    assert abs(_acc(res, "external_work")[-1]) > (1.0 if zero_power else 1e-3)
    # the discretisation's share: Kutta's RK3 at h = 100 µs leaves 2e-10 (paper) and 1.0e-8
    # (zero-power) of the amplifier energy (the classical RK4: 1e-12 and 8e-11); a missing
    # or wrong term is far larger
    assert electrical == pytest.approx(car, abs=3e-8 * pw.amplifier_energy)


def test_budget_is_flagged_as_events(eccentric):
    _, res = eccentric
    pw = res.power()
    events = [e for e in res.events if e.kind == "power_budget"]
    assert events and pw.over_budget and pw.budget == 100.0
    over = res.copper_power > 100.0
    # each event starts at a sample above the budget, after one below it
    for e in events:
        k = int(np.searchsorted(res.time, e.start - 1e-12))
        assert over[k] and (k == 0 or not over[k - 1])
    spans = sum((e.end if e.end is not None else res.time[-1]) - e.start for e in events)
    assert spans == pytest.approx(pw.time_over_budget, abs=2 * (res.time[1] - res.time[0]))
    d = res.metrics().to_dict()
    assert {"holding", "mean", "peak", "energy", "amplifier_energy"} <= set(d["power"])
    assert any(e["kind"] == "power_budget" for e in d["events"])


def test_no_budget_no_event(params):
    res = run_setup(prepare("wall-impact", params=params, duration=0.3))
    assert not [e for e in res.events if e.kind == "power_budget"]
    assert res.power().budget is None and not res.power().over_budget


@pytest.mark.parametrize("value", [0.0, -5.0])
def test_budget_must_be_positive(params, value):
    with pytest.raises(ConfigError, match=r"power\.budget .*greater than 0"):
        params.with_overrides({"power": {"budget": value}})


def test_window_power_of_a_later_start(eccentric):
    _, res = eccentric
    whole, late = res.power(), res.power(start=0.5)
    e = _acc(res, "coil_loss")
    k = int(np.searchsorted(res.time, 0.5 - 1e-9))
    assert late.energy == pytest.approx(e[-1] - e[k], rel=1e-12)
    assert late.holding == pytest.approx(whole.holding, rel=1e-12)
    assert late.duration == pytest.approx(0.7)
