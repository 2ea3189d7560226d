"""The simulation evaluator against independent paths: simulate(), the full design's MIMO
check, the rails module's gap offsets, and the statics of a shifted rail."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magguide import default_params, default_topology
from magguide.control.analysis import mimo_closed_loop
from magguide.control.design import design_controller
from magguide.ride.rails import CSV_COLUMNS, RailSet, gap_offsets_at
from magguide.sim.simulation import simulate
from magguide.sweep import Case, SweepSpec, evaluate_batch
from magguide.sweep.evaluate import (
    _gap_offsets,
    build_evaluator,
    flatten,
    linear_stability,
    windowed_metrics,
)
from magguide.sweep.spec import RAIL_FACES

DURATION = 0.6


@pytest.fixture(scope="module")
def evaluator():
    return build_evaluator(SweepSpec(duration=DURATION))


def _same(a, b) -> bool:
    """Equal to 1e-9 relative (NaN equals NaN). Not to the bit: the compiled kernel's last
    bits can depend on where its arrays lie in memory (LLVM chooses between a vectorised
    and a plain version of a loop by run-time checks on the addresses, and the two round
    their sums differently), so two equal runs in one process may differ by an ulp, seen
    in the full suite's order."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-18)
    return a == b


def test_case_without_load_equals_simulate(evaluator):
    spec = SweepSpec.model_validate({"duration": DURATION, "vary": {"magnet.temperature": [80.0]}})
    ev = build_evaluator(spec)
    out = evaluate_batch(ev, spec, [0])
    hot = default_params().with_overrides({"magnet": {"temperature": 80.0}})
    assert hot.magnet.effective_remanence == pytest.approx(1.25 * (1 - 0.0012 * 60), rel=1e-12)
    fixed = design_controller(default_params(), sample_rate=10e3).feedback
    np.testing.assert_array_equal(ev.feedback.gains, fixed.gains)
    ref = flatten(
        simulate("wall-impact", params=hot, controller=fixed, duration=DURATION).metrics()
    )
    assert out["status"] == ["ok"]
    for name, value in ref.items():
        assert _same(out[name][0], value), name
    lin = mimo_closed_loop(design_controller(default_params(), sample_rate=10e3))
    # the same law on a hotter magnet: weaker negative stiffness, a different slowest pole
    assert out["stable"] == [True] and out["slowest_pole"][0] != lin.slowest_pole.real


def test_linear_check_of_the_law_equals_the_full_designs_mimo_check():
    p = default_params().with_overrides({"car": {"mass": 1100.0}})
    for rate in (None, 10e3):
        d = design_controller(p, sample_rate=rate)
        ref = mimo_closed_loop(d)
        got = linear_stability(d.feedback, p)
        assert got == {"stable": ref.stable, "slowest_pole": ref.slowest_pole.real}


def test_unstable_case_fails_with_its_pole_and_is_not_simulated():
    spec = SweepSpec.model_validate({"duration": DURATION, "vary": {"coil.resistance": [3.0]}})
    out = evaluate_batch(build_evaluator(spec), spec, [0])
    assert out["status"] == ["failed"] and out["stable"] == [False]
    assert (
        out["reason"][0]
        == f"unstable: linearised closed loop (slowest pole {out['slowest_pole'][0]:+.4g} rad/s)"
    )
    assert out["slowest_pole"][0] > 0 and out["max_gap_deviation"] == [None]


def test_design_and_parameter_failures_are_recorded():
    from magguide.errors import DesignError

    spec = SweepSpec.model_validate(
        {"duration": DURATION, "vary": {"magnet.temperature": [20.0, 500.0]}}
    )
    out = evaluate_batch(build_evaluator(spec), spec, [1])
    assert out["reason"][0].startswith("invalid parameters: magnet.temperature = 500.0")
    redesign = spec.with_changes(controller={"design": "redesign", "method": "poles"})
    out = evaluate_batch(build_evaluator(redesign), redesign, [0])
    assert out["reason"][0].startswith("design failed: controller.poles")
    with pytest.raises(DesignError, match="controller.poles"):  # a fixed design fails at once
        build_evaluator(redesign.with_changes(controller={"design": "fixed", "method": "poles"}))


def test_rail_offsets_map_to_gaps_as_the_rails_module_does():
    topo = default_topology(default_params().geometry)
    e = np.array([1.0, -2.0, 3.0, -4.0, 5.0, -6.0]) * 1e-4
    assert tuple(CSV_COLUMNS) == RAIL_FACES
    rails = RailSet.from_samples([-10.0, 10.0], np.tile(e[:, None], (1, 2)))
    d, d_dot = gap_offsets_at(rails, topo, [0.0], [0.0])
    np.testing.assert_allclose(_gap_offsets(tuple(e), topo), d[0], rtol=0, atol=1e-15)


def test_car_follows_a_shifted_rail_blade(evaluator):
    # blade of the rail at y = +b shifted by e in +x: the gap integrators make the x pairs
    # at +b see s = e and those at −b s = 0, so x = e/2 and γ = −e/(2b), β = φ = 0
    e = 0.2e-3
    case = Case(0, {"rail_offset.pos_xp": e, "rail_offset.pos_xn": e})
    res, settle = evaluator.run(case)
    assert settle == 0.0 and res.completed  # it starts from its static equilibrium
    b = default_params().geometry.rail_half_span
    k = int(np.searchsorted(res.time, 0.1)) - 1  # just before the wall impact starts
    x, y, alpha, beta, gamma, phi = res.q[k]
    assert x == pytest.approx(e / 2, rel=1e-3)
    assert gamma == pytest.approx(-e / (2 * b), rel=1e-3)
    assert max(abs(beta), abs(phi), abs(y), abs(alpha)) < 1e-3 * e


def test_windowed_metrics_of_a_settled_car_equal_the_plain_metrics(evaluator):
    # a 1 g load: the same run delayed by 1 s; the window must reproduce Results.metrics()
    spec = SweepSpec.model_validate(
        {"duration": DURATION, "load": {"mass": 1e-3}, "vary": {"car.mass": [900.0]}}
    )
    out = evaluate_batch(build_evaluator(spec), spec, [0])
    ref = flatten(simulate("wall-impact", duration=DURATION).metrics())
    for c in ("x", "beta", "gamma"):
        assert out[f"{c}.peak"][0] == pytest.approx(ref[f"{c}.peak"], rel=1e-4)
        assert out[f"{c}.t_peak"][0] == pytest.approx(ref[f"{c}.t_peak"], abs=1e-3)
        assert out[f"{c}.settling_time"][0] == pytest.approx(ref[f"{c}.settling_time"], abs=2e-3)
    # extremes from output samples (2 kHz) against the engine's every-step extremes
    assert out["min_gap"][0] == pytest.approx(ref["min_gap"], abs=1e-6)
    assert out["max_current"][0] == pytest.approx(ref["max_current"], rel=1e-2)
    assert out["coil_energy"][0] == pytest.approx(ref["coil_energy"], rel=1e-4)
    assert out["touchdown"] == [False] and math.isfinite(out["x.settling_time"][0])


def test_equilibrium_start_equals_a_long_settling():
    # each case starts from its static equilibrium; simulating 20 s of settling instead (the
    # loaded car's slowest mode, about -3.9 ± 24j rad/s, decays by e^-78) gives the same
    # metrics, taken on the same output samples
    vary = {"load.mass": [150.0, 900.0], "load.x": [0.1, -0.15], "load.y": [-0.12, 0.08]}
    spec = SweepSpec.model_validate({"duration": DURATION, "vary": vary})
    ev, long = build_evaluator(spec), build_evaluator(spec.with_changes(settle=20.0))
    start = ev.scenario.disturbance_start
    for i in (0, 5):  # a light load at +x and a heavy one at -x (bits of i pick the values)
        case = Case(i, {k: v[(i >> b) & 1] for b, (k, v) in enumerate(vary.items())})
        res, settle = ev.run(case)
        ref, ref_settle = long.run(case)
        assert settle == 0.0 and ref_settle == 20.0
        got, want = windowed_metrics(res, 0.0, start), windowed_metrics(ref, 20.0, start)
        for name, value in want.items():
            assert got[name] == pytest.approx(value, rel=1e-6, abs=1e-15), name


def test_spec_checks_at_build_time():
    from magguide.errors import ConfigError

    spec = SweepSpec.model_validate({"vary": {"sensors.gap_noise_rms": [0.0, 1e-5]}})
    with pytest.raises(ConfigError, match="no effect with ideal sensing"):
        build_evaluator(spec)
    with pytest.raises(ConfigError, match="scenario"):
        build_evaluator(SweepSpec(scenario="no-such-scenario"))


def test_touchdown_is_timed_in_scenario_time(tmp_path):
    # the paper's impact at five times its force: the backup guides catch the car
    scenario = tmp_path / "overload.toml"
    scenario.write_text(
        '[scenario]\nname = "overload"\nduration = 0.5\n[[scenario.force]]\n'
        'profile = "pulse"\nmagnitude = 5000.0\ndirection = [1.0, 0.0, 0.0]\n'
        "point = [0.7, 0.3, -0.1]\nstart = 0.1\nduration = 0.2\n"
    )
    spec = SweepSpec.model_validate(
        {
            "scenario": str(scenario),
            "settle": 0.5,
            "load": {"x": 0.175, "y": 0.15},
            "failure": {"unstable": False},
            "vary": {"load.mass": [0.0, 1600.0]},
        }
    )
    out = evaluate_batch(build_evaluator(spec), spec, [0, 1])
    assert out["touchdown"] == [True, True] and out["saturation"] == [True, True]
    t_impact, t_load = out["touchdown_time"]
    assert 0.1 < t_impact < 0.3  # during the pulse
    assert -0.5 < t_load < 0  # 1.6 t at the EN 81-20 eccentricity: down before the impact
    assert out["reason"][0] == f"touchdown: a backup guide touched at t = {t_impact:.4g} s"
    assert out["reason"][1].endswith("(while settling under the load)")
    assert all(0 < g < 0.5e-3 for g in out["min_gap"])  # on the backup guides, finite


def test_fast_case_path_equals_the_plain_evaluation():
    """Cases of the Monte Carlo example through the evaluator's fast path (sections-only
    validation, the numpy MIMO check, the scenario snapped once, the lean metrics) give the
    very numbers of the plain path built from the public pieces: the full parameter
    validation, ``mimo_closed_loop`` of a Design, ``prepare`` of the scenario with the load
    standing, ``static_equilibrium``, ``run_setup`` and ``Results.metrics``."""
    from dataclasses import replace
    from pathlib import Path

    from magguide.control.design import Design
    from magguide.model.carbody import Load
    from magguide.params import _deep_merge, params_from_dict
    from magguide.sim.equilibrium import static_equilibrium
    from magguide.sim.scenarios import LoadSpec
    from magguide.sim.simulation import prepare, run_setup
    from magguide.sweep import load_sweep
    from magguide.sweep.evaluate import touchdown_time
    from magguide.sweep.sampling import case_values

    root = Path(__file__).resolve().parents[2]
    spec = load_sweep(root / "examples" / "sweeps" / "wall-impact-mc.toml").with_changes(
        cases=4, duration=0.4
    )
    ev = build_evaluator(spec)
    values = case_values(spec, range(4))
    fb = ev.feedback
    for i in range(4):
        case = Case(i, {k: float(values[k][i]) for k in spec.keys})
        got = ev(case)
        # the plain path
        p = params_from_dict(_deep_merge(ev.base.model_dump(), case.param_overrides()))
        assert p == ev.case_params(case)
        v = case.values
        load = Load(v["load.mass"], (v["load.x"], v["load.y"], p.geometry.floor_height))
        topo = default_topology(p.geometry)
        design = Design("given", fb.sample_rate, fb.delay, (), fb, p, topo, (load,))
        lin = mimo_closed_loop(design, (load,))
        standing = LoadSpec(load.mass, position=load.position, start=0.0, label="standing load 1")
        sc = replace(ev.scenario, loads=(standing, *ev.scenario.loads))
        setup = prepare(sc, params=p, controller=fb)
        engine = replace(setup.engine, start=static_equilibrium(setup.engine, params=p))
        ends = [f.end for f in ev.scenario.forces if f.end is not None]
        setup = replace(
            setup, engine=engine, disturbance=(ev.scenario.disturbance_start, max(ends))
        )
        res = run_setup(setup, chunk_time=np.inf)
        want = {"stable": lin.stable, "slowest_pole": lin.slowest_pole.real}
        want.update(flatten(res.metrics()), touchdown_time=touchdown_time(res))
        assert set(got) == set(want)
        for name, value in want.items():
            assert _same(got[name], value), (i, name, got[name], value)
