"""``simulate()``: run a load case on the nonlinear guided car under the designed controller.

Data flow: scenario (name, TOML path or :class:`~magguide.sim.scenarios.Scenario`) → parameters
(the given ones, or the defaults, with the scenario's own overrides applied on top) →
controller design (:func:`magguide.control.design.design_controller`, continuous or digital at
``controller.sample_rate``) → engine (:mod:`magguide.sim.engine`) → :class:`Results`.

Examples
--------
>>> import magguide
>>> res = magguide.simulate("wall-impact", controller="continuous", duration=0.3)
>>> m = res.metrics()
>>> round(m.coordinates["x"].peak * 1e3, 2), m.touchdown, m.saturation
(0.43, False, False)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..control.law import LinearController, StateFeedback
from ..errors import ConfigError, DesignError, MagGuideError
from ..model.carbody import Load
from ..model.sensors import SensorChain
from ..model.topology import Topology, default_topology
from ..params import Params, default_params
from ..validation import check_number, check_type
from .engine import Engine
from .layout import StepGrid
from .plant import mass_segments, plant_model
from .results import Results, offset_limit_state
from .scenarios import MAX_TIME, LoadSpec, ResolvedScenario, Scenario, load_scenario

CONTROLLERS: tuple[str, ...] = ("digital", "continuous")
"""Controller kinds of :func:`simulate`."""

CHUNK_TIME = 0.25
"""Simulated time per kernel call [s] (the progress bar's granularity)."""


@dataclass(frozen=True)
class Setup:
    """Everything a run needs, shared by the compiled engine and the reference path."""

    scenario: Scenario
    params: Params
    topology: Topology
    feedback: StateFeedback
    engine: Engine
    grid: StepGrid
    inputs: ResolvedScenario | Any  # the engine's InputSchedule
    label: str
    disturbance: tuple[float, float | None] | None = None

    @property
    def duration(self) -> float:
        """Simulated time [s] (the scenario's, rounded up to whole output samples)."""
        return self.grid.duration

    def results_info(self) -> dict[str, Any]:
        """The scenario's attributes of the :class:`Results` of this run (names, times;
        :func:`results_of` adds the parameters' limits).

        ``disturbance`` (start, end) [s] overrides the scenario's forces and loads, for
        inputs that are not a scenario (a travel's rails) or loads standing from the start.
        """
        if self.disturbance is None:
            ends = [f.end for f in self.scenario.forces if f.end is not None]
            start, end = self.scenario.disturbance_start, (max(ends) if ends else None)
        else:
            start, end = self.disturbance
        return {
            "scenario": self.scenario.name,
            "controller": self.label,
            "disturbance_start": start,
            "disturbance_end": end,
            "disturbance": self.scenario.disturbance_text,
            "sample_time": self.feedback.sample_time,
        }


def resolve_feedback(controller: str | StateFeedback | object, params: Params, topology: Topology):
    """The StateFeedback for a controller request, and its label.

    ``"digital"`` and ``"continuous"`` run :func:`magguide.control.design.design_controller` on the
    parameters (method ``controller.method``, zero-power if ``controller.zero_power``); a
    StateFeedback or a Design is used as is, but must then be zero-power when the
    parameters ask for it (:class:`~magguide.errors.DesignError` otherwise). A comfort
    design (method ``comfort``, or a :class:`~magguide.control.comfort.ComfortDesign`) is
    returned as is, in place of the StateFeedback.
    """
    if getattr(controller, "method", None) == "comfort":
        return controller, _comfort_label(controller)
    if isinstance(controller, StateFeedback):
        fb = controller
    elif hasattr(controller, "feedback") and isinstance(controller.feedback, StateFeedback):
        fb = controller.feedback
    elif isinstance(controller, str):
        if controller not in CONTROLLERS:
            raise ConfigError(
                f"controller = {controller!r}: must be one of {', '.join(CONTROLLERS)}"
            )
        from ..control.design import design_controller

        rate = params.controller.sample_rate if controller == "digital" else None
        if params.controller.method == "comfort":
            if controller != "digital":
                raise ConfigError(
                    "controller: the comfort controller (controller.method = 'comfort') is "
                    "digital; use --controller digital"
                )
            d = design_controller(params, sample_rate=rate, topology=topology)
            return d, _comfort_label(d)
        fb = design_controller(params, sample_rate=rate, topology=topology).feedback
    else:
        raise ConfigError(
            f"controller = {controller!r}: must be 'digital', 'continuous', a StateFeedback "
            "or a Design"
        )
    if params.controller.zero_power and not fb.zero_power:
        raise DesignError(
            "controller.zero_power = true, but the given controller integrates the gap: it "
            "cannot provide zero-power control (design it with zero_power=True)"
        )
    if fb.digital:
        label = f"digital {fb.sample_rate / 1e3:g} kHz" + (", 1 sample delay" if fb.delay else "")
    else:
        label = "continuous"
    if fb.zero_power:
        label += ", zero-power"
    return fb, label


def _comfort_label(design) -> str:
    return f"comfort, digital {design.sample_rate / 1e3:g} kHz, 1 sample delay"


def prepare(
    scenario: str | Scenario,
    *,
    params: Params | None = None,
    controller: str | StateFeedback | object = "digital",
    duration: float | None = None,
    sensors: SensorChain | None = None,
    anti_windup: bool = True,
) -> Setup:
    """Resolve scenario, parameters and controller into an engine ready to run."""
    if sensors is not None:
        check_type(sensors, SensorChain, "sensors", "a magguide SensorChain or None")
    return _prepare(_scenario(scenario, duration), params, controller, sensors, anti_windup)


def _prepare(
    sc: Scenario,
    params: Params | None,
    controller,
    sensors: SensorChain | None,
    anti_windup: bool,
    standing: tuple[LoadSpec, ...] = (),
) -> Setup:
    """:func:`prepare` of the scenario ``sc`` with the loads ``standing`` (start 0) added in
    front of its own: the Setup of ``replace(sc, loads=standing + sc.loads)``, with the
    scenario snapped to the step grid once for all cases (a load at t = 0 is on the grid;
    measured: 0.15 ms per sweep case for snapping and validating each case's scenario)."""
    p = sc.apply_parameters(params)
    topo = default_topology(p.geometry)
    fb, label = resolve_feedback(controller, p, topo)
    comfort = getattr(fb, "method", None) == "comfort"
    sample_time = fb.sample_time if comfort or fb.digital else 1.0 / p.controller.sample_rate
    sim = p.simulation
    grid = StepGrid.build(sample_time, sim.step, sim.output_rate, sc.duration, sim.integrator)
    snapped = sc.snapped(grid.step)  # forces and loads after the end simply never act
    if standing:
        snapped = replace(snapped, loads=standing + snapped.loads)
    inputs = snapped.resolve(p)
    joins = [(grid.step_of(t), load) for t, load in inputs.loads]
    if comfort:  # standstill: ρ = 1 (the stiff law), no motor ripple to feed forward
        ctrl = fb.linear_controller()
        chain = sensors if sensors is not None else fb.sensor_chain(seed=p.simulation.seed)
        return assemble(snapped, p, topo, fb, ctrl, grid, inputs, joins, label, chain,
                        sample_inputs=fb.sample_inputs())  # fmt: skip
    ctrl = LinearController.from_feedback(fb, topo, anti_windup=anti_windup)
    return assemble(snapped, p, topo, fb, ctrl, grid, inputs, joins, label, sensors)


def assemble(
    scenario: Scenario,
    params: Params,
    topology: Topology,
    feedback: StateFeedback,
    controller: LinearController,
    grid: StepGrid,
    inputs: Any,
    joins: list[tuple[int, Any]],
    label: str,
    sensors: SensorChain | None = None,
    disturbance: tuple[float, float | None] | None = None,
    sample_inputs: Callable | None = None,
) -> Setup:
    """The engine of a run and its :class:`Setup` (shared by :func:`prepare` and the travel of
    :func:`magguide.ride.simulate_travel`).

    ``inputs``: the engine's input schedule; ``joins``: (step, Load) of loads joining;
    ``feedback``: the designed law (its sample time goes into the results), ``controller``:
    the linear controller the engine applies (the law itself, or an observer-based one);
    ``sample_inputs``: an extended controller's per-sample inputs
    (:class:`~magguide.sim.engine.Engine`).
    """
    engine = Engine(
        plant_model(params, topology), controller, mass_segments(params, joins), inputs,
        sensors, sample_inputs,
    )  # fmt: skip
    return Setup(scenario, params, topology, feedback, engine, grid, inputs, label, disturbance)


def simulate(
    scenario: str | Scenario,
    *,
    params: Params | None = None,
    controller: str | StateFeedback | object = "digital",
    duration: float | None = None,
    sensors: SensorChain | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> Results:
    """Simulate a load case on the nonlinear car with its closed-loop guiding control.

    Parameters
    ----------
    scenario : str, path or Scenario
        A built-in name (``wall-impact``, ``eccentric-load``, ``boarding``), a scenario TOML
        file, or a :class:`~magguide.sim.scenarios.Scenario`.
    params : Params, optional
        Parameter set (default: the defaults); the scenario's own parameter sections are
        applied on top.
    controller : {'digital', 'continuous'} or StateFeedback or Design or ComfortDesign
        ``digital`` (default): the design at ``controller.sample_rate`` under zero-order
        hold; ``continuous``: the paper's continuous law. A given feedback is used as is.
        A comfort design (or ``controller.method = "comfort"``) runs in its standstill
        behaviour (schedule ρ = 1).
    duration : float, optional
        Simulated time [s] instead of the scenario's.
    sensors : SensorChain, optional
        Noise, filter and quantisation of the digital measurement path (ideal by default;
        a comfort design's default is its realistic chain with noise, bias and drift,
        :meth:`~magguide.control.comfort.ComfortDesign.sensor_chain`).
    progress : callable, optional
        Called as ``progress(t, duration)`` [s] after each chunk of the run.

    Returns
    -------
    Results

    Raises
    ------
    ConfigError
        Unknown scenario or controller, invalid values.
    DesignError
        If the controller design fails.

    Examples
    --------
    >>> import magguide
    >>> res = magguide.simulate("wall-impact", duration=0.5)
    >>> m = res.metrics()
    >>> round(m.coordinates["x"].peak * 1e3, 2), m.touchdown, m.saturation
    (0.43, False, False)
    """
    if progress is not None and not callable(progress):
        check_type(progress, type(None), "progress", "a callable progress(t, duration) or None")
    setup = prepare(
        scenario, params=params, controller=controller, duration=duration, sensors=sensors
    )
    return run_setup(setup, progress=progress)


def run_setup(
    setup: Setup,
    progress: Callable[[float, float], None] | None = None,
    external: Callable | None = None,
    chunk_time: float | None = None,
) -> Results:
    """Run a prepared :class:`Setup` on the compiled engine.

    ``external``: an outside digital controller, see :meth:`Engine.run` (co-simulation,
    :func:`magguide.export.cosim.cosimulate`). ``chunk_time``: simulated time per kernel
    call [s] (``inf``: one call); by default :data:`CHUNK_TIME` with ``progress`` (its
    granularity), twice that without: few kernel calls, while the input arrays of a chunk
    (inputs given on the stage times, such as a travel's rails) stay in cache and are
    reused by the allocator (a 2 s chunk faulted in ~7 MB of fresh pages per run).
    """
    grid = setup.grid
    if chunk_time is None:
        chunk_time = CHUNK_TIME if progress is not None else 2 * CHUNK_TIME
    chunk = max(1, int(round(min(chunk_time, grid.duration) / grid.step)))
    cb = None if progress is None else (lambda t: progress(t, grid.duration))
    raw = setup.engine.run(grid, chunk_steps=chunk, progress=cb, external=external)
    return results_of(raw, setup.engine, setup.params, **setup.results_info())


def results_of(raw, engine: Engine, params: Params, **info) -> Results:
    """:class:`Results` of an engine run with the parameters' limits, the power budget and
    the controller's offset-limit state (``info``: scenario, controller label, times)."""
    p = params
    return Results.from_raw(
        raw,
        engine.plant.names,
        nominal_gap=p.gap.nominal,
        backup_gap=p.gap.backup,
        coil_resistance=p.coil.resistance,
        voltage_limit=p.amplifier.voltage_limit,
        current_limit=p.amplifier.current_limit,
        power_budget=p.power.budget,
        holding_window=p.power.holding_window,
        offset_limit=offset_limit_state(engine.controller, raw.final_controller_state),
        **info,
    )


# -- many cases of one scenario ----------------------------------------------------------------

STARTS: tuple[str, ...] = ("equilibrium", "rest")
"""How :func:`simulate_batch` starts a case that carries loads or rail offsets."""


@dataclass(frozen=True)
class RailShift:
    """An input schedule plus constant gap offsets from shifted rail faces.

    Implements :class:`magguide.sim.engine.InputSchedule` around ``inputs``.
    """

    inputs: Any
    offsets: np.ndarray  # (n_magnets,) d_j [m]

    def generalized_force(self, t: np.ndarray) -> np.ndarray:
        """Q_ext of the wrapped inputs [N, N·m]."""
        return self.inputs.generalized_force(t)

    def force_pieces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Q_ext of the wrapped inputs as piecewise-linear columns (the kernel evaluates them)."""
        return self.inputs.force_pieces()

    def rail_offsets(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d, ḋ) per magnet [m, m/s]: constant offsets, zero rate."""
        t = np.asarray(t, dtype=float)
        d = np.broadcast_to(self.offsets, t.shape + self.offsets.shape).copy()
        return d, np.zeros_like(d)


@dataclass(frozen=True)
class BatchCase:
    """One case of :func:`simulate_batch`.

    Parameters
    ----------
    params : Params
        Its parameter set (the scenario's own sections are applied on top).
    loads : tuple of Load
        Loads standing on the car from t = 0 (besides the scenario's own).
    rail_offsets : ndarray, optional
        Constant gap offset d_j of each magnet [m] (shifted rail faces), or None.
    sensors : SensorChain, optional
        Its digital measurement path (default ideal).
    """

    params: Params
    loads: tuple[Load, ...] = ()
    rail_offsets: np.ndarray | None = None
    sensors: SensorChain | None = None


def simulate_batch(
    scenario: str | Scenario,
    cases: Sequence[BatchCase | Params],
    *,
    controller: str | StateFeedback | object = "digital",
    duration: float | None = None,
    start: str = "equilibrium",
) -> list[Results | MagGuideError]:
    """Simulate one scenario for many cases (parameters, standing loads, rail offsets).

    What the cases share is made once: the scenario (read, cut to ``duration``, snapped to
    the step grid), the controller (a given law, or a design cached on its parameter
    sections, see :func:`magguide.control.design.design_controller`), the plant models of
    equal parameter sections. Each case with loads or rail offsets starts, with
    ``start="equilibrium"``, from its static equilibrium under them
    (:func:`magguide.sim.equilibrium.static_equilibrium`): at rest, the controller in steady
    state, so no settling needs to be simulated; its results' disturbance is then the
    scenario's own. With ``start="rest"`` it starts at the working point and the loads are
    set down at t = 0. Each case runs in one call of the compiled kernel.

    Parameters
    ----------
    scenario : str, path or Scenario
        As for :func:`simulate`.
    cases : sequence of BatchCase or Params
        A bare Params is a case without loads or rail offsets.
    controller : {'digital', 'continuous'} or StateFeedback or Design
        As for :func:`simulate`; a given law is the same for every case.
    duration : float, optional
        Simulated time [s] instead of the scenario's.
    start : {'equilibrium', 'rest'}
        Where a case with loads or rail offsets starts.

    Returns
    -------
    list
        Per case its :class:`Results`, or the :class:`~magguide.errors.MagGuideError` that
        stopped it (for example no static equilibrium within the amplifiers' limits), so
        that one bad case does not stop the others.

    Raises
    ------
    ConfigError
        Unknown scenario or start, invalid duration.

    Examples
    --------
    >>> from magguide import default_params
    >>> from magguide.model.carbody import Load
    >>> p = default_params()
    >>> floor = p.geometry.floor_height
    >>> cases = [BatchCase(p, (Load(m, (0.1, 0.1, floor)),)) for m in (200.0, 600.0)]
    >>> runs = simulate_batch("wall-impact", cases, duration=0.5)
    >>> [round(r.metrics().coordinates["x"].peak * 1e3, 3) for r in runs]
    [0.439, 0.429]
    """
    if start not in STARTS:
        raise ConfigError(f"start = {start!r}: must be one of {', '.join(STARTS)}")
    sc = _scenario(scenario, duration)
    out: list[Results | MagGuideError] = []
    for case in cases:
        if not isinstance(case, BatchCase):
            case = BatchCase(case)
        try:
            out.append(run_setup(case_setup(sc, case, controller, start), chunk_time=np.inf))
        except MagGuideError as exc:
            out.append(exc)
    return out


def case_setup(sc: Scenario, case: BatchCase, controller, start: str = "equilibrium") -> Setup:
    """The :class:`Setup` of one case of :func:`simulate_batch` (ready to run).

    Raises
    ------
    SimulationError
        ``start="equilibrium"`` and the case has no static equilibrium.
    """
    from .equilibrium import static_equilibrium

    standing = tuple(
        LoadSpec(ld.mass, position=ld.position, start=0.0, label=f"standing load {i + 1}")
        for i, ld in enumerate(case.loads)
    )
    sc = load_scenario(sc)
    setup = _prepare(sc, case.params, controller, None, True, standing)
    engine = setup.engine
    rails = case.rail_offsets is not None and bool(np.any(case.rail_offsets))
    changes: dict[str, Any] = {}  # one new Engine for all of them
    if rails:
        offsets = np.asarray(case.rail_offsets, dtype=float)
        changes["inputs"] = RailShift(setup.inputs, offsets)
    if case.sensors is not None:
        changes["sensors"] = case.sensors
    if changes:
        engine = replace(engine, **changes)
    if start == "equilibrium" and (standing or rails):
        engine = replace(engine, start=static_equilibrium(engine, params=setup.params))
        # standing from the start, at rest: the loads are no disturbance of the scenario
        ends = [f.end for f in sc.forces if f.end is not None]
        return replace(
            setup, engine=engine, disturbance=(sc.disturbance_start, max(ends) if ends else None)
        )
    return replace(setup, engine=engine) if engine is not setup.engine else setup


def _scenario(scenario: str | Scenario, duration: float | None) -> Scenario:
    """The scenario, cut to ``duration`` [s] if given."""
    sc = load_scenario(scenario)
    if duration is not None:
        sc = sc.with_duration(check_number(duration, "duration", gt=0, le=MAX_TIME, unit="s"))
    return sc


def warm_up() -> float:
    """Compile every engine kernel once (or load it from numba's disk cache).

    Runs the undisturbed car for two samples with the digital and with the continuous
    controller, so that later calls in this process start without compiling. On a fresh
    cache this takes about 45 s on the 2-core reference machine, from the cache about 0.2 s.

    Returns
    -------
    float
        Wall time it took [s].

    Examples
    --------
    >>> from magguide.sim.simulation import warm_up
    >>> warm_up() >= 0.0
    True
    """
    import time

    start = time.perf_counter()
    p = default_params()
    quiet = replace(
        load_scenario("wall-impact"), forces=(), loads=(), duration=2 / p.controller.sample_rate
    )
    for controller in CONTROLLERS:
        run_setup(prepare(quiet, params=p, controller=controller))
    return time.perf_counter() - start


__all__ = [
    "CONTROLLERS",
    "STARTS",
    "BatchCase",
    "RailShift",
    "Setup",
    "assemble",
    "case_setup",
    "prepare",
    "results_of",
    "run_setup",
    "simulate",
    "simulate_batch",
    "warm_up",
]
