"""The comfort controller on the nonlinear car: the comparison with both controllers, its
JSON, the trade-off, and the standstill load cases."""

from __future__ import annotations

import json

import numpy as np
import pytest

import magguide
from magguide import ConfigError
from magguide.control.design import design_controller
from magguide.ride import compare_ride, simulate_travel
from magguide.ride.rails import RailSet
from magguide.ride.travel import TravelProfile

SHORT = {"travel": {"height": 8.0, "speed": 2.0, "dwell": 0.2}}


@pytest.fixture(scope="module")
def short_params(params):
    return params.with_overrides(SHORT)


@pytest.fixture(scope="module")
def both(short_params):
    return compare_ride(short_params, seed=11)


def test_both_controllers_run_on_the_same_rails(both):
    kinds = [(c.guide, c.controller, c.feedforward, c.sensing, c.noise) for c in both.cases]
    assert kinds == [
        ("magnetic", "paper", None, "ideal", False),
        ("magnetic", "paper", None, "realistic", True),
        ("magnetic", "paper", None, "realistic", False),
        ("magnetic", "comfort", True, "realistic", True),
        ("magnetic", "comfort", False, "realistic", True),
        ("magnetic", "comfort", True, "realistic", False),
        ("roller", None, None, None, None),
    ]
    for c in both.cases:
        assert c.completed and not c.touchdown
        assert np.all(np.isfinite(c.acceleration))
    # the feedforward changes only the comfort cases that have it
    ff, no_ff = both.cases[3], both.cases[4]
    assert not np.array_equal(ff.acceleration, no_ff.acceleration)


def test_comfort_json_keys_and_ratios(both):
    d = both.to_dict()
    text = json.dumps(d)
    assert "NaN" not in text and "Infinity" not in text
    for case in d["cases"]:
        assert {"guide", "controller", "feedforward", "sensing", "noise"} <= set(case)
        r = case["ratio_to_rollers"]
        if case["guide"] == "roller":
            assert r is None and case["coil_power"] is None
        else:
            assert set(r) == {"a95_x", "a95_y", "max_peak_to_peak_x", "max_peak_to_peak_y"}
            assert case["coil_power"] > 0
    roller = d["cases"][-1]
    comfort = d["cases"][3]
    a, b = comfort["constant_speed"]["y"]["a95_mg"], roller["constant_speed"]["y"]["a95_mg"]
    assert comfort["ratio_to_rollers"]["a95_y"] == pytest.approx(b / a)


def test_comfort_rides_better_than_rollers_on_a_short_run(both):
    """Even 8 m at 2 m/s: the comfort controller's A95 y and max peak-to-peak y lie below
    the rollers' (the full requirement is measured in benchmarks/bench_comfort.py)."""
    r = both.ratios(both.cases[3])
    assert r["a95_y"] > 1.5 and r["max_peak_to_peak_y"] > 1.5


def test_unknown_or_repeated_controllers(short_params):
    with pytest.raises(ConfigError, match="controllers"):
        compare_ride(short_params, controllers=("paper", "paper"))
    with pytest.raises(ConfigError, match="controllers"):
        compare_ride(short_params, controllers=("pid",))
    with pytest.raises(ConfigError, match="controllers"):
        compare_ride(short_params, controllers=())


def test_zero_power_request_warns_that_the_comfort_cases_run_without_it(short_params, monkeypatch):
    """Said once, before any rails, design or run (stopped there by a stand-in)."""
    import warnings

    from magguide.errors import MagGuideWarning
    from magguide.ride import compare

    class Stop(Exception):
        pass

    def stop(*args, **kwargs):
        raise Stop

    monkeypatch.setattr(compare, "check_travel_memory", stop)
    zp = short_params.with_overrides({"controller": {"zero_power": True}})
    with pytest.warns(MagGuideWarning, match="comfort controller has no zero-power mode"):
        with pytest.raises(Stop):
            compare_ride(zp)
    for p, chosen in ((zp, ("paper",)), (short_params, ("paper", "comfort"))):
        with warnings.catch_warnings():
            warnings.simplefilter("error", MagGuideWarning)
            with pytest.raises(Stop):
                compare_ride(p, controllers=chosen)


def test_comfort_without_motors_has_no_feedforward_and_rests_on_perfect_rails(short_params):
    prof = TravelProfile.from_params(short_params.travel)
    run = simulate_travel(short_params, profile=prof, rails=RailSet.flat(-5.0, 15.0),
                          controller="comfort", sensing="ideal", motors=False)  # fmt: skip
    assert run.feedforward is False and run.controller == "comfort"
    assert np.max(np.abs(run.q)) < 1e-12
    assert "ideal sensors" in run.label


def test_tradeoff_points(short_params):
    from magguide.ride.tradeoff import comfort_tradeoff

    t = comfort_tradeoff(short_params, weights=(100.0, 3.0))
    d = t.to_dict()
    assert [p["weight"] for p in d["points"]] == [3.0, 100.0]
    assert d["default_weight"] == short_params.controller.comfort.weight
    for p in d["points"]:
        assert p["min_gap"] < short_params.gap.nominal and p["coil_power"] > 0
        assert set(p["ratio_to_rollers"]) == {"a95_x", "a95_y", "max_peak_to_peak_x",
                                             "max_peak_to_peak_y"}  # fmt: skip
    fig = t.plot()
    assert len(fig.axes) == 2


# -- standstill: the paper's load cases with the comfort controller -------------------------


@pytest.fixture(scope="module")
def comfort_design(params):
    return design_controller(params, method="comfort", speed=5.0)


@pytest.mark.parametrize("scenario", ["wall-impact", "eccentric-load", "boarding"])
def test_standstill_load_cases(params, comfort_design, scenario):
    """Realistic sensing with noise, bias and drift: no touchdown, no saturation, and the
    response to the disturbance (the run minus the same run without it: the same noise)
    back within 1 s after the last load or force begins or ends: the largest gap
    deviation of any magnet within 2 % of its peak, and each coordinate whose peak moves a
    gap by at least 10 µm within 2 % of that peak. (Coordinates that the load only couples
    into, by a micrometre or less, are left out: the paper's own controller needs 0.8–1.2 s
    for them.)"""
    from dataclasses import replace

    from magguide.model.topology import COORDINATES
    from magguide.sim.scenarios import load_scenario

    sc = load_scenario(scenario)
    res = magguide.simulate(sc, params=params, controller=comfort_design)
    calm = magguide.simulate(replace(sc, forces=(), loads=()), params=params,
                             controller=comfort_design)  # fmt: skip
    m = res.metrics()
    assert not m.touchdown and not m.saturation
    assert float(np.min(res.step_min_gap)) > 2e-3
    last = max([ld.start for ld in sc.loads] + [f.end or f.start for f in sc.forces])
    gap = np.max(np.abs(res.gaps - calm.gaps), axis=1)
    signals = [("gap", gap)]
    lever = np.max(np.abs(comfort_design.topology.J), axis=0)
    response = res.q - calm.q
    for i, name in enumerate(COORDINATES):
        if np.max(np.abs(response[:, i])) * lever[i] >= 10e-6:
            signals.append((name, response[:, i]))
    for name, dq in signals:
        peak = np.max(np.abs(dq))
        outside = np.flatnonzero(np.abs(dq) > 0.02 * peak)
        t_back = res.time[outside[-1]]
        assert t_back - last < 1.0, (name, t_back, last, peak)


def test_report_of_a_load_case_with_the_comfort_controller(params):
    from magguide.report import build_report

    p = params.with_overrides({"controller": {"method": "comfort", "comfort": {"speed": 5.0}}})
    html = build_report("wall-impact", params=p)
    assert "Method <b>comfort</b>" in html and "Full-car MIMO check" in html
    assert "UNSTABLE" not in html
