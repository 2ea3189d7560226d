"""Load cases as data: forces at car points, loads set down on the floor, a duration.

A scenario is a TOML file with a ``[scenario]`` table (and, optionally, parameter sections
such as ``[car]`` that override the parameters for this scenario), or the same objects built
in Python. Built-in scenarios (package data, ``magguide/sim/scenarios/*.toml``):

``wall-impact``
    The paper's: a person hits the wall, 1000 N in +x for 0.2 s at r = (0.7, 0.3, −0.1) m.
``eccentric-load``
    The nominal load, 630 kg, set down at the EN 81-20 eccentricity: 1/8 of the car width
    (along x) and 1/8 of the car depth (along y) from the floor's centre, both in the
    positive direction, i.e. at (+car_width/8, +car_depth/8, floor_height).
``boarding``
    Six persons of 100 kg stepping in one after another at given floor spots.

TOML layout (SI units)::

    [scenario]
    name = "my-case"
    description = "..."
    duration = 1.0                      # s

    [[scenario.force]]
    profile = "pulse"                   # step | pulse | ramp | table
    magnitude = 1000.0                  # N (table: scale factor, default 1)
    direction = [1.0, 0.0, 0.0]         # shaft frame, normalised
    point = [0.7, 0.3, -0.1]            # car point relative to O [m]
    start = 0.1                         # s
    duration = 0.2                      # s (pulse: required; step, ramp: optional end)
    # rise = 0.05                       # ramp: time from 0 to magnitude [s]
    # table = "impact.csv"              # table: CSV (time from start [s], force [N])

    [[scenario.load]]
    mass = 630.0                        # kg
    floor_fraction = [0.125, 0.125]     # of (car_width, car_depth); or position = [x, y(, z)]
    start = 0.1                         # s

Profiles: ``step`` is ``magnitude`` from ``start`` on; ``pulse`` is ``magnitude`` during
``[start, start + duration)``; ``ramp`` rises linearly from 0 at ``start`` to ``magnitude``
at ``start + rise`` and holds; ``table`` interpolates the CSV linearly (times counted from
``start``), zero before ``start`` and held at the last value after the table. A load joins
the car at ``start`` (mass, first moments and inertia; its weight acts on the floor as a
vertical step, docs/model.md §4). The simulation snaps ``start`` and pulse ends to its step grid.

Examples
--------
>>> from magguide.sim.scenarios import load_scenario
>>> s = load_scenario("wall-impact")
>>> s.forces[0].magnitude, s.forces[0].duration, s.forces[0].point
(1000.0, 0.2, (0.7, 0.3, -0.1))
>>> sorted(builtin_scenarios())
['boarding', 'eccentric-load', 'wall-impact']
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..._cache import Memo
from ...errors import ConfigError
from ...model.carbody import Load, generalized_force, load_weight_force
from ...params import GeometryParams, Params, as_params, default_params, frozen
from ...validation import (
    build,
    check_car_point,
    check_path,
    check_type,
    input_dataclass,
    read_text,
    read_toml,
)

PROFILES: tuple[str, ...] = ("step", "pulse", "ramp", "table")
"""Force profiles."""

MAX_TIME = 1e6
"""Largest start, duration or rise time of a scenario [s] (11.6 days; the memory a run
would need is checked separately, see :func:`magguide.validation.check_memory`)."""

MAX_FORCE = 1e6
"""Largest force magnitude or table value [N]."""

MAX_LOAD = 1e5
"""Largest load mass [kg]."""

_FORCE_KEYS = ("profile", "magnitude", "direction", "point", "start", "duration", "rise")
_FORCE_KEYS_ALL = (*_FORCE_KEYS, "table", "label")
_LOAD_KEYS = ("mass", "position", "floor_fraction", "start", "label")
_SCENARIO_KEYS = ("name", "description", "duration", "force", "load")

Time = Annotated[float, Field(ge=0, le=MAX_TIME)]
Vector3 = tuple[
    Annotated[float, Field(ge=-100.0, le=100.0)],
    Annotated[float, Field(ge=-100.0, le=100.0)],
    Annotated[float, Field(ge=-100.0, le=100.0)],
]
Row = tuple[
    Annotated[float, Field(ge=0, le=MAX_TIME)],
    Annotated[float, Field(ge=-MAX_FORCE, le=MAX_FORCE)],
]


def _named_by_label(kind: str):
    """``_where`` of an input dataclass: ``"force 'impact'"``, or ``"force"`` unlabelled."""

    def where(values: Mapping[str, Any]) -> str:
        label = values.get("label")
        return f"{kind} {label!r}" if isinstance(label, str) and label else kind

    return staticmethod(where)


@input_dataclass
class ForceSpec:
    """An external force on the car.

    Parameters
    ----------
    point : tuple of float
        Car point r where it acts, relative to O [m] (inside the car, checked against the
        geometry when the scenario is resolved).
    direction : tuple of float
        Direction in the shaft frame (normalised on construction) [-].
    magnitude : float
        Force [N] (``table``: a scale factor on the table's values), |F| ≤ 1e6.
    profile : {'step', 'pulse', 'ramp', 'table'}
        Time profile.
    start : float
        Start time [s], in [0, 1e6].
    duration : float, optional
        Length [s]: required for ``pulse``; optional end of ``step`` and ``ramp``.
    rise : float
        ``ramp``: time to reach ``magnitude`` [s].
    table : tuple of (float, float), optional
        ``table``: (time from start [s], force [N]) breakpoints, times increasing.
    label : str
        Name used in reports.

    Raises
    ------
    ConfigError
        One line naming the field, for any invalid value.

    Examples
    --------
    >>> f = ForceSpec((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), 100.0, "ramp", start=1.0, rise=2.0)
    >>> f.direction, f.value(np.array([0.5, 2.0, 9.0])).tolist()
    ((1.0, 0.0, 0.0), [0.0, 50.0, 100.0])
    """

    point: Annotated[
        Vector3, Field(description="car point where the force acts, relative to O [m]")
    ]
    direction: Annotated[
        Vector3, Field(description="direction in the shaft frame, normalised, not zero [-]")
    ]
    magnitude: float = Field(
        1.0, ge=-MAX_FORCE, le=MAX_FORCE, description="force [N] (table: scale factor), |F| ≤ 1e6"
    )
    profile: Literal["step", "pulse", "ramp", "table"] = Field(
        "step", description="time profile: step, pulse, ramp or table [-]"
    )
    start: Time = Field(0.0, description="start time [s], in [0, 1e6]")
    duration: float | None = Field(
        None, gt=0, le=MAX_TIME, description="length [s], in (0, 1e6]; a pulse needs one"
    )
    rise: Time = Field(0.0, description="ramp: time from 0 to magnitude [s], in [0, 1e6]")
    table: tuple[Row, ...] | None = Field(
        None, description="table: (time from start [s], force [N]) rows, times increasing"
    )
    label: str = Field("", description="name used in reports [-]")

    _where = _named_by_label("force")

    @field_validator("direction")
    @classmethod
    def _normalised(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.sqrt(sum(x * x for x in v))
        if norm == 0:
            raise ValueError("must not be the zero vector")
        return tuple(float(x) / norm for x in v)

    @field_validator("table")
    @classmethod
    def _rows(cls, v: tuple | None) -> tuple | None:
        if v is None:
            return v
        if len(v) < 2:
            raise ValueError("needs at least two (time, force) rows")
        times = [r[0] for r in v]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError("times must be >= 0 s and strictly increasing")
        return tuple((float(a), float(b)) for a, b in v)

    @model_validator(mode="after")
    def _profile_needs(self) -> ForceSpec:
        if self.profile == "pulse" and self.duration is None:
            raise ValueError("duration: a pulse needs a duration > 0 s")
        if self.profile == "ramp" and not self.rise > 0:
            raise ValueError(f"rise = {self.rise!r}: a ramp needs a rise time > 0 s")
        if self.profile == "table" and self.table is None:
            raise ValueError("table: a table profile needs a table")
        if self.profile != "table" and self.table is not None:
            raise ValueError("table: only the 'table' profile takes a table")
        return self

    @property
    def end(self) -> float | None:
        """End time [s] of the force, or None if it lasts to the end of the run."""
        return None if self.duration is None else self.start + self.duration

    def value(self, t: np.ndarray) -> np.ndarray:
        """Force along :attr:`direction` [N] at times t [s] (vectorised)."""
        t = np.asarray(t, dtype=float)
        tau = t - self.start
        if self.profile in ("step", "pulse"):
            v = np.where(tau >= 0, self.magnitude, 0.0)
        elif self.profile == "ramp":
            v = self.magnitude * np.clip(tau / self.rise, 0.0, 1.0)
        else:
            tab = np.asarray(self.table, dtype=float)
            v = self.magnitude * np.interp(tau, tab[:, 0], tab[:, 1], left=0.0)
            v = np.where(tau >= 0, v, 0.0)
        if self.duration is not None:
            v = np.where(tau < self.duration, v, 0.0)
        return v

    def edges(self) -> list[float]:
        """Times [s] where the profile jumps or kinks (for integrators that need them)."""
        out = [self.start]
        if self.profile == "ramp":
            out.append(self.start + self.rise)
        if self.profile == "table":
            out += [self.start + float(t) for t, _ in self.table or ()]
        if self.end is not None:
            out.append(self.end)
        return sorted(set(out))

    def pieces(self) -> np.ndarray:
        """The profile as linear pieces, shape (n, 3): start [s], value there [N], slope [N/s].

        Zero before the first piece, each piece holding until the next: :meth:`value` up to
        rounding (the compiled engine evaluates this form at its stage times).

        Examples
        --------
        >>> ForceSpec((0, 0, 0), (1, 0, 0), 100.0, "ramp", start=1.0, rise=2.0).pieces().tolist()
        [[1.0, 0.0, 50.0], [3.0, 100.0, 0.0]]
        """
        s, m = self.start, self.magnitude
        if self.profile in ("step", "pulse"):
            rows = [(s, m, 0.0)]
        elif self.profile == "ramp":
            rows = [(s, 0.0, m / self.rise), (s + self.rise, m, 0.0)]
        else:  # linear between the table's rows, its last value after them, 0 before
            tab = np.asarray(self.table, dtype=float)
            slopes = np.diff(tab[:, 1]) / np.diff(tab[:, 0])
            pairs = zip(tab[:, 0], tab[:, 1], [*slopes, 0.0], strict=True)
            rows = [(s + t, m * v, m * k) for t, v, k in pairs]
        if self.end is not None:
            rows = [r for r in rows if r[0] < self.end] + [(self.end, 0.0, 0.0)]
        return np.array(rows, dtype=float)

    def generalized(self) -> np.ndarray:
        """Generalised force [6] of a unit force along the direction at the point."""
        return generalized_force(self.direction, self.point)


def read_force_table(path: str | Path) -> tuple[tuple[float, float], ...]:
    """Read a CSV of (time [s], force [N]) rows; a non-numeric first row is a header.

    Raises
    ------
    ConfigError
        Missing or unreadable file (a folder, binary, no permission), fewer than two rows,
        non-numeric values, times not increasing.
    """
    p = check_path(path, "force table")
    text = read_text(p, "force table")
    rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    out = []
    for i, r in enumerate(rows):
        try:
            vals = [float(c) for c in r[:2]]
        except ValueError:
            if i == 0:
                continue
            raise ConfigError(f"{p}: row {i + 1} is not two numbers: {r[:4]!r}") from None
        if len(vals) != 2:
            raise ConfigError(f"{p}: row {i + 1} needs two columns (time [s], force [N])")
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"{p}: row {i + 1} holds a value that is not finite: {r[:2]!r}")
        out.append(tuple(vals))
    if len(out) < 2:
        raise ConfigError(f"{p}: needs at least two (time, force) rows")
    times = [r[0] for r in out]
    if times[0] < 0 or any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise ConfigError(f"{p}: times must be >= 0 s and strictly increasing")
    return tuple(out)


@input_dataclass
class LoadSpec:
    """A mass set down on the car (a person, freight).

    Parameters
    ----------
    mass : float
        Mass [kg], in (0, 1e5].
    position : tuple of float, optional
        (x, y) on the floor or (x, y, z), relative to O [m] (on the floor, or inside the
        car, checked against the geometry when the scenario is resolved).
    floor_fraction : tuple of float, optional
        (f_x, f_y): at ``(f_x·car_width, f_y·car_depth, floor_height)`` instead.
    start : float
        Time it joins the car [s].
    label : str
        Name used in reports.

    Raises
    ------
    ConfigError
        One line naming the field, for any invalid value.

    Examples
    --------
    >>> from magguide import LoadSpec
    >>> LoadSpec(mass=630.0, floor_fraction=(0.125, 0.125), start=0.1).mass
    630.0
    """

    mass: Annotated[float, Field(gt=0, le=MAX_LOAD, description="load mass [kg], in (0, 1e5]")]
    position: tuple[Annotated[float, Field(ge=-100.0, le=100.0)], ...] | None = Field(
        None, description="(x, y) on the floor or (x, y, z) relative to O [m]"
    )
    floor_fraction: (
        tuple[Annotated[float, Field(ge=-0.5, le=0.5)], Annotated[float, Field(ge=-0.5, le=0.5)]]
        | None
    ) = Field(
        None,
        description="(f_x, f_y) of (car_width, car_depth) from the floor's centre, in "
        "[-0.5, 0.5] (the floor) [-]",
    )
    start: Time = Field(0.0, description="time the load joins the car [s], in [0, 1e6]")
    label: str = Field("", description="name used in reports [-]")

    _where = _named_by_label("load")

    @field_validator("position")
    @classmethod
    def _two_or_three(cls, v: tuple | None) -> tuple | None:
        if v is not None and len(v) not in (2, 3):
            raise ValueError("must be (x, y) on the floor or (x, y, z) [m]")
        return v

    @model_validator(mode="after")
    def _one_place(self) -> LoadSpec:
        if (self.position is None) == (self.floor_fraction is None):
            raise ValueError("give exactly one of position or floor_fraction")
        return self

    def resolve(self, geometry: GeometryParams) -> Load:
        """The :class:`~magguide.model.carbody.Load` at its position for this car geometry.

        Raises
        ------
        ConfigError
            If the position lies off the floor (x, y) or outside the car (x, y, z).
        """
        where = LoadSpec._where({"label": self.label})
        if self.floor_fraction is not None:
            fx, fy = self.floor_fraction
            pos = (fx * geometry.car_width, fy * geometry.car_depth, geometry.floor_height)
        elif len(self.position) == 2:
            check_car_point(self.position, geometry, f"{where}.position", floor=True)
            pos = (self.position[0], self.position[1], geometry.floor_height)
        else:
            check_car_point(self.position, geometry, f"{where}.position")
            pos = self.position
        return Load(self.mass, tuple(float(v) for v in pos))


@input_dataclass
class Scenario:
    """A load case: forces, loads, duration and optional parameter overrides.

    Parameters
    ----------
    name : str
    duration : float
        Simulated time [s], in (0, 1e6].
    forces : tuple of ForceSpec
    loads : tuple of LoadSpec
    description : str
    parameters : mapping
        Nested ``{section: {key: value}}`` parameter overrides (as in a config file),
        applied over the parameters the simulation is given.

    Raises
    ------
    ConfigError
        One line naming the field, for any invalid value.

    Examples
    --------
    >>> s = Scenario("push", 0.5, forces=(ForceSpec((0, 0, 0), (1, 0, 0), 100.0),))
    >>> s.disturbance_start
    0.0
    """

    name: Annotated[str, Field(min_length=1, description="name of the load case [-]")]
    duration: float = Field(1.0, gt=0, le=MAX_TIME, description="simulated time [s], in (0, 1e6]")
    forces: tuple[ForceSpec, ...] = Field((), description="forces on the car [-]")
    loads: tuple[LoadSpec, ...] = Field((), description="loads set down on the car [-]")
    description: str = Field("", description="what the load case is [-]")
    parameters: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @staticmethod
    def _where(values: Mapping[str, Any]) -> str:
        return "scenario"

    @model_validator(mode="after")
    def _parameters_valid(self) -> Scenario:
        if self.parameters:
            default_params().with_overrides(dict(self.parameters))  # validate early
        return self

    @property
    def disturbance_start(self) -> float:
        """Earliest start of a force or load [s] (0 if there is none)."""
        starts = [f.start for f in self.forces] + [ld.start for ld in self.loads]
        return min(starts) if starts else 0.0

    @property
    def disturbance_text(self) -> str:
        """Short description of the forces and loads, for figure legends.

        Examples
        --------
        >>> f = ForceSpec((0, 0, 0), (1, 0, 0), 1000.0, "pulse", 0.1, 0.2, label="impact")
        >>> Scenario("push", 1.0, forces=(f,)).disturbance_text
        'impact: 1000 N pulse, 0.2 s'
        """
        parts = []
        for f in self.forces:
            what = f"{f.magnitude:g} N {f.profile}" + (f", {f.duration:g} s" if f.duration else "")
            parts.append(f"{f.label}: {what}" if f.label else what)
        for ld in self.loads:
            parts.append(f"{ld.label or 'load'}: {ld.mass:g} kg at {ld.start:g} s")
        return "; ".join(parts)

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario with another duration [s]."""
        return replace(self, duration=duration)

    def apply_parameters(self, params: Params | None = None) -> Params:
        """``params`` (default: the defaults) with this scenario's overrides applied."""
        base = as_params(params)
        return base.with_overrides(dict(self.parameters)) if self.parameters else base

    def snapped(self, step: float) -> Scenario:
        """Starts and ends of forces and loads moved to the nearest multiple of ``step`` [s]."""
        key = (self, frozen(dict(self.parameters)), float(step))
        return _SNAPPED.get(key, lambda: self._snapped(step))

    def _snapped(self, step: float) -> Scenario:

        def snap(t: float) -> float:
            return round(t / step) * step

        forces = []
        for f in self.forces:
            start = snap(f.start)
            duration = None
            if f.duration is not None:
                duration = max(snap(f.start + f.duration) - start, step)
            forces.append(replace(f, start=start, duration=duration))
        loads = [replace(ld, start=snap(ld.start)) for ld in self.loads]
        return replace(self, forces=tuple(forces), loads=tuple(loads))

    def resolve(self, params: Params) -> ResolvedScenario:
        """Concrete generalised forces and loads for a parameter set.

        Raises
        ------
        ConfigError
            A force point outside the car or a load off the floor for these parameters.
        """
        for i, f in enumerate(self.forces):
            where = f"force {f.label!r}" if f.label else f"force #{i + 1}"
            check_car_point(f.point, params.geometry, f"{where}.point")
        resolved = ResolvedScenario(self, params)
        _ = resolved.loads  # a load off the floor or outside the car is refused here
        return resolved


_SNAPPED: Memo[Scenario] = Memo(64)


@dataclass(frozen=True)
class ResolvedScenario:
    """A scenario evaluated for one parameter set: Q_ext(t) and the loads' join times.

    Implements the engine's input schedule (:class:`magguide.sim.engine.InputSchedule`).
    """

    scenario: Scenario
    params: Params

    @cached_property
    def loads(self) -> tuple[tuple[float, Load], ...]:
        """(join time [s], Load) of every load."""
        g = self.params.geometry
        return tuple((ld.start, ld.resolve(g)) for ld in self.scenario.loads)

    @cached_property
    def _unit_forces(self) -> tuple[np.ndarray, ...]:
        return tuple(f.generalized() for f in self.scenario.forces)

    @cached_property
    def _weights(self) -> tuple[tuple[float, np.ndarray], ...]:
        return tuple((start, load_weight_force(load)) for start, load in self.loads)

    def generalized_force(self, t: np.ndarray) -> np.ndarray:
        """Q_ext [6] at times t (forces plus the loads' weights), shape ``t.shape + (6,)``."""
        t = np.asarray(t, dtype=float)
        columns = [f.value(t) for f in self.scenario.forces]
        columns += [(t >= start).astype(float) for start, _ in self._weights]
        if not columns:
            return np.zeros(t.shape + (6,))
        units = list(self._unit_forces) + [w for _, w in self._weights]
        # broadcast products, not a matrix product: BLAS would wake its worker threads, which
        # then spin on the second core while the engine runs
        out = columns[0][..., None] * units[0]
        for column, unit in zip(columns[1:], units[1:], strict=True):
            out += column[..., None] * unit
        return out

    def force_pieces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Q_ext as columns of piecewise-linear profiles: (pieces, pointers, unit forces).

        Column c (a force, or a load's weight from its start on) is
        ``pieces[pointers[c]:pointers[c + 1]]`` (rows start [s], value, slope; see
        :meth:`ForceSpec.pieces`) times ``units[c]`` [N, N·m per unit]. The engine evaluates
        this form itself, instead of :meth:`generalized_force` on every step's stage times
        (0.4 ms of numpy per simulated second of the wall impact).
        """
        blocks = [f.pieces() for f in self.scenario.forces]
        blocks += [np.array([[start, 1.0, 0.0]]) for start, _ in self._weights]
        units = list(self._unit_forces) + [w for _, w in self._weights]
        ptr = np.cumsum([0] + [b.shape[0] for b in blocks]).astype(np.int64)
        pieces = np.vstack(blocks) if blocks else np.zeros((1, 3))
        units_arr = np.array(units, dtype=float).reshape(-1, 6) if units else np.zeros((1, 6))
        return pieces, ptr, units_arr

    def rail_offsets(self, t: np.ndarray) -> None:
        """No rail-surface offsets in these load cases (straight, perfect rails)."""
        return None

    def edges(self) -> list[float]:
        """Times [s] where an input jumps or kinks."""
        out: list[float] = []
        for f in self.scenario.forces:
            out += f.edges()
        out += [start for start, _ in self.loads]
        return sorted(set(out))


# -- TOML ------------------------------------------------------------------------------------


def builtin_scenarios() -> dict[str, Path]:
    """Built-in scenario names and their TOML files (package data)."""
    return dict(_builtin_scenarios())


@lru_cache(maxsize=1)
def _builtin_scenarios() -> dict[str, Path]:
    root = resources.files(__name__)
    return {
        p.name.removesuffix(".toml"): Path(str(p))
        for p in root.iterdir()
        if p.name.endswith(".toml")
    }


def load_scenario(source: str | Path | Scenario) -> Scenario:
    """A scenario from a built-in name, a TOML path, or a :class:`Scenario` (returned as is).

    Parameters
    ----------
    source : str, Path or Scenario
        ``wall-impact``, ``eccentric-load``, ``boarding``, a scenario TOML file, or a
        scenario object.

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        Unknown name, missing file, invalid TOML, unknown key or invalid value.

    Examples
    --------
    >>> s = load_scenario("wall-impact")
    >>> s.name, s.forces[0].magnitude, s.forces[0].direction
    ('wall-impact', 1000.0, (1.0, 0.0, 0.0))
    """
    if isinstance(source, Scenario):
        return source
    check_type(source, (str, Path), "scenario", "a built-in name, a TOML path or a Scenario")
    builtins = builtin_scenarios()
    if isinstance(source, str) and source in builtins:
        return _read_scenario(builtins[source])
    path = Path(source)
    if path.suffix.lower() == ".toml" or path.exists():
        return _read_scenario(path)
    raise ConfigError(
        f"scenario {str(source)!r}: not a built-in ({', '.join(sorted(builtins))}) "
        "nor a .toml file"
    )


_SCENARIOS: Memo[Scenario] = Memo(64)


def _read_scenario(path: Path) -> Scenario:
    """:func:`scenario_from_toml`, kept while the file is unchanged (a TOML parse and the
    validation of its parameter sections take ~0.3 ms)."""
    try:
        st = path.stat()
    except OSError:
        return scenario_from_toml(path)  # raises the one-line error
    key = (str(path), st.st_mtime_ns, st.st_size)
    return _SCENARIOS.get(key, lambda: scenario_from_toml(path))


def scenario_from_toml(path: str | Path) -> Scenario:
    """Read a scenario TOML file (see the module docstring for its layout).

    Raises
    ------
    ConfigError
        Unreadable file, invalid TOML, unknown key or invalid value (one line).
    """
    p = check_path(path, "scenario")
    data = read_toml(p, "scenario file")
    if "scenario" not in data or not isinstance(data["scenario"], dict):
        raise ConfigError(f"{p}: needs a [scenario] table")
    from ...params import load_params

    load_params(p)  # validates the parameter sections and refuses unknown tables
    overrides = {k: v for k, v in data.items() if k in Params.model_fields}
    try:
        return scenario_from_dict(
            data["scenario"], default_name=p.stem, base_dir=p.parent, parameters=overrides
        )
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def scenario_from_dict(
    data: Mapping[str, Any],
    *,
    default_name: str = "scenario",
    base_dir: str | Path = ".",
    parameters: Mapping[str, Any] | None = None,
) -> Scenario:
    """Build a scenario from the contents of a ``[scenario]`` table.

    Raises
    ------
    ConfigError
        Unknown keys or invalid values, naming the entry.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"[scenario] must be a table, got {type(data).__name__}")
    _refuse_unknown(data, _SCENARIO_KEYS, "[scenario]")
    forces = []
    for i, entry in enumerate(_entries(data.get("force", []), "scenario.force")):
        where = f"[[scenario.force]] #{i + 1}"
        _refuse_unknown(entry, _FORCE_KEYS_ALL, where)
        for key in ("point", "direction"):
            if key not in entry:
                raise ConfigError(f"{where}: missing '{key}' (a 3-vector)")
        if entry.get("profile", "step") != "table" and "magnitude" not in entry:
            raise ConfigError(f"{where}: missing 'magnitude' [N]")
        values = dict(entry)
        table = values.get("table")
        if isinstance(table, str):
            if not table.strip():
                raise ConfigError(f"{where}: table = '': give the path of a CSV file")
            values["table"] = read_force_table(Path(base_dir) / table)
        forces.append(build(ForceSpec, values, where))
    loads = []
    for i, entry in enumerate(_entries(data.get("load", []), "scenario.load")):
        where = f"[[scenario.load]] #{i + 1}"
        _refuse_unknown(entry, _LOAD_KEYS, where)
        if "mass" not in entry:
            raise ConfigError(f"{where}: missing 'mass' [kg]")
        loads.append(build(LoadSpec, entry, where))
    top = {k: data[k] for k in ("duration", "description") if k in data}
    return build(
        Scenario,
        {
            "name": data.get("name", default_name),
            **top,
            "forces": tuple(forces),
            "loads": tuple(loads),
            "parameters": dict(parameters or {}),
        },
        "[scenario]",
    )


def _entries(value: Any, where: str) -> Sequence[Mapping[str, Any]]:
    if isinstance(value, Mapping):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value):
        raise ConfigError(f"{where}: must be an array of tables ([[{where}]])")
    return value


def _refuse_unknown(entry: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    for key in entry:
        if key not in allowed:
            raise ConfigError(f"{where}: unknown key '{key}' (allowed: {', '.join(allowed)})")


__all__ = [
    "PROFILES",
    "ForceSpec",
    "LoadSpec",
    "ResolvedScenario",
    "Scenario",
    "builtin_scenarios",
    "load_scenario",
    "read_force_table",
    "scenario_from_dict",
    "scenario_from_toml",
]
