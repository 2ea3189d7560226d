"""Compiled engine: physics checks (rest, symmetry, energy, equilibrium, linear model)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest
import scipy.linalg

from magguide.control.law import StateFeedback
from magguide.model.carbody import Load, load_weight_force, mass_matrix
from magguide.model.linear import car_model
from magguide.model.magnet import linearize
from magguide.sim.engine import (
    ACCUMULATORS,
    Engine,
    LinearController,
    SensorChain,
    StepGrid,
    mass_segments,
    plant_model,
    stage_times,
)
from magguide.sim.reference import ReferenceModel
from magguide.sim.scenarios import ForceSpec, LoadSpec, Scenario
from magguide.sim.simulation import prepare, run_setup


def _push(point=(0.0, 0.0, 0.0), direction=(1.0, 0.0, 0.0), magnitude=200.0, **kw):
    return ForceSpec(point, direction, magnitude, "pulse", start=0.05, duration=0.1, **kw)


def _run(scenario, controller="continuous", **kw):
    return run_setup(prepare(scenario, controller=controller, **kw))


def test_at_rest_without_input_stays_at_rest():
    for controller in ("continuous", "digital"):
        res = _run(Scenario("rest", 0.3), controller)
        assert np.max(np.abs(res.q)) < 1e-15
        assert np.max(np.abs(res.currents)) < 1e-9
        assert not res.events


def test_quantised_sensors_keep_a_car_at_rest_exactly():
    # below half a quantum the controller is blind and the open-loop unstable car would
    # amplify any rounding asymmetry (e^{30 t}); opposed forces must cancel exactly
    setup = prepare(Scenario("rest", 3.0), controller="digital")
    e, ny = setup.engine, setup.engine.plant.n_measurements
    quant = np.r_[np.full(6, 1e-7), np.zeros(6), np.full(6, 0.2)]
    sensors = SensorChain(np.zeros(ny), np.zeros(ny), quant)
    raw = Engine(e.plant, e.controller, e.segments, e.inputs, sensors).run(setup.grid)
    assert np.abs(raw.rows[:, :12]).max() < 1e-15
    dX = e.derivative(e.initial_state())
    nm = e.plant.n_magnets
    assert np.abs(dX[:12]).max() == 0.0  # no force, no motion at the working point
    # the flux rates are a rounding residual of Θ(Φ0) = 0 (fused multiply-adds), the same
    # in every magnet, so they cannot unbalance the car
    flux_rate = dX[12 : 12 + nm]
    assert np.abs(flux_rate).max() < 1e-12 * e.plant.flux0
    assert np.all(flux_rate == flux_rate[0])


def test_force_at_O_along_x_moves_only_x():
    res = _run(Scenario("push", 0.4, forces=(_push(),)))
    x = res.coordinate("x")
    assert x.max() > 1e-5
    others = np.abs(res.q[:, 1:]).max()
    assert others < 1e-12 * np.abs(x).max() + 1e-18


def test_mirror_image_loads_give_mirror_image_responses():
    # mirror at the xz-plane: y, α, γ, φ change sign, x and β do not. Exact in the linear
    # model; the gap sensors sit on each pair's positive magnet only, so the mirror image
    # of a measured gap is the unmeasured one, equal only to first order: the asymmetry
    # must be second order (relative size ∝ the load) and small
    def run(mass, y):
        sc = Scenario("m", 0.6, loads=(LoadSpec(mass, position=(0.3, y), start=0.05),))
        return _run(sc, "digital").q

    mirror = np.array([1, -1, -1, 1, -1, -1])
    first_order = [0, 2, 3, 4, 5]
    rel = {}
    for mass in (20.0, 200.0):
        qa, qb = run(mass, 0.2), run(mass, -0.2)
        scale = np.abs(qa).max(axis=0)
        rel[mass] = (np.abs(qb - qa * mirror).max(axis=0) / scale)[first_order]
    assert np.all(rel[20.0] < 1e-4)
    assert np.all(rel[200.0] < 1e-3)
    assert rel[200.0][3] / rel[20.0][3] == pytest.approx(10.0, rel=0.1)  # γ: second order


def _energy_terms(setup, res):
    """Stored energy (kinetic + torsion + magnetic field) and the accumulated energy flows."""
    seg = setup.engine.segments
    M = seg.M[-1]
    Ks = setup.engine.plant.Ks
    mag = setup.engine.plant.magnet
    kinetic = 0.5 * np.einsum("ni,ij,nj->n", res.qd, M, res.qd)
    torsion = 0.5 * np.einsum("ni,ij,nj->n", res.q, Ks, res.q)
    # W(Φ, δ) = ½ Rm(δ) Φ² − Θ_PM Φ: ∂W/∂Φ = Θ, ∂W/∂δ = F (docs/model.md §3)
    field = np.sum(0.5 * mag.reluctance(res.gaps) * res.flux**2 - mag.magnet_mmf * res.flux, 1)
    stored = kinetic + torsion + field
    E = {name: res.energy[:, k] for k, name in enumerate(ACCUMULATORS)}
    flows = (
        E["electrical_input"]
        - E["coil_loss"]
        + E["external_work"]
        - E["structural_dissipation"]
        + E["contact_work"]
        - E["gyroscopic_work"]
        + E["rail_work"]
    )
    return stored - stored[0], flows


def test_energy_balance_wall_impact():
    setup = prepare("wall-impact", controller="continuous", duration=0.6)
    res = run_setup(setup)
    stored, flows = _energy_terms(setup, res)
    scale = np.max(np.abs(res.energy[:, :3]))
    assert scale > 1.0
    assert np.max(np.abs(stored - flows)) < 1e-8 * scale


def test_energy_balance_with_backup_contacts_and_saturation():
    force = ForceSpec((0.7, 0.3, -0.1), (1, 0, 0), 5000.0, "pulse", start=0.05, duration=0.2)
    setup = prepare(Scenario("overload", 0.4, forces=(force,)), controller="digital")
    res = run_setup(setup)
    kinds = {e.kind for e in res.events}
    assert {"touchdown", "voltage_saturation", "current_limit"} <= kinds
    stored, flows = _energy_terms(setup, res)
    work = np.abs(res.energy[-1, ACCUMULATORS.index("contact_work")])
    assert work > 0.01
    # RK4 across the contacts' kinks: 2e-4 J of 320 J; a wrong sign would be ~10 J
    assert np.max(np.abs(stored - flows)) < 5e-6 * np.max(np.abs(res.energy[:, :3]))


def test_static_equilibrium_equals_linear_force_balance(params, topology):
    # with integral action q → 0; at s = 0 the pair forces are exactly F_Θ·Θd, so the
    # steady differential linkages balance the load's weight moments: Jᵀ F_Θ Θd = −Q_w
    spec = LoadSpec(630.0, floor_fraction=(0.125, 0.125), start=0.02)
    res = _run(Scenario("hold", 3.0, loads=(spec,)), "continuous")
    load = spec.resolve(params.geometry)
    theta_d = (res.currents[-1] * params.coil.turns) @ topology.pair_matrix.T
    expected = np.linalg.solve(topology.J.T, -load_weight_force(load)) / linearize(params).F_theta
    assert np.max(np.abs(res.q[-1])) < 1e-8
    assert np.allclose(theta_d, expected, rtol=1e-4, atol=1e-6 * np.abs(expected).max())


def test_small_signal_response_matches_the_linear_car_model(params, topology):
    # the full linearised car of magguide.model.linear (built magnet by magnet) closed with the
    # same controller matrices; a 2 N push keeps the nonlinearity below 1e-3
    force = ForceSpec((0.7, 0.3, -0.1), (1.0, 0.0, 0.0), 2.0, "step", start=0.0)
    setup = prepare(Scenario("small", 0.3, forces=(force,)), controller="continuous")
    res = run_setup(setup)
    car = car_model(params)
    ctrl = setup.engine.controller
    A, B = np.asarray(car.system.A), np.asarray(car.system.B)
    nm = car.n_magnets
    J, S = topology.J, topology.pair_matrix
    # measurement y = (J q, J q̇, S ΔΘ) and controller states z
    Cy = np.zeros((18, 12 + nm))
    Cy[:6, :6] = J
    Cy[6:12, 6:12] = J
    Cy[12:, 12:] = S
    n = 12 + nm
    Acl = np.zeros((n + 6, n + 6))
    Acl[:n, :n] = A + B @ S.T @ ctrl.Dc @ Cy
    Acl[:n, n:] = B @ S.T @ ctrl.Cc
    Acl[n:, :n] = ctrl.Bc @ Cy
    Acl[n:, n:] = ctrl.Ac
    Bq = np.zeros((n + 6, 6))
    Bq[6:12] = np.linalg.inv(car.M)
    u = force.generalized() * 2.0
    # step response x(t) = A⁻¹(e^{At} − I) B u, evaluated exactly
    t = res.time
    lin = np.array(
        [np.linalg.solve(Acl, (scipy.linalg.expm(Acl * ti) - np.eye(n + 6)) @ Bq @ u) for ti in t]
    )
    q_lin = lin[:, :6]
    scale = np.abs(q_lin).max(axis=0)
    assert scale[0] > 1e-7
    err = np.abs(res.q - q_lin).max(axis=0)
    assert np.all(err[[0, 3, 4, 5]] < 2e-3 * scale[[0, 3, 4, 5]])


def test_load_join_conserves_generalized_momentum(params):
    seg = mass_segments(params, [(100, Load(630.0, (0.2, 0.15, -1.3)))])
    qd = np.random.default_rng(3).normal(size=6)
    assert np.allclose(seg.M[1] @ (seg.jump[1] @ qd), seg.M[0] @ qd)
    assert np.allclose(seg.M[1], mass_matrix(params, [Load(630.0, (0.2, 0.15, -1.3))]))


def test_kernel_rhs_equals_numpy_reference_at_random_states():
    # large angles, contacts, saturated amplifiers, offset loads aboard
    for controller in ("continuous", "digital"):
        setup = prepare("eccentric-load", controller=controller)
        ref = ReferenceModel(setup)
        ref.seg = 1
        rng = np.random.default_rng(7)
        for _ in range(3):
            X = ref.initial_state()
            X[:6] = rng.normal(scale=1e-3, size=6)
            X[6:12] = rng.normal(scale=0.05, size=6)
            X[12:24] *= 1 + rng.normal(scale=0.3, size=12)
            if controller == "continuous":
                X[24:30] = rng.normal(scale=1e-4, size=6)
            U = rng.normal(scale=30.0, size=6)
            dk = setup.engine.derivative(X, t=0.5, pair_voltages=U, segment=1)
            dr = ref.rhs(0.5, X, U)
            assert np.allclose(dk, dr, rtol=1e-10, atol=1e-12 * np.abs(dr).max())


@dataclass(frozen=True)
class _Bump:
    """Test input: the +x face of P1 moves by a smooth bump of 0.2 mm (rail offset d)."""

    base: object
    magnet: int = 0

    def generalized_force(self, t):
        return self.base.generalized_force(t)

    def rail_offsets(self, t):
        d = np.zeros(t.shape + (12,))
        dd = np.zeros(t.shape + (12,))
        w = 2 * np.pi * 5.0
        on = (t > 0.05) & (t < 0.05 + 2 * np.pi / w)
        d[..., self.magnet] = np.where(on, 1e-4 * (1 - np.cos(w * (t - 0.05))), 0.0)
        dd[..., self.magnet] = np.where(on, 1e-4 * w * np.sin(w * (t - 0.05)), 0.0)
        return d, dd


def test_rail_offset_input_reaches_the_gap_and_matches_the_reference():
    setup = prepare(Scenario("bump", 0.4), controller="continuous")
    engine = Engine(
        setup.engine.plant, setup.engine.controller, setup.engine.segments, _Bump(setup.inputs)
    )
    raw = engine.run(setup.grid)
    gaps = raw.rows[:, raw.layout["gap"]]
    assert np.abs(gaps[:, 0] - 3e-3).max() > 1e-5
    rng = np.random.default_rng(0)
    X = engine.initial_state()
    X[:6] = rng.normal(scale=1e-4, size=6)
    X[6:12] = rng.normal(scale=1e-2, size=6)
    ref = ReferenceModel(replace(setup, engine=engine, inputs=engine.inputs))
    t = 0.1
    dk = engine.derivative(X, t=t)
    dr = ref.rhs(t, X)
    assert np.allclose(dk, dr, rtol=1e-10, atol=1e-12 * np.abs(dr).max())
    assert abs(dk[-1]) > 0  # rail work accumulates F·ḋ


def test_zero_noise_changes_nothing_and_noise_is_seeded():
    setup = prepare("wall-impact", controller="digital", duration=0.4)
    e, ny = setup.engine, setup.engine.plant.n_measurements

    def run(sensors, chunk=None):
        eng = Engine(e.plant, e.controller, e.segments, e.inputs, sensors)
        return eng.run(setup.grid, chunk_steps=chunk).rows

    ideal = run(None)
    zero = SensorChain(np.zeros(ny), np.zeros(ny), np.zeros(ny), seed=5)
    gap_noise = np.r_[np.full(6, 2e-6), np.zeros(12)]
    noisy = SensorChain(gap_noise, np.zeros(ny), np.zeros(ny), seed=5)
    assert np.array_equal(run(zero), ideal)
    a, b = run(noisy), run(noisy, chunk=700)
    assert np.array_equal(a, b)  # same seed, other chunking: the same noise sequence
    other = run(SensorChain(gap_noise, np.zeros(ny), np.zeros(ny), seed=6))
    assert not np.array_equal(a, other)
    diff = np.abs(a[:, :6] - ideal[:, :6]).max()
    assert 1e-9 < diff < 1e-4
    # a precomputed noise array is added sample by sample: the same draws give the same run
    n = setup.grid.n_steps // setup.grid.substeps + 1
    drawn = np.random.default_rng(5).standard_normal((n, ny)) * gap_noise
    given = SensorChain(np.zeros(ny), np.zeros(ny), np.zeros(ny), samples=drawn)
    assert np.array_equal(run(given, chunk=300), a)


def test_inputs_made_on_a_second_thread_give_the_same_run(monkeypatch):
    """Engine.run(overlap=True) makes each chunk's inputs (here sensor noise with bias and
    drift, composed into the two alternating work arrays) while the kernel runs the chunk
    before: the kernel is handed the same inputs, to the bit, and the run is the one made
    in turn (to 1e-12: the kernel's last bits may depend on where its arrays lie, see
    tests/sweep/test_evaluate.py), also when it stops early."""
    import magguide.sim.engine as engine_module

    setup = prepare("wall-impact", controller="digital", duration=0.4)
    e, ny = setup.engine, setup.engine.plant.n_measurements
    rms = np.r_[np.full(6, 2e-6), np.zeros(6), np.full(6, 0.01)]
    chain = SensorChain(rms, np.zeros(ny), np.zeros(ny), seed=3, bias=np.full(ny, 1e-6),
                        drift=np.r_[np.zeros(12), np.full(6, 1e-3)])  # fmt: skip
    eng = Engine(e.plant, e.controller, e.segments, e.inputs, chain)
    assert eng._heavy_inputs() == (len(__import__("os").sched_getaffinity(0)) > 1)
    kernel = engine_module.run_chunk_digital
    seen: list[np.ndarray] = []

    def recording(model, state, work, inputs, out):
        seen.append(inputs.noise.copy())
        return kernel(model, state, work, inputs, out)

    monkeypatch.setattr(engine_module, "run_chunk_digital", recording)
    runs, noise = [], []
    for ov in (True, False, True):
        seen.clear()
        runs.append(eng.run(setup.grid, chunk_steps=300, overlap=ov))
        noise.append(list(seen))
    assert len(noise[0]) == 14  # 4000 steps in chunks of 300
    for n in noise[1:]:
        assert len(n) == len(noise[0])
        assert all(np.array_equal(a, b) for a, b in zip(n, noise[0], strict=True))
    for r in runs[1:]:
        np.testing.assert_allclose(r.rows, runs[0].rows, rtol=1e-12, atol=1e-18)
        assert r.events == runs[0].events
    ideal = Engine(e.plant, e.controller, e.segments, e.inputs).run(setup.grid)
    assert 1e-9 < np.abs(runs[0].rows[:, :6] - ideal.rows[:, :6]).max() < 1e-4
    # a run that stops early (the gap closes) leaves the prefetched chunk unused
    force = ForceSpec((0.0, 0.0, 0.0), (1, 0, 0), 2e5, "step", start=0.01)
    crash = prepare(Scenario("crash", 0.3, forces=(force,)), controller="digital")
    c = crash.engine
    eng = Engine(c.plant, c.controller, c.segments, c.inputs, chain)
    stops = [eng.run(crash.grid, chunk_steps=200, overlap=ov) for ov in (True, False)]
    assert stops[0].stop_time is not None and stops[0].stop_time < 0.3
    assert stops[0].stop_time == stops[1].stop_time
    np.testing.assert_allclose(stops[0].rows, stops[1].rows, rtol=1e-12, atol=1e-18)


def test_quantisation_and_filter_act_on_the_measurement():
    setup = prepare("wall-impact", controller="digital", duration=0.4)
    e, ny = setup.engine, setup.engine.plant.n_measurements
    ideal = run_setup(setup).q
    T = setup.grid.sample_time
    for sensors in (
        SensorChain(np.zeros(ny), np.zeros(ny), np.r_[np.full(6, 1e-6), np.zeros(12)]),
        SensorChain(
            np.zeros(ny), np.full(ny, SensorChain.filter_from_bandwidth(2e3, T)), np.zeros(ny)
        ),
    ):
        q = (
            Engine(e.plant, e.controller, e.segments, e.inputs, sensors)
            .run(setup.grid)
            .rows[:, :6]
        )
        d = np.abs(q - ideal).max()
        assert 1e-9 < d < 0.2 * np.abs(ideal).max()


def test_divergence_stops_the_run_without_nan():
    # an absurd force drives the car through its backup guides: the run stops and reports
    force = ForceSpec((0.0, 0.0, 0.0), (1, 0, 0), 2e5, "step", start=0.01)
    res = _run(Scenario("crash", 0.3, forces=(force,)), "digital")
    assert not res.completed
    assert res.events[-1].kind == "divergence"
    for a in (res.q, res.gaps, res.currents, res.voltages):
        assert np.all(np.isfinite(a))
    assert res.time[-1] < 0.3
    m = res.metrics()
    assert m.touchdown and not m.completed


def test_grid_and_stage_times():
    g = StepGrid.build(1e-4, 1e-4, 2000.0, 1.0)
    assert (g.step, g.substeps, g.output_every, g.n_steps, g.n_rows) == (1e-4, 1, 5, 10000, 2001)
    g2 = StepGrid.build(1e-4, 3e-5, 2000.0, 0.1)
    assert g2.substeps == 4 and g2.step == pytest.approx(2.5e-5)
    ts = stage_times(2000, 1, 1e-4)
    # a pulse starting at 0.2 s is on in step 2000 from its start, not at the end of 1999
    f = ForceSpec((0, 0, 0), (1, 0, 0), 1.0, "pulse", start=0.2, duration=0.1)
    assert f.value(ts).tolist() == [[1.0, 1.0, 1.0]]
    assert f.value(stage_times(1999, 1, 1e-4)).tolist() == [[0.0, 0.0, 0.0]]


def test_controller_matrices_reproduce_the_state_feedback(topology):
    rng = np.random.default_rng(2)
    K = rng.uniform(1, 2, size=(6, 4)) * [1e5, 1e4, 3e2, 1e-3]
    fb = StateFeedback(K)
    ctrl = LinearController.from_feedback(fb, topology)
    z, q, qd, th = (rng.normal(size=6) for _ in range(4))
    y = np.concatenate([topology.J @ q, topology.J @ qd, topology.J @ th])
    U = ctrl.Cc @ z + ctrl.Dc @ y
    assert np.allclose(U, topology.J @ fb.output(z, q, qd, th))
    assert np.allclose(ctrl.Bc @ y, q)  # ż = q̃
    # digital with one sample of delay: the output is the held previous value
    fbd = StateFeedback(np.c_[K, rng.uniform(size=6)], sample_rate=1e4, delay=True)
    cd = LinearController.from_feedback(fbd, topology)
    xc = np.r_[z, rng.normal(size=6)]
    assert np.allclose(cd.Cc @ xc + cd.Dc @ y, topology.J @ xc[6:])
    nxt = cd.Ac @ xc + cd.Bc @ y
    assert np.allclose(nxt[6:], fbd.output(z, q, qd, th, xc[6:]))
    assert np.allclose(nxt[:6], z + 1e-4 * q)


def test_plant_model_arrays(params, topology):
    p = plant_model(params, topology)
    geo, mag, pairs, snz = p.packed
    assert p.n_magnets == 12 and p.points.shape == (4, 3)
    assert geo.shape == (4 + 8, 4)  # 4 points, 8 axes (x and y at each package)
    assert pairs.shape == (6, 2) and snz.shape == (1, 4)
    assert p.flux0 == pytest.approx(linearize(params).Phi0)


def test_actuator_order_does_not_matter(params, topology):
    # the kernel's loops follow an index built from the layout: a shuffled actuator list
    # gives the same motion and the same per-magnet values, permuted
    from magguide.model.topology import Topology

    order = np.random.default_rng(11).permutation(topology.n_actuators)
    shuffled = Topology(tuple(topology.actuators[k] for k in order))
    setup = prepare("wall-impact", controller="digital", duration=0.4)
    e = setup.engine
    fb = setup.feedback
    eng = Engine(
        plant_model(params, shuffled),
        LinearController.from_feedback(fb, shuffled),
        e.segments,
        e.inputs,
    )
    raw_a = e.run(setup.grid)
    raw_b = eng.run(setup.grid)
    La, Lb = raw_a.layout, raw_b.layout
    assert np.allclose(raw_b.rows[:, :12], raw_a.rows[:, :12], rtol=0, atol=1e-15)
    gaps_a = raw_a.rows[:, La["gap"]][:, order]
    assert np.allclose(raw_b.rows[:, Lb["gap"]], gaps_a, rtol=0, atol=1e-15)


def test_small_angle_sine_and_cosine_are_exact_to_rounding():
    import math

    from magguide.sim._kernels import _sincos

    for x in np.r_[np.linspace(-0.06, 0.06, 2001), 0.3, -1.0]:
        s, c = _sincos(float(x))
        assert abs(s - math.sin(x)) <= 1e-17 and abs(c - math.cos(x)) <= 2e-16
