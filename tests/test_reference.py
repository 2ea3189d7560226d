"""The compiled engine against the tight-tolerance solve_ivp reference of the same equations."""

from __future__ import annotations

import numpy as np
import pytest

from magguide.sim.reference import simulate_reference
from magguide.sim.scenarios import ForceSpec, LoadSpec, Scenario
from magguide.sim.simulation import prepare, run_setup

MICROMETRE = 1e-6


def _compare(setup, **kw):
    res = run_setup(setup)
    ref = simulate_reference(setup, **kw)
    n = len(ref.time)
    assert n == len(res.time)
    assert np.allclose(ref.time, res.time[:n])
    return res, ref, np.abs(res.gaps[:n] - ref.gaps).max()


@pytest.mark.parametrize("scenario", ["wall-impact", "eccentric-load"])
def test_engine_matches_reference_to_a_micrometre(scenario):
    setup = prepare(scenario, controller="continuous")
    res, ref, err = _compare(setup, rtol=1e-10)
    assert np.abs(res.gap_deviation).max() > 1e-4  # the gaps really moved (0.1 mm and more)
    assert err < MICROMETRE
    assert err < 1e-9  # measured: below 1e-12 m


def test_digital_engine_matches_reference_sample_by_sample():
    setup = prepare("wall-impact", controller="digital", duration=0.12)
    res, ref, err = _compare(setup, rtol=1e-10)
    assert np.abs(res.gap_deviation).max() > 1e-4
    assert err < MICROMETRE
    assert err < 1e-9


def test_reference_handles_boarding_loads_joining():
    # loads joining (momentum conserved) and their weights, on a short boarding sequence
    loads = tuple(
        LoadSpec(100.0, floor_fraction=(0.3, s), start=t) for s, t in ((0.3, 0.05), (-0.3, 0.2))
    )
    setup = prepare(Scenario("two", 0.4, loads=loads), controller="continuous")
    _, _, err = _compare(setup, rtol=1e-10)
    assert err < 1e-9


def test_reference_and_engine_agree_through_saturation():
    force = ForceSpec((0.7, 0.3, -0.1), (1, 0, 0), 3000.0, "pulse", start=0.02, duration=0.1)
    setup = prepare(Scenario("hard", 0.25, forces=(force,)), controller="continuous")
    res, _, err = _compare(setup, rtol=1e-9)
    assert res.metrics().saturation
    assert err < MICROMETRE


@pytest.mark.parametrize("controller", ["continuous", "digital"])
def test_zero_power_engine_matches_reference_with_the_offset_limit_active(params, controller):
    """1000 kg at the EN 81-20 eccentricity: the y pairs' offsets reach their limit within
    the run, so the clamp (continuous: integration stopped; digital: clipped) acts in both."""
    p = params.with_overrides({"controller": {"zero_power": True}})
    load = LoadSpec(1000.0, floor_fraction=(0.125, 0.125), start=0.02)
    setup = prepare(Scenario("heavy", 0.5, loads=(load,)), params=p, controller=controller)
    res, _, err = _compare(setup, rtol=1e-10)
    assert res.offset_limit.active
    assert err < 1e-8  # the clamp's kink inside a step: measured 1.0e-10 m continuous


def test_reference_holds_and_releases_the_offset_limit_as_the_engine(params):
    """A 1200 N lateral pulse drives the y pairs' offsets onto −L; after it they leave the
    bound again. The reference (projected dynamics, switches at located events) keeps
    |w| ≤ L, sits exactly on the bound while held, releases both symmetric pairs (the solver
    reports only one of two simultaneous switches) and agrees with the engine throughout."""
    p = params.with_overrides({"controller": {"zero_power": True}})
    force = ForceSpec((0.0, 0.0, 0.0), (0, 1, 0), 1200.0, "pulse", start=0.02, duration=0.2)
    setup = prepare(Scenario("push", 0.6, forces=(force,)), params=p, controller="continuous")
    res, ref, err = _compare(setup, rtol=1e-10)
    lim = setup.engine.controller.state_limit
    nm = setup.engine.plant.n_magnets
    w = ref.states[:, 12 + nm : 12 + nm + len(lim)]
    assert np.all(np.abs(w) <= lim)
    held = np.abs(w) == lim
    assert held[:, 4:].any(axis=0).all() and not held[:, :4].any()  # the y pairs held ...
    assert not held[-1].any() and not res.offset_limit.active  # ... and released
    assert np.allclose(w[-1], res.offset_limit.pair_offsets, rtol=0, atol=1e-10)  # 1.6e-12 m
    assert err < 1e-8  # measured 1.7e-10 m
    loose = simulate_reference(setup, rtol=1e-9)
    assert np.abs(loose.gaps - ref.gaps).max() < 1e-10


def _with_integrator(integrator: str, step: float = 1e-4):
    from magguide import default_params

    sim = {"integrator": integrator, "step": step}
    return default_params().with_overrides({"simulation": sim})


@pytest.mark.parametrize(("controller", "duration"), [("digital", 0.12), ("continuous", 0.3)])
def test_heun_is_second_order_and_within_its_documented_error(controller, duration):
    # simulation.integrator = "heun": one right-hand side less a step; measured on the 1 s
    # wall impact 1.2e-8 m (digital and continuous) against 7.7e-11 and 3.6e-11 m of RK3
    errs = {}
    for integrator, step in [("rk3", 1e-4), ("heun", 1e-4), ("heun", 5e-5)]:
        p = _with_integrator(integrator, step)
        setup = prepare("wall-impact", params=p, controller=controller, duration=duration)
        assert setup.grid.stages == (3 if integrator == "rk3" else 2)
        res, _, errs[integrator, step] = _compare(setup, rtol=1e-10)
        assert np.abs(res.gap_deviation).max() > 1e-4
    assert errs["rk3", 1e-4] < 1e-9
    assert 1e-9 < errs["heun", 1e-4] < 2e-8  # the documented bound (parameter description)
    # halving the step divides a second-order method's error by about four
    assert 3.0 < errs["heun", 1e-4] / errs["heun", 5e-5] < 5.5
