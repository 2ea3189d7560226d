"""Margins and the MIMO closed loop of the full car."""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import pytest

from magguide.control.analysis import (
    frequency_response,
    loop_transfer,
    mimo_closed_loop,
)
from magguide.control.design import design_controller, match_poles
from magguide.model.carbody import Load
from magguide.model.linear import common_mode_pole
from magguide.model.topology import COORDINATES


@pytest.fixture(scope="module")
def designs():
    return {
        "paper": design_controller(),
        "paper_10k": design_controller(sample_rate=10e3),
        "paper_10k_delay": design_controller(sample_rate=10e3, delay=True),
        "lqr": design_controller(method="lqr"),
        "lqr_10k": design_controller(method="lqr", sample_rate=10e3),
    }


def closed_loop_eigs(cd, k):
    A = np.asarray(cd.model.A) - k * np.asarray(cd.model.B) @ cd.gains[None, :]
    return np.linalg.eigvals(A)


def is_stable(cd, k):
    e = closed_loop_eigs(cd, k)
    return bool(np.all(np.abs(e) < 1)) if cd.digital else bool(np.all(e.real < 0))


@pytest.mark.parametrize("coord", COORDINATES)
def test_margins_match_python_control(designs, coord):
    cd = designs["paper"][coord]
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(loop_transfer(cd.model, cd.gains))
    m = cd.margins
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-6)
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-6)
    if np.isfinite(gm):
        assert m.gain_margin == pytest.approx(gm, rel=1e-6)
        assert m.phase_crossover == pytest.approx(wpc, rel=1e-6)
    else:
        assert m.gain_margin == np.inf


@pytest.mark.parametrize("name", ["paper", "paper_10k", "lqr", "lqr_10k"])
def test_gain_margins_are_stability_boundaries(designs, name):
    """Scaling the loop gain just inside/outside the reported margins (un)stabilises it."""
    for cd in designs[name].coordinates:
        m = cd.margins
        assert is_stable(cd, 1.0)
        if m.gain_margin_lower > 0:
            assert is_stable(cd, m.gain_margin_lower * 1.001)
            assert not is_stable(cd, m.gain_margin_lower * 0.999)
        if np.isfinite(m.gain_margin_upper):
            assert is_stable(cd, m.gain_margin_upper * 0.999)
            assert not is_stable(cd, m.gain_margin_upper * 1.001)


def test_phase_margin_at_unit_gain(designs):
    for cd in designs["paper_10k"].coordinates:
        m = cd.margins
        L = frequency_response(cd.loop_transfer, m.gain_crossover)[0]
        assert abs(L) == pytest.approx(1.0, rel=1e-8)
        assert 180 + np.degrees(np.angle(L)) == pytest.approx(m.phase_margin_deg, abs=1e-6)


@pytest.mark.parametrize("name", ["lqr", "lqr_10k"])
def test_lqr_margins(designs, name):
    for cd in designs[name].coordinates:
        m = cd.margins
        if name == "lqr":  # Kalman's guarantee: PM ≥ 60°, stable for gains in (1/2, ∞)
            assert m.phase_margin_deg >= 60.0
            assert m.gain_margin_lower <= 0.5 and m.gain_margin_upper == np.inf
            assert m.stability_margin >= 1.0 - 1e-9
        else:
            assert m.phase_margin_deg > 45.0 and m.gain_margin_upper > 5.0


def test_delay_design_has_delay_free_loop(designs):
    """With the delay's pole at z = 0 the loop transfer equals the delay-free one."""
    for a, b in zip(
        designs["paper_10k"].coordinates, designs["paper_10k_delay"].coordinates, strict=True
    ):
        w = np.geomspace(1, 3e4, 50)
        np.testing.assert_allclose(
            frequency_response(a.loop_transfer, w),
            frequency_response(b.loop_transfer, w),
            rtol=1e-6,
        )


def union(design):
    digital = design.sample_rate is not None
    per = [
        cd.closed_loop_poles_z if digital else cd.closed_loop_poles for cd in design.coordinates
    ]
    cm = common_mode_pole(design.params)
    if digital:
        cm = np.exp(cm / design.sample_rate)
    return np.concatenate([*per, np.full(6, cm)]), digital


@pytest.mark.parametrize("name", ["paper", "paper_10k", "paper_10k_delay", "lqr", "lqr_10k"])
def test_mimo_equals_union_of_dofs(designs, name):
    d = designs[name]
    r = mimo_closed_loop(d)
    want, digital = union(d)
    got = match_poles(r.poles_z if digital else r.poles, want)
    scale = np.maximum(np.abs(want), 1.0) if digital else np.abs(want)
    np.testing.assert_array_less(np.abs(got - want) / scale, 1e-6)
    assert r.stable


def test_mimo_offset_load_couples_but_stays_stable(designs):
    load = Load(630.0, (0.2, 0.15, designs["paper"].params.geometry.floor_height))
    for name in ("paper", "paper_10k", "lqr"):
        d = designs[name]
        r = mimo_closed_loop(d, [load])
        assert r.stable
        want, digital = union(d)
        got = match_poles(r.poles_z if digital else r.poles, want)
        assert np.max(np.abs(got - want)) > 1e-3  # the coordinates couple
        assert r.slowest_pole.real == max(p.real for p in r.poles if np.isfinite(p.real))


def test_mimo_unstable_detected(params):
    """A design for a much lighter car is not stable on the heavy real one."""
    light = params.with_overrides({"car": {"mass": 90.0, "inertia": [70.0, 73.0, 25.0]}})
    d = design_controller(
        light, method="poles", poles={c: [-5.0, -6.0, -7.0, -8.0] for c in COORDINATES}
    )
    heavy = dataclasses.replace(d, params=params)
    r = mimo_closed_loop(heavy)
    assert not r.stable and r.slowest_pole.real > 0


# -- the numpy-only closed loop of a sweep's per-case check -------------------------------------


@pytest.mark.parametrize(
    "loads", [(), (Load(640.0, (0.15, -0.1, -1.25)),), (Load(80.0, (0.0, 0.1, -1.25)),) * 2]
)
def test_car_matrices_are_car_model_exactly(params, topology, loads):
    from magguide.control.analysis import car_matrices
    from magguide.model.linear import car_model

    for p in (params, params.with_overrides({"magnet": {"temperature": 73.5}})):
        loads = tuple(dataclasses.replace(ld, position=(*ld.position[:2], p.geometry.floor_height))
                      for ld in loads)  # fmt: skip
        A, B = car_matrices(p, topology, loads)
        car = car_model(p, topology, loads).system
        assert np.array_equal(A, car.A) and np.array_equal(B, car.B)


@pytest.mark.parametrize("name", ["paper", "paper_10k", "paper_10k_delay", "lqr_10k", "zp"])
def test_mimo_stability_is_mimo_closed_loop_exactly(designs, params, topology, name):
    from magguide.control.analysis import mimo_stability
    from magguide.control.design import Design

    d = design_controller(sample_rate=10e3, zero_power=True) if name == "zp" else designs[name]
    load = Load(900.0, (-0.17, 0.14, params.geometry.floor_height))
    for p, loads in ((params, ()), (params.with_overrides({"magnet": {"temperature": -15.0}}),
                                    (load,))):  # fmt: skip
        fb = d.feedback
        plain = Design(
            method="given", sample_rate=fb.sample_rate, delay=fb.delay, coordinates=(),
            feedback=fb, params=p, topology=topology, loads=loads,
        )  # fmt: skip
        ref = mimo_closed_loop(plain, loads)
        stable, slowest = mimo_stability(fb, p, topology, loads)
        assert stable == ref.stable and slowest == ref.slowest_pole


def test_mimo_stability_sees_an_unstable_loop(designs, params, topology):
    from magguide.control.analysis import mimo_stability

    fb = designs["paper_10k"].feedback
    weak = dataclasses.replace(fb, gains=fb.gains * 0.05)
    stable, slowest = mimo_stability(weak, params, topology)
    assert not stable and slowest.real > 0
