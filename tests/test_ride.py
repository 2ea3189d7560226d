"""Travel simulation of the magnetic guides and the comfort comparison with roller guides."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from magguide import ConfigError, SimulationError
from magguide.model.carbody import Load, load_weight_force
from magguide.ride import (
    RideComparison,
    TravelInputs,
    compare_ride,
    simulate_roller_travel,
    simulate_travel,
    start_pose,
    travel_params,
)
from magguide.ride.motor import LinearMotors, motor_force
from magguide.ride.rails import FaceProfile, JointSteps, RailSet, gap_offsets_at
from magguide.ride.travel import TravelProfile
from magguide.sim.engine import stage_times

SHORT = {"travel": {"height": 8.0, "speed": 2.0, "dwell": 0.2}}  # 1.3 s at constant speed


def rails_with_joint(step, z_joint, z=(-5.0, 40.0), sides=2):
    """Perfect rails except one joint step on the blade of the rail at +b (both sides)."""
    flat = CubicSpline(np.array(z), np.zeros(2))
    joint = JointSteps(np.array([z_joint]), np.array([step]), 0.04)
    faces = [FaceProfile(flat, joint)] * sides + [FaceProfile(flat)] * (6 - sides)
    return RailSet(tuple(faces), z[0], z[1])


@pytest.fixture(scope="module")
def short_params(params):
    return params.with_overrides(SHORT)


@pytest.fixture(scope="module")
def comparison(short_params):
    return compare_ride(short_params, seed=3, controllers=("paper",))


# -- inputs --------------------------------------------------------------------------------------


def test_inputs_equal_the_rail_and_motor_models(params, topology):
    """Half-step evaluation at the engine's stage times and direct evaluation elsewhere both
    equal rails.gap_offsets_at / motor_force (the part-1 references), shifted by G q0.

    The half-step path evaluates a step's edges at k·h instead of k·h ± 1e-9·h (the engine's
    left/right limits); the inputs are continuous, so they differ by rate × 1e-13 s."""
    prof = TravelProfile.from_params(params.travel)
    rails = RailSet.for_travel(params, prof, topology)
    motors = LinearMotors.from_params(params)
    load = Load(100.0, (0.3, 0.2, -1.3))
    q0 = np.array([1e-4, -2e-4, 1e-5, 3e-5, -2e-5, 1e-5])
    settle = 0.5
    h = 1e-4
    inp = TravelInputs(
        prof, rails, topology, motors, settle, load_weight_force(load), step=h, start_pose=q0
    )
    for ts in (stage_times(60_000, 3000, h), np.linspace(0.0, prof.duration + settle, 777)):
        d, dd = inp.rail_offsets(ts)
        Q = inp.generalized_force(ts)
        assert d.shape == ts.shape + (12,) and Q.shape == ts.shape + (6,)
        z, v, _, _ = prof.state(ts.ravel() - settle)
        d_ref, dd_ref = gap_offsets_at(rails, topology, z, v)
        d_ref = d_ref - topology.gap_jacobian @ q0
        np.testing.assert_allclose(d.reshape(-1, 12), d_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(dd.reshape(-1, 12), dd_ref, rtol=0, atol=1e-9)
        Q_ref = motor_force(motors, prof, ts.ravel() - settle) + load_weight_force(load)
        np.testing.assert_allclose(Q.reshape(-1, 6), Q_ref, rtol=1e-12, atol=1e-7)
    assert np.abs(dd_ref).max() > 1e-3  # the rails do move the gaps


def test_start_pose_fits_the_gaps_where_the_car_stands(params, topology):
    """Opposed magnets share a line (G_neg = −G_pos) and J is square, so the least-squares
    pose meets every pair's mean offset exactly: G_pos q0 = (d_pos − d_neg)/2."""
    prof = TravelProfile(height=20.0, start=7.0)
    rails = RailSet.for_travel(params, prof, topology)
    q0 = start_pose(rails, topology, prof)
    d0 = gap_offsets_at(rails, topology, [7.0], [0.0])[0][0]
    G = topology.gap_jacobian
    for k in range(topology.n_pairs):
        pos, neg = topology._pair_members(k)
        assert G[pos] @ q0 == pytest.approx((d0[pos] - d0[neg]) / 2, abs=1e-12)
    assert np.abs(d0).max() > 1e-5


def test_offsets_fade_in_during_the_standstill(params, topology):
    prof = TravelProfile(height=5.0)
    rails = RailSet.for_travel(params, prof, topology)
    kw = dict(settle=1.0, step=1e-4)
    plain = TravelInputs(prof, rails, topology, None, **kw)
    faded = TravelInputs(prof, rails, topology, None, fade=0.5, **kw)
    t = np.array([[0.0, 0.1, 0.25], [0.4, 0.5, 0.9]])
    d0, dd0 = plain.rail_offsets(t)
    d1, dd1 = faded.rail_offsets(t)
    r = np.array([[0.0, 0.104, 0.5], [0.896, 1.0, 1.0]])[..., None]
    np.testing.assert_allclose(d1, r * d0, atol=1e-15)
    # standing still: the only rate is the fade's own, r'·d (r' = 6u(1 − u)/fade)
    dr = np.array([[0.0, 1.92, 3.0], [1.92, 0.0, 0.0]])[..., None]
    np.testing.assert_allclose(dd1, dr * d0, atol=1e-15)
    assert np.all(dd0 == 0.0) and np.abs(d0).max() > 1e-5


def test_realistic_start_is_gentle(short_params):
    """No amplifier limit is reached while the observers and the controller settle."""
    run = simulate_travel(short_params, sensing="realistic")
    assert not run.events
    assert run.results.step_max_voltage.max() < 0.5 * short_params.amplifier.voltage_limit


# -- one run -------------------------------------------------------------------------------------


def test_perfect_rails_without_motors_keep_the_car_at_rest(short_params, topology):
    prof = TravelProfile.from_params(short_params.travel)
    flat = RailSet.flat(-5.0, 15.0)
    for sensing in ("ideal", "realistic"):
        run = simulate_travel(
            short_params, profile=prof, rails=flat, sensing=sensing, noise=False, motors=False
        )
        assert run.completed and not run.touchdown
        assert np.max(np.abs(run.q)) < 1e-15
        assert np.max(np.abs(run.acceleration)) < 1e-12


def test_sensor_noise_is_seeded_and_only_adds_to_realistic_sensing(short_params):
    prof = TravelProfile.from_params(short_params.travel)
    flat = RailSet.flat(-5.0, 15.0)

    def run(seed, noise=True):
        p = short_params.with_overrides({"simulation": {"seed": seed}})
        return simulate_travel(
            p, profile=prof, rails=flat, sensing="realistic", noise=noise, motors=False
        )

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.acceleration, b.acceleration)
    assert not np.array_equal(a.acceleration, c.acceleration)
    assert 0 < np.abs(a.q).max() < 2e-6  # the gap noise moves the car, a few micrometres at most
    assert a.noise is True and run(1, noise=False).noise is False


def test_car_follows_a_rail_joint_like_the_roller_guides(short_params, topology):
    """After a +0.1 mm joint of the +b blade, both guide types settle at the same pose:
    P1 and P3 follow the rail (x_P = e), P2 and P4 stay, so x = e/2 and γ = −e/(2b)."""
    e, b = 1e-4, short_params.geometry.rail_half_span
    p = short_params.with_overrides({"travel": {"height": 6.0, "dwell": 1.5}})
    prof = TravelProfile.from_params(p.travel)
    rails = rails_with_joint(e, 3.0)
    mag = simulate_travel(p, profile=prof, rails=rails, motors=False)
    rol = simulate_roller_travel(p, profile=prof, rails=rails, motors=False)
    want = np.array([e / 2, 0.0, 0.0, 0.0, -e / (2 * b), 0.0])
    for run in (mag, rol):
        np.testing.assert_allclose(run.q[-1], want, atol=2e-3 * e)
        np.testing.assert_allclose(run.q[0], 0.0, atol=1e-12)
    assert not mag.touchdown


def test_run_outputs_are_aligned_with_the_roller_run(comparison):
    mag, rol = comparison.cases[0], comparison.cases[3]
    assert mag.t[0] == 0.0 and rol.t[0] == 0.0
    assert mag.t.size == rol.t.size
    np.testing.assert_allclose(mag.t, rol.t, atol=1e-9)
    for c in comparison.cases:
        assert c.acceleration.shape == (c.t.size, 3)
        assert np.all(np.isfinite(c.acceleration))
        cs = c.comfort.constant_speed
        assert cs is not None and cs.start == pytest.approx(
            comparison.profile.constant_speed.start
        )


def test_invalid_requests(short_params):
    with pytest.raises(ConfigError, match="sensing"):
        simulate_travel(short_params, sensing="psychic")
    with pytest.raises(ConfigError, match="settle"):
        simulate_travel(short_params, settle=-1.0)
    with pytest.raises(ConfigError, match="travel.speed"):
        travel_params(short_params, speed=12.0)
    with pytest.raises(ConfigError, match="travel.height"):
        travel_params(short_params, height=0.0)
    with pytest.raises(ConfigError, match="simulation.seed"):
        travel_params(short_params, seed=-1)


# -- touchdown -----------------------------------------------------------------------------------


@pytest.mark.parametrize("sensing", ["ideal", "realistic"])
def test_a_joint_step_beyond_the_gap_margin_is_a_touchdown_with_finite_values(params, sensing):
    """One 3 mm misaligned joint (gap margin δ0 − δ_backup = 2.5 mm) on otherwise perfect
    rails: the backup guides touch when the bottom package P3 passes it; the run goes on."""
    p = params.with_overrides({"travel": {"height": 10.0, "speed": 1.0, "dwell": 0.2}})
    prof = TravelProfile.from_params(p.travel)
    z_joint = 6.0
    run = simulate_travel(p, profile=prof, rails=rails_with_joint(3e-3, z_joint), sensing=sensing)
    assert run.completed and run.touchdown
    touch = [e for e in run.events if e.kind == "touchdown"]
    # P3 (z = −h on the car) reaches the joint when O is at z_joint + h
    t_pass = float(np.interp(z_joint + p.geometry.package_half_height, *_z_of_t(prof)))
    assert any(e.magnet == "P3+x" and abs(e.start - t_pass) < 0.2 for e in touch)
    assert 0.0 < run.min_gap < p.gap.backup
    for arr in (run.q, run.acceleration, run.results.gaps, run.results.currents):
        assert np.all(np.isfinite(arr))
    for window in (run.comfort.whole_run, run.comfort.constant_speed):
        assert all(math.isfinite(v) for v in (window.x.a95_mg, window.y.max_peak_to_peak_mg))


def _z_of_t(prof):
    t = np.linspace(0, prof.duration, 20001)
    return prof.position(t), t


@pytest.mark.slow
def test_large_random_joint_steps_report_touchdown_not_nan(params):
    """The issue's case: joint steps of 3 mm with the tolerance not enforced."""
    p = params.with_overrides({"rails": {"joint_step": 3e-3, "enforce_tolerance": False}})
    for sensing in ("ideal", "realistic"):
        run = simulate_travel(p, sensing=sensing)
        assert run.touchdown
        assert np.all(np.isfinite(run.acceleration)) and np.all(np.isfinite(run.q))
        case = run.case_dict()
        text = json.dumps(case)  # no NaN / Infinity tokens
        assert "NaN" not in text and "Infinity" not in text
        w = case["whole_run"]
        assert all(math.isfinite(w[a][k]) for a in "xy" for k in ("a95_mg", "max_peak_to_peak_mg"))
        if not run.completed:
            assert "gap closed" in run.stop_reason


def test_rails_that_leave_no_room_at_the_start_raise(params):
    p = params.with_overrides({"travel": {"height": 2.0}})
    prof = TravelProfile.from_params(p.travel)
    # the two y magnets of the top pair: tips 3 mm closer on both sides at the start
    flat = CubicSpline(np.array([-5.0, 10.0]), np.zeros(2))
    tip_in = CubicSpline(np.array([-5.0, 10.0]), np.full(2, 3.5e-3))
    tip_out = CubicSpline(np.array([-5.0, 10.0]), np.full(2, -3.5e-3))
    faces = (
        FaceProfile(flat), FaceProfile(flat), FaceProfile(tip_out),
        FaceProfile(flat), FaceProfile(flat), FaceProfile(tip_in),
    )  # fmt: skip
    with pytest.raises(SimulationError, match="before it began"):
        simulate_travel(p, profile=prof, rails=RailSet(faces, -5.0, 10.0))


# -- comparison ----------------------------------------------------------------------------------


def test_comparison_cases_and_same_rails(comparison, short_params):
    kinds = [(c.guide, c.sensing, c.noise) for c in comparison.cases]
    assert kinds == [
        ("magnetic", "ideal", False),
        ("magnetic", "realistic", True),
        ("magnetic", "realistic", False),
        ("roller", None, None),
    ]
    # deterministic: the ideal case re-run alone on the same seed gives the same numbers
    p = travel_params(short_params, seed=3)
    again = simulate_travel(p, sensing="ideal")
    np.testing.assert_array_equal(again.acceleration, comparison.cases[0].acceleration)
    roller = simulate_roller_travel(p)
    np.testing.assert_array_equal(roller.acceleration, comparison.cases[3].acceleration)
    # noise changes the realistic result, and only it
    a_noise, a_quiet = comparison.cases[1].acceleration, comparison.cases[2].acceleration
    assert not np.array_equal(a_noise, a_quiet)
    assert np.abs(a_noise - a_quiet).max() < np.abs(a_quiet).max()


def test_comparison_json_and_table(comparison):
    d = comparison.to_dict()
    text = json.dumps(d)
    assert "NaN" not in text
    assert d["run"]["seed"] == 3 and d["run"]["height"] == 8.0
    assert len(d["cases"]) == 4
    for case in d["cases"]:
        for window in ("constant_speed", "whole_run"):
            for axis in ("x", "y"):
                entry = case[window][axis]
                assert entry["a95_mg"] > 0 and entry["max_peak_to_peak_mg"] >= entry["a95_mg"]
    rows = comparison.table()
    assert [r[0] for r in rows] == [c.label for c in comparison.cases]
    assert rows[3][1] == pytest.approx(d["cases"][3]["constant_speed"]["x"]["a95_mg"])
    with pytest.raises(ConfigError, match="window"):
        comparison.table("cruise")


def test_comparison_figures(comparison, tmp_path):
    paths = comparison.save_figures(tmp_path / "figs")
    names = sorted(p.name for p in paths)
    assert names == [
        "comfort_accelerations.png",
        "comfort_comparison.png",
        "comfort_comparison_whole_run.png",
        "comfort_spectra.png",
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_comparison_type(comparison):
    assert isinstance(comparison, RideComparison)
    assert comparison.passenger_point == (0.0, 0.0, -1.3)


def test_heun_travel_agrees_with_rk3(short_params):
    # simulation.integrator = "heun" reaches the travel engine (rails and motor forces on the
    # stage times, realistic sensing with noise): a second-order step, not a different run
    runs = {}
    for integrator in ("rk3", "heun"):
        p = short_params.with_overrides({"simulation": {"integrator": integrator}})
        runs[integrator] = simulate_travel(p, sensing="realistic")
    a, b = runs["rk3"].results, runs["heun"].results
    assert a.gaps.shape == b.gaps.shape and np.abs(a.gap_deviation).max() > 1e-5
    diff = np.abs(a.gaps - b.gaps).max()
    assert 0.0 < diff < 3e-8  # measured 6.9e-9 m (the gaps moved by 0.64 mm)
