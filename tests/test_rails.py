"""Rails: seeded profiles, tolerance, joints, gauge, CSV, per-guide gap offsets and signs."""

from __future__ import annotations

import numpy as np
import pytest

from magguide import default_params
from magguide.errors import ConfigError
from magguide.ride.rails import (
    CSV_COLUMNS,
    RailSet,
    face_map,
    gap_offsets,
    gap_offsets_at,
    read_rail_csv,
    write_rail_csv,
)
from magguide.ride.travel import TravelProfile


def rail_params(**kw):
    return default_params().with_overrides({"rails": kw}).rails


def test_same_seed_same_rails_different_seed_differs():
    rp = default_params().rails
    z = np.linspace(0.0, 60.0, 6001)
    a = RailSet.random(rp, -2.0, 62.0, seed=3).offsets(z)
    b = RailSet.random(rp, -2.0, 62.0, seed=3).offsets(z)
    c = RailSet.random(rp, -2.0, 62.0, seed=4).offsets(z)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-4
    # every face is its own realisation
    flat = a.reshape(6, -1)
    assert np.min(np.abs(np.corrcoef(flat))[np.triu_indices(6, 1)]) < 0.99


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_default_rails_within_installation_tolerance(seed):
    rails = RailSet.random(default_params().rails, -2.0, 62.0, seed=seed)
    worst = rails.tolerance_report(step=0.005)
    assert worst.max() <= 0.6e-3 * (1 + 1e-6)
    assert 0.0 < rails.straightness_scale <= 1.0
    assert worst.max() > 0.55e-3  # the scale is the largest that fits


def test_tolerance_off_keeps_the_full_amplitude():
    rp = rail_params(
        enforce_tolerance=False, joint_step=0.0, gauge_amplitude=0.0, thickness_amplitude=0.0
    )
    rails = RailSet.random(rp, 0.0, 60.0, seed=0)
    z = np.linspace(0.0, 60.0, 60001)
    e = rails.offsets(z)
    assert rails.straightness_scale == 1.0
    np.testing.assert_allclose(np.abs(e).max(axis=-1), 0.3e-3, rtol=1e-3)
    np.testing.assert_allclose(e[:, 0], e[:, 1])  # both blade sides move together


def test_impossible_tolerance_is_a_config_error():
    with pytest.raises(ConfigError, match="rails.tolerance") as exc:
        RailSet.random(rail_params(joint_step=1e-3), 0.0, 60.0)
    assert "\n" not in str(exc.value)


def test_straightness_power_inside_band():
    rp = rail_params(
        enforce_tolerance=False, joint_step=0.0, gauge_amplitude=0.0, thickness_amplitude=0.0
    )
    rails = RailSet.random(rp, 0.0, 400.0, seed=5)
    dz = 0.05
    z = np.arange(0.0, 400.0, dz)
    e = rails.offsets(z)[0, 0]
    k = np.fft.rfftfreq(z.size, dz)
    p = np.abs(np.fft.rfft(e * np.hanning(z.size))) ** 2
    inside = (k >= 0.09) & (k <= 1.1)
    assert p[inside].sum() / p.sum() > 0.98


def test_joint_steps():
    rp = rail_params(
        straightness_amplitude=0.0, thickness_amplitude=0.0, gauge_amplitude=0.0, joint_step=0.2e-3
    )
    rails = RailSet.random(rp, 0.0, 30.0, seed=1)
    w = rp.joint_transition
    for k in (5.0, 10.0, 15.0, 20.0, 25.0):
        before, after = (
            rails.offsets([k - w, k + w])[..., 0],
            rails.offsets([k - w, k + w])[..., 1],
        )
        step = after - before
        np.testing.assert_allclose(np.abs(step), 0.2e-3, rtol=1e-9)
        np.testing.assert_allclose(step[:, 0], step[:, 1])  # blade sides step together
    mid = rails.offsets(np.linspace(5.1, 9.9, 50))
    assert np.ptp(mid, axis=-1).max() < 1e-12  # flat between joints
    # the passage is smooth (C1): its slope is finite, at most 1.5·step/transition
    _, slope = rails.offsets_and_slopes(np.linspace(4.9, 5.1, 2001))
    assert np.abs(slope).max() <= 1.5 * 0.2e-3 / w + 1e-12


def test_thickness_and_gauge_components():
    rp = rail_params(straightness_amplitude=0.0, joint_step=0.0, enforce_tolerance=False)
    rails = RailSet.random(rp, 0.0, 200.0, seed=2)
    z = np.linspace(0.0, 200.0, 20001)
    e = rails.offsets(z)
    thickness = e[:, 0] - e[:, 1]
    np.testing.assert_allclose(np.abs(thickness).max(axis=-1), rp.thickness_amplitude, rtol=1e-3)
    gauge = rails.gauge(z, 1.3) - 1.3
    np.testing.assert_allclose(np.abs(gauge).max(), rp.gauge_amplitude, rtol=1e-3)
    np.testing.assert_allclose(e[0, 2], -e[1, 2])  # split over the two tips


def test_face_map_of_default_topology(topology):
    fm = face_map(topology)
    names = [a.name for a in topology.actuators]
    got = {
        n: (int(r), ("xp", "xn", "tip")[f], float(s))
        for n, r, f, s in zip(names, fm.rail, fm.face, fm.sign, strict=True)
    }
    assert got["P1+x"] == (0, "xn", 1.0)
    assert got["P1-x"] == (0, "xp", -1.0)
    assert got["P1+y"] == (0, "tip", 1.0)
    assert got["P2-y"] == (1, "tip", -1.0)
    assert got["P4+x"] == (1, "xn", 1.0)


def constant_rails(values):
    z = np.array([-50.0, 0.0, 50.0])
    return RailSet.from_samples(z, np.repeat(np.asarray(values, float)[:, None], 3, axis=1))


def test_gap_offset_signs(topology):
    # rail +b: xp face +1 mm (+x), xn face +2 mm, tip +3 mm (+y, away from the car);
    # rail -b: tip +4 mm (+y, towards the car)
    rails = constant_rails([1e-3, 2e-3, 3e-3, 0.0, 0.0, 4e-3])
    d, d_dot = gap_offsets_at(rails, topology, [0.0], [0.0])
    by_name = dict(zip([a.name for a in topology.actuators], d[0], strict=True))
    assert by_name["P1+x"] == pytest.approx(2e-3)  # xn face moved +x: away from the magnet
    assert by_name["P1-x"] == pytest.approx(-1e-3)  # xp face moved +x: towards it
    assert by_name["P1+y"] == pytest.approx(3e-3)  # tip moved away
    assert by_name["P2-y"] == pytest.approx(-4e-3)  # −b tip moved +y, towards the car
    assert np.all(d_dot == 0.0)


def test_gap_offsets_follow_the_package_height_and_rate(params, topology):
    run = TravelProfile(20.0, start=5.0, dwell=0.2)
    rails = RailSet.for_travel(params, run, topology)
    t = run.times(1000.0)
    g = gap_offsets(rails, topology, run, t)
    fm = face_map(topology)
    z = run.position(t)
    j = 0  # P1+x at the top package
    e = rails.offsets(z + fm.height[j])[fm.rail[j], fm.face[j]]
    np.testing.assert_allclose(g.d[:, j], fm.sign[j] * e)
    # ḋ against a central difference of d
    h = 1e-6
    dp = gap_offsets(rails, topology, run, t[1:-1] + h).d
    dm = gap_offsets(rails, topology, run, t[1:-1] - h).d
    np.testing.assert_allclose(g.d_dot[1:-1], (dp - dm) / (2 * h), atol=2e-6, rtol=1e-4)


def test_outside_the_covered_range_is_an_error(topology):
    rails = RailSet.flat(0.0, 10.0)
    with pytest.raises(ConfigError, match=r"cover z in \[0, 10\] m"):
        gap_offsets_at(rails, topology, [9.0], [0.0])  # the top package is at 10.4 m


def test_from_params_uses_simulation_seed():
    p = default_params()
    a = RailSet.from_params(p.with_overrides({"simulation": {"seed": 7}}), 0.0, 20.0)
    b = RailSet.random(p.rails, 0.0, 20.0, seed=7)
    z = np.linspace(0, 20, 101)
    np.testing.assert_array_equal(a.offsets(z), b.offsets(z))


def test_csv_round_trip(tmp_path):
    z = np.linspace(0.0, 10.0, 201)
    e = np.array([k * 1e-4 * np.sin(z + k) for k in range(1, 7)])
    path = write_rail_csv(tmp_path / "rails.csv", z, e)
    p = default_params().with_overrides({"rails": {"csv": str(path)}})
    rails = RailSet.from_params(p, 0.0, 10.0)
    got = rails.offsets(z).reshape(6, -1)
    np.testing.assert_allclose(got, e, atol=1e-15)
    zz = np.linspace(0.0, 10.0, 1001)  # PCHIP between samples: close to the smooth curve
    ref = np.array([k * 1e-4 * np.sin(zz + k) for k in range(1, 7)])
    np.testing.assert_allclose(rails.offsets(zz).reshape(6, -1), ref, atol=2e-7)
    with pytest.raises(ConfigError, match="cover"):
        RailSet.from_params(p, 0.0, 11.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (None, "not found"),
        ("", "empty rail profile"),
        ("z,pos_xp\n0,0\n", "missing column 'pos_xn'"),
        ("z," + ",".join(CSV_COLUMNS) + ",extra\n", "unknown column 'extra'"),
        ("z," + ",".join(CSV_COLUMNS) + "\n0,0,0,0,0,0,0\n1,0,0,x,0,0,0\n", r"rails.csv:3: not a"),
        ("z," + ",".join(CSV_COLUMNS) + "\n0,0,0,0,0,0,0\n0,0,0,0,0,0,0\n", "strictly increase"),
        ("z," + ",".join(CSV_COLUMNS) + "\n0,0,0,0,0,0,0\n", "at least 2 data rows"),
        ("z," + ",".join(CSV_COLUMNS) + "\n0,0,0,0,0,0,0\n1,0,0\n", "3 values, expected 7"),
        ("z," + ",".join(CSV_COLUMNS) + "\n0,0,0,0,0,0,0\n1,0,0,0,nan,0,0\n", "finite"),
    ],
)
def test_bad_csv_files(tmp_path, text, message):
    path = tmp_path / "rails.csv"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigError, match=message) as exc:
        RailSet.from_csv(path)
    assert "\n" not in str(exc.value)
    assert "rails.csv" in str(exc.value)


def test_vectorised_over_long_rails():
    rails = RailSet.random(default_params().rails, 0.0, 60.0, seed=0)
    z = np.arange(0.0, 60.0, 1e-3)  # 60 m at mm resolution
    e, de = rails.offsets_and_slopes(z)
    assert e.shape == (2, 3, z.size) and np.all(np.isfinite(de))


def test_a_missing_or_unreadable_rail_file_is_one_config_error_line(tmp_path):
    with pytest.raises(ConfigError) as info:
        read_rail_csv(tmp_path / "none.csv")
    assert str(info.value) == f"{tmp_path / 'none.csv'}: rail profile file not found"
    with pytest.raises(ConfigError) as info:
        read_rail_csv(tmp_path)  # a folder
    assert str(info.value).startswith(f"{tmp_path}: cannot read rail profile file: [Errno ")
