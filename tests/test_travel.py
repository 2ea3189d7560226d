"""Jerk-limited run profile: analytic checks, finite differences, short runs."""

from __future__ import annotations

import numpy as np
import pytest

from magguide import default_params
from magguide.errors import ConfigError
from magguide.ride.travel import TravelProfile

CASES = [
    # height, speed, acceleration, jerk: full profile, no cruise, no constant accel, v·j < a²
    (60.0, 4.0, 1.0, 1.5),
    (500.0, 10.0, 1.2, 2.0),
    (2.0, 4.0, 1.0, 1.5),
    (0.5, 4.0, 1.0, 1.5),
    (30.0, 1.0, 1.0, 0.5),
    (0.01, 10.0, 5.0, 50.0),
]


def sample(run: TravelProfile, n: int = 200_001):
    t = np.linspace(0.0, run.duration, n)
    return t, *run.state(t)


@pytest.mark.parametrize(("H", "v", "a", "j"), CASES)
def test_limits_and_end_position(H, v, a, j):
    run = TravelProfile(H, v, a, j, start=3.0, dwell=0.25)
    t, z, vel, acc, jerk = sample(run)
    assert z[0] == pytest.approx(3.0, abs=1e-12)
    assert z[-1] == pytest.approx(3.0 + H, rel=1e-12, abs=1e-12)
    assert vel.max() <= v * (1 + 1e-12)
    assert vel.min() >= -1e-12
    assert np.abs(acc).max() <= a * (1 + 1e-12)
    assert np.abs(jerk).max() <= j * (1 + 1e-12)
    assert vel.max() == pytest.approx(run.peak_speed, rel=1e-6)
    assert np.abs(acc).max() == pytest.approx(run.peak_acceleration, rel=1e-4)  # sampled peak
    assert np.all(np.diff(z) >= -1e-15)  # never moves backwards


def test_full_profile_time_formula():
    H, v, a, j = 60.0, 4.0, 1.0, 1.5
    run = TravelProfile(H, v, a, j)
    assert run.motion_time == pytest.approx(H / v + v / a + a / j, rel=1e-14)
    acc, cruise, dec = run.phases
    assert acc.duration == pytest.approx(v / a + a / j)
    assert cruise.duration == pytest.approx(H / v - v / a - a / j)
    assert dec.duration == pytest.approx(acc.duration)


def test_short_run_reaching_acceleration_but_not_speed():
    H, v, a, j = 2.0, 4.0, 1.0, 1.5
    run = TravelProfile(H, v, a, j)
    vp = run.peak_speed
    assert vp < v
    assert run.peak_acceleration == a
    # H = v_p (v_p/a + a/j) when the rated acceleration is reached
    assert vp * (vp / a + a / j) == pytest.approx(H, rel=1e-12)
    assert run.constant_speed.duration == 0.0


def test_short_run_reaching_neither():
    H, v, a, j = 0.5, 4.0, 1.0, 1.5
    run = TravelProfile(H, v, a, j)
    vp, ap = run.peak_speed, run.peak_acceleration
    assert ap < a
    assert ap == pytest.approx(np.sqrt(vp * j))
    assert 2 * vp**1.5 / np.sqrt(j) == pytest.approx(H, rel=1e-12)
    assert run.motion_time == pytest.approx(4 * np.sqrt(vp / j))


def test_rated_speed_below_a_squared_over_j():
    run = TravelProfile(30.0, 1.0, 1.0, 0.5)  # v·j < a²: the rated acceleration is never reached
    assert run.peak_speed == 1.0
    assert run.peak_acceleration == pytest.approx(np.sqrt(0.5))


@pytest.mark.parametrize(("H", "v", "a", "j"), CASES[:4])
def test_finite_differences(H, v, a, j):
    run = TravelProfile(H, v, a, j, direction=-1, dwell=0.1)
    knots = run._segments[0]
    t = np.linspace(0.0, run.duration, 4001)
    t = t[np.min(np.abs(t[:, None] - knots[None, :]), axis=1) > 2e-3]
    h = 1e-4
    zp, vp, ap, _ = run.state(t + h)
    zm, vm, am, _ = run.state(t - h)
    _, v0, a0, j0 = run.state(t)
    np.testing.assert_allclose((zp - zm) / (2 * h), v0, atol=1e-7)
    np.testing.assert_allclose((vp - vm) / (2 * h), a0, atol=1e-7)
    np.testing.assert_allclose((ap - am) / (2 * h), j0, atol=1e-7)


def test_continuity_at_segment_boundaries():
    run = TravelProfile(60.0)
    knots = run._segments[0]
    eps = 1e-9
    below = np.array(run.state(knots - eps))[:3]
    above = np.array(run.state(knots + eps))[:3]
    np.testing.assert_allclose(below, above, atol=1e-7)


@pytest.mark.parametrize(("H", "v", "a", "j"), CASES)
def test_compiled_state_equals_its_numpy_twin(H, v, a, j):
    """The compiled profile against the numpy expressions: times out of order, outside the
    run, on the knots, NaN, in a 2-D array."""
    run = TravelProfile(H, speed=v, acceleration=a, jerk=j, dwell=0.5)
    rng = np.random.default_rng(7)
    t = np.concatenate([rng.uniform(-1.0, run.duration + 1.0, 5000), run._segments[0], [np.nan]])
    got, want = run.state(t.reshape(-1, 1)), run._state_numpy(t)
    for g, w in zip(got, want, strict=True):
        assert g.shape == (t.size, 1)
        np.testing.assert_allclose(g[:, 0], w, rtol=1e-14, atol=1e-14 * max(H, 1.0))
    assert np.isnan(got[0][-1, 0]) and np.isnan(got[1][-1, 0]) and got[2][-1, 0] == 0.0


def test_direction_down_and_phases_contiguous():
    run = TravelProfile(20.0, direction=-1, start=100.0, dwell=1.0)
    assert run.end == 80.0
    assert run.position(run.duration) == pytest.approx(80.0)
    assert run.velocity(run.duration / 2) == pytest.approx(-4.0)
    p = run.phases
    assert p[0].start == 1.0 and p[0].end == p[1].start and p[1].end == p[2].start
    assert p[2].end == pytest.approx(run.t_stop)
    assert run.z_range == (80.0, 100.0)


def test_at_rest_outside_the_motion():
    run = TravelProfile(10.0, dwell=2.0)
    z, v, a, j = run.state([-1.0, 0.5, run.duration + 3.0])
    np.testing.assert_allclose(z, [0.0, 0.0, 10.0], atol=1e-12)
    np.testing.assert_allclose(np.concatenate([v, a, j]), 0.0, atol=1e-12)


def test_from_params_defaults():
    run = TravelProfile.from_params(default_params().travel)
    assert (run.speed, run.acceleration, run.jerk, run.height) == (4.0, 1.0, 1.5, 60.0)
    assert run.times(100.0)[-1] == pytest.approx(run.duration, abs=0.01)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"height": 0.0}, "travel.height"),
        ({"height": 600.0}, "travel.height"),
        ({"height": 10.0, "speed": 12.0}, "travel.speed"),
        ({"height": 10.0, "jerk": -1.0}, "travel.jerk"),
        ({"height": 10.0, "direction": 2}, "travel.direction"),
    ],
)
def test_bad_input_one_line(kwargs, field):
    with pytest.raises(ConfigError, match=field) as exc:
        TravelProfile(**kwargs)
    assert "\n" not in str(exc.value)
