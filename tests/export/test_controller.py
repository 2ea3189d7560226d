"""The exported controller is the simulation's: stepper against the engine, StateSpace
against the stepper and the full linearised car."""

from __future__ import annotations

import numpy as np
import pytest
from export_helpers import bench_measurements, sensor_chain_readings

import magguide
from magguide.control.design import design_controller, match_poles
from magguide.control.observer import (
    design_observers,
    mimo_observer_closed_loop,
    observer_compensator,
    sensor_model,
)
from magguide.errors import ConfigError, DesignError
from magguide.export import ControllerStepper, digital_controller
from magguide.export.cosim import engine_setup
from magguide.model.linear import car_model, discretize_plant
from magguide.model.sensors import SensorChain
from magguide.sim.scenarios import ForceSpec, Scenario
from magguide.sim.simulation import prepare, run_setup

EVERY_SAMPLE = {"simulation": {"output_rate": 10000.0}}  # one output row per sample
OVERLOAD = Scenario(
    "overload",
    0.6,
    forces=(ForceSpec((0.7, 0.3, -0.1), (1, 0, 0), 5000.0, "pulse", start=0.1, duration=0.2),),
)


def _replay(setup, res, ctrl, Y=None):
    """Stepper outputs for the measurements of every row, and the engine's commands."""
    Y = bench_measurements(setup, res, ctrl) if Y is None else Y
    u = ControllerStepper(ctrl).run(Y)
    engine_cmd = ctrl.amplifier.clip(res.pair_voltages @ setup.topology.pair_matrix)
    return u, engine_cmd


@pytest.mark.parametrize("scenario", ["wall-impact", OVERLOAD], ids=["wall-impact", "overload"])
def test_stepper_applies_what_the_engine_applied(scenario, controllers):
    p = magguide.default_params().with_overrides(EVERY_SAMPLE)
    setup = prepare(scenario, params=p)
    res = run_setup(setup)
    ctrl = controllers["ideal"]
    u, engine_cmd = _replay(setup, res, ctrl)
    scale = np.abs(engine_cmd).max()
    assert np.abs(u - engine_cmd).max() <= 1e-12 * scale
    # what the amplifiers delivered at each sample: the Results' voltages
    delivered = ctrl.amplifier.deliver(u, res.currents)
    assert np.abs(delivered - res.voltages).max() <= 1e-12 * scale
    if scenario is OVERLOAD:  # the anti-windup path ran: the amplifiers limited
        assert res.metrics().saturation
        assert np.abs(delivered - u).max() > 1.0


def test_stepper_applies_what_the_engine_applied_with_noisy_sensors(controllers):
    """Realistic sensing (Kalman observers, delay): the engine's sensor chain adds noise,
    filters and quantises the pair measurements; the stepper gets what the controller saw."""
    ctrl = controllers["realistic"]
    p = magguide.default_params().with_overrides(EVERY_SAMPLE)
    duration = 0.3
    n = int(round(duration / ctrl.sample_time)) + 1
    model = sensor_model(p, ctrl.sample_time)
    rng = np.random.default_rng(7)
    noise = rng.standard_normal((n, model.noise_rms.size)) * model.noise_rms
    chain = SensorChain(
        model.noise_rms, model.filter_coefficient, model.quantization, samples=noise
    )
    setup = engine_setup(ctrl, "wall-impact", params=p, duration=duration, sensors=chain)
    res = run_setup(setup)
    Y = bench_measurements(setup, res, ctrl)
    N = p.coil.turns
    pos, neg = ctrl.pairs
    d0 = p.gap.nominal
    y_true = np.hstack(
        [d0 - res.gaps[:, pos], np.zeros((len(Y), 6)), N * (Y[:, 12 + pos] - Y[:, 12 + neg])]
    )
    seen = sensor_chain_readings(y_true, chain)
    # bench channels that carry exactly what the controller saw
    Y[:, pos] = d0 - seen[:, :6]
    Y[:, 12 + pos] = Y[:, 12 + neg] + seen[:, 12:] / N
    u, engine_cmd = _replay(setup, res, ctrl, Y)
    assert np.abs(seen - y_true)[:, :6].max() > 1e-6  # the noise is there
    assert np.abs(u - engine_cmd).max() <= 1e-11 * np.abs(engine_cmd).max()


def test_state_space_is_the_stepper_while_nothing_limits(controllers):
    for ctrl in controllers.values():
        ss = ctrl.state_space()
        assert ss.dt == ctrl.sample_time and ss.ninputs == ctrl.n_inputs
        rng = np.random.default_rng(3)
        m = ctrl.measurements
        scale = np.array(
            [{"gap": 20e-6, "current": 0.5, "gap_rate": 2e-3}[c.kind] for c in m.channels]
        )
        dY = scale * rng.standard_normal((400, ctrl.n_inputs))
        st = ControllerStepper(ctrl)
        u = st.run(m.nominal + dY)
        A, B, C, D = (np.asarray(M) for M in (ss.A, ss.B, ss.C, ss.D))
        x = np.zeros(A.shape[0])
        y_ss = []
        for dy in dY:
            y_ss.append(C @ x + D @ dy)
            x = A @ x + B @ dy
        assert np.abs(u).max() < ctrl.amplifier.voltage_limit
        assert np.abs(np.array(y_ss) - u).max() <= 1e-9 * np.abs(u).max()
        assert list(ss.output_labels) == [f"voltage_{n}" for n in ctrl.magnet_names]


def test_anti_windup_inputs_of_the_state_space(controllers):
    ctrl = controllers["ideal"]
    ss = ctrl.state_space(anti_windup=True)
    assert ss.input_labels[-6:] == [f"aw_{k}" for k in range(1, 7)]
    assert np.array_equal(np.asarray(ss.B)[:, -6:], ctrl.law.Bw)
    assert not np.any(np.asarray(ss.D)[:, -6:])


def _closed_loop_z(ctrl, design):
    """z-plane poles of the ZOH full car closed with the exported StateSpace."""
    car = car_model(design.params, design.topology)
    Phi, Gam = discretize_plant(car.system, ctrl.sample_time)
    G, N = car.G, design.params.coil.turns
    nm = G.shape[0]
    Cy = np.zeros((ctrl.n_inputs, Phi.shape[0]))  # gap deviations, currents, gap rates
    Cy[:nm, :6] = -G
    Cy[nm : 2 * nm, 12:] = np.eye(nm) / N
    if ctrl.n_inputs > 2 * nm:
        Cy[2 * nm :, 6:12] = -G
    ss = ctrl.state_space()
    A, B, C, D = (np.asarray(M) for M in (ss.A, ss.B, ss.C, ss.D))
    Acl = np.block([[Phi + Gam @ D @ Cy, Gam @ C], [B @ Cy, A]])
    return np.linalg.eigvals(Acl)


def test_state_space_closes_the_full_car_with_the_design_mimo_poles():
    p = magguide.default_params()
    d = design_controller(p, sample_rate=p.controller.sample_rate)
    ideal = digital_controller(d, sensing="ideal")
    expect = magguide.control.analysis.mimo_closed_loop(d).poles_z
    got = _closed_loop_z(ideal, d)
    assert np.abs(match_poles(got, expect) - expect).max() < 1e-8
    dd = design_controller(p, sample_rate=p.controller.sample_rate, delay=True)
    real = digital_controller(dd, sensing="realistic")
    comp = observer_compensator(dd, design_observers(dd))
    expect = mimo_observer_closed_loop(dd, comp).poles_z
    got = _closed_loop_z(real, dd)
    assert np.abs(match_poles(got, expect) - expect).max() < 1e-8
    assert np.all(np.abs(got) < 1.0)


def test_channels_follow_the_results_columns(controllers):
    res = magguide.simulate("wall-impact", duration=0.01)
    cols = [c.split(" [")[0] for c in res.columns()]
    for ctrl in controllers.values():
        names = [c.name for c in ctrl.measurements.channels[:24]]
        assert names == [c for c in cols if c.startswith(("gap ", "current "))]
    assert controllers["ideal"].measurements.channels[24].name == "gap_rate P1+x"


def test_reset_returns_to_the_working_point(controllers):
    st = ControllerStepper(controllers["realistic"])
    y = st.controller.measurements.nominal.copy()
    y[0] -= 20e-6
    first = [st.step(y) for _ in range(5)]
    st.reset()
    again = [st.step(y) for _ in range(5)]
    assert np.array_equal(first, again) and np.abs(first[-1]).max() > 0
    st.reset()
    assert not np.any(st.step(st.controller.measurements.nominal))


def test_what_cannot_be_exported_says_so():
    with pytest.raises(DesignError, match="continuous"):
        ControllerStepper(design_controller())
    with pytest.raises(DesignError, match="sensing"):
        digital_controller(sensing="psychic")
    with pytest.raises(DesignError, match="method 'comfort'"):  # also from the parameters
        digital_controller(
            magguide.default_params().with_overrides({"controller": {"method": "comfort"}})
        )
    ideal = design_controller(sample_rate=10e3)
    with pytest.raises(ConfigError, match="shape"):
        ControllerStepper(ideal).step(np.zeros(3))
