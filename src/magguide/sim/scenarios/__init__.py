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
vertical step, MODEL.md §4). The simulation snaps ``start`` and pulse ends to its step grid.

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
from typing import Any

import numpy as np

from ..._cache import Memo
from ...errors import ConfigError
from ...model.carbody import Load, generalized_force, load_weight_force
from ...params import GeometryParams, Params, default_params, frozen, read_toml

PROFILES: tuple[str, ...] = ("step", "pulse", "ramp", "table")
"""Force profiles."""

_FORCE_KEYS = ("profile", "magnitude", "direction", "point", "start", "duration", "rise")
_FORCE_KEYS_ALL = (*_FORCE_KEYS, "table", "label")
_LOAD_KEYS = ("mass", "position", "floor_fraction", "start", "label")
_SCENARIO_KEYS = ("name", "description", "duration", "force", "load")


def _finite(value: Any, where: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where} = {value!r}: must be a number")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{where} = {value!r}: must be finite")
    if positive and not v > 0:
        raise ConfigError(f"{where} = {value!r}: must be > 0")
    if nonneg and v < 0:
        raise ConfigError(f"{where} = {value!r}: must be >= 0")
    return v


def _vector(value: Any, where: str, sizes: tuple[int, ...] = (3,)) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) not in sizes:
        n = " or ".join(str(s) for s in sizes)
        raise ConfigError(f"{where} = {value!r}: must be a list of {n} numbers")
    return tuple(_finite(v, where) for v in value)


@dataclass(frozen=True)
class ForceSpec:
    """An external force on the car.

    Parameters
    ----------
    point : tuple of float
        Car point r where it acts, relative to O [m].
    direction : tuple of float
        Direction in the shaft frame (normalised on construction) [-].
    magnitude : float
        Force [N] (``table``: a scale factor on the table's values).
    profile : {'step', 'pulse', 'ramp', 'table'}
        Time profile.
    start : float
        Start time [s].
    duration : float, optional
        Length [s]: required for ``pulse``; optional end of ``step`` and ``ramp``.
    rise : float
        ``ramp``: time to reach ``magnitude`` [s].
    table : tuple of (float, float), optional
        ``table``: (time from start [s], force [N]) breakpoints, times increasing.
    label : str
        Name used in reports.

    Examples
    --------
    >>> f = ForceSpec((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), 100.0, "ramp", start=1.0, rise=2.0)
    >>> f.direction, f.value(np.array([0.5, 2.0, 9.0])).tolist()
    ((1.0, 0.0, 0.0), [0.0, 50.0, 100.0])
    """

    point: tuple[float, float, float]
    direction: tuple[float, float, float]
    magnitude: float = 1.0
    profile: str = "step"
    start: float = 0.0
    duration: float | None = None
    rise: float = 0.0
    table: tuple[tuple[float, float], ...] | None = None
    label: str = ""

    def __post_init__(self) -> None:
        where = f"force {self.label!r}" if self.label else "force"
        point = _vector(list(self.point), f"{where}.point")
        d = np.asarray(_vector(list(self.direction), f"{where}.direction"))
        norm = float(np.linalg.norm(d))
        if norm == 0:
            raise ConfigError(f"{where}.direction: must not be the zero vector")
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "direction", tuple(float(v) for v in d / norm))
        object.__setattr__(self, "magnitude", _finite(self.magnitude, f"{where}.magnitude"))
        object.__setattr__(self, "start", _finite(self.start, f"{where}.start", nonneg=True))
        if self.profile not in PROFILES:
            raise ConfigError(
                f"{where}.profile = {self.profile!r}: must be one of {', '.join(PROFILES)}"
            )
        if self.duration is not None:
            object.__setattr__(
                self, "duration", _finite(self.duration, f"{where}.duration", positive=True)
            )
        elif self.profile == "pulse":
            raise ConfigError(f"{where}.duration: a pulse needs a duration > 0 s")
        object.__setattr__(self, "rise", _finite(self.rise, f"{where}.rise", nonneg=True))
        if self.profile == "ramp" and not self.rise > 0:
            raise ConfigError(f"{where}.rise = {self.rise!r}: a ramp needs a rise time > 0 s")
        if self.profile == "table":
            if self.table is None:
                raise ConfigError(f"{where}.table: a table profile needs a table")
            object.__setattr__(self, "table", _check_table(self.table, f"{where}.table"))
        elif self.table is not None:
            raise ConfigError(f"{where}.table: only the 'table' profile takes a table")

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


def _check_table(table: Any, where: str) -> tuple[tuple[float, float], ...]:
    rows = [tuple(_vector(list(r), where, (2,))) for r in table]
    if len(rows) < 2:
        raise ConfigError(f"{where}: needs at least two (time, force) rows")
    times = [r[0] for r in rows]
    if any(t < 0 for t in times) or any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise ConfigError(f"{where}: times must be >= 0 s and strictly increasing")
    return tuple((float(a), float(b)) for a, b in rows)


def read_force_table(path: str | Path) -> tuple[tuple[float, float], ...]:
    """Read a CSV of (time [s], force [N]) rows; a non-numeric first row is a header.

    Raises
    ------
    ConfigError
        Missing file, fewer than two rows, non-numeric values, times not increasing.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{p}: force table not found") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    out = []
    for i, r in enumerate(rows):
        try:
            vals = [float(c) for c in r[:2]]
        except ValueError:
            if i == 0:
                continue
            raise ConfigError(f"{p}: row {i + 1} is not two numbers: {r!r}") from None
        if len(vals) != 2:
            raise ConfigError(f"{p}: row {i + 1} needs two columns (time [s], force [N])")
        out.append(tuple(vals))
    return _check_table(out, str(p))


@dataclass(frozen=True)
class LoadSpec:
    """A mass set down on the car (a person, freight).

    Parameters
    ----------
    mass : float
        Mass [kg].
    position : tuple of float, optional
        (x, y) on the floor or (x, y, z), relative to O [m].
    floor_fraction : tuple of float, optional
        (f_x, f_y): at ``(f_x·car_width, f_y·car_depth, floor_height)`` instead.
    start : float
        Time it joins the car [s].
    label : str
        Name used in reports.
    """

    mass: float
    position: tuple[float, ...] | None = None
    floor_fraction: tuple[float, float] | None = None
    start: float = 0.0
    label: str = ""

    def __post_init__(self) -> None:
        where = f"load {self.label!r}" if self.label else "load"
        object.__setattr__(self, "mass", _finite(self.mass, f"{where}.mass", positive=True))
        object.__setattr__(self, "start", _finite(self.start, f"{where}.start", nonneg=True))
        if (self.position is None) == (self.floor_fraction is None):
            raise ConfigError(f"{where}: give exactly one of position or floor_fraction")
        if self.position is not None:
            pos = _vector(list(self.position), f"{where}.position", (2, 3))
            object.__setattr__(self, "position", pos)
        if self.floor_fraction is not None:
            ff = _vector(list(self.floor_fraction), f"{where}.floor_fraction", (2,))
            if any(abs(v) > 0.5 for v in ff):
                raise ConfigError(
                    f"{where}.floor_fraction = {list(ff)}: must lie in [-0.5, 0.5] (the floor)"
                )
            object.__setattr__(self, "floor_fraction", ff)

    def resolve(self, geometry: GeometryParams) -> Load:
        """The :class:`~magguide.model.carbody.Load` at its position for this car geometry."""
        if self.floor_fraction is not None:
            fx, fy = self.floor_fraction
            pos = (fx * geometry.car_width, fy * geometry.car_depth, geometry.floor_height)
        elif len(self.position) == 2:
            pos = (self.position[0], self.position[1], geometry.floor_height)
        else:
            pos = self.position
        return Load(self.mass, tuple(float(v) for v in pos))


@dataclass(frozen=True)
class Scenario:
    """A load case: forces, loads, duration and optional parameter overrides.

    Parameters
    ----------
    name : str
    duration : float
        Simulated time [s].
    forces : tuple of ForceSpec
    loads : tuple of LoadSpec
    description : str
    parameters : mapping
        Nested ``{section: {key: value}}`` parameter overrides (as in a config file),
        applied over the parameters the simulation is given.

    Examples
    --------
    >>> s = Scenario("push", 0.5, forces=(ForceSpec((0, 0, 0), (1, 0, 0), 100.0),))
    >>> s.disturbance_start
    0.0
    """

    name: str
    duration: float = 1.0
    forces: tuple[ForceSpec, ...] = ()
    loads: tuple[LoadSpec, ...] = ()
    description: str = ""
    parameters: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "duration", _finite(self.duration, "scenario.duration", positive=True)
        )
        object.__setattr__(self, "forces", tuple(self.forces))
        object.__setattr__(self, "loads", tuple(self.loads))
        for i, f in enumerate(self.forces):
            if not isinstance(f, ForceSpec):
                raise ConfigError(f"scenario.force #{i + 1}: must be a ForceSpec")
        for i, ld in enumerate(self.loads):
            if not isinstance(ld, LoadSpec):
                raise ConfigError(f"scenario.load #{i + 1}: must be a LoadSpec")
        if self.parameters:
            default_params().with_overrides(dict(self.parameters))  # validate early

    @property
    def disturbance_start(self) -> float:
        """Earliest start of a force or load [s] (0 if there is none)."""
        starts = [f.start for f in self.forces] + [ld.start for ld in self.loads]
        return min(starts) if starts else 0.0

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario with another duration [s]."""
        return replace(self, duration=duration)

    def apply_parameters(self, params: Params | None = None) -> Params:
        """``params`` (default: the defaults) with this scenario's overrides applied."""
        base = params if params is not None else default_params()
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
        """Concrete generalised forces and loads for a parameter set."""
        return ResolvedScenario(self, params)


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

    Raises
    ------
    ConfigError
        Unknown name, missing file, invalid TOML, unknown key or invalid value.
    """
    if isinstance(source, Scenario):
        return source
    if not isinstance(source, str | Path):
        raise ConfigError(f"scenario = {source!r}: must be a name, a path or a Scenario")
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
    """Read a scenario TOML file (see the module docstring for its layout)."""
    p = Path(path)
    data = read_toml(p)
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
        kwargs = {k: entry[k] for k in _FORCE_KEYS if k in entry}
        table = entry.get("table")
        if isinstance(table, str):
            table = read_force_table(Path(base_dir) / table)
        try:
            forces.append(ForceSpec(**kwargs, table=table, label=str(entry.get("label", ""))))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        except TypeError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    loads = []
    for i, entry in enumerate(_entries(data.get("load", []), "scenario.load")):
        where = f"[[scenario.load]] #{i + 1}"
        _refuse_unknown(entry, _LOAD_KEYS, where)
        if "mass" not in entry:
            raise ConfigError(f"{where}: missing 'mass' [kg]")
        try:
            loads.append(LoadSpec(**{k: entry[k] for k in _LOAD_KEYS if k in entry}))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"scenario.name = {name!r}: must be a non-empty string")
    return Scenario(
        name=name,
        duration=data.get("duration", 1.0),
        forces=tuple(forces),
        loads=tuple(loads),
        description=str(data.get("description", "")),
        parameters=dict(parameters or {}),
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
