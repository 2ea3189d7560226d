"""Results of a simulation: time series, events, metrics, files and figures.

All arrays are in SI units (m, rad, m/s, rad/s, A, V, N, Wb, J) on the output grid
(default 2 kHz). Extremes that matter for limits (minimum gap, maximum current and voltage)
are tracked by the engine at every integration step, not only at the output samples.

Metrics (:meth:`Results.metrics`):

- per coordinate the signed peak deviation from the working point (q = 0), its time, and
  the 2 % settling time: the time, counted from the disturbance's start, after which
  ``|q_i|`` stays within 2 % of ``|peak|`` until the end of the run (None if it does not);
- the largest gap deviation ``max |δ − δ0|``, the smallest gap, the largest ``|i|`` and
  ``|U|`` of any coil, the coil energy ``∫ Σ R i² dt`` [J];
- whether a backup guide touched (touchdown) and whether an amplifier saturated (voltage
  limit or current limit);
- the power block (:class:`PowerMetrics`): the coils' copper power ``Σ R·i²`` — its holding
  value (mean over the last ``power.holding_window``, 0.2 s), mean, peak and energy — the
  energy the amplifiers delivered, ``∫ Σ U·i dt``, and per magnet the same from the output
  samples; with ``[power] budget`` the intervals above it are ``power_budget`` events;
- for a controller with state limits (zero-power control), which pairs hold their offset
  at the limit at the end of the run (:class:`OffsetLimit`).
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..conventions import COORDINATE_UNITS, COORDINATES
from ..errors import MagGuideError
from ..jsonio import to_jsonable
from .layout import ACCUMULATORS, EVENT_KINDS, STATUS_OK, STATUS_TEXT, RawRun

SETTLING_BAND = 0.02
"""Settling band as a fraction of the peak deviation [-]."""

EVENT_MERGE_GAP = 1e-3
"""Intervals of the same event kind and magnet closer than this are merged [s]."""


@dataclass(frozen=True)
class Event:
    """Something that happened during a run.

    Attributes
    ----------
    kind : str
        ``touchdown``, ``voltage_saturation``, ``current_limit``, ``power_budget`` (the
        copper power above ``[power] budget``) or ``divergence``.
    magnet : str or None
        Magnet concerned (None for divergence).
    start : float
        Start time [s].
    end : float or None
        End time [s]; None if still active when the run ended.
    detail : str
        Free text (the reason of a divergence).
    """

    kind: str
    magnet: str | None
    start: float
    end: float | None = None
    detail: str = ""

    @property
    def duration(self) -> float | None:
        """end − start [s], or None if open."""
        return None if self.end is None else self.end - self.start

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON."""
        return asdict(self)


@dataclass(frozen=True)
class PowerMetrics:
    """Copper power of the coils and the amplifiers' energy over a run (SI: W, J, s).

    Totals come from the engine's accumulators (integrated at every Runge–Kutta step): ``energy``
    is ``∫ Σ R·i² dt`` and ``amplifier_energy`` ``∫ Σ U·i dt``, the energy the (ideal)
    amplifiers put into the coils — negative when the coils return it. Their difference is
    the energy stored in the magnetic circuits plus the work the magnets did on the car
    (``U·i = R·i² + dW/dt − F·δ̇``, docs/model.md). The holding power is the mean copper power
    over the run's last ``holding_window`` seconds (from the accumulator, so exact for the
    window); ``peak`` is the largest total copper power at the output samples. The
    per-magnet values are integrated from the output samples (trapezoidal rule), except
    ``peak``, which is ``R·i_max²`` with i_max taken at every step.

    Attributes
    ----------
    holding, mean, peak : float
        Total copper power [W].
    energy : float
        Copper energy of the run [J].
    amplifier_energy : float
        ∫ Σ U·i dt [J].
    amplifier_mean : float
        amplifier_energy / duration [W].
    duration, holding_window : float
        [s].
    per_magnet : dict
        Magnet name → ``{"holding", "mean", "peak", "energy"}`` [W, J].
    budget : float or None
        ``[power] budget`` [W].
    time_over_budget : float
        Time the total copper power spent above the budget [s] (output samples).
    """

    holding: float
    mean: float
    peak: float
    energy: float
    amplifier_energy: float
    amplifier_mean: float
    duration: float
    holding_window: float
    per_magnet: dict[str, dict[str, float]] = field(default_factory=dict)
    budget: float | None = None
    time_over_budget: float = 0.0

    @property
    def over_budget(self) -> bool:
        """Whether the copper power exceeded the budget at some time."""
        return self.time_over_budget > 0

    def to_dict(self) -> dict[str, Any]:
        """The JSON ``power`` block."""
        return {
            "holding": self.holding,
            "mean": self.mean,
            "peak": self.peak,
            "energy": self.energy,
            "amplifier_energy": self.amplifier_energy,
            "amplifier_mean": self.amplifier_mean,
            "duration": self.duration,
            "holding_window": self.holding_window,
            "budget": self.budget,
            "over_budget": self.over_budget,
            "time_over_budget": self.time_over_budget,
            "per_magnet": self.per_magnet,
        }


@dataclass(frozen=True)
class OffsetLimit:
    """State of a controller's offset limit at the end of a run (zero-power control).

    Attributes
    ----------
    limit : float
        The limit of each pair offset [m].
    pair_offsets : tuple of float
        The offsets w_k of the current-free pose the controller steers to [m].
    limited_pairs : tuple of int
        Pairs (1-based) held at the limit: there the current carries the rest of the load.
    """

    limit: float
    pair_offsets: tuple[float, ...]
    limited_pairs: tuple[int, ...]

    @property
    def active(self) -> bool:
        """Some pair's offset is held at the limit."""
        return bool(self.limited_pairs)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON."""
        return {
            "offset_limit": self.limit,
            "limited": self.active,
            "limited_pairs": list(self.limited_pairs),
            "pair_offsets": list(self.pair_offsets),
        }


@dataclass(frozen=True)
class CoordinateMetrics:
    """Peak and settling of one coordinate (SI: m or rad, s)."""

    peak: float
    t_peak: float
    settling_time: float | None

    def to_dict(self) -> dict[str, float | None]:
        """``{"peak", "t_peak", "settling_time"}``."""
        return {"peak": self.peak, "t_peak": self.t_peak, "settling_time": self.settling_time}


@dataclass(frozen=True)
class Metrics:
    """Summary numbers of a run (SI units: m, rad, s, A, V, J).

    Parameters
    ----------
    coordinates : dict of str to CoordinateMetrics
        Peak, time of peak [s] and settling time [s] of each coordinate.

    Other fields hold the smallest gap, the peak currents and voltages, touchdown and
    saturation flags and the energy balance; :meth:`to_dict` gives them all.

    Examples
    --------
    >>> import magguide
    >>> m = magguide.simulate("wall-impact", duration=0.3).metrics()
    >>> round(m.coordinates["x"].peak * 1e3, 2), m.touchdown
    (0.43, False)
    """

    coordinates: dict[str, CoordinateMetrics]
    max_gap_deviation: float
    min_gap: float
    max_current: float
    max_voltage: float
    coil_energy: float
    touchdown: bool
    saturation: bool
    disturbance_start: float
    completed: bool = True
    events: tuple[Event, ...] = ()
    power: PowerMetrics | None = None
    offset_limit: OffsetLimit | None = None

    def to_dict(self) -> dict[str, Any]:
        """The CLI's JSON layout (plus ``disturbance_start``, ``completed``, ``events``, the
        ``power`` block and, for zero-power control, ``zero_power``)."""
        extra: dict[str, Any] = {}
        if self.power is not None:
            extra["power"] = self.power.to_dict()
        if self.offset_limit is not None:
            extra["zero_power"] = self.offset_limit.to_dict()
        return {
            "coordinates": {k: v.to_dict() for k, v in self.coordinates.items()},
            "max_gap_deviation": self.max_gap_deviation,
            "min_gap": self.min_gap,
            "max_current": self.max_current,
            "max_voltage": self.max_voltage,
            "coil_energy": self.coil_energy,
            "touchdown": self.touchdown,
            "saturation": self.saturation,
            "disturbance_start": self.disturbance_start,
            "completed": self.completed,
            "events": [e.to_dict() for e in self.events],
            **extra,
        }


def settling(
    t: np.ndarray, dev: np.ndarray, start: float, band: float = SETTLING_BAND
) -> CoordinateMetrics:
    """Signed peak, its time and the settling time (from ``start``) of one deviation signal.

    The settling time is where ``|dev|`` last leaves the band ``band·|peak|``, linearly
    interpolated between samples and counted from ``start``; None if ``|dev|`` is outside
    the band at the last sample.

    Examples
    --------
    >>> t = np.linspace(0, 1, 1001)
    >>> m = settling(t, np.exp(-10 * t), 0.0)
    >>> round(m.peak, 3), round(m.settling_time, 3)
    (1.0, 0.391)
    """
    t = np.asarray(t, dtype=float)
    dev = np.asarray(dev, dtype=float)
    size = np.abs(dev)  # once for both (six per case of a sweep)
    k = int(np.argmax(size))
    peak = float(dev[k])
    if peak == 0.0:
        return CoordinateMetrics(0.0, float(t[0]), 0.0)
    limit = band * abs(peak)
    outside = np.flatnonzero(size > limit)
    last = int(outside[-1])
    if last == len(t) - 1:
        return CoordinateMetrics(peak, float(t[k]), None)
    a, b = abs(dev[last]), abs(dev[last + 1])
    frac = (a - limit) / (a - b) if a != b else 0.0
    t_cross = t[last] + frac * (t[last + 1] - t[last])
    return CoordinateMetrics(peak, float(t[k]), max(0.0, float(t_cross - start)))


@dataclass(frozen=True)
class Results:
    """Time series and events of one simulation run (SI units).

    Attributes
    ----------
    time : ndarray (n,)
        [s]
    q, qd : ndarray (n, 6)
        Coordinates (x, y [m]; α, β, γ, φ [rad]) and their rates.
    gaps, flux, currents, voltages, forces, contact_forces : ndarray (n, n_magnets)
        Per magnet: gap δ [m], flux Φ [Wb], coil current i [A], applied coil voltage [V],
        magnet pull [N] and backup-guide contact force [N].
    pair_voltages : ndarray (n, n_pairs)
        Controller output per pair (before the amplifiers' limits) [V].
    energy : ndarray (n, 7)
        Energy accumulators [J], columns :data:`magguide.sim.engine.ACCUMULATORS`.
    magnet_names : tuple of str
    events : tuple of Event
    disturbance_start, disturbance_end : float
        When the scenario's forces and loads begin and the forces end [s] (settling
        times count from the start).
    disturbance : str
        What they are, for legends (e.g. ``"impact: 1000 N pulse, 0.2 s"``).

    Examples
    --------
    >>> import magguide
    >>> res = magguide.simulate("wall-impact", duration=0.3)
    >>> res.gaps.shape[1], round(float(res.gaps.min()) * 1e3, 2)
    (12, 2.28)
    """

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    gaps: np.ndarray
    flux: np.ndarray
    currents: np.ndarray
    voltages: np.ndarray
    forces: np.ndarray
    contact_forces: np.ndarray
    pair_voltages: np.ndarray
    energy: np.ndarray
    magnet_names: tuple[str, ...]
    events: tuple[Event, ...]
    scenario: str = ""
    controller: str = ""
    disturbance_start: float = 0.0
    disturbance_end: float | None = None
    disturbance: str = ""
    nominal_gap: float = 3e-3
    backup_gap: float = 0.5e-3
    coil_resistance: float = 0.32
    voltage_limit: float = 48.0
    current_limit: float = 25.0
    step: float = 1e-4
    sample_time: float | None = None
    completed: bool = True
    stop_reason: str = ""
    wall_time: float = 0.0
    step_min_gap: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_max_current: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_max_voltage: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dropped_events: int = 0
    power_budget: float | None = None
    holding_window: float = 0.2
    offset_limit: OffsetLimit | None = None

    # -- display ------------------------------------------------------------------------------

    def __repr__(self) -> str:
        """One line: scenario, controller, samples, magnets, how the run ended."""
        state = "completed" if self.completed else f"stopped: {self.stop_reason}"
        t0, t1 = (float(self.time[0]), float(self.time[-1])) if self.time.size else (0.0, 0.0)
        return (
            f"Results(scenario={self.scenario!r}, controller={self.controller!r}, "
            f"{self.time.size} samples over {t0:g}–{t1:g} s, {len(self.magnet_names)} magnets, "
            f"{len(self.events)} events, {state})"
        )

    def _repr_html_(self) -> str:
        """Jupyter summary: the metrics table (peaks, settling, limits) and the events."""
        from ..report.html import esc, fmt_number, table

        m = self.metrics()
        rows = []
        for name, unit in zip(COORDINATES, COORDINATE_UNITS, strict=True):
            c = m.coordinates[name]
            shown = "mm" if unit == "m" else "mrad"
            settle = "not settled" if c.settling_time is None else c.settling_time
            rows.append([name, f"{fmt_number(c.peak * 1e3)} {shown}", c.t_peak, settle])
        limits = [
            ["largest gap deviation [mm]", m.max_gap_deviation * 1e3],
            ["smallest gap [mm]", m.min_gap * 1e3],
            ["largest |current| [A]", m.max_current],
            ["largest |voltage| [V]", m.max_voltage],
            ["coil energy [J]", m.coil_energy],
            ["touchdown", m.touchdown],
            ["saturation", m.saturation],
        ]
        events = "".join(
            f"<li>{esc(e.kind)} {esc(e.magnet or '')} at {fmt_number(e.start)} s</li>"
            for e in self.events[:10]
        )
        more = f"<li>… {len(self.events) - 10} more</li>" if len(self.events) > 10 else ""
        return (
            f"<div><p><b>{esc(repr(self))}</b></p>"
            + table(["coordinate", "peak", "time of peak [s]",
                     f"2 % settling from {fmt_number(m.disturbance_start)} s [s]"], rows)
            + table(["limit", "value"], limits)
            + (f"<ul>{events}{more}</ul>" if events else "")
            + "</div>"
        )  # fmt: skip

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_raw(cls, raw: RawRun, names: tuple[str, ...], **info: Any) -> Results:
        """Wrap an engine run (``info``: the scalar attributes above)."""
        L = raw.layout
        rows = raw.rows
        events = _events_from_transitions(raw.events, names, raw.grid.step)
        budget = info.get("power_budget")
        if budget is not None:
            total = _copper_power(rows[:, L["current"]], info.get("coil_resistance", 0.32))
            events = _with_budget_events(events, raw.time, total, float(budget))
        if raw.status != STATUS_OK:
            events = events + (
                Event("divergence", None, float(raw.stop_time), None, STATUS_TEXT[raw.status]),
            )
        return cls(
            time=raw.time,
            q=rows[:, L["q"]],
            qd=rows[:, L["qd"]],
            gaps=rows[:, L["gap"]],
            flux=rows[:, L["flux"]],
            currents=rows[:, L["current"]],
            voltages=rows[:, L["voltage"]],
            forces=rows[:, L["force"]],
            contact_forces=rows[:, L["contact"]],
            pair_voltages=rows[:, L["pair_command"]],
            energy=rows[:, L["energy"]],
            magnet_names=tuple(names),
            events=events,
            completed=raw.status == STATUS_OK,
            stop_reason="" if raw.status == STATUS_OK else STATUS_TEXT[raw.status],
            wall_time=raw.wall_time,
            step=raw.grid.step,
            step_min_gap=raw.extremes[0].copy(),
            step_max_current=raw.extremes[1].copy(),
            step_max_voltage=raw.extremes[2].copy(),
            dropped_events=raw.dropped_events,
            **info,
        )

    # -- derived series ------------------------------------------------------------------------

    @property
    def coil_power(self) -> np.ndarray:
        """Ohmic power R·i² of each coil [W], shape (n, n_magnets)."""
        return self.coil_resistance * self.currents**2

    @property
    def copper_power(self) -> np.ndarray:
        """Total ohmic power Σ R·i² of all coils [W], shape (n,)."""
        return _copper_power(self.currents, self.coil_resistance)

    @property
    def amplifier_power(self) -> np.ndarray:
        """Power Σ U·i the amplifiers deliver to the coils [W], shape (n,)."""
        return np.sum(self.voltages * self.currents, axis=1)

    def power(self, start: float | None = None) -> PowerMetrics:
        """The power block of the run (see :class:`PowerMetrics`), from ``start`` [s] on
        (default: the whole run)."""
        return self._power(start, per_magnet=True)

    def _power(self, start: float | None, per_magnet: bool) -> PowerMetrics:
        """:meth:`power`; without ``per_magnet`` its ``per_magnet`` is left empty (a sweep
        keeps the totals only: the twelve columns' integrals were half of the metrics,
        measured 0.5 → 0.15 ms per 1 s case), every other value the same."""
        k = 0 if start is None else int(np.searchsorted(self.time, start - 1e-9))
        t = self.time[k:]
        coil = self.energy[k:, ACCUMULATORS.index("coil_loss")]
        amp = self.energy[k:, ACCUMULATORS.index("electrical_input")]
        coil, amp = coil - coil[0], amp - amp[0]
        duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
        window = min(self.holding_window, duration)
        holding = _window_mean(t, coil, window)
        per = {}
        for j, name in enumerate(self.magnet_names if per_magnet else ()):  # column by column
            p_j = self.coil_resistance * self.currents[k:, j] ** 2
            e_j = _cumulative(t, p_j)
            if self.step_max_current.size and k == 0:  # the largest current at any step
                i_max = self.step_max_current[j]
            else:
                i_max = np.max(np.abs(self.currents[k:, j]))
            per[name] = {
                "holding": _window_mean(t, e_j, window),
                "mean": float(e_j[-1] / duration) if duration > 0 else float(p_j[0]),
                "peak": float(self.coil_resistance * i_max**2),
                "energy": float(e_j[-1]),
            }
        total = self.copper_power[k:]
        over = 0.0
        if self.power_budget is not None and t.size > 1:
            above = (total > self.power_budget).astype(float)
            over = float(np.sum(0.5 * (above[1:] + above[:-1]) * np.diff(t)))
        return PowerMetrics(
            holding=holding,
            mean=float(coil[-1] / duration) if duration > 0 else float(total[0]),
            peak=float(np.max(total)),
            energy=float(coil[-1]),
            amplifier_energy=float(amp[-1]),
            amplifier_mean=float(amp[-1] / duration) if duration > 0 else 0.0,
            duration=duration,
            holding_window=window,
            per_magnet=per,
            budget=self.power_budget,
            time_over_budget=over,
        )

    @property
    def gap_deviation(self) -> np.ndarray:
        """δ − δ0 of each magnet [m]."""
        return self.gaps - self.nominal_gap

    @property
    def coil_energy(self) -> float:
        """∫ Σ R i² dt over the run [J] (integrated by the engine at every step)."""
        return float(self.energy[-1, ACCUMULATORS.index("coil_loss")])

    def coordinate(self, name: str) -> np.ndarray:
        """Time series of one coordinate (x, y [m]; alpha, beta, gamma, phi [rad])."""
        return self.q[:, COORDINATES.index(name)]

    # -- metrics --------------------------------------------------------------------------------

    def metrics(self, band: float = SETTLING_BAND) -> Metrics:
        """Peak, settling and limit metrics of the run (see the module docstring)."""
        return self._metrics(band, per_magnet=True)

    def _metrics(self, band: float, per_magnet: bool) -> Metrics:
        """:meth:`metrics`, the power block's ``per_magnet`` left empty unless ``per_magnet``
        (see :meth:`_power`)."""
        coords = {
            name: settling(self.time, self.q[:, i], self.disturbance_start, band)
            for i, name in enumerate(COORDINATES)
        }
        min_gap = (
            float(np.min(self.step_min_gap))
            if self.step_min_gap.size
            else float(np.min(self.gaps))
        )
        # max |δ − δ0| from the extremes (no run-length temporary: long runs)
        max_dev = max(
            float(np.max(self.gaps)) - self.nominal_gap,
            self.nominal_gap - float(np.min(self.gaps)),
        )
        max_dev = max(max_dev, self.nominal_gap - min_gap)
        max_i = (
            float(np.max(self.step_max_current))
            if self.step_max_current.size
            else float(np.max(np.abs(self.currents)))
        )
        max_u = (
            float(np.max(self.step_max_voltage))
            if self.step_max_voltage.size
            else float(np.max(np.abs(self.voltages)))
        )
        kinds = {e.kind for e in self.events}
        return Metrics(
            coordinates=coords,
            max_gap_deviation=max_dev,
            min_gap=min_gap,
            max_current=max_i,
            max_voltage=max_u,
            coil_energy=self.coil_energy,
            touchdown="touchdown" in kinds,
            saturation=bool(kinds & {"voltage_saturation", "current_limit"}),
            disturbance_start=self.disturbance_start,
            completed=self.completed,
            events=self.events,
            power=self._power(None, per_magnet),
            offset_limit=self.offset_limit,
        )

    # -- files --------------------------------------------------------------------------------

    def series(self) -> list[tuple[str, str, np.ndarray]]:
        """Every time series as ``(name, SI unit, values)``, in the files' column order."""
        out: list[tuple[str, str, np.ndarray]] = [("time", "s", self.time)]
        units = list(zip(COORDINATES, COORDINATE_UNITS, strict=True))
        out += [(c, u, self.q[:, i]) for i, (c, u) in enumerate(units)]
        out += [(f"{c}_dot", f"{u}/s", self.qd[:, i]) for i, (c, u) in enumerate(units)]
        for series, label, unit in (
            (self.gaps, "gap", "m"),
            (self.currents, "current", "A"),
            (self.voltages, "voltage", "V"),
            (self.forces, "force", "N"),
            (self.contact_forces, "contact_force", "N"),
            (self.coil_power, "coil_power", "W"),
            (self.flux, "flux", "Wb"),
        ):
            out += [(f"{label} {name}", unit, series[:, j]) for j, name in
                    enumerate(self.magnet_names)]  # fmt: skip
        out.append(("copper_power", "W", self.copper_power))
        out += [(f"pair_voltage {k + 1}", "V", self.pair_voltages[:, k])
                for k in range(self.pair_voltages.shape[1])]  # fmt: skip
        out += [(f"energy {name}", "J", self.energy[:, k]) for k, name in enumerate(ACCUMULATORS)]
        return out

    def columns(self) -> dict[str, np.ndarray]:
        """All time series as named columns ``"name [unit]"`` (the CSV/Parquet layout)."""
        return {f"{name} [{unit}]": values for name, unit, values in self.series()}

    def to_arrow(self):
        """All time series as a :class:`pyarrow.Table` with the CSV/Parquet column names;
        each field's metadata holds its ``unit`` (and ``name`` without the unit)."""
        import pyarrow as pa

        fields, arrays = [], []
        for name, unit, values in self.series():
            meta = {"name": name, "unit": unit}
            fields.append(pa.field(f"{name} [{unit}]", pa.float64(), metadata=meta))
            arrays.append(pa.array(np.ascontiguousarray(values, dtype=float)))
        return pa.Table.from_arrays(arrays, schema=pa.schema(fields))

    def to_pandas(self):
        """All time series as a :class:`pandas.DataFrame` indexed by time [s].

        Columns are the series' names without units (``x``, ``gap P1+x``, …); their SI units
        are in ``df.attrs["units"]`` (``{"x": "m", ...}``, ``"time": "s"`` for the index),
        with ``scenario`` and ``controller`` in ``df.attrs`` too. Needs pandas, which
        MagGuide does not install by itself: ``pip install 'magguide[pandas]'``.

        Raises
        ------
        MagGuideError
            If pandas is not installed.

        Examples
        --------
        >>> from magguide import simulate
        >>> df = simulate("wall-impact", duration=0.2).to_pandas()
        >>> df.shape, round(float(df["x"].max()) * 1e3, 3), df.attrs["units"]["x"]
        ((401, 110), 0.428, 'm')
        """
        try:
            import pandas as pd
        except ImportError:
            raise MagGuideError(
                "to_pandas needs pandas; install it with: pip install 'magguide[pandas]'"
            ) from None
        series = self.series()
        _, _, time = series[0]
        df = pd.DataFrame(
            {name: values for name, _, values in series[1:]},
            index=pd.Index(time, name="time"),
        )
        df.attrs["units"] = {name: unit for name, unit, _ in series}
        df.attrs["scenario"] = self.scenario
        df.attrs["controller"] = self.controller
        return df

    def to_csv(self, path: str | Path) -> Path:
        """Write all time series as CSV: one header row ``name [unit]``, then one row per
        output sample, every number with the digits that read back exactly.

        Written by pyarrow's CSV writer (``benchmarks/bench_csv.py``: 40 001 rows × 110
        columns in 0.46 s against 4.06 s for the former cell-by-cell ``repr`` writer, same
        numbers, load average 3.3 on 2 cores).
        """
        import pyarrow.csv as pacsv

        p = Path(path)
        table = self.to_arrow()
        head = io.StringIO()
        csv.writer(head, lineterminator="\n").writerow(table.column_names)  # quotes if needed
        with p.open("wb") as fh:
            fh.write(head.getvalue().encode("utf-8"))
            pacsv.write_csv(table, fh, pacsv.WriteOptions(include_header=False))
        return p

    def to_parquet(self, path: str | Path) -> Path:
        """Write all time series as Parquet (column names as in the CSV; units also in the
        fields' metadata, see :meth:`to_arrow`)."""
        try:
            import pyarrow.parquet as pq
        except ImportError:  # pyarrow is a dependency: only a broken installation lacks it
            raise MagGuideError(
                "to_parquet needs pyarrow, a dependency of MagGuide that is missing here; "
                "reinstall MagGuide: pip install --force-reinstall magguide"
            ) from None
        p = Path(path)
        pq.write_table(self.to_arrow(), p)
        return p

    def metrics_json(self) -> str:
        """:meth:`metrics` as indented JSON (non-finite numbers as null)."""
        return json.dumps(to_jsonable(self.metrics().to_dict()), indent=2)

    # -- figures --------------------------------------------------------------------------------

    def plot_deviations(self):
        """The paper's Fig. 6: every coordinate's deviation over time (mm and mrad)."""
        from ..plotting.simulation import plot_deviations

        return plot_deviations(self)

    def plot_gaps(self):
        """Air gaps of all magnets over time, by package (mm)."""
        from ..plotting.simulation import plot_gaps

        return plot_gaps(self)

    def plot_currents(self):
        """Coil currents over time, by package (A)."""
        from ..plotting.simulation import plot_currents

        return plot_currents(self)

    def plot_voltages(self):
        """Applied coil voltages over time, by package (V)."""
        from ..plotting.simulation import plot_voltages

        return plot_voltages(self)

    def plot_power(self):
        """Copper power over time: total, per package, and the budget if set (W)."""
        from ..plotting.simulation import plot_power

        return plot_power(self)


def offset_limit_state(controller, state: np.ndarray) -> OffsetLimit | None:
    """The :class:`OffsetLimit` of a controller with state limits (zero-power control) at
    its state ``state``; None for a controller without them.

    A state counts as held when it lies within 1e-9 (relative) of its limit.
    """
    lim = getattr(controller, "state_limit", None)
    if lim is None or state.size < 6 or not np.all(np.isfinite(lim[:6])):
        return None
    lim = np.asarray(lim, dtype=float)
    w = np.asarray(state[:6], dtype=float)
    held = tuple(int(k + 1) for k in np.flatnonzero(np.abs(w) >= lim[:6] * (1 - 1e-9)))
    return OffsetLimit(float(lim[0]), tuple(float(v) for v in w), held)


def _copper_power(currents: np.ndarray, resistance: float) -> np.ndarray:
    """Σ R·i² per row [W] of currents (n, n_magnets), without an (n, n_magnets) temporary
    (a 1-hour travel's would take 170 MB)."""
    return resistance * np.einsum("ij,ij->i", currents, currents)


def _cumulative(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """∫ p dt from t[0] at every sample (trapezoidal rule)."""
    if t.size < 2:
        return np.zeros_like(p)
    return np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))])


def _window_mean(t: np.ndarray, energy: np.ndarray, window: float) -> float:
    """(E(t_end) − E(t_end − window))/window of a cumulative energy, interpolated in t."""
    if t.size < 2 or window <= 0:
        return 0.0
    e0 = float(np.interp(t[-1] - window, t, energy))
    return float((energy[-1] - e0) / window)


def _with_budget_events(events, t, power, budget: float) -> tuple[Event, ...]:
    """Add a ``power_budget`` event for every interval the total power exceeds the budget."""
    above = power > budget
    if not np.any(above):
        return events
    edges = np.flatnonzero(np.diff(above.astype(np.int8)))
    starts = ([0] if above[0] else []) + [k + 1 for k in edges if not above[k]]
    ends = [k + 1 for k in edges if above[k]]
    new = []
    for i, k0 in enumerate(starts):
        t1 = float(t[ends[i]]) if i < len(ends) else None
        new.append(
            Event("power_budget", None, float(t[k0]), t1, f"copper power above {budget:g} W")
        )
    return tuple(sorted(events + tuple(new), key=lambda e: (e.start, e.kind, e.magnet or "")))


def _events_from_transitions(
    transitions: list[tuple[int, int, int, int]],
    names: tuple[str, ...],
    step: float,
) -> tuple[Event, ...]:
    """Turn (step, magnet, kind, on/off) transitions into merged intervals."""
    open_at: dict[tuple[int, int], float] = {}
    intervals: dict[tuple[int, int], list[list[float | None]]] = {}
    for k, j, kind, on in transitions:
        key = (kind, j)
        t = k * step
        if on:
            open_at[key] = t
        elif key in open_at:
            intervals.setdefault(key, []).append([open_at.pop(key), t])
    for key, t0 in open_at.items():
        intervals.setdefault(key, []).append([t0, None])
    events = []
    for (kind, j), spans in intervals.items():
        spans.sort(key=lambda s: s[0])
        merged = [spans[0]]
        for s in spans[1:]:
            last = merged[-1]
            if last[1] is not None and s[0] - last[1] < EVENT_MERGE_GAP:
                last[1] = s[1]
            else:
                merged.append(s)
        for t0, t1 in merged:
            events.append(Event(EVENT_KINDS[kind], names[j], float(t0), t1))
    events.sort(key=lambda e: (e.start, e.kind, e.magnet or ""))
    return tuple(events)


__all__ = [
    "SETTLING_BAND",
    "CoordinateMetrics",
    "Event",
    "Metrics",
    "OffsetLimit",
    "PowerMetrics",
    "Results",
    "offset_limit_state",
    "settling",
]
