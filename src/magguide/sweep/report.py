"""Read a sweep folder and summarise it: failures, percentiles and the worst case.

Examples
--------
>>> import tempfile
>>> from magguide.sweep.spec import SweepSpec
>>> from magguide.sweep.execute import run_sweep
>>> spec = SweepSpec.model_validate({"vary": {"car.mass": {"start": 500.0, "stop": 1500.0,
...     "num": 5}}, "outputs": ["slowest_pole", "stable"], "failure": {"unstable": True}})
>>> def toy(case):  # a damped mass: one pole at −c/m, "unstable" above 1200 kg
...     m = case.values["car.mass"]
...     return {"slowest_pole": -1e4 / m + (20.0 if m > 1200 else 0.0), "stable": m <= 1200}
>>> with tempfile.TemporaryDirectory() as d:
...     _ = run_sweep(spec, d, workers=1, evaluator=toy, progress=False)
...     s = summarize(load_results(d))
>>> s.n_ok, s.n_failed, s.failures
(3, 2, {'unstable': 2})
>>> s.metrics["slowest_pole"].worst_case, round(s.metrics["slowest_pole"].worst, 6)
(4, 13.333333)
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from .store import Column, columns_from_manifest, open_store, read_manifest

PERCENTILES = (5.0, 50.0, 95.0)
"""Percentiles [%] reported per metric."""

_LOWER_IS_WORSE = {"min_gap"}
"""Metrics whose worst case is the smallest value; for all others it is the largest
(of the absolute value for signed peaks)."""


def by_magnitude(name: str) -> bool:
    """Whether metric ``name`` is a signed peak (``x.peak`` …), shown and summarised by its
    magnitude ``|x.peak|`` everywhere (tables, histograms, worst cases): an impact's peak and
    the rebound after it are of similar size and either may be the larger one.

    Examples
    --------
    ``power.peak``, the largest copper power, is never negative: shown as it is.

    >>> by_magnitude("x.peak"), by_magnitude("max_current"), by_magnitude("power.peak")
    (True, False, False)
    """
    return name.endswith(".peak") and not name.startswith("power.")


def shown_name(name: str) -> str:
    """``|x.peak|`` for a signed peak, else the name."""
    return f"|{name}|" if by_magnitude(name) else name


@dataclass(frozen=True)
class SweepResults:
    """The recorded cases of a sweep folder.

    Attributes
    ----------
    directory : Path
    manifest : dict
        Contents of ``sweep.json`` (the spec, columns, number of cases).
    table : pyarrow.Table
        One row per recorded case, sorted by case index.
    """

    directory: Path
    manifest: dict[str, Any]
    table: pa.Table

    @property
    def columns(self) -> tuple[Column, ...]:
        """All result columns."""
        return columns_from_manifest(self.manifest)

    @property
    def keys(self) -> tuple[str, ...]:
        """The varied keys, in the order of the spec."""
        return tuple(self.manifest["spec"]["vary"])

    @property
    def grid_keys(self) -> tuple[str, ...]:
        """The keys varied on a grid."""
        return tuple(
            k for k, d in self.manifest["spec"]["vary"].items() if "distribution" not in d
        )

    @property
    def metric_columns(self) -> tuple[Column, ...]:
        """The metric columns (after case, status, reason and the varied keys)."""
        skip = {"case", "status", "reason", *self.keys}
        return tuple(c for c in self.columns if c.name not in skip)

    @property
    def n_cases(self) -> int:
        """Cases of the sweep (recorded or not)."""
        return int(self.manifest["n_cases"])

    def array(self, name: str) -> np.ndarray:
        """A column as a float array (null → NaN, bool → 0/1)."""
        col = self.table.column(name)
        if pa.types.is_boolean(col.type):
            return np.array([np.nan if v is None else float(v) for v in col.to_pylist()])
        if pa.types.is_string(col.type):
            return np.asarray(col.to_pylist(), dtype=object)
        return np.asarray(col.to_numpy(zero_copy_only=False), dtype=float)

    def ok(self) -> np.ndarray:
        """Boolean mask of the cases that did not fail."""
        return self.array("status") == "ok"


def load_results(directory: str | Path) -> SweepResults:
    """Read every recorded case of a sweep folder (finished or interrupted).

    Raises
    ------
    ConfigError
        If the folder holds no sweep.
    """
    directory = Path(directory)
    manifest = read_manifest(directory)
    store = open_store(directory)
    return SweepResults(directory, manifest, store.read())


@dataclass(frozen=True)
class MetricSummary:
    """Statistics of one metric over the cases where it is known.

    ``worst`` is the largest value (smallest for ``min_gap``, largest magnitude for signed
    peaks), ``worst_case`` its case index; ``percentiles`` maps 5, 50, 95 [%] to values.
    For a yes/no metric ``mean`` is the fraction of cases with "yes". Signed peaks
    (``x.peak`` …) are summarised by their magnitude (``absolute``): an impact's peak and
    the overshoot after it are of similar size and either may be the larger one.
    """

    name: str
    unit: str
    kind: str
    count: int
    mean: float
    minimum: float
    maximum: float
    percentiles: dict[float, float]
    worst: float
    worst_case: int
    absolute: bool = False

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON."""
        return {
            "unit": self.unit,
            "kind": self.kind,
            "count": self.count,
            "mean": self.mean,
            "min": self.minimum,
            "max": self.maximum,
            "percentiles": {f"p{p:g}": v for p, v in self.percentiles.items()},
            "worst": self.worst,
            "worst_case": self.worst_case,
            "absolute": self.absolute,
        }


@dataclass(frozen=True)
class SweepSummary:
    """Summary of a sweep: counts, failures by kind, per-metric statistics, worst cases.

    ``failures`` counts failed cases by the kind of reason (the text before the first
    colon: ``touchdown``, ``unstable``, ``design failed``, ``diverged``, …);
    ``worst_cases`` gives, per metric, the varied values of its worst case.
    """

    name: str
    n_cases: int
    n_recorded: int
    n_ok: int
    n_failed: int
    failures: dict[str, int]
    metrics: dict[str, MetricSummary]
    worst_cases: dict[str, dict[str, float]] = field(default_factory=dict)
    examples: dict[str, str] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """Whether every case is recorded."""
        return self.n_recorded == self.n_cases

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON."""
        return {
            "name": self.name,
            "n_cases": self.n_cases,
            "n_recorded": self.n_recorded,
            "complete": self.complete,
            "n_ok": self.n_ok,
            "n_failed": self.n_failed,
            "failures": self.failures,
            "failure_examples": self.examples,
            "metrics": {k: m.to_dict() for k, m in self.metrics.items()},
            "worst_cases": self.worst_cases,
        }


def failure_kind(reason: str) -> str:
    """The kind of a failure reason: its text before the first colon.

    Examples
    --------
    >>> failure_kind("touchdown: a backup guide touched at t = 0.16 s")
    'touchdown'
    """
    return reason.split(":", 1)[0].strip() or "failed"


def summarize(results: SweepResults) -> SweepSummary:
    """Counts, failures and per-metric statistics of a sweep (see :class:`SweepSummary`)."""
    status = results.array("status")
    reasons = results.array("reason")
    failed = status != "ok"
    kinds = Counter(failure_kind(r) for r in reasons[failed])
    examples: dict[str, str] = {}
    for r in reasons[failed]:
        examples.setdefault(failure_kind(r), r)
    cases = results.array("case").astype(int)
    metrics: dict[str, MetricSummary] = {}
    worst_cases: dict[str, dict[str, float]] = {}
    for col in results.metric_columns:
        values = results.array(col.name)
        known = np.isfinite(values) | np.isinf(values)
        if not np.any(known):
            continue
        v = values[known]
        absolute = by_magnitude(col.name)
        if absolute:
            v = np.abs(v)
        score = badness(col.name, v)
        j = int(np.argmax(score))
        finite = v[np.isfinite(v)]
        pct = {
            p: float(np.percentile(finite, p)) if finite.size else float("nan")
            for p in PERCENTILES
        }
        case = int(cases[known][j])
        metrics[col.name] = MetricSummary(
            name=col.name,
            unit=col.unit,
            kind=col.kind,
            count=int(v.size),
            mean=float(np.mean(finite)) if finite.size else float("nan"),
            minimum=float(np.min(v)),
            maximum=float(np.max(v)),
            percentiles=pct,
            worst=float(v[j]),
            worst_case=case,
            absolute=absolute,
        )
        row = int(np.flatnonzero(cases == case)[0])
        worst_cases[col.name] = {k: float(results.array(k)[row]) for k in results.keys}
    return SweepSummary(
        name=str(results.manifest["spec"].get("name", "sweep")),
        n_cases=results.n_cases,
        n_recorded=int(status.size),
        n_ok=int(np.sum(~failed)),
        n_failed=int(np.sum(failed)),
        failures=dict(sorted(kinds.items(), key=lambda kv: -kv[1])),
        metrics=metrics,
        worst_cases=worst_cases,
        examples=examples,
    )


def badness(name: str, v: np.ndarray) -> np.ndarray:
    """A score that is largest for the worst value of metric ``name`` (see
    :class:`MetricSummary`)."""
    if name in _LOWER_IS_WORSE:
        return -v
    if by_magnitude(name):
        return np.abs(v)
    return v


def base_params(results: SweepResults, params=None):
    """The parameters the cases start from: ``params`` (a Params or a TOML file; default:
    the spec's parameter file, found beside the sweep folder or in the working folder, or
    the defaults) with the spec's ``base`` overrides. ``None`` if the spec names a file that
    cannot be found."""
    from ..params import Params, default_params, load_params

    spec = results.manifest["spec"]
    if isinstance(params, Params):
        start = params
    elif params is not None:
        start = load_params(params)
    elif spec.get("config"):
        candidates = [Path(spec["config"]), results.directory.parent / spec["config"]]
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            return None
        start = load_params(found)
    else:
        start = default_params()
    return start.with_overrides(spec.get("base", {}))
