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

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..control.law import LinearController, StateFeedback
from ..errors import ConfigError
from ..model.sensors import SensorChain
from ..model.topology import Topology, default_topology
from ..params import Params
from .engine import Engine
from .layout import StepGrid
from .plant import mass_segments, plant_model
from .results import Results
from .scenarios import ResolvedScenario, Scenario, load_scenario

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
        """The scalar attributes of the :class:`Results` of this run (names, limits, times).

        ``disturbance`` (start, end) [s] overrides the scenario's forces and loads, for
        inputs that are not a scenario (a travel's rails).
        """
        p = self.params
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
            "nominal_gap": p.gap.nominal,
            "backup_gap": p.gap.backup,
            "coil_resistance": p.coil.resistance,
            "voltage_limit": p.amplifier.voltage_limit,
            "current_limit": p.amplifier.current_limit,
            "sample_time": self.feedback.sample_time,
        }


def resolve_feedback(controller: str | StateFeedback | object, params: Params, topology: Topology):
    """The StateFeedback for a controller request, and its label.

    ``"digital"`` and ``"continuous"`` run :func:`magguide.control.design.design_controller` on the
    parameters (method ``controller.method``); a StateFeedback or a Design is used as is.
    """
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
        fb = design_controller(params, sample_rate=rate, topology=topology).feedback
    else:
        raise ConfigError(
            f"controller = {controller!r}: must be 'digital', 'continuous', a StateFeedback "
            "or a Design"
        )
    if fb.digital:
        label = f"digital {fb.sample_rate / 1e3:g} kHz" + (", 1 sample delay" if fb.delay else "")
    else:
        label = "continuous"
    return fb, label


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
    sc = load_scenario(scenario)
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, int | float) or not duration > 0:
            raise ConfigError(f"duration = {duration!r}: must be > 0 s")
        sc = sc.with_duration(float(duration))
    p = sc.apply_parameters(params)
    topo = default_topology(p.geometry)
    fb, label = resolve_feedback(controller, p, topo)
    sample_time = fb.sample_time if fb.digital else 1.0 / p.controller.sample_rate
    grid = StepGrid.build(sample_time, p.simulation.step, p.simulation.output_rate, sc.duration)
    snapped = sc.snapped(grid.step)  # forces and loads after the end simply never act
    inputs = snapped.resolve(p)
    joins = [(grid.step_of(t), load) for t, load in inputs.loads]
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
) -> Setup:
    """The engine of a run and its :class:`Setup` (shared by :func:`prepare` and the travel of
    :func:`magguide.ride.simulate_travel`).

    ``inputs``: the engine's input schedule; ``joins``: (step, Load) of loads joining;
    ``feedback``: the designed law (its sample time goes into the results), ``controller``:
    the linear controller the engine applies (the law itself, or an observer-based one).
    """
    engine = Engine(
        plant_model(params, topology), controller, mass_segments(params, joins), inputs, sensors
    )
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
    controller : {'digital', 'continuous'} or StateFeedback or Design
        ``digital`` (default): the design at ``controller.sample_rate`` under zero-order
        hold; ``continuous``: the paper's continuous law. A given feedback is used as is.
    duration : float, optional
        Simulated time [s] instead of the scenario's.
    sensors : SensorChain, optional
        Noise, filter and quantisation of the digital measurement path (ideal by default).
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
    """
    setup = prepare(
        scenario, params=params, controller=controller, duration=duration, sensors=sensors
    )
    return run_setup(setup, progress=progress)


def run_setup(
    setup: Setup,
    progress: Callable[[float, float], None] | None = None,
    chunk_time: float | None = None,
) -> Results:
    """Run a prepared :class:`Setup` on the compiled engine.

    ``chunk_time``: simulated time per kernel call [s]; by default :data:`CHUNK_TIME` with
    ``progress`` (its granularity), twice that without: few kernel calls, while the chunk's
    input arrays stay in cache and are reused by the allocator (a 2 s chunk faulted in ~7 MB
    of fresh pages per run: +1 ms of 18).
    """
    grid = setup.grid
    if chunk_time is None:
        chunk_time = CHUNK_TIME if progress is not None else 2 * CHUNK_TIME
    chunk = max(1, int(round(chunk_time / grid.step)))
    cb = None if progress is None else (lambda t: progress(t, grid.duration))
    raw = setup.engine.run(grid, chunk_steps=chunk, progress=cb)
    return Results.from_raw(raw, setup.engine.plant.names, **setup.results_info())


__all__ = ["CONTROLLERS", "Setup", "assemble", "prepare", "run_setup", "simulate"]
