"""One case of a sweep, the metrics it can report, and the evaluation of a batch.

The evaluation of one case is a callable ``evaluator(case) -> {metric: value}``; it raises
:class:`CaseFailure` (or any exception) when the case cannot be evaluated. A batch runs
every case of a list of indices, turns every failure into a recorded reason and applies
the spec's failure rules (touchdown, saturation, instability), so that one bad case never
stops the sweep.

Examples
--------
>>> from magguide import default_params
>>> from magguide.sweep.spec import SweepSpec
>>> spec = SweepSpec.model_validate({"vary": {"car.mass": [800.0, 2e6]},
...                                  "outputs": ["slowest_pole", "stable"]})
>>> def toy(case):  # a mass on a damper: one pole at −c/m
...     p = case.params(default_params())
...     return {"slowest_pole": -1e4 / p.car.mass, "stable": True}
>>> out = evaluate_batch(toy, spec, [0, 1])
>>> out["status"], out["slowest_pole"]
(['ok', 'failed'], [-12.5, None])
>>> out["reason"][1]
'invalid parameters: car.mass = 2000000.0: Input should be less than or equal to 1000000 — empty car mass [kg]'
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..conventions import COORDINATES
from ..errors import ConfigError, DesignError, MagGuideError, SimulationError
from ..params import Params
from .metrics import METRICS, Metric  # noqa: F401  (re-exported)
from .sampling import case_values
from .spec import RAIL_KEYS, SWEEP_KEYS, SweepSpec, key_value
from .store import Column

COORDINATE_NAMES = COORDINATES

FIXED_COLUMNS = (
    Column("case", "int", "", "case index"),
    Column("status", "str", "", "'ok' or 'failed'"),
    Column("reason", "str", "", "why the case failed ('' when ok)"),
)


class CaseFailure(Exception):
    """A case could not be evaluated, or its outcome counts as a failure.

    Parameters
    ----------
    reason : str
        One line saying why (recorded in the ``reason`` column).
    values : mapping, optional
        Metrics known at the time of failure (recorded too).
    """

    def __init__(self, reason: str, values: Mapping[str, Any] | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.values = dict(values or {})


@dataclass(frozen=True)
class Case:
    """One case: its index and the value of every varied key (SI units)."""

    index: int
    values: Mapping[str, float] = field(default_factory=dict)

    def param_overrides(self) -> dict[str, dict[str, float | bool]]:
        """Nested ``{section: {key: value}}`` overrides of the parameter keys (a boolean
        key's grid value 0.0 or 1.0 as ``False`` or ``True``)."""
        out: dict[str, dict[str, float | bool]] = {}
        for key, value in self.values.items():
            if key in SWEEP_KEYS:
                continue
            section, _, name = key.partition(".")
            out.setdefault(section, {})[name] = key_value(key, value)
        return out

    def params(self, base: Params) -> Params:
        """``base`` with this case's parameter values.

        Raises
        ------
        CaseFailure
            If a drawn value is outside the parameter's allowed range.
        """
        overrides = self.param_overrides()
        if not overrides:
            return base
        try:
            return base.with_overrides(overrides)
        except ConfigError as exc:
            raise CaseFailure(f"invalid parameters: {exc}") from None

    def rail_offsets(self) -> tuple[float, ...]:
        """Offsets of the six rail faces [m] (order :data:`~magguide.sweep.spec.RAIL_FACES`);
        zero where not varied."""
        return tuple(float(self.values.get(k, 0.0)) for k in RAIL_KEYS)


Evaluator = Callable[[Case], Mapping[str, Any]]


def output_metrics(spec: SweepSpec, evaluator: Any) -> tuple[Metric, ...]:
    """The metrics recorded: the evaluator's own ``outputs`` if it declares them, else the
    spec's."""
    declared = getattr(evaluator, "outputs", None)
    if declared is not None:
        return tuple(declared)
    return tuple(METRICS[name] for name in spec.metric_names)


def result_columns(spec: SweepSpec, evaluator: Any) -> tuple[Column, ...]:
    """All columns of the result table: case, status, reason, varied keys, metrics."""
    params = tuple(Column(k, "float", "", "varied value") for k in spec.keys)
    return FIXED_COLUMNS + params + tuple(m.column() for m in output_metrics(spec, evaluator))


def failure_of(spec: SweepSpec, values: Mapping[str, Any]) -> str:
    """The failure the spec's rules see in a case's metrics ('' if none)."""
    rules = spec.failure
    if rules.unstable and values.get("stable") is False:
        pole = values.get("slowest_pole")
        shown = f" (slowest pole {pole:+.4g} rad/s)" if isinstance(pole, float) else ""
        return f"unstable: linearised closed loop{shown}"
    if rules.touchdown and values.get("touchdown") is True:
        t = values.get("touchdown_time")
        when = ""
        if isinstance(t, float) and math.isfinite(t):
            when = f" at t = {t:.4g} s" + (" (while settling under the load)" if t < 0 else "")
        return f"touchdown: a backup guide touched{when}"
    if rules.saturation and values.get("saturation") is True:
        return "saturation: an amplifier limit was reached"
    return ""


def evaluate_case(evaluator: Evaluator, spec: SweepSpec, case: Case) -> tuple[str, str, dict]:
    """Evaluate one case; return (status, reason, metrics), never raising for the case."""
    try:
        values = dict(evaluator(case))
        reason = failure_of(spec, values)
    except CaseFailure as exc:
        values, reason = exc.values, exc.reason
    except DesignError as exc:
        values, reason = {}, f"design failed: {exc}"
    except SimulationError as exc:
        values, reason = {}, f"diverged: {exc}"
    except MagGuideError as exc:
        values, reason = {}, f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # a bad case must not stop the sweep
        values, reason = {}, f"exception: {type(exc).__name__}: {exc}"
    reason = " ".join(str(reason).split()) or ""
    return ("failed" if reason else "ok"), reason, values


def evaluate_batch(
    evaluator: Evaluator, spec: SweepSpec, indices: Sequence[int]
) -> dict[str, list[Any]]:
    """Evaluate the cases ``indices``; return the result columns as lists.

    Every case yields one row, failed ones with their reason and whatever metrics were
    known; a metric that is unknown or NaN is recorded as null.
    """
    metrics = output_metrics(spec, evaluator)
    values = case_values(spec, indices)
    cols: dict[str, list[Any]] = {c.name: [] for c in FIXED_COLUMNS}
    for key in spec.keys:
        cols[key] = [float(v) for v in values[key]]
    for m in metrics:
        cols[m.name] = []
    for j, i in enumerate(indices):
        case = Case(int(i), {k: float(values[k][j]) for k in spec.keys})
        status, reason, out = evaluate_case(evaluator, spec, case)
        cols["case"].append(int(i))
        cols["status"].append(status)
        cols["reason"].append(reason)
        for m in metrics:
            cols[m.name].append(_convert(out.get(m.name), m.kind))
    return cols


def failed_batch(
    evaluator: Evaluator, spec: SweepSpec, indices: Sequence[int], reason: str
) -> dict[str, list[Any]]:
    """Result columns recording the cases ``indices`` as failed with ``reason``."""

    def fail(case: Case) -> dict[str, Any]:
        raise CaseFailure(reason)

    fail.outputs = output_metrics(spec, evaluator)  # type: ignore[attr-defined]
    return evaluate_batch(fail, spec, indices)


def _convert(value: Any, kind: str) -> Any:
    if value is None:
        return None
    if kind == "bool":
        return bool(value)
    v = float(value)
    return None if math.isnan(v) else v
