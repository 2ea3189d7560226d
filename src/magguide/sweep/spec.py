"""The sweep specification: what to vary, how to sample it, what to run and what to keep.

A sweep is read from the ``[sweep]`` table of a TOML file (or built in Python, the same
object). Parameters are named by their dotted configuration keys (``car.mass``,
``magnet.temperature``, ``amplifier.voltage_limit``, ``sensors.gap_noise_rms`` …) or by
the sweep's own keys for a load on the floor (``load.mass`` [kg], ``load.x``, ``load.y``
[m], relative to O) and for a shifted rail face (``rail_offset.pos_xp``, ``pos_xn``,
``pos_tip``, ``neg_xp``, ``neg_xn``, ``neg_tip`` [m]: the faces of
:data:`magguide.ride.rails.CSV_COLUMNS`, each offset by a constant over the car's height, an
installation misalignment). Each is varied
on a grid (``values = [...]`` or ``start``/``stop``/``num``) or drawn from a distribution
(``uniform``, ``normal``, ``truncnormal``). Grid dimensions form a full factorial in the
order written (the first varies slowest); at each grid point ``cases`` random draws are
made. Case ``i`` is therefore grid point ``i // cases`` with draw ``i % cases``, and its
random numbers depend only on ``(seed, i % cases)``: the same draws are reused at every
grid point (common random numbers), and no case depends on how many workers run it.

Examples
--------
>>> spec = SweepSpec.model_validate({
...     "scenario": "wall-impact",
...     "cases": 4,
...     "seed": 7,
...     "vary": {
...         "magnet.temperature": {"distribution": "uniform", "low": 0.0, "high": 60.0},
...         "amplifier.voltage_limit": {"values": [24.0, 48.0]},
...     },
... })
>>> spec.n_cases
8
>>> spec.grid_shape
(2,)
>>> sorted(spec.keys)
['amplifier.voltage_limit', 'magnet.temperature']
"""

from __future__ import annotations

import hashlib
import json
import math
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)

from ..errors import ConfigError
from ..params import MAX_SAMPLE_RATE, Params
from ..sim.scenarios import MAX_LOAD
from ..validation import FrozenModel, check_path, echo, one_line, read_toml
from .metrics import METRICS

LOAD_KEYS = ("load.mass", "load.x", "load.y")
"""Sweep keys of the load standing on the car floor: mass [kg] and floor point x, y [m]."""

RAIL_FACES = ("pos_xp", "pos_xn", "pos_tip", "neg_xp", "neg_xn", "neg_tip")
"""Rail faces (as :data:`magguide.ride.rails.CSV_COLUMNS`): rail at y = +b (pos) or −b (neg);
blade side facing +x (xp), −x (xn), blade tip (tip)."""

RAIL_KEYS = tuple(f"rail_offset.{f}" for f in RAIL_FACES)
"""Sweep keys of constant rail-face offsets [m] (shaft-frame signs: +x for the blade sides,
+y for the tips, as in :mod:`magguide.ride.rails`)."""

SWEEP_KEYS = LOAD_KEYS + RAIL_KEYS
"""Keys a sweep adds to the parameter keys."""


class _Model(FrozenModel):
    """Sweep tables validate like parameters (:class:`~magguide.validation.FrozenModel`)."""


class Uniform(_Model):
    """Uniform distribution on ``[low, high)``."""

    distribution: Literal["uniform"] = "uniform"
    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self) -> Uniform:
        if not self.high > self.low:
            raise ValueError(f"high = {self.high:g} must be above low = {self.low:g}")
        return self

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse cumulative distribution at ``u`` in (0, 1)."""
        return self.low + (self.high - self.low) * u


class Normal(_Model):
    """Normal distribution with ``mean`` and standard deviation ``std`` (> 0)."""

    distribution: Literal["normal"] = "normal"
    mean: float
    std: float = Field(gt=0)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse cumulative distribution at ``u`` in (0, 1)."""
        from scipy.special import ndtri

        return self.mean + self.std * ndtri(u)


class TruncNormal(_Model):
    """Normal distribution (``mean``, ``std``) truncated to ``[low, high]`` (either bound may
    be left out: unbounded on that side)."""

    distribution: Literal["truncnormal"] = "truncnormal"
    mean: float
    std: float = Field(gt=0)
    low: float | None = None
    high: float | None = None

    @model_validator(mode="after")
    def _ordered(self) -> TruncNormal:
        if self.low is not None and self.high is not None and not self.high > self.low:
            raise ValueError(f"high = {self.high:g} must be above low = {self.low:g}")
        return self

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse cumulative distribution at ``u`` in (0, 1)."""
        from scipy.stats import truncnorm

        low = -math.inf if self.low is None else self.low
        high = math.inf if self.high is None else self.high
        a = (low - self.mean) / self.std
        b = (high - self.mean) / self.std
        return truncnorm.ppf(u, a, b, loc=self.mean, scale=self.std)


_NUMBERS = TypeAdapter(tuple[float, ...], config=ConfigDict(allow_inf_nan=False))


class Grid(_Model):
    """Grid values: an explicit list, or ``num`` points evenly spaced from ``start`` to
    ``stop`` (both included)."""

    values: tuple[StrictBool, ...] | tuple[float, ...] | None = None  # bools: boolean keys
    start: float | None = None
    stop: float | None = None
    num: int | None = Field(None, ge=1, le=1_000_000)

    @field_validator("values", mode="before")
    @classmethod
    def _numbers_or_booleans(cls, v: Any) -> Any:
        if isinstance(v, list | tuple) and any(isinstance(x, bool) for x in v):
            if not all(isinstance(x, bool) for x in v):
                raise ValueError("values must be all numbers or all booleans (true/false)")
        elif isinstance(v, list | tuple):  # numbers: say so, not "should be a valid boolean"
            try:
                _NUMBERS.validate_python(v)
            except ValidationError as exc:
                err = exc.errors()[0]
                i = next((p for p in err["loc"] if isinstance(p, int)), 0)
                raise ValueError(
                    f"values[{i}] = {echo(v[i])}: {err['msg']} (values are finite numbers, "
                    "or all true/false for a boolean key)"
                ) from None
        return v

    @model_validator(mode="after")
    def _one_form(self) -> Grid:
        ranged = (self.start, self.stop, self.num)
        if self.values is not None:
            if any(v is not None for v in ranged):
                raise ValueError("give either values or start/stop/num, not both")
            if not self.values:
                raise ValueError("values must not be empty")
            if not all(math.isfinite(v) for v in self.values):
                raise ValueError("values must be finite")
        elif any(v is None for v in ranged):
            raise ValueError("a grid needs values = [...] or all of start, stop, num")
        return self

    @property
    def points(self) -> np.ndarray:
        """The grid values as an array."""
        if self.values is not None:
            return np.asarray(self.values, dtype=float)
        return np.linspace(self.start, self.stop, self.num)

    def __len__(self) -> int:
        return len(self.points)


Distribution = Uniform | Normal | TruncNormal
Dimension = Grid | Distribution
_DISTRIBUTIONS: dict[str, type[BaseModel]] = {
    "uniform": Uniform,
    "normal": Normal,
    "truncnormal": TruncNormal,
}


class ControllerSpec(_Model):
    """The controller of every case.

    ``design = "fixed"`` designs once on the base parameters (no load, nominal values) and
    applies that controller to every case, as a real installation would; ``"redesign"``
    designs anew for each case's parameters with ``method``.
    """

    design: Literal["fixed", "redesign"] = Field(
        "fixed", description="'fixed': one design on the base parameters; 'redesign': per case"
    )
    method: Literal["paper", "lqr", "poles"] | None = Field(
        None, description="design method (default: controller.method of the parameters)"
    )
    sample_rate: float | None = Field(
        None,
        gt=0,
        le=MAX_SAMPLE_RATE,
        description="controller sample rate [Hz], in (0, 1e7] (default: the parameters')",
    )
    delay: bool | None = Field(None, description="design with one sample of computation delay")
    kind: Literal["digital", "continuous"] = Field(
        "digital", description="control law applied by the simulation"
    )
    sensing: Literal["ideal", "noisy"] = Field(
        "ideal",
        description="'ideal' states, or 'noisy': the digital measurement path of [sensors] "
        "(noise, filter, quantisation) with a noise seed per draw",
    )

    @model_validator(mode="after")
    def _consistent(self) -> ControllerSpec:
        if self.kind == "continuous" and (self.sample_rate is not None or self.delay):
            raise ValueError("controller: sample_rate and delay need kind = 'digital'")
        if self.kind == "continuous" and self.sensing == "noisy":
            raise ValueError("controller.sensing = 'noisy' needs kind = 'digital'")
        return self


class FailureSpec(_Model):
    """Which outcomes count as a failed case (besides design failures, divergence and
    exceptions, which always do)."""

    touchdown: bool = Field(True, description="a backup-guide touchdown fails the case")
    saturation: bool = Field(False, description="amplifier saturation fails the case")
    unstable: bool = Field(True, description="an unstable linearised closed loop fails the case")


class SweepSpec(_Model):
    """A parameter sweep or Monte Carlo study (the ``[sweep]`` table of a TOML file).

    Parameters
    ----------
    scenario : str
        Scenario name (``"wall-impact"``) or path of a scenario TOML file.
    vary : dict
        Dotted key → grid or distribution (see the module docstring).
    cases : int
        Random draws per grid point (required when a distribution is used).
    seed : int
        Seed of all random draws.
    sampling : {"random", "sobol"}
        Independent pseudo-random draws, or a scrambled Sobol sequence (point ``r`` for draw
        ``r``; quasi-random, fills the parameter box more evenly).
    duration : float, optional
        Simulated time of each case [s] (default: the scenario's).
    settle : float, optional
        Simulate the settling instead: time [s] the car carries the case's load (set down
        at t = 0 on the car at rest) and rail offsets before the scenario starts; the
        metrics are taken after it. Default: none, every case starts from its static
        equilibrium under its load and rail offsets (a zero-power law's case on shifted
        rails settles for 1 s of simulated time instead,
        ``magguide.sweep.evaluate.ZERO_POWER_SETTLE``).
    config : str, optional
        Parameter TOML file the cases start from (relative to the spec file).
    base : dict
        Nested ``{section: {key: value}}`` overrides of the base parameters.
    load : dict
        Load standing on the floor of every case: ``mass`` [kg], ``x``, ``y`` [m]; the
        ``load.*`` keys of ``vary`` replace these values per case.
    controller, failure
        See :class:`ControllerSpec` and :class:`FailureSpec`.
    outputs : list of str
        Metrics to keep per case (default: all; see
        :data:`magguide.sweep.metrics.METRICS`).
    batch_size : int
        Cases per task (0: chosen from the number of cases and workers). Does not change
        any result.
    format : {"parquet", "csv"}
        Format of the result part files.

    Examples
    --------
    >>> from magguide import SweepSpec
    >>> spec = SweepSpec.model_validate(
    ...     {"scenario": "wall-impact", "vary": {"car.mass": {"values": [800.0, 1000.0]}}}
    ... )
    >>> spec.scenario, spec.n_cases
    ('wall-impact', 2)
    """

    name: str = Field("sweep", min_length=1, description="name of the study")
    scenario: str = Field("wall-impact", min_length=1)
    vary: dict[str, Annotated[Dimension, Field(union_mode="left_to_right")]] = Field(
        default_factory=dict
    )
    cases: int | None = Field(None, ge=1, le=100_000_000)
    seed: int = Field(0, ge=0)
    sampling: Literal["random", "sobol"] = "random"
    duration: float | None = Field(None, gt=0, le=3600)
    settle: float | None = Field(None, ge=0, le=3600)
    config: str | None = None
    base: dict[str, dict[str, Any]] = Field(default_factory=dict)
    load: SweepLoad | None = None
    controller: ControllerSpec = ControllerSpec()
    failure: FailureSpec = FailureSpec()
    outputs: tuple[str, ...] | None = None
    batch_size: int = Field(0, ge=0, le=100_000)
    format: Literal["parquet", "csv"] = "parquet"

    @field_validator("vary", mode="before")
    @classmethod
    def _parse_dimensions(cls, value: Any) -> Any:
        if not isinstance(value, dict):
            return value
        return {key: _parse_dimension(key, dim) for key, dim in value.items()}

    @field_validator("vary")
    @classmethod
    def _known_keys(cls, value: dict[str, Dimension]) -> dict[str, Dimension]:
        for key in value:
            check_key(key)
        return value

    @model_validator(mode="after")
    def _consistent(self) -> SweepSpec:
        for key, dim in self.vary.items():
            if is_bool_key(key) and (
                not isinstance(dim, Grid) or not set(dim.points.tolist()) <= {0.0, 1.0}
            ):
                raise ValueError(f"{_where(key)}: a boolean key takes values = [false, true]")
        for key, dim in self.vary.items():
            if is_int_key(key) and (
                not isinstance(dim, Grid) or not all(float(v).is_integer() for v in dim.points)
            ):
                raise ValueError(
                    f"{_where(key)}: an integer parameter takes whole-number grid values "
                    "(values = [...] or start/stop/num on whole numbers, no distribution)"
                )
        if self.random_keys and self.cases is None:
            raise ValueError("cases: required when a parameter is drawn from a distribution")
        if self.n_cases > 100_000_000:
            raise ValueError(f"the sweep has {self.n_cases} cases (at most 100 000 000)")
        varied_load = [k for k in self.vary if k in LOAD_KEYS]
        if varied_load and "load.mass" not in self.vary and self.load is None:
            raise ValueError(
                f"vary.{varied_load[0]}: needs a load (vary load.mass or set [sweep.load])"
            )
        for section, values in self.base.items():
            info = Params.model_fields.get(section)
            if info is None:
                allowed = ", ".join(Params.model_fields)
                raise ValueError(f"base.{section}: unknown section (allowed: {allowed})")
            fields = info.annotation.model_fields  # type: ignore[union-attr]
            for key in values:
                if key not in fields:
                    allowed = ", ".join(fields)
                    raise ValueError(f"base.{section}.{key}: unknown key (allowed: {allowed})")
        if self.outputs is not None:
            for name in self.outputs:
                if name not in METRICS:
                    raise ValueError(
                        f"outputs: unknown metric '{name}' (allowed: {', '.join(METRICS)})"
                    )
            twice = next((n for i, n in enumerate(self.outputs) if n in self.outputs[:i]), None)
            if twice is not None:
                raise ValueError(f"outputs: metric '{twice}' is given twice (each at most once)")
        return self

    # -- structure -----------------------------------------------------------------------

    @property
    def keys(self) -> tuple[str, ...]:
        """All varied keys, in the order written."""
        return tuple(self.vary)

    @property
    def grid_keys(self) -> tuple[str, ...]:
        """Keys varied on a grid (the first varies slowest)."""
        return tuple(k for k, d in self.vary.items() if isinstance(d, Grid))

    @property
    def random_keys(self) -> tuple[str, ...]:
        """Keys drawn from a distribution."""
        return tuple(k for k, d in self.vary.items() if not isinstance(d, Grid))

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """Number of grid values of each grid key."""
        return tuple(len(self.vary[k]) for k in self.grid_keys)

    @property
    def draws(self) -> int:
        """Random draws per grid point."""
        return self.cases if self.cases is not None else 1

    @property
    def n_cases(self) -> int:
        """Total number of cases: grid points × draws."""
        return math.prod(self.grid_shape) * self.draws

    @property
    def metric_names(self) -> tuple[str, ...]:
        """The metrics kept per case."""
        return self.outputs if self.outputs is not None else tuple(METRICS)

    @cached_property
    def fingerprint(self) -> str:
        """Hash of everything that determines the results (not ``batch_size``)."""
        data = self.model_dump(mode="json", exclude={"batch_size"})
        text = json.dumps(data, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_changes(self, **changes: Any) -> SweepSpec:
        """A validated copy with top-level fields replaced."""
        data = self.model_dump()
        data.update(changes)
        return sweep_from_dict(data)


class SweepLoad(_Model):
    """A load standing on the car floor (at ``geometry.floor_height``)."""

    mass: float = Field(
        0.0, ge=0, le=MAX_LOAD, description="load mass [kg], in [0, 1e5]; 0 for none"
    )
    x: float = Field(0.0, description="floor point x relative to O [m]")
    y: float = Field(0.0, description="floor point y relative to O [m]")


SweepSpec.model_rebuild()


def _where(key: str) -> str:
    return f'vary."{key}"'


def check_key(key: str) -> None:
    """Raise ``ValueError`` unless ``key`` names a scalar numeric parameter or a sweep key."""
    if key in SWEEP_KEYS:
        return
    section, _, field = key.partition(".")
    model = Params.model_fields.get(section)
    if model is None or not field or "." in field:
        raise ValueError(
            f"{_where(key)}: not a parameter key (use section.key, e.g. car.mass, "
            f"or one of {', '.join(SWEEP_KEYS)})"
        )
    fields = model.annotation.model_fields  # type: ignore[union-attr]
    info = fields.get(field)
    if info is None:
        raise ValueError(
            f"{_where(key)}: unknown key in [{section}] (allowed: {', '.join(fields)})"
        )
    if info.annotation not in (float, int, bool):
        raise ValueError(
            f"{_where(key)}: only scalar numeric parameters (or booleans) can be varied"
        )


def _key_annotation(key: str) -> Any:
    """The annotation of the parameter ``section.name`` (None if there is none)."""
    section, _, name = key.partition(".")
    model = Params.model_fields.get(section)
    if model is None:
        return None
    info = model.annotation.model_fields.get(name)  # type: ignore[union-attr]
    return None if info is None else info.annotation


def is_int_key(key: str) -> bool:
    """Whether ``key`` names an integer parameter (``coil.turns``, ``simulation.seed``)."""
    return _key_annotation(key) is int


def is_bool_key(key: str) -> bool:
    """Whether ``key`` names a boolean parameter (varied on a grid of false/true)."""
    return _key_annotation(key) is bool


def key_value(key: str, value: float) -> float | bool:
    """A varied value as the parameter ``key`` takes it: a boolean key's grid value 0.0 or
    1.0 as ``False`` or ``True`` (the parameters refuse numbers there), else the number."""
    return bool(value) if is_bool_key(key) else float(value)


def _parse_dimension(key: str, dim: Any) -> Any:
    if isinstance(dim, BaseModel):
        return dim
    if isinstance(dim, list | tuple):
        return _validate_dimension(key, Grid, {"values": dim})
    if not isinstance(dim, dict):
        raise ValueError(
            f"{_where(key)}: give a table with values, start/stop/num or distribution"
        )
    if "distribution" in dim:
        name = dim["distribution"]
        model = _DISTRIBUTIONS.get(name)
        if model is None:
            raise ValueError(
                f"{_where(key)}: unknown distribution '{name}' (allowed: {', '.join(_DISTRIBUTIONS)})"
            )
        return _validate_dimension(key, model, dim)
    return _validate_dimension(key, Grid, dim)


def _validate_dimension(key: str, model: type[BaseModel], dim: dict[str, Any]) -> BaseModel:
    try:
        return model.model_validate(dim)
    except ValidationError as exc:
        raise ValueError(one_line(exc, model, _where(key), table=_where(key))) from None


def sweep_from_dict(data: dict[str, Any], *, source: str = "sweep") -> SweepSpec:
    """Validate a ``[sweep]`` table into a :class:`SweepSpec`.

    Raises
    ------
    ConfigError
        One line naming the offending key and what is allowed.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: [sweep] must be a table, got {echo(data)}")
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(one_line(exc, SweepSpec, source, table="sweep")) from None


def load_sweep(path: str | Path) -> SweepSpec:
    """Read the ``[sweep]`` table of a TOML file.

    A relative ``config`` path is resolved against the spec file's folder, as is a
    ``scenario`` that names an existing file there. Other top-level tables (parameter
    sections) of the same file are merged under ``base``.

    Parameters
    ----------
    path : str or Path
        The sweep spec (see ``examples/sweeps/``).

    Returns
    -------
    SweepSpec

    Raises
    ------
    ConfigError
        If the file is missing, has no ``[sweep]`` table, or any value is invalid.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "mass.toml"
    >>> _ = f.write_text(
    ...     '[sweep]\\nscenario = "wall-impact"\\n'
    ...     '[sweep.vary."car.mass"]\\nvalues = [800.0, 1000.0]\\n'
    ... )
    >>> load_sweep(f).n_cases
    2
    """
    path = check_path(path, "sweep spec")
    data = read_toml(path, "sweep spec")
    if "sweep" not in data:
        raise ConfigError(f"{path}: no [sweep] table")
    unknown = [k for k in data if k != "sweep" and k not in Params.model_fields]
    if unknown:
        allowed = ", ".join(["sweep", *Params.model_fields])
        raise ConfigError(f"{path}: unknown table '{unknown[0]}' (allowed: {allowed})")
    if not isinstance(data["sweep"], dict):
        raise ConfigError(f"{path}: sweep = {echo(data['sweep'])}: must be a table ([sweep])")
    table = dict(data["sweep"])
    sections = {k: v for k, v in data.items() if k in Params.model_fields}
    base = table.get("base", {})
    if sections and isinstance(base, dict):  # anything else is reported by the validation
        base = dict(base)
        for section, values in sections.items():
            old = base.get(section, {})
            if not isinstance(values, dict) or not isinstance(old, dict):
                raise ConfigError(f"{path}: [{section}] and base.{section} must be tables of keys")
            base[section] = {**values, **old}
        table["base"] = base
    if isinstance(table.get("config"), str):
        cfg = Path(table["config"])
        table["config"] = str(cfg if cfg.is_absolute() else (path.parent / cfg))
    scen = table.get("scenario")
    if isinstance(scen, str) and (path.parent / scen).is_file():
        table["scenario"] = str(path.parent / scen)
    return sweep_from_dict(table, source=str(path))
