"""The per-case evaluation of a sweep: linearised MIMO stability and nonlinear simulation.

For each case, :class:`SimulationEvaluator`

1. applies the case's values to the base parameters (the spec's ``config`` file and
   ``base`` overrides, then the scenario's own parameter sections);
2. takes the controller: the one fixed design made once on the base parameters (no load),
   or a new design for this case's parameters and load with the chosen method;
3. closes the full linearised car of this case (its parameters, its load) with that
   controller (:func:`magguide.control.analysis.mimo_closed_loop`) and records ``stable`` and
   ``slowest_pole`` (the largest real part [rad/s]); an unstable case fails here when the
   spec says so, without simulating;
4. simulates the scenario on the nonlinear car (:func:`magguide.sim.simulation.prepare` and
   :func:`~magguide.sim.simulation.run_setup`, the compiled engine) and records the metrics of
   :meth:`magguide.sim.results.Results.metrics`.

A load and rail-face offsets are present from t = 0, and the case starts from the car's
static equilibrium under them (:func:`magguide.sim.equilibrium.static_equilibrium`: at
rest, the controller in steady state), so the scenario acts on the settled car at once and
the metrics are exactly those of ``Results.metrics()`` (extremes at every integration
step). A case whose load the amplifiers cannot hold has no equilibrium and fails with that
reason. With an explicit ``settle`` [s] the spec asks for the former way instead: the car
starts at rest without the load, which is set down at t = 0; the scenario's forces and
loads are delayed by ``settle``, and the metrics are then taken over the scenario's window
only: peaks of the coordinates relative to their value at the scenario's start, 2 %
settling counted from the first disturbance, gap, current and voltage extremes over the
window's output samples (``simulation.output_rate``), the coil energy and the power block
of the window (holding power: the run's last 0.2 s); touchdown and saturation over the
whole run (a touchdown while loading is a touchdown). A settling time is ``inf`` when the
coordinate has not settled by the end of the run.

Everything the cases share is made once, in :func:`build_evaluator`: the parameters, the
parsed scenario and the fixed design; the evaluator is sent to each worker once.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..control.law import StateFeedback
from ..errors import ConfigError
from ..model.carbody import Load
from ..model.topology import default_topology
from ..params import Params, load_params
from ..validation import check_car_point, check_run_memory
from .cases import COORDINATE_NAMES, Case, CaseFailure
from .spec import LOAD_KEYS, RAIL_FACES, RAIL_KEYS, SweepSpec, key_value

ZERO_POWER_SETTLE = 1.0
"""Simulated settling [s] of a zero-power law's case on shifted rails (its steady state
there is not solved by :func:`~magguide.sim.equilibrium.static_equilibrium`)."""

LINEAR_METRICS = ("stable", "slowest_pole")
"""Metrics of the linearised closed loop; all others need the simulation."""


@dataclass(frozen=True)
class SimulationEvaluator:
    """Evaluate cases of ``spec``: see the module docstring.

    Build with :func:`build_evaluator`.

    Attributes
    ----------
    spec : SweepSpec
    base : Params
        Parameters of every case before its own values (scenario sections applied).
    scenario : magguide.sim.scenarios.Scenario
        The scenario, with the spec's duration.
    feedback : magguide.control.law.StateFeedback or None
        The fixed design's control law (gains computed once, in the parent process, and
        shipped to every worker); ``None`` when every case is redesigned.
    """

    spec: SweepSpec
    base: Params
    scenario: Any
    feedback: StateFeedback | None
    feedbacks: dict[tuple, StateFeedback] = field(default_factory=dict)
    """With a fixed design and varied ``controller.*`` keys: one design per combination of
    their grid values, keyed by those values."""

    # -- the pieces of one case ---------------------------------------------------------------

    def case_params(self, case: Case) -> Params:
        """Base parameters with the case's values."""
        return case.params(self.base)

    def case_load(self, case: Case, params: Params) -> Load | None:
        """The load standing on the floor in this case (``None`` for none)."""
        fixed = self.spec.load
        values = {
            "load.mass": fixed.mass if fixed else 0.0,
            "load.x": fixed.x if fixed else 0.0,
            "load.y": fixed.y if fixed else 0.0,
        }
        values.update({k: v for k, v in case.values.items() if k in LOAD_KEYS})
        mass = values["load.mass"]
        if mass < 0 or not math.isfinite(mass):
            raise CaseFailure(f"invalid parameters: load.mass = {mass:g}: must be ≥ 0 kg")
        if mass == 0:
            return None
        point = (float(values["load.x"]), float(values["load.y"]))
        try:
            check_car_point(point, params.geometry, "load (x, y)", floor=True)
            return Load(float(mass), (*point, params.geometry.floor_height))
        except ConfigError as exc:
            raise CaseFailure(f"invalid parameters: {exc}") from None

    def settle_time(
        self, load: Load | None, rails: tuple[float, ...], feedback: StateFeedback | None = None
    ) -> float:
        """Seconds of simulated settling before the scenario: the spec's ``settle``, else 0
        (the case starts from its static equilibrium; see the module docstring) — except for
        a zero-power law on shifted rails, whose steady state the equilibrium solver does
        not cover: :data:`ZERO_POWER_SETTLE` of simulated settling."""
        if self.spec.settle is not None:
            return self.spec.settle
        zero_power = feedback is not None and feedback.zero_power
        return ZERO_POWER_SETTLE if zero_power and any(rails) else 0.0

    def controller(self, params: Params, loads: tuple[Load, ...]) -> StateFeedback:
        """The fixed control law (the one for this case's controller settings when they are
        varied), or the law of a new design for this case."""
        if self.feedbacks:
            return self.feedbacks[controller_values(self.spec, params)]
        if self.feedback is not None:
            return self.feedback
        return _design(self.spec, params, loads).feedback

    def linear(
        self, feedback: StateFeedback, params: Params, loads: tuple[Load, ...]
    ) -> dict[str, Any]:
        """Stability and slowest pole of this case's linearised car under ``feedback``."""
        return linear_stability(feedback, params, loads)

    # -- evaluation ------------------------------------------------------------------------------

    def __call__(self, case: Case) -> dict[str, Any]:
        """Metrics of one case (raises :class:`~magguide.sweep.cases.CaseFailure`)."""
        p = self.case_params(case)
        load = self.case_load(case, p)
        loads = () if load is None else (load,)
        feedback = self.controller(p, loads)
        values = self.linear(feedback, p, loads)
        if self.spec.failure.unstable and not values["stable"]:
            raise CaseFailure(
                f"unstable: linearised closed loop (slowest pole "
                f"{values['slowest_pole']:+.4g} rad/s)",
                values,
            )
        if not any(m not in LINEAR_METRICS for m in self.spec.metric_names):
            return values
        values.update(self.simulate(case, p, feedback, load))
        return values

    def simulate(
        self, case: Case, params: Params, feedback: StateFeedback, load: Load | None
    ) -> dict[str, Any]:
        """Nonlinear metrics of the case (flattened, :data:`~magguide.sweep.cases.METRICS`)."""
        from ..sim.results import SETTLING_BAND

        res, settle = self.run(case, params, feedback, load)
        if not res.completed:
            raise CaseFailure(f"diverged: {res.stop_reason}", _partial(res))
        values = (
            windowed_metrics(res, settle, self.scenario.disturbance_start)
            if settle > 0
            else flatten(res._metrics(SETTLING_BAND, per_magnet=False))
        )  # the metrics without the power block's per-magnet integrals, which flatten drops
        values["touchdown_time"] = touchdown_time(res, settle)
        return values

    def run(
        self,
        case: Case,
        params: Params | None = None,
        feedback: StateFeedback | None = None,
        load: Load | None = None,
    ):
        """Simulate one case; return its :class:`~magguide.sim.results.Results` and the settling
        time [s] the scenario was delayed by (0: it starts from the static equilibrium), to
        look at a case closely, e.g. the worst.

        ``params``, ``feedback`` and ``load`` default to the case's own.
        """
        from ..errors import SimulationError
        from ..sim.simulation import BatchCase, case_setup, run_setup

        if params is None:
            params = self.case_params(case)
            load = self.case_load(case, params)
        if feedback is None:
            feedback = self.controller(params, () if load is None else (load,))
        rails = case.rail_offsets()
        settle = self.settle_time(load, rails, feedback)
        scenario = _delayed(self.scenario, settle, None)
        run_params = self.scenario.apply_parameters(params)
        sensors = None
        if self.spec.controller.sensing == "noisy":
            sensors = self._sensors(case, run_params, feedback)
        topo = default_topology(run_params.geometry)
        offsets = _gap_offsets(rails, topo) if any(rails) else None
        one = BatchCase(params, () if load is None else (load,), offsets, sensors)
        try:
            setup = case_setup(scenario, one, feedback, "rest" if settle > 0 else "equilibrium")
        except SimulationError as exc:
            raise CaseFailure(f"no static equilibrium under the load: {exc}") from None
        return run_setup(setup, chunk_time=np.inf), settle

    def warm_up(self) -> None:
        """Run the undisturbed car for two controller samples on the base parameters, so that
        numba compiles the engine's kernels (or loads them from its cache) once, in this
        process, before the workers start and find them in the cache."""
        from ..sim.simulation import prepare, run_setup

        feedback = self.feedback or _design(self.spec, self.base).feedback
        T = feedback.sample_time or 1.0 / self.base.controller.sample_rate
        quiet = replace(self.scenario, forces=(), loads=(), duration=2 * T)
        run_setup(prepare(quiet, params=self.base, controller=feedback))

    def _sensors(self, case: Case, params: Params, feedback: StateFeedback):
        from ..control.observer import sensor_model

        draw = case.index % self.spec.draws
        seed = int(
            np.random.SeedSequence(self.spec.seed, spawn_key=(draw, 1)).generate_state(1)[0]
        )
        n_pairs = default_topology(params.geometry).n_pairs
        return sensor_model(params, feedback.sample_time, n_pairs).chain(seed)

    def describe(self) -> dict[str, Any]:
        """What determines the results besides the spec (checked on resume)."""
        data = {
            "base": self.base.to_dict(),
            "scenario": repr(self.scenario),
            "gains": None if self.feedback is None else np.asarray(self.feedback.gains).tolist(),
        }
        if self.feedbacks:
            data["designs"] = {
                str(k): np.asarray(fb.gains).tolist() for k, fb in self.feedbacks.items()
            }
        text = json.dumps(data, sort_keys=True, default=str)
        return {"kind": "simulation", "hash": hashlib.sha256(text.encode()).hexdigest()[:16]}


def linear_stability(
    feedback: StateFeedback, params: Params, loads: tuple[Load, ...] = ()
) -> dict[str, Any]:
    """``stable`` and ``slowest_pole`` [rad/s, real part] of the full linearised car with
    ``params`` and ``loads`` under the law ``feedback`` (:func:`magguide.control.analysis.mimo_closed_loop`).

    The closed loop needs the law and the plant only
    (:func:`magguide.control.analysis.mimo_stability`: the same closed-loop matrix and
    eigenvalues, without python-control objects).

    Examples
    --------
    >>> from magguide import default_params
    >>> from magguide.control.design import design_controller
    >>> fb = design_controller(sample_rate=10e3).feedback
    >>> r = linear_stability(fb, default_params())
    >>> r["stable"], round(r["slowest_pole"], 2)
    (True, -5.77)
    """
    from ..control.analysis import mimo_stability

    # the closed loop of mimo_closed_loop in numpy only: its three control.ss objects
    # were most of the check (measured: 1.2 → 0.7 ms per case of wall-impact-mc)
    stable, slowest = mimo_stability(
        feedback, params, default_topology(params.geometry), tuple(loads)
    )
    return {"stable": bool(stable), "slowest_pole": float(slowest.real)}


def _gap_offsets(rails: tuple[float, ...], topology) -> np.ndarray:
    """d_j [m] of each magnet for constant face offsets (signs of :mod:`magguide.ride.rails`)."""
    from ..ride.rails import face_map

    fm = face_map(topology)
    e = np.asarray(rails, dtype=float).reshape(2, 3)  # [rail (+b, −b)][face (xp, xn, tip)]
    return fm.sign * e[fm.rail, fm.face]


def _delayed(scenario, settle: float, load: Load | None = None):
    """The scenario shifted by ``settle`` with ``load`` set down at t = 0."""
    from ..sim.scenarios import LoadSpec

    if settle == 0 and load is None:
        return scenario
    forces = tuple(replace(f, start=f.start + settle) for f in scenario.forces)
    loads = tuple(replace(ld, start=ld.start + settle) for ld in scenario.loads)
    if load is not None:
        loads = (
            LoadSpec(load.mass, position=load.position, start=0.0, label="sweep load"),
        ) + loads
    return replace(scenario, forces=forces, loads=loads, duration=scenario.duration + settle)


def flatten(metrics) -> dict[str, Any]:
    """:class:`magguide.sim.results.Metrics` → ``{metric name: value}`` (unsettled: ``inf``)."""
    out: dict[str, Any] = {
        "max_gap_deviation": metrics.max_gap_deviation,
        "min_gap": metrics.min_gap,
        "max_current": metrics.max_current,
        "max_voltage": metrics.max_voltage,
        "coil_energy": metrics.coil_energy,
        "touchdown": metrics.touchdown,
        "saturation": metrics.saturation,
    }
    for name in COORDINATE_NAMES:
        c = metrics.coordinates[name]
        out[f"{name}.peak"] = c.peak
        out[f"{name}.t_peak"] = c.t_peak
        out[f"{name}.settling_time"] = math.inf if c.settling_time is None else c.settling_time
    out.update(_power_values(metrics.power, metrics.offset_limit))
    return out


def _power_values(power, offset_limit) -> dict[str, Any]:
    return {
        "power.holding": power.holding,
        "power.mean": power.mean,
        "power.peak": power.peak,
        "power.energy": power.energy,
        "offset_limited": bool(offset_limit is not None and offset_limit.active),
    }


def windowed_metrics(res, settle: float, start: float) -> dict[str, Any]:
    """Metrics over ``t ≥ settle`` with times relative to it (see the module docstring).

    Parameters
    ----------
    res : magguide.sim.results.Results
    settle : float
        Start of the scenario in the run [s].
    start : float
        First disturbance in scenario time [s] (settling is counted from it).
    """
    from ..sim.layout import ACCUMULATORS
    from ..sim.results import settling

    k = int(np.searchsorted(res.time, settle - 1e-9))
    t = res.time[k:] - settle
    q = res.q[k:] - res.q[k]
    gaps = res.gaps[k:]
    coil = ACCUMULATORS.index("coil_loss")
    kinds = {e.kind for e in res.events}
    out: dict[str, Any] = {
        "max_gap_deviation": float(np.max(np.abs(gaps - res.nominal_gap))),
        "min_gap": float(np.min(gaps)),
        "max_current": float(np.max(np.abs(res.currents[k:]))),
        "max_voltage": float(np.max(np.abs(res.voltages[k:]))),
        "coil_energy": float(res.energy[-1, coil] - res.energy[k, coil]),
        "touchdown": "touchdown" in kinds,
        "saturation": bool(kinds & {"voltage_saturation", "current_limit"}),
    }
    for i, name in enumerate(COORDINATE_NAMES):
        c = settling(t, q[:, i], start)
        out[f"{name}.peak"] = c.peak
        out[f"{name}.t_peak"] = c.t_peak
        out[f"{name}.settling_time"] = math.inf if c.settling_time is None else c.settling_time
    out.update(_power_values(res._power(settle, per_magnet=False), res.offset_limit))
    return out


def touchdown_time(res, settle: float = 0.0) -> float:
    """Start of the first touchdown event in scenario time [s] (NaN if none)."""
    starts = [e.start for e in res.events if e.kind == "touchdown"]
    return min(starts) - settle if starts else math.nan


def _partial(res) -> dict[str, Any]:
    kinds = {e.kind for e in res.events}
    return {
        "touchdown": "touchdown" in kinds,
        "saturation": bool(kinds & {"voltage_saturation", "current_limit"}),
        "min_gap": float(np.min(res.gaps)) if res.gaps.size else None,
    }


def _design(spec: SweepSpec, params: Params, loads: tuple[Load, ...] = ()):
    from ..control.design import design_controller

    c = spec.controller
    rate = None
    if c.kind == "digital":
        rate = c.sample_rate if c.sample_rate is not None else params.controller.sample_rate
    return design_controller(
        params, method=c.method, sample_rate=rate, delay=c.delay if rate else None, loads=loads
    )


def base_params(spec: SweepSpec) -> Params:
    """The spec's ``config`` file (or the defaults) with its ``base`` overrides."""
    p = load_params(spec.config) if spec.config else load_params(None)
    return p.with_overrides(spec.base) if spec.base else p


def build_evaluator(spec: SweepSpec) -> SimulationEvaluator:
    """Parse the scenario, resolve the base parameters and make the fixed design once.

    Raises
    ------
    ConfigError
        If the scenario is unknown, it sets a parameter the sweep varies, or a varied
        sensor parameter would have no effect.
    DesignError
        If the fixed design fails.
    """
    from ..sim.scenarios import load_scenario

    scenario = load_scenario(spec.scenario)
    if spec.duration is not None:
        scenario = scenario.with_duration(spec.duration)
    own = {f"{s}.{k}" for s, values in dict(scenario.parameters).items() for k in values}
    clash = [k for k in spec.keys if k in own]
    if clash:
        raise ConfigError(
            f"vary.{clash[0]}: scenario {scenario.name!r} sets this parameter itself"
        )
    noisy = spec.controller.sensing == "noisy"
    sensors = [k for k in spec.keys if k.startswith("sensors.")]
    if sensors and not noisy:
        raise ConfigError(
            f'vary."{sensors[0]}": has no effect with ideal sensing '
            '(set [sweep.controller] sensing = "noisy")'
        )
    base = scenario.apply_parameters(base_params(spec))
    _check_case_size(spec, scenario, base)
    fixed = spec.controller.design == "fixed"
    feedback = _design(spec, base).feedback if fixed else None
    feedbacks = fixed_designs(spec, base) if fixed else {}
    return SimulationEvaluator(
        spec=spec, base=base, scenario=scenario, feedback=feedback, feedbacks=feedbacks
    )


def controller_keys(spec: SweepSpec) -> tuple[str, ...]:
    """The varied keys of the ``[controller]`` section (they change the design)."""
    return tuple(k for k in spec.keys if k.startswith("controller."))


def controller_values(spec: SweepSpec, params: Params) -> tuple:
    """The values of :func:`controller_keys` in ``params`` (the key of a fixed design)."""
    return tuple(getattr(params.controller, k.partition(".")[2]) for k in controller_keys(spec))


def fixed_designs(spec: SweepSpec, base: Params) -> dict[tuple, StateFeedback]:
    """One fixed design per combination of the varied controller keys' grid values (made on
    the base parameters, as installed); empty when no controller key is varied.

    Raises
    ------
    ConfigError
        A controller key drawn from a distribution (a fixed design cannot follow it).
    """
    import itertools

    keys = controller_keys(spec)
    drawn = [k for k in keys if k in spec.random_keys]
    if drawn:
        raise ConfigError(
            f'vary."{drawn[0]}": a fixed design cannot follow drawn controller values; '
            'give grid values or set [sweep.controller] design = "redesign"'
        )
    out: dict[tuple, StateFeedback] = {}
    for combo in itertools.product(*(spec.vary[k].points for k in keys)) if keys else ():
        over: dict[str, Any] = {}
        for k, v in zip(keys, combo, strict=True):
            over[k.partition(".")[2]] = key_value(k, v)
        try:
            p = base.with_overrides({"controller": over})
        except ConfigError as exc:
            raise ConfigError(f"fixed design: {exc}") from None
        out[controller_values(spec, p)] = _design(spec, p).feedback
    return out


def _check_case_size(spec: SweepSpec, scenario, base: Params) -> None:
    """Refuse, before any case runs, a fixed load off the floor and cases whose runs would
    not fit in memory (the longest settle the spec allows, the scenario's duration)."""
    from ..model.topology import default_topology
    from ..sim.layout import OutputLayout, StepGrid

    fixed = spec.load is not None and not any(k in spec.vary for k in LOAD_KEYS)
    if fixed and spec.load.mass > 0:  # varied ones fail per case, with their reason
        point = (spec.load.x, spec.load.y)
        check_car_point(point, base.geometry, "[sweep.load] (x, y)", floor=True)
    settle = spec.settle if spec.settle is not None else ZERO_POWER_SETTLE  # the longest
    duration = scenario.duration + settle
    topo = default_topology(base.geometry)
    grid = StepGrid.build(
        1.0 / base.controller.sample_rate,
        base.simulation.step,
        base.simulation.output_rate,
        duration,
        base.simulation.integrator,
    )
    check_run_memory(
        grid.n_rows,
        OutputLayout(topo.n_actuators, topo.n_pairs).width,
        f"each case, simulating {duration:.4g} s,",
        "shorten duration or settle, or lower simulation.output_rate",
    )


__all__ = [
    "LINEAR_METRICS",
    "ZERO_POWER_SETTLE",
    "RAIL_FACES",
    "RAIL_KEYS",
    "SimulationEvaluator",
    "build_evaluator",
    "flatten",
    "windowed_metrics",
]
