"""Ride comfort during travel: magnetic guides (the paper's or the comfort controller, ideal
or realistic sensing) against roller guides.

A run (:class:`~magguide.ride.travel.TravelProfile`) moves the car over seeded rails
(:class:`~magguide.ride.rails.RailSet`); every magnet's gap sees its rail face at its current
height, ``δ_j = δ0 − n_j·u(r_j) + d_j(t)`` with ``d_j, ḋ_j`` from
:func:`~magguide.ride.rails.gap_offsets_at`, and the linear motors' normal force
(:mod:`magguide.ride.motor`) acts on the car. The nonlinear engine (:mod:`magguide.sim.engine`)
simulates the car under the digital controller at ``controller.sample_rate`` with one of
two kinds of sensing:

``ideal``
    The paper's reference: the full state ``(∫q̃, q̃, q̃̇, Θ̃)`` is fed back exactly
    (velocity included), no sensor noise, computation delay as ``controller.computation_delay``.
``realistic``
    Gap and current sensors only (:func:`magguide.control.observer.sensor_model`; defaults: 2 µm rms
    gap noise, 5 kHz first-order sensor bandwidth, 0.1 µm gap and 1 mA current quantisation,
    10 mA rms current noise), per-DOF observers (``observer.kind``, Kalman by default) and one sample of
    computation delay (the design made for it). With ``noise=False`` only the random noise is
    switched off (filter, quantisation, observers and delay stay), which isolates its effect.

``controller="comfort"`` runs the comfort controller of :mod:`magguide.control.comfort`
instead (designed for the run's speed): realistic sensing is its gap and current sensors,
both gaps of every pair and the accelerometers of ``[sensors.accelerometers]`` (noise,
bias, drift; ``noise=False`` switches those off), ideal sensing the same channels without
any error; the engine gives it, per sample, the speed schedule ρ(|v|) and (with
``feedforward``) the ripple feedforward's voltages from the car's known height.

Start. The engine starts at its working point (q = 0, Θ = 0). Its origin is put at the
rigid pose q0 that best fits the gap offsets where the car stands before the run
(:func:`start_pose`; the offsets become ``d_j − G_j q0``, a constant shift of the shaft
frame whose effect on the exact kinematics is of second order, about ``r·θ²`` ≈ µm). The
car then hangs at standstill for :data:`SETTLE_TIME` before ``t = 0`` (not part of the
results): the remaining offsets (blade thickness, gauge) rise smoothly from zero over its
first half (a gentle lift-off, so that neither controller nor observers start with a jump
in their measurements) and the controller settles them, the motor force and any loads in
the second half. Reported poses are ``q0 + q``. The roller guides start in their static
equilibrium (:func:`~magguide.ride.rollerguide.simulate_roller_guides`).

Passenger accelerations are the car's accelerations at ``comfort.passenger_point`` (floor
centre by default), from ``q̈`` by central differences of the output ``q̇`` (2 kHz by
default), and go to :func:`magguide.ride.comfort.comfort_metrics`.

A touchdown on the backup guides (for example a rail step larger than the gap margin
``gap.nominal − gap.backup``) is physics: it is reported as an event and the values stay
finite. If a gap closes completely the engine stops the run; the comfort metrics then cover
the part that was simulated and the case is marked not completed.

Examples
--------
>>> from magguide import default_params
>>> from magguide.ride import simulate_travel
>>> p = default_params().with_overrides({"travel": {"height": 3.0, "dwell": 0.1}})
>>> run = simulate_travel(p, sensing="realistic")
>>> run.completed, run.touchdown, run.acceleration.shape[1]
(True, False, 3)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..errors import ConfigError, SimulationError
from ..model.carbody import Load, load_weight_force
from ..model.carbody import generalized_force as point_generalized_force
from ..model.topology import Topology, default_topology
from ..params import Params, as_params
from ..sim._kernels import travel_inputs
from ..sim.simulation import CHUNK_TIME
from ..validation import warn
from .comfort import ComfortMetrics, comfort_metrics, passenger_acceleration, passenger_point
from .motor import LinearMotors
from .rails import FaceProfile, RailSet, face_map
from .travel import TravelProfile

SENSING: tuple[str, ...] = ("ideal", "realistic")
"""Sensing kinds of the magnetic guides."""

CONTROLLERS: tuple[str, ...] = ("paper", "comfort")
"""Controllers of the magnetic guides: the paper's state feedback and the comfort controller."""

SETTLE_TIME = 1.0
"""Standstill simulated before ``t = 0`` so that the magnetic car starts settled [s]."""

ROLLER_LABEL = "roller guides"
"""Name of the roller-guide case."""


# -- inputs of the engine ----------------------------------------------------------------------


def _pack_faces(
    faces: Sequence[FaceProfile],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(X, C, jumps, meta) of :func:`~magguide.sim._kernels.travel_inputs` for one face per guide, padded.

    meta rows: n_intervals, n_joints, joint width.
    """
    polys = [f.smooth for f in faces]
    for pp in polys:
        if np.asarray(pp.c).ndim != 2:
            raise ConfigError("rail profiles must be scalar piecewise polynomials")
    k = max(np.asarray(pp.c).shape[0] for pp in polys)
    m = max(np.asarray(pp.x).size - 1 for pp in polys)
    nj = max((0 if f.joints is None else f.joints.positions.size) for f in faces)
    X = np.full((len(faces), m + 1), np.inf)
    C = np.zeros((len(faces), m, k))  # an interval's coefficients side by side
    J = np.zeros((len(faces), 3, max(nj, 1)))
    meta = np.zeros((len(faces), 3))
    for j, (f, pp) in enumerate(zip(faces, polys, strict=True)):
        x, c = np.asarray(pp.x, float), np.asarray(pp.c, float)
        X[j, : x.size] = x
        C[j, : c.shape[1], k - c.shape[0] :] = c.T  # lower order: leading zero coefficients
        meta[j, 0] = c.shape[1]
        meta[j, 2] = 1.0
        if f.joints is not None and f.joints.positions.size:
            js = f.joints
            n = js.positions.size
            J[j, 0, :n] = js.positions
            J[j, 1, :n] = np.concatenate([[0.0], np.cumsum(js.steps)])[:-1]
            J[j, 2, :n] = js.steps
            meta[j, 1] = n
            meta[j, 2] = js.transition
    return X, C, J, meta


@dataclass
class TravelInputs:
    """The engine's input schedule of a run: rail offsets per magnet and the motor force.

    Engine time ``τ`` counts from the start of the settling standstill: the run's time is
    ``t = τ − settle``. Loads aboard add their weights' moments (constant).

    Every input here is continuous in time (the rails are C¹, the motor force smooth), so
    when the engine asks for the Runge–Kutta stage times of its step grid (``step`` given), the
    inputs are evaluated once per half step and shared between a step's end and the next
    one's start (their left and right limits agree); any other times are evaluated directly.

    Parameters
    ----------
    profile : TravelProfile
        The run.
    rails : RailSet
        The rails (they must cover every magnet's heights).
    topology : Topology
        The magnets (their directions pick the faces, see :func:`magguide.ride.rails.face_map`).
    motors : LinearMotors or None
        Normal-force disturbance, or None for none.
    settle : float
        Standstill before the run [s].
    static_force : ndarray, shape (6,)
        Constant generalised force (loads' weights) [N, N·m].
    step : float, optional
        The engine's step h [s] (enables the half-step evaluation).
    start_pose : ndarray, shape (6,), optional
        Pose q0 [m, rad] taken as the engine's origin: the offsets are ``d_j − G_j q0``
        (a constant shift of the shaft frame; see :func:`start_pose`).
    fade : float
        The offsets rise from 0 with a smoothstep over engine times ``[0, fade]`` [s] (a
        gentle start inside the standstill; 0: none). Must end before the run starts.
    """

    profile: TravelProfile
    rails: RailSet
    topology: Topology
    motors: LinearMotors | None = None
    settle: float = 0.0
    static_force: np.ndarray = field(default_factory=lambda: np.zeros(6))
    step: float | None = None
    start_pose: np.ndarray | None = None
    fade: float = 0.0
    _map: Any = field(init=False, repr=False)
    _packed: tuple[np.ndarray, ...] = field(init=False, repr=False)
    _n_motors: int = field(init=False, repr=False)
    _cache: tuple[Any, tuple[np.ndarray, ...]] | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        fm = face_map(self.topology)
        self._map = fm
        lo, hi = self.profile.z_range
        self.rails.check_covers(lo + float(fm.height.min()), hi + float(fm.height.max()))
        self._cache = None
        faces = [self.rails.faces[3 * fm.rail[j] + fm.face[j]] for j in range(fm.rail.size)]
        X, C, jumps, meta = _pack_faces(faces)
        q0 = np.zeros(6) if self.start_pose is None else np.asarray(self.start_pose, float)
        shift = self.topology.gap_jacobian @ q0
        guides = np.column_stack([fm.height, fm.sign, shift, meta])
        # motors: phase and generalised force per newton g_i (Q = Σ_i F_i(z) g_i); row 0
        # also carries mean, amplitude, wavenumber and the static force
        m = self.motors
        n_mot = 1 if m is None else len(m.phases)
        motors = np.zeros((n_mot, 16))
        motors[0, 10:16] = np.asarray(self.static_force, dtype=float)
        self._n_motors = 0 if m is None else n_mot
        if m is not None:
            for i, (r, n) in enumerate(zip(m.points, m.normals, strict=True)):
                motors[i, 0] = m.phases[i]
                motors[i, 1:7] = point_generalized_force(n, r)
            motors[:, 7] = m.mean
            motors[0, 8] = m.amplitude
            motors[0, 9] = 2.0 * math.pi / m.pole_pitch
        self._packed = tuple(
            np.ascontiguousarray(a, dtype=float) for a in (guides, X, C, jumps, motors)
        )

    def _staged_steps(self, t: np.ndarray) -> int:
        """n if t are the stage times of n steps of the grid (see :func:`stage_times`), else 0."""
        h = self.step
        if h is None or t.ndim != 2 or t.shape[1] != 3 or t.shape[0] == 0:
            return 0
        n = t.shape[0]
        k0 = round(float(t[0, 0]) / h)
        k = k0 + np.arange(n, dtype=float)
        tol = 1e-6 * h
        on_grid = (
            np.max(np.abs(t[:, 0] - k * h)) <= tol
            and np.max(np.abs(t[:, 1] - (k + 0.5) * h)) <= tol
            and np.max(np.abs(t[:, 2] - (k + 1.0) * h)) <= tol
        )
        return n if on_grid else 0

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(d, ḋ, Q) at t, computed once per t object (the engine asks for Q, then d)."""
        if self._cache is not None and self._cache[0] is t:
            return self._cache[1]
        n = self._staged_steps(t)
        if n:
            k0 = round(float(t[0, 0]) / self.step)
            times = (2 * k0 + np.arange(2 * n + 1)) * (0.5 * self.step)
            rows, stages = n, 3
        else:
            times = t.ravel()
            rows, stages = times.size, 1
        z, v, _, _ = self.profile.state(times - self.settle)
        nm = self.topology.n_actuators
        d = np.empty((rows, stages, nm))
        dd = np.empty((rows, stages, nm))
        Q = np.empty((rows, stages, 6))
        guides, X, C, jumps, motors = self._packed
        travel_inputs(z, v, n > 0, guides, X, C, jumps, motors, self._n_motors, d, dd, Q)
        if self.fade > 0 and float(np.min(times)) < self.fade:
            # offsets r(τ)·d with r the C¹ smoothstep: rates r·ḋ + r'·d
            u = np.clip(t / self.fade, 0.0, 1.0).reshape(rows, stages, 1)
            r, dr = u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / self.fade
            dd = r * dd + dr * d
            d = r * d
        out = (
            d.reshape(t.shape + (nm,)),
            dd.reshape(t.shape + (nm,)),
            Q.reshape(t.shape + (6,)),
        )
        self._cache = (t, out)
        return out

    def generalized_force(self, t: np.ndarray) -> np.ndarray:
        """Q_ext [N, N·m] at engine times t [s], shape ``t.shape + (6,)``."""
        return self._evaluate(np.asarray(t, dtype=float))[2]

    def motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Height z [m] and speed v [m/s] of the car at engine times t [s] (what the drive
        knows: the comfort controller's schedule and feedforward use it)."""
        z, v, _, _ = self.profile.state(np.asarray(t, dtype=float) - self.settle)
        return z, v

    def rail_offsets(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d, ḋ) per magnet [m, m/s] at engine times t [s], shape ``t.shape + (n_magnets,)``."""
        d, dd, _ = self._evaluate(np.asarray(t, dtype=float))
        return d, dd


def start_pose(rails: RailSet, topology: Topology, profile: TravelProfile) -> np.ndarray:
    """Rigid pose q0 [m, rad] that best fits the gap offsets at the start of a run.

    Least squares ``min ‖G q0 − d(0)‖`` over the magnets (``δ = δ0 − G q + d``): the pose in
    which the car's gaps are closest to nominal where it stands before the run. Opposed
    magnets share a line of action and J is square, so the fit meets every pair's mean
    offset ``(d_pos − d_neg)/2`` exactly and splits the rest, the blade-thickness and gauge
    variations, evenly between the pair's two gaps.

    Examples
    --------
    >>> from magguide import default_params, default_topology
    >>> p = default_params()
    >>> topo = default_topology(p.geometry)
    >>> run = TravelProfile(height=10.0)
    >>> q0 = start_pose(RailSet.for_travel(p, run, topo), topo, run)
    >>> q0.shape, bool(abs(q0[0]) < 1e-3)
    ((6,), True)
    """
    from .rails import gap_offsets_at

    z0, v0, _, _ = profile.state(np.array([0.0]))
    d0, _ = gap_offsets_at(rails, topology, z0, v0)
    return np.linalg.lstsq(topology.gap_jacobian, d0[0], rcond=None)[0]


# -- one run -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class TravelRun:
    """One guide type and setting driven over a run (SI units).

    Attributes
    ----------
    guide : str
        ``magnetic`` or ``roller``.
    sensing : str or None
        ``ideal`` or ``realistic`` (magnetic), None (roller).
    noise : bool or None
        Sensor noise on (realistic magnetic), None where it does not apply.
    label : str
        Human-readable name.
    t : ndarray, shape (n,)
        Times [s] from the start of the run (the settling standstill excluded).
    q : ndarray, shape (n, 6)
        Pose [m, rad].
    acceleration : ndarray, shape (n, 3)
        Passenger-point acceleration [m/s²].
    comfort : ComfortMetrics
        Of the horizontal accelerations.
    controller : str or None
        ``paper`` or ``comfort`` (magnetic), None (roller).
    feedforward : bool or None
        The comfort controller's ripple feedforward on or off; None where it does not
        apply (paper controller, rollers).
    touchdown : bool
        A backup guide touched (magnetic); False for rollers.
    completed : bool
        The run reached its end (False if a gap closed and the engine stopped).
    stop_reason : str
        Why it stopped early ('' if completed).
    events : tuple
        :class:`magguide.sim.results.Event` of the engine (magnetic) or empty.
    contact_lost : bool
        A roller lifted off its face (roller) — False for magnetic guides.
    min_gap : float or None
        Smallest air gap of any magnet during the run [m] (magnetic).
    wall_time : float
        Computing time of the simulation (engine and inputs; roller: the whole model) [s].
    simulated_time : float
        Simulated time including the settling standstill [s].
    results : Results or None
        The engine's full results (magnetic).
    """

    guide: str
    sensing: str | None
    noise: bool | None
    label: str
    t: np.ndarray
    q: np.ndarray
    acceleration: np.ndarray
    comfort: ComfortMetrics
    controller: str | None = None
    feedforward: bool | None = None
    touchdown: bool = False
    completed: bool = True
    stop_reason: str = ""
    events: tuple = ()
    contact_lost: bool = False
    min_gap: float | None = None
    wall_time: float = 0.0
    simulated_time: float = 0.0
    results: Any = field(default=None, repr=False)

    @property
    def real_time_factor(self) -> float:
        """Simulated time per computing time [-] (≥ 1: faster than real time)."""
        return self.simulated_time / self.wall_time if self.wall_time > 0 else math.inf

    @property
    def energy_per_trip(self) -> float | None:
        """Copper energy ∫ Σ R·i² dt of the coils over the run [J] (None for rollers)."""
        return None if self.guide != "magnetic" else self.results.power().energy

    def power_dict(self) -> dict[str, Any] | None:
        """The run's power block without the per-magnet table (None for rollers)."""
        if self.guide != "magnetic":
            return None
        out = self.results.power().to_dict()
        out.pop("per_magnet")
        return out

    @property
    def coil_power(self) -> float | None:
        """Mean Joule power of all coils over the run [W] (magnetic), None for rollers."""
        if self.guide != "magnetic" or self.results is None:
            return None
        return float(np.mean(np.sum(self.results.coil_power, axis=1)))

    @property
    def weighted(self) -> np.ndarray:
        """W_d-weighted x and y accelerations [m/s²], shape (n, 2)."""
        from .comfort import weight_wd

        return weight_wd(self.acceleration[:, :2], 1.0 / float(self.t[1] - self.t[0]))

    def case_dict(self) -> dict[str, Any]:
        """The JSON entry of this case (see :meth:`RideComparison.to_dict`)."""
        return {
            "guide": self.guide,
            "controller": self.controller,
            "feedforward": self.feedforward,
            "sensing": self.sensing,
            "noise": self.noise,
            "label": self.label,
            "constant_speed": _window_dict(self.comfort.constant_speed),
            "whole_run": _window_dict(self.comfort.whole_run),
            "touchdown": self.touchdown,
            "contact_lost": self.contact_lost,
            "completed": self.completed,
            "stop_reason": self.stop_reason,
            "min_gap": self.min_gap,
            "events": [e.to_dict() for e in self.events],
            "wall_time": self.wall_time,
            "simulated_time": self.simulated_time,
            "real_time_factor": self.real_time_factor,
            "energy_per_trip": self.energy_per_trip,
            "power": self.power_dict(),
            "coil_power": self.coil_power,
        }


def _window_dict(w) -> dict[str, Any] | None:
    if w is None:
        return None
    out: dict[str, Any] = {"start": w.start, "end": w.end}
    for name in ("x", "y"):
        a = getattr(w, name)
        out[name] = {
            "a95_mg": a.a95_mg,
            "max_peak_to_peak_mg": a.max_peak_to_peak_mg,
            "rms_mg": a.rms_mg,
            "max_jerk": a.max_jerk,
            "n_peak_to_peak": a.n_peak_to_peak,
        }
    return out


def travel_params(
    params: Params | None = None,
    *,
    speed: float | None = None,
    height: float | None = None,
    seed: int | None = None,
) -> Params:
    """``params`` with the run's speed [m/s], height [m] and the seed of rails and noise.

    ``seed`` sets both ``simulation.seed`` (sensor noise) and ``rails.seed``.

    Raises
    ------
    ConfigError
        One line naming ``travel.speed``, ``travel.height`` or ``simulation.seed``.
    """
    p = as_params(params)
    over: dict[str, dict[str, Any]] = {}
    if speed is not None:
        over.setdefault("travel", {})["speed"] = speed
    if height is not None:
        over.setdefault("travel", {})["height"] = height
    if seed is not None:
        over["simulation"] = {"seed": seed}
        over["rails"] = {"seed": seed}
    return p.with_overrides(over) if over else p


class MagneticController(NamedTuple):
    """The digital controller of a sensing mode, as :func:`magnetic_controller` makes it.

    Attributes
    ----------
    controller : magguide.control.law.LinearController
        What the engine applies (the full-state law, the observer-based compensator or the
        comfort controller).
    design : magguide.control.design.Design or magguide.control.comfort.ComfortDesign
        The design it comes from (its sample time and feedback).
    label : str
        Name of the case in tables and figures.
    """

    controller: Any
    design: Any
    label: str


def magnetic_controller(
    params: Params,
    topology: Topology,
    sensing: str = "ideal",
    observer: str | None = None,
    loads: Sequence[Load] = (),
    controller: str = "paper",
    design=None,
) -> MagneticController:
    """The digital controller for ``sensing``: (LinearController, Design, label).

    ``paper`` (the state-feedback design of ``controller.method``, ``paper`` when that is
    ``comfort``): ``ideal`` is the full-state law
    (:meth:`magguide.sim.engine.LinearController.from_feedback`) with the delay setting of
    ``controller.computation_delay``; ``realistic`` the design with one sample of delay and
    the observer-based compensator of :func:`magguide.control.observer.observer_compensator`
    (``observer`` overrides ``observer.kind``). ``comfort``: the law of
    :func:`magguide.control.comfort.design_comfort` for the run's speed (or ``design``, a
    :class:`~magguide.control.comfort.ComfortDesign` to reuse); its sensing is chosen by
    :func:`simulate_travel`.

    Raises
    ------
    ConfigError
        Unknown sensing or controller.
    """
    from ..control.design import design_controller
    from ..control.law import LinearController
    from ..control.observer import design_observers, observer_compensator

    if sensing not in SENSING:
        raise ConfigError(f"sensing = {sensing!r}: must be one of {', '.join(SENSING)}")
    if controller not in CONTROLLERS:
        raise ConfigError(f"controller = {controller!r}: must be one of {', '.join(CONTROLLERS)}")
    if controller == "comfort":
        from ..control.comfort import design_comfort

        d = (
            design
            if design is not None
            else design_comfort(params, topology=topology, loads=loads)
        )
        return MagneticController(d.linear_controller(), d, "magnetic, comfort")
    if params.controller.method == "comfort":
        params = params.with_overrides({"controller": {"method": "paper"}})
    rate = params.controller.sample_rate
    if sensing == "ideal":
        d = design_controller(params, sample_rate=rate, topology=topology, loads=loads)
        ctrl = LinearController.from_feedback(d.feedback, topology)
        label = "magnetic, ideal full state" + (", 1 sample delay" if d.delay else "")
        return MagneticController(ctrl, d, label)
    d = design_controller(params, sample_rate=rate, delay=True, topology=topology, loads=loads)
    obs = design_observers(d, params, kind=observer)
    comp = observer_compensator(d, obs, topology)
    return MagneticController(comp.linear_controller(), d, f"magnetic, {obs.kind} observers")


def case_label(controller_label: str, sensing: str, noise: bool) -> str:
    """The name of a magnetic case everywhere (tables, figures, JSON ``label``): the
    controller's label of :func:`magnetic_controller`, with the sensor noise for
    realistic sensing.

    Examples
    --------
    >>> case_label("magnetic, kalman observers", "realistic", False)
    'magnetic, kalman observers, no sensor noise'
    """
    if sensing != "realistic":
        return controller_label
    return controller_label + (", sensor noise" if noise else ", no sensor noise")


def simulate_travel(
    params: Params | None = None,
    *,
    profile: TravelProfile | None = None,
    rails: RailSet | None = None,
    sensing: str = "ideal",
    noise: bool = True,
    observer: str | None = None,
    loads: Sequence[Load] = (),
    motors: bool = True,
    settle: float = SETTLE_TIME,
    progress: Callable[[float, float], None] | None = None,
    controller: str | MagneticController = "paper",
    feedforward: bool | None = None,
) -> TravelRun:
    """Simulate the magnetically guided car over a run on the nonlinear engine.

    Parameters
    ----------
    params : Params, optional
        All settings; default the defaults (``[travel]``, ``[rails]``, ``[motor]``,
        ``[controller]``, ``[sensors]``, ``[observer]``, ``[simulation]``, ``[comfort]``).
    profile : TravelProfile, optional
        Default from ``params.travel``.
    rails : RailSet, optional
        Default :meth:`RailSet.for_travel` of ``params`` (seeded).
    sensing : {'ideal', 'realistic'}
        See the module docstring.
    noise : bool
        Realistic sensing only: random sensor noise on (seed ``simulation.seed``) or off.
    observer : {'kalman', 'luenberger'}, optional
        Overrides ``observer.kind``.
    loads : sequence of Load
        Loads aboard during the whole run.
    motors : bool
        Include the linear motors' normal force.
    settle : float
        Standstill simulated before the run [s] (≥ 0).
    progress : callable, optional
        ``progress(t, duration)`` after each chunk [s].
    controller : {'paper', 'comfort'} or MagneticController
        The paper's controller (default) or the comfort controller, designed here; or
        what :func:`magnetic_controller` made for this ``sensing`` (to reuse one design
        for several runs).
    feedforward : bool, optional
        Comfort controller: the motor ripple's feedforward on or off (default
        ``controller.comfort.feedforward``); it needs the motors (``motors=True``).

    Returns
    -------
    TravelRun

    Raises
    ------
    ConfigError
        Invalid sensing, settle time or rails that do not cover the run.
    """
    from ..control.observer import sensor_model
    from ..sim.layout import StepGrid
    from ..sim.scenarios import Scenario
    from ..sim.simulation import assemble, run_setup

    p = as_params(params)
    if not (math.isfinite(settle) and settle >= 0):
        raise ConfigError(f"settle = {settle!r}: must be >= 0 s")
    topo = default_topology(p.geometry)
    prof = profile if profile is not None else TravelProfile.from_params(p.travel)
    check_travel_memory(p, prof, topo, rollers=False, settle=settle)  # before rails, designs
    rails = rails if rails is not None else RailSet.for_travel(p, prof, topo)
    if isinstance(controller, str):
        controller = magnetic_controller(p, topo, sensing, observer, loads, controller)
    ctrl, design, label = controller
    is_comfort = getattr(design, "method", None) == "comfort"
    T = float(design.sample_time)
    sensors = None
    if is_comfort:
        sensors = design.sensor_chain(noise=noise, ideal=sensing == "ideal")
        label += ", " + ("ideal sensors" if sensing == "ideal" else "realistic sensing")
    if sensing == "realistic":
        if not is_comfort:
            sensors = sensor_model(p, T, topo.n_pairs, noise=noise).chain(p.simulation.seed)
        label = case_label(label, sensing, noise)
    ff = None
    if is_comfort:
        ff = p.controller.comfort.feedforward if feedforward is None else bool(feedforward)
        ff = ff and motors
        label += ", feedforward" if ff else ", no feedforward"
    # the run starts on an output row: round the standstill to whole output intervals
    sim = p.simulation
    row_dt = StepGrid.row_interval(T, sim.step, sim.output_rate)
    settle = round(settle / row_dt) * row_dt
    grid = StepGrid.build(T, sim.step, sim.output_rate, settle + prof.duration, sim.integrator)
    static = np.zeros(6)
    for load in loads:
        static += load_weight_force(load)
    q0 = start_pose(rails, topo, prof)
    inputs = TravelInputs(
        prof, rails, topo, LinearMotors.from_params(p) if motors else None, settle, static,
        step=grid.step, start_pose=q0, fade=0.5 * settle,
    )  # fmt: skip
    sample_inputs = None
    if is_comfort:
        from ..control.comfort import ripple_feedforward

        model = ripple_feedforward(p, topo, design.gains, T) if ff else None
        sample_inputs = design.sample_inputs(inputs.motion, model)
    feedback = design if is_comfort else design.feedback
    setup = assemble(
        Scenario("travel", grid.duration), p, topo, feedback, ctrl, grid, inputs,
        [(0, ld) for ld in loads], label, sensors, disturbance=(settle, None),
        sample_inputs=sample_inputs,
    )  # fmt: skip
    # without progress, long chunks: less Python between kernel calls
    res = run_setup(setup, progress, chunk_time=None if progress else 4 * CHUNK_TIME)
    wall = res.wall_time
    first = int(round(settle / row_dt))
    if res.time.size - first < 8:
        raise SimulationError(
            f"{label}: the run stopped at t = {res.time[-1] - settle:.3g} s, before it began "
            f"({res.stop_reason}); the rails at the start do not leave the car room "
            "(check rails.joint_step, rails.gauge_amplitude)"
        )
    # rows of the run: from its start to its end (the grid rounds the duration up)
    last = min(res.time.size, first + int(math.floor(prof.duration / row_dt + 1e-9)) + 1)
    # q̈ of the kept rows only (with one neighbour each side: the same central differences
    # as over the whole run, without a run-length temporary)
    lo, hi = max(first - 1, 0), min(last + 1, res.time.size)
    qdd = np.gradient(res.qd[lo:hi], res.time[lo:hi], axis=0)[first - lo : last - lo]
    run_res = _crop(res, first, last, settle, q0)
    point = passenger_point(p)
    acc = passenger_acceleration(qdd, point)
    metrics = _metrics(run_res.time, acc, prof, label, p)
    kinds = {e.kind for e in run_res.events}
    return TravelRun(
        guide="magnetic",
        sensing=sensing,
        noise=bool(noise) if sensing == "realistic" else False,
        controller="comfort" if is_comfort else "paper",
        feedforward=ff,
        label=label,
        t=run_res.time,
        q=run_res.q,
        acceleration=acc,
        comfort=metrics,
        touchdown="touchdown" in kinds,
        completed=res.completed,
        stop_reason=res.stop_reason,
        events=run_res.events,
        min_gap=float(np.min(res.step_min_gap)) if res.step_min_gap.size else None,
        wall_time=wall,
        simulated_time=float(res.time[-1]) if res.time.size else 0.0,
        results=run_res,
    )


def check_travel_memory(
    p: Params,
    prof: TravelProfile,
    topo: Topology,
    rollers: bool = True,
    settle: float = SETTLE_TIME,
) -> None:
    """Refuse, before anything runs, a run whose output rate is too low for the comfort
    metrics or whose magnetic (or, with ``rollers``, roller-guide) simulation would not fit
    in memory.

    Raises
    ------
    ConfigError
        One line with the rate or the estimate and what to change.
    """
    from ..model.iso2631 import WD_MIN_RATE
    from ..sim.layout import OutputLayout, StepGrid
    from ..validation import check_run_memory
    from .rollerguide import check_roller_memory

    T = 1.0 / p.controller.sample_rate
    sim = p.simulation
    row_rate = 1.0 / StepGrid.row_interval(T, sim.step, sim.output_rate)
    if row_rate < WD_MIN_RATE * (1 - 1e-9):
        raise ConfigError(
            f"simulation.output_rate = {sim.output_rate:g} Hz (--output-rate): a travel's "
            f"comfort metrics need output samples at {WD_MIN_RATE:g} Hz or more (the W_d "
            f"filter), allowed [{WD_MIN_RATE:g}, 1e6] Hz"
        )
    grid = StepGrid.build(T, sim.step, sim.output_rate, settle + prof.duration, sim.integrator)
    width = OutputLayout(topo.n_actuators, topo.n_pairs).width
    check_run_memory(
        grid.n_rows,
        width,
        f"the run of {prof.height:g} m at {prof.peak_speed:g} m/s ({prof.duration:.4g} s)",
        "shorten it (travel.height, travel.speed) or lower the output rate (--output-rate, "
        "simulation.output_rate; 500 Hz at the least for a travel)",
    )
    if rollers:
        check_roller_memory(prof.duration, p.roller_guides.sample_rate)


def _crop(res, first: int, last: int, settle: float, q0: np.ndarray):
    """Results from the run's start on: time from 0, poses q0 + q, energies from 0.

    Events keep their (shifted) times: one that began during the standstill starts < 0.
    The per-step extremes (minimum gap, maximum current and voltage) cover the standstill too.
    The poses and energies are shifted in place, in ``res``'s own arrays (``res`` is not
    used for them afterwards): a 1-hour travel would otherwise copy 190 MB.
    """
    cut = {
        name: getattr(res, name)[first:last]
        for name in (
            "qd", "gaps", "flux", "currents", "voltages", "forces", "contact_forces",
            "pair_voltages",
        )
    }  # fmt: skip
    events = tuple(
        replace(e, start=e.start - settle, end=None if e.end is None else e.end - settle)
        for e in res.events
    )
    q = res.q[first:last]
    q += q0
    energy = res.energy[first:last]
    energy -= energy[0].copy()
    return replace(
        res,
        time=res.time[first:last] - settle,
        q=q,
        energy=energy,
        events=events,
        disturbance_start=0.0,
        **cut,
    )


def _metrics(t, acc, prof: TravelProfile, label: str, p: Params) -> ComfortMetrics:
    """Comfort metrics over the samples there are (a run that stopped early is cut)."""
    if t.size < 8:
        raise SimulationError(f"{label}: only {t.size} output samples; comfort needs 8")
    cs = prof.constant_speed
    end = min(cs.end, float(t[-1]))
    window = (cs.start, end) if end > cs.start else None
    return comfort_metrics(t, acc, window, label, p.comfort.jerk_lowpass)


def simulate_roller_travel(
    params: Params | None = None,
    *,
    profile: TravelProfile | None = None,
    rails: RailSet | None = None,
    loads: Sequence[Load] = (),
    motors: bool = True,
) -> TravelRun:
    """The roller-guide baseline on the same run and rails, as a :class:`TravelRun`."""
    from .rollerguide import simulate_roller_guides

    p = as_params(params)
    topo = default_topology(p.geometry)
    prof = profile if profile is not None else TravelProfile.from_params(p.travel)
    rails = rails if rails is not None else RailSet.for_travel(p, prof, topo)
    r = simulate_roller_guides(p, prof, rails, loads=loads, motors=motors, topology=topo)
    label = ROLLER_LABEL
    comfort = _metrics(r.t, r.acceleration, prof, label, p)
    return TravelRun(
        guide="roller",
        sensing=None,
        noise=None,
        label=label,
        t=r.t,
        q=r.q,
        acceleration=r.acceleration,
        comfort=comfort,
        contact_lost=r.contact_lost,
        wall_time=r.wall_time,
        simulated_time=float(r.t[-1]),
        results=r,
    )


# -- the comparison ----------------------------------------------------------------------------


@dataclass(frozen=True)
class RideComparison:
    """Magnetic guides (the paper's and the comfort controller) and roller guides on one run.

    Attributes
    ----------
    cases : tuple of TravelRun
        In the order of :func:`compare_ride`: the paper's controller ideal, realistic with
        and without noise; the comfort controller (realistic sensing) with noise and
        feedforward, with noise without feedforward, without noise with feedforward; the
        roller guides last.
    profile : TravelProfile
    params : Params
    passenger_point : tuple of float
        Where the accelerations are taken [m].
    """

    cases: tuple[TravelRun, ...]
    profile: TravelProfile
    params: Params = field(repr=False)
    passenger_point: tuple[float, float, float] = (0.0, 0.0, 0.0)

    TABLE_COLUMNS = (
        "case",
        "A95 x [mg]",
        "max p-p x [mg]",
        "A95 y [mg]",
        "max p-p y [mg]",
        "rms x [mg]",
        "rms y [mg]",
        "touchdown",
    )

    def table(self, window: str = "constant_speed") -> list[list[Any]]:
        """Rows (one per case) of :attr:`TABLE_COLUMNS` for ``window``
        (``constant_speed`` or ``whole_run``)."""
        if window not in ("constant_speed", "whole_run"):
            raise ConfigError(f"window = {window!r}: must be constant_speed or whole_run")
        rows = []
        for c in self.cases:
            w = getattr(c.comfort, window) or c.comfort.whole_run
            rows.append(
                [
                    c.label,
                    w.x.a95_mg,
                    w.x.max_peak_to_peak_mg,
                    w.y.a95_mg,
                    w.y.max_peak_to_peak_mg,
                    w.x.rms_mg,
                    w.y.rms_mg,
                    "yes" if c.touchdown else "no",
                ]
            )
        return rows

    def to_dict(self) -> dict[str, Any]:
        """``{"run": {...}, "passenger_point": [...], "cases": [case, ...]}``.

        Each case: ``guide`` (magnetic|roller), ``controller`` (paper|comfort|null),
        ``feedforward`` (true|false|null), ``sensing`` (ideal|realistic|null),
        ``noise`` (true|false|null), ``label``, ``constant_speed`` and ``whole_run`` windows
        ``{"start", "end", "x": {"a95_mg", "max_peak_to_peak_mg", "rms_mg", "max_jerk",
        "n_peak_to_peak"}, "y": {...}}`` (constant_speed null without such a phase), then
        ``touchdown``, ``contact_lost``, ``completed``, ``stop_reason``, ``min_gap`` [m],
        ``events``, ``wall_time`` [s], ``simulated_time`` [s], ``real_time_factor``,
        ``energy_per_trip`` [J] (the coils' copper energy over the run; null for rollers) and
        ``power`` (the run's power block of :class:`~magguide.sim.results.PowerMetrics`,
        without the per-magnet table; null for rollers).
        ``coil_power`` [W] (mean Joule power of all coils; null for rollers) and
        ``ratio_to_rollers`` (:meth:`ratios`; null for the rollers).
        """
        tr = self.params.travel
        seed = self.params.rails.seed
        cases = [c.case_dict() for c in self.cases]
        for c, d in zip(self.cases, cases, strict=True):
            d["ratio_to_rollers"] = self.ratios(c)
        return {
            "run": {
                "speed": self.profile.peak_speed,
                "rated_speed": tr.speed,
                "height": self.profile.height,
                "duration": self.profile.duration,
                "constant_speed": [
                    self.profile.constant_speed.start,
                    self.profile.constant_speed.end,
                ],
                "seed": seed if seed is not None else self.params.simulation.seed,
            },
            "passenger_point": list(self.passenger_point),
            "cases": cases,
        }

    @property
    def roller(self) -> TravelRun | None:
        """The roller-guide case (None if the comparison has none)."""
        return next((c for c in self.cases if c.guide == "roller"), None)

    def ratios(self, case: TravelRun) -> dict[str, float] | None:
        """Roller guides' values divided by ``case``'s (> 1: the case rides better):
        ``a95_x``, ``a95_y`` over the constant-speed phase (the whole run if it has none),
        ``max_peak_to_peak_x``, ``max_peak_to_peak_y`` over the whole run; None for the
        rollers themselves or without a roller case."""
        ref = self.roller
        if ref is None or case.guide == "roller":
            return None

        def div(a: float, b: float) -> float:
            return a / b if b > 0 else math.inf

        r, c = ref.comfort, case.comfort
        return {
            "a95_x": div(r.headline.x.a95_mg, c.headline.x.a95_mg),
            "a95_y": div(r.headline.y.a95_mg, c.headline.y.a95_mg),
            "max_peak_to_peak_x": div(r.whole_run.x.max_peak_to_peak_mg,
                                      c.whole_run.x.max_peak_to_peak_mg),
            "max_peak_to_peak_y": div(r.whole_run.y.max_peak_to_peak_mg,
                                      c.whole_run.y.max_peak_to_peak_mg),
        }  # fmt: skip

    def traces(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``label → (t, W_d-weighted (x, y) accelerations)`` of every case."""
        return {c.label: (c.t, c.weighted) for c in self.cases}

    def metrics(self) -> dict[str, ComfortMetrics]:
        """``label → ComfortMetrics``."""
        return {c.label: c.comfort for c in self.cases}

    def plot_accelerations(self):
        """Weighted accelerations over time (Figure)."""
        from ..plotting.comfort import plot_weighted_accelerations

        return plot_weighted_accelerations(self.traces(), self.profile.phases)

    def plot_spectra(self):
        """Welch spectra of the weighted accelerations (Figure)."""
        from ..plotting.comfort import plot_acceleration_spectra

        return plot_acceleration_spectra(self.traces())

    def plot_comparison(self, window: str = "constant_speed"):
        """A95 and max peak-to-peak bar chart (Figure)."""
        from ..plotting.comfort import plot_comfort_comparison

        return plot_comfort_comparison(self.metrics(), window)

    def save_figures(self, directory: str | Path, suffix: str = ".png") -> list[Path]:
        """Write ``comfort_accelerations``, ``comfort_spectra``, ``comfort_comparison``
        (constant speed) and ``comfort_comparison_whole_run`` figures; returns the paths."""
        from ..plotting import save_figure

        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        figures = {
            "comfort_accelerations": self.plot_accelerations(),
            "comfort_spectra": self.plot_spectra(),
            "comfort_comparison": self.plot_comparison("constant_speed"),
            "comfort_comparison_whole_run": self.plot_comparison("whole_run"),
        }
        paths = []
        for name, fig in figures.items():
            paths.append(save_figure(fig, out / f"{name}{suffix}"))
        return paths


def compare_ride(
    params: Params | None = None,
    *,
    speed: float | None = None,
    height: float | None = None,
    seed: int | None = None,
    observer: str | None = None,
    loads: Sequence[Load] = (),
    progress: Callable[[str], None] | None = None,
    run_progress: Callable[[int, int, float, float], None] | None = None,
    controllers: Sequence[str] = CONTROLLERS,
) -> RideComparison:
    """Run the cases on the same seeded rails and run and compare their comfort.

    The paper's controller runs with ideal full-state sensing and with realistic sensing
    with and without noise; the comfort controller (designed for the run's speed) with
    realistic sensing and noise, with and without its ripple feedforward, and without noise
    with feedforward; then the roller guides.

    Parameters
    ----------
    params : Params, optional
        Settings (default: the defaults).
    speed, height : float, optional
        Rated speed [m/s] and travel height [m] instead of ``params.travel``'s.
    seed : int, optional
        Seed of the rails and the sensor noise.
    observer : {'kalman', 'luenberger'}, optional
        Observer kind of the realistic cases.
    loads : sequence of Load
        Loads aboard (all cases).
    progress : callable, optional
        Called with each case's label (:attr:`TravelRun.label`) before it runs.
    run_progress : callable, optional
        Called as ``run_progress(case, n_cases, t, duration)`` while the cases run:
        case index from 0, simulated time and duration of that case's run [s]
        (``duration = 0`` for a case that reports no time: the roller guides).
        Called with each case's label before it runs.
    controllers : sequence of {'paper', 'comfort'}
        Which magnetic controllers to run (default both).

    Returns
    -------
    RideComparison

    Raises
    ------
    ConfigError
        An unknown or repeated controller, or none.
    """
    chosen = tuple(controllers)
    bad = [c for c in chosen if c not in CONTROLLERS]
    if bad or not chosen or len(set(chosen)) != len(chosen):
        raise ConfigError(
            f"controllers = {','.join(chosen) or '(none)'}: give one or both of "
            f"{', '.join(CONTROLLERS)}, each once"
        )
    p = travel_params(params, speed=speed, height=height, seed=seed)
    if p.controller.zero_power and "comfort" in chosen:
        warn(
            "controller.zero_power: the comfort controller has no zero-power mode; its cases "
            "run without it (only the paper's controller's cases are zero-power)"
        )
    topo = default_topology(p.geometry)
    prof = TravelProfile.from_params(p.travel)
    check_travel_memory(p, prof, topo)  # before rails, designs and the first run
    rails = RailSet.for_travel(p, prof, topo)
    specs = []
    if "paper" in chosen:
        laws = {s: magnetic_controller(p, topo, s, observer, loads) for s in SENSING}
        specs += [(laws["ideal"], "ideal", True, None), (laws["realistic"], "realistic", True, None),
                  (laws["realistic"], "realistic", False, None)]  # fmt: skip
    if "comfort" in chosen:
        law = magnetic_controller(p, topo, "realistic", observer, loads, "comfort")
        specs += [(law, "realistic", True, True), (law, "realistic", True, False),
                  (law, "realistic", False, True)]  # fmt: skip
    cases = []
    n_cases = len(specs) + 1
    for k, (law, sensing, noise, ff) in enumerate(specs):
        if progress is not None:
            progress(_planned_label(law, sensing, noise, ff))
        cases.append(
            simulate_travel(
                p,
                profile=prof,
                rails=rails,
                sensing=sensing,
                noise=noise,
                loads=loads,
                controller=law,
                feedforward=ff,
                progress=_case_progress(run_progress, k, n_cases),
            )
        )
    if progress is not None:
        progress(ROLLER_LABEL)
    if run_progress is not None:
        run_progress(n_cases - 1, n_cases, 0.0, 0.0)  # the roller run reports no time
    cases.append(simulate_roller_travel(p, profile=prof, rails=rails, loads=loads))
    return RideComparison(tuple(cases), prof, p, passenger_point(p))


def _planned_label(law, sensing: str, noise: bool, ff: bool | None) -> str:
    """The label :func:`simulate_travel` gives the case (for the progress bar, before it runs)."""
    label = law[2]
    if ff is not None:  # the comfort controller
        label += ", " + ("ideal sensors" if sensing == "ideal" else "realistic sensing")
    label = case_label(label, sensing, noise)
    if ff is not None:
        label += ", feedforward" if ff else ", no feedforward"
    return label


def _case_progress(run_progress, case: int, n_cases: int):
    """``progress(t, duration)`` of one case for :func:`simulate_travel`, or None."""
    if run_progress is None:
        return None
    return lambda t, duration: run_progress(case, n_cases, t, duration)


__all__ = [
    "CONTROLLERS",
    "SENSING",
    "SETTLE_TIME",
    "RideComparison",
    "TravelInputs",
    "TravelRun",
    "case_label",
    "compare_ride",
    "MagneticController",
    "magnetic_controller",
    "simulate_roller_travel",
    "simulate_travel",
    "travel_params",
]
