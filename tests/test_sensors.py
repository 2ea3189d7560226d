"""Accelerometers and the measurement chain: geometry, the kernel's specific force, noise
density, bias, drift, bandwidth and quantisation as the engine applies them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from magguide import ConfigError
from magguide.control import comfort as cf
from magguide.control.design import design_controller
from magguide.control.law import LinearController
from magguide.model.carbody import displacement
from magguide.model.sensors import SensorChain, accelerometer_array
from magguide.model.topology import COORDINATES
from magguide.params import GRAVITY, MICRO_G
from magguide.sim.engine import Engine, StepGrid, mass_segments, plant_model


class Still:
    """No external force, perfect rails."""

    def generalized_force(self, t):
        return np.zeros(np.shape(t) + (6,))

    def rail_offsets(self, t):
        return None


def test_default_accelerometers_are_x_and_y_at_every_package(params):
    acc = accelerometer_array(params)
    b, h = params.geometry.rail_half_span, params.geometry.package_half_height
    assert acc.n_channels == 8
    assert {tuple(p) for p in acc.points} == {(0, b, h), (0, -b, h), (0, b, -h), (0, -b, -h)}
    assert np.linalg.matrix_rank(acc.jacobian) == 6
    np.testing.assert_allclose(acc.estimator() @ acc.jacobian, np.eye(6), atol=1e-12)


def test_jacobian_is_the_small_angle_limit_of_the_exact_motion(params):
    """A q̈ from central differences of the exact displacement along each axis."""
    acc = accelerometer_array(params)
    eps = 1e-7
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = eps
        for ch in range(acc.n_channels):
            r, h, e = acc.points[ch], int(acc.halves[ch]), acc.axes[ch]
            du = (displacement(r, dq, h) - displacement(r, -dq, h)) / (2 * eps)
            assert e @ du == pytest.approx(acc.jacobian[ch, i], abs=1e-8)
    # gravity tilt: pitching by β turns the x axis towards −z, so it reads −g·β
    assert acc.tilt[0, 3] == pytest.approx(-GRAVITY) and acc.tilt[1, 2] == pytest.approx(GRAVITY)


def test_channels_that_miss_a_coordinate_are_refused(params):
    only_x = params.with_overrides(
        {"sensors": {"accelerometers": {"points": [[0, 0.65, 1.4], [0, -0.65, -1.4]],
                                        "axes": [[1, 0, 0], [1, 0, 0]]}}}
    )  # fmt: skip
    with pytest.raises(ConfigError, match="sense only 2 of the 6"):
        accelerometer_array(only_x).estimator()


@pytest.mark.parametrize(
    ("over", "message"),
    [
        ({"noise_density": -1e-4}, "sensors.accelerometers.noise_density"),
        ({"points": [[0.0, 0.0, 2.0]], "axes": [[1.0, 0.0, 0.0]]}, "off the car"),
        ({"points": [[0.0, 0.0, 0.0]], "axes": [[0.0, 0.0, 1.0]]}, "horizontal unit vector"),
        ({"points": [[0.0, 0.0, 0.0]]}, "give both"),
        ({"bandwidth": 0.0}, "sensors.accelerometers.bandwidth"),
        ({"gain": 1.0}, "unknown key 'sensors.accelerometers.gain'"),
    ],
)
def test_bad_accelerometer_settings_are_one_line(params, over, message):
    with pytest.raises(ConfigError) as info:
        params.with_overrides({"sensors": {"accelerometers": over}})
    assert message in str(info.value) and "\n" not in str(info.value)


# -- the kernel's measurement ---------------------------------------------------------------


@pytest.fixture(scope="module")
def comfort_engine(params, topology):
    """An engine with a comfort law (physical rules, no optimisation) and ρ = 0.3."""
    acc = accelerometer_array(params)
    gains = tuple(cf.heuristic_gains(params, topology, c) for c in COORDINATES)
    ctrl = cf.assemble(gains, topology, acc, 1e-4, (0,))
    ny = ctrl.n_measurements(topology.n_pairs)
    inputs = np.array([[0.3, 1.25]])

    def sample_inputs(t):
        return np.repeat(inputs, np.size(t), axis=0)

    engine = Engine(plant_model(params, topology), ctrl, mass_segments(params, []), Still(),
                    SensorChain.ideal(ny), sample_inputs)  # fmt: skip
    return engine, acc


def test_kernel_reads_the_specific_force_both_gaps_and_the_inputs(comfort_engine, topology):
    """At a perturbed state: the accelerometers read A q̈ + T q with q̈ of the engine's own
    right-hand side; s_neg = δ_neg − δ0; ρ·s_mid; the input channel as given."""
    engine, acc = comfort_engine
    X = engine.initial_state()
    X[:6] = [2e-4, -1e-4, 3e-5, -2e-5, 4e-5, 1e-5]
    X[6:12] = [1e-3, 2e-3, -1e-3, 5e-4, 1e-4, -2e-4]
    X[12 : 12 + 12] *= 1.0 + 1e-3 * np.arange(12)
    y = engine.measurement(X)
    qdd = engine.derivative(X)[6:12]
    npair, nacc = topology.n_pairs, acc.n_channels
    np.testing.assert_allclose(y[4 * npair : 4 * npair + nacc], acc.jacobian @ qdd + acc.tilt @ X[:6],
                               rtol=1e-3, atol=1e-9)  # fmt: skip
    s_pos, s_neg = y[:npair], y[3 * npair : 4 * npair]
    gaps = topology.gaps(X[:6], 3e-3)  # linear gaps: the exact ones agree to ~1e-9 m here
    neg = [topology._pair_members(k)[1] for k in range(npair)]
    np.testing.assert_allclose(s_neg, gaps[neg] - 3e-3, atol=1e-8)
    np.testing.assert_allclose(s_pos, s_neg, atol=1e-8)  # flat rails: the same motion
    o = 4 * npair + nacc
    np.testing.assert_allclose(y[o : o + npair], 0.3 * 0.5 * (s_pos + s_neg), rtol=1e-12)
    assert y[o + npair] == 1.25
    assert y.size == ny_of(engine)


def ny_of(engine):
    return engine.controller.n_measurements(engine.plant.n_pairs)


@pytest.fixture(scope="module")
def probe_run(params, topology):
    """The processed reading of accelerometer 0, as the controller saw it, at every sample.

    The paper's digital law holds the car; the probe adds 2⁻⁴⁰ × the processed reading to
    pair 1's command (exact in binary), far too little to move the car (the accelerometer's
    true reading stays below 1e-9 m/s², under one LSB): the recorded command divided by
    2⁻⁴⁰ minus the law's part is the reading itself.
    """
    p = params.with_overrides({"simulation": {"output_rate": 1e4}})
    acc = accelerometer_array(p)
    d = design_controller(p, sample_rate=1e4)
    base = LinearController.from_feedback(d.feedback, topology)
    npair, nacc = topology.n_pairs, acc.n_channels
    ny = 5 * npair + nacc
    Bc = np.zeros((base.n_states, ny))
    Bc[:, : 3 * npair] = base.Bc
    Dc = np.zeros((npair, ny))
    Dc[:, : 3 * npair] = base.Dc
    probe = 2.0**-40
    Dc[0, 4 * npair] = probe
    ctrl = LinearController(base.Ac, Bc, base.Cc, Dc, base.Bw, base.sample_time,
                            accelerometers=acc.packed, n_inputs=0)  # fmt: skip
    ap = p.sensors.accelerometers
    T = 1e-4
    rms = np.zeros(ny)
    rms[4 * npair : 4 * npair + nacc] = ap.noise_density * math.sqrt(0.5 / T)
    filt = np.zeros(ny)
    filt[4 * npair : 4 * npair + nacc] = math.exp(-2 * math.pi * ap.bandwidth * T)
    quant = np.zeros(ny)
    quant[4 * npair : 4 * npair + nacc] = ap.resolution
    bias = np.zeros(ny)
    bias[4 * npair : 4 * npair + nacc] = ap.bias
    chain = SensorChain(rms, filt, quant, seed=4, bias=bias, drift=np.zeros(ny))
    engine = Engine(plant_model(p, topology), ctrl, mass_segments(p, []), Still(), chain)
    grid = StepGrid.build(T, T, 1e4, 0.6)
    raw = engine.run(grid)
    assert raw.status == 0
    law = raw.rows[:, raw.layout["pair_command"]][:, 0]
    reading = law / probe  # the law's own part is exactly 0: the car never moves
    return reading[1:], chain.stream(T).offset(0)[4 * npair], ap, raw


def test_probe_leaves_the_car_at_rest(probe_run):
    *_, raw = probe_run
    assert np.max(np.abs(raw.rows[:, raw.layout["q"]])) < 1e-12


def test_readings_are_quantised_to_the_lsb(probe_run):
    reading, _, ap, _ = probe_run
    steps = reading / ap.resolution
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.unique(np.round(steps)).size > 50  # the noise spans many LSBs


def test_bias_is_the_reading_mean(probe_run):
    """Over 0.6 s the white noise averages to well below the 0.1 mg bias rms."""
    reading, bias, ap, _ = probe_run
    sem = ap.noise_density * math.sqrt(0.5 * ap.bandwidth * math.pi / reading.size / 1e-4)
    assert abs(reading.mean() - bias) < 5 * sem + ap.resolution
    assert abs(bias) > 0  # drawn


def test_noise_density_and_bandwidth_of_the_reading(probe_run):
    """Welch PSD of the reading: the configured density well below the bandwidth, the
    first-order filter's −3 dB near it."""
    reading, _, ap, _ = probe_run
    fs = 1e4
    f, pxx = signal.welch(reading - reading.mean(), fs=fs, nperseg=500)
    a = math.exp(-2 * math.pi * ap.bandwidth / fs)
    w = 2 * math.pi * f / fs
    H2 = (1 - a) ** 2 / (1 - 2 * a * np.cos(w) + a * a)
    low = (f > 40) & (f < 300)
    density = math.sqrt(np.mean(pxx[low] / H2[low]))
    assert density == pytest.approx(ap.noise_density, rel=0.1)
    assert ap.noise_density == pytest.approx(25 * MICRO_G)
    near = (f > 800) & (f < 1200)
    ratio = np.mean(pxx[near]) / np.mean(pxx[low])
    assert ratio == pytest.approx(np.mean(H2[near]) / np.mean(H2[low]), rel=0.2)
    assert 0.3 < ratio < 0.7  # the filter does act: about half the power at its corner


# -- the noise stream ------------------------------------------------------------------------


def chain(n=3, rms=(1.0, 0.0, 2.0), bias=(0.0, 1.0, 0.0), drift=(0.0, 0.0, 1.0), seed=3):
    return SensorChain(np.array(rms), np.zeros(n), np.zeros(n), seed, bias=np.array(bias),
                       drift=np.array(drift))  # fmt: skip


def test_stream_does_not_depend_on_how_the_run_is_cut():
    a = chain().stream(1e-4)
    b = chain().stream(1e-4)
    parts = np.vstack([a.rows(0, 250).copy(), a.rows(250, 30000).copy(), a.rows(30250, 5)])
    np.testing.assert_array_equal(parts, b.rows(0, 30255))


def test_compiled_rows_equal_their_numpy_twin_to_the_bit():
    """The engine's compiled composition (NoiseStream.draw + noise_rows) against
    NoiseStream.rows, chunk by chunk, on the test chain and on one with silent,
    biased-only and drifting channels mixed."""
    from magguide.sim.engine import _noise_rows

    mixed = dict(rms=(1.0, 0.0, 2.0, 0.0, 3.0), bias=(0.5, 1.0, 0.0, 0.0, 2.0),
                 drift=(0.0, 3.0, 1.0, 0.0, 0.0))  # fmt: skip
    for kw in ({}, {"n": 5, **mixed}):
        a, b = chain(**kw).stream(1e-4), chain(**kw).stream(1e-4)
        for first, n in ((0, 250), (250, 30_000), (30_250, 7)):
            got = _noise_rows(a, first, n).copy()
            want = b.rows(first, n)
            assert got.dtype == want.dtype == np.float32
            np.testing.assert_array_equal(got, want)
        assert np.count_nonzero(got) > 0


def test_white_noise_rms_and_independence_from_bias():
    rows = chain().stream(1e-4).rows(0, 200_000)
    assert rows[:, 0].std() == pytest.approx(1.0, rel=0.01)
    no_bias = chain(bias=(0.0, 0.0, 0.0), drift=(0.0, 0.0, 0.0)).stream(1e-4).rows(0, 1000)
    np.testing.assert_array_equal(rows[:1000, 0], no_bias[:, 0])  # own streams: same white noise


def test_bias_rms_over_seeds():
    b = np.array([chain(seed=s).stream(1e-4).offset(0)[1] for s in range(600)])
    assert b.std() == pytest.approx(1.0, rel=0.08)
    assert abs(b.mean()) < 0.15


def test_drift_is_a_random_walk():
    """Var(b(t) − b(0)) = drift²·t (rms change 1 after 1 s, 2 after 4 s)."""
    k1, k4 = 10_000, 40_000  # samples at 1e-4 s
    walks = []
    for s in range(400):
        st = chain(seed=s).stream(1e-4)
        walks.append([st.offset(k1)[2], st.offset(k4)[2]])
    w = np.array(walks)
    assert w[:, 0].std() == pytest.approx(1.0, rel=0.12)
    assert w[:, 1].std() == pytest.approx(2.0, rel=0.12)
