"""Figures of a sweep: a metric over two varied keys, histograms, the stable region.

All functions take the :class:`~magguide.sweep.report.SweepResults` of a sweep folder and
return a :class:`matplotlib.figure.Figure`. Lengths are drawn in mm, angles in mrad, other
quantities in their SI unit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..conventions import unit_of
from ..sweep.report import SweepResults, failure_kind

_SCALE = {"m": (1e3, "mm"), "rad": (1e3, "mrad")}


def _scaled(results: SweepResults, name: str) -> tuple[np.ndarray, str]:
    unit = next((c.unit for c in results.columns if c.name == name), "")
    if name in results.keys:
        unit = _key_unit(name)
    factor, shown = _SCALE.get(unit, (1.0, unit))
    return results.array(name) * factor, shown


def _key_unit(key: str) -> str:
    from ..params import Params

    if key.startswith("load."):
        return "kg" if key == "load.mass" else "m"
    if key.startswith("rail_offset."):
        return "m"
    section, _, field = key.partition(".")
    model = Params.model_fields[section].annotation
    return unit_of(model.model_fields[field].description)  # type: ignore[union-attr]


def _label(results: SweepResults, name: str) -> str:
    _, unit = _scaled(results, name)
    return f"{name} [{unit}]" if unit else name


def _axes_over(results: SweepResults, x: str):
    """A 7 × 5 in figure, its axes and the varied key ``x`` in its display unit."""
    fig = Figure(figsize=(7, 5))
    xs, _ = _scaled(results, x)
    return fig, fig.add_subplot(), xs


def plot_metric_map(results: SweepResults, metric: str, x: str, y: str) -> Figure:
    """``metric`` over the varied keys ``x`` and ``y``.

    A heat map when both are grid keys (each cell shows the worst value over the cell's
    draws), otherwise a scatter of every case coloured by the metric; failed cases are
    marked with a cross.

    Parameters
    ----------
    results : SweepResults
    metric : str
        A metric column.
    x, y : str
        Two varied keys.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..sweep.report import badness

    fig, ax, xs = _axes_over(results, x)
    ys, _ = _scaled(results, y)
    values, unit = _scaled(results, metric)
    failed = ~results.ok()
    if x in results.grid_keys and y in results.grid_keys:
        ux, uy, grid = _cell_grid(xs, ys, values, lambda c: c[int(np.argmax(badness(metric, c)))])
        mesh = ax.pcolormesh(_edges(ux), _edges(uy), grid, shading="flat", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=f"{metric} [{unit}] (worst per cell)")
    else:
        sc = ax.scatter(xs[~failed], ys[~failed], c=values[~failed], s=12, cmap="viridis")
        fig.colorbar(sc, ax=ax, label=f"{metric} [{unit}]")
    if np.any(failed):
        ax.scatter(xs[failed], ys[failed], marker="x", color="red", s=20, label="failed")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(_label(results, x))
    ax.set_ylabel(_label(results, y))
    ax.set_title(f"{metric} over {x} and {y}")
    return fig


def _cell_grid(xs, ys, values, pick):
    """(x centres, y centres, grid) of ``pick(values in the cell)`` on the (x, y) grid; NaN
    where a cell has no known value."""
    ux, uy = np.unique(xs), np.unique(ys)
    grid = np.full((uy.size, ux.size), np.nan)
    for i, vx in enumerate(ux):
        for j, vy in enumerate(uy):
            cell = values[(xs == vx) & (ys == vy)]
            cell = cell[~np.isnan(cell)]
            if cell.size:
                grid[j, i] = pick(cell)
    return ux, uy, grid


def _edges(centres: np.ndarray) -> np.ndarray:
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    mid = (centres[1:] + centres[:-1]) / 2
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def default_histograms(results: SweepResults) -> list[str]:
    """The metrics :func:`plot_histograms` draws by default: every float metric with a
    finite value that is not a coordinate's time or settling time (the overall limits and
    the coordinates' peaks); :func:`float_metrics` lists all of them."""
    return [m for m in float_metrics(results) if "." not in m or m.endswith(".peak")]


def float_metrics(results: SweepResults) -> list[str]:
    """The float metrics of a sweep with at least one finite value, in recorded order."""
    return [
        c.name
        for c in results.metric_columns
        if c.kind == "float" and np.any(np.isfinite(results.array(c.name)))
    ]


def metric_limits(params) -> dict[str, tuple[float, tuple[str, ...], str]]:
    """The limit each metric runs into: ``name → (value [SI], parameter keys, label)``."""
    return {
        "max_current": (params.amplifier.current_limit, ("amplifier.current_limit",),
                        "current limit"),
        "max_voltage": (params.amplifier.voltage_limit, ("amplifier.voltage_limit",),
                        "voltage limit"),
        "min_gap": (params.gap.backup, ("gap.backup",), "backup guides"),
        "max_gap_deviation": (params.gap.nominal - params.gap.backup,
                              ("gap.nominal", "gap.backup"), "backup guides"),
        "slowest_pole": (0.0, (), "stability boundary"),
    }  # fmt: skip


HEADROOM = 1.25
"""A histogram's count axis reaches this factor above its tallest bar, so that the note of
its limit (drawn at the top) stays clear of the bars [-]."""


def plot_histograms(
    results: SweepResults, metrics: Sequence[str] | None = None, params=None
) -> Figure:
    """Histograms of float metrics over all cases where they are known.

    Each panel is titled with the metric's meaning and labelled with its name and unit
    (lengths in mm, angles in mrad). Signed peaks (``x.peak`` …) are drawn as their
    magnitude ``|x.peak|``, as in the summary tables. The limit a metric runs into (current
    and voltage limits, backup guides, the stability boundary of ``slowest_pole``) is drawn
    in red where it is not itself varied. The title says how many metrics are shown.

    Parameters
    ----------
    results : SweepResults
    metrics : sequence of str, optional
        Metrics to draw; default :func:`default_histograms`.
    params : Params, optional
        Base parameters for the limits; default those of the sweep
        (:func:`magguide.sweep.report.base_params`); none are drawn if they cannot be found.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ConfigError
        A metric that is not a float metric with a finite value in this sweep.
    """
    from ..errors import ConfigError
    from ..sweep.report import base_params, by_magnitude, shown_name

    available = float_metrics(results)
    chosen = list(metrics) if metrics is not None else default_histograms(results)
    unknown = [m for m in chosen if m not in available]
    if unknown:
        raise ConfigError(
            f"metrics: {unknown[0]!r} is not a float metric with values in this sweep "
            f"(available: {', '.join(available)})"
        )
    base = params if params is not None else base_params(results)
    limits = metric_limits(base) if base is not None else {}
    described = {c.name: c.description for c in results.metric_columns}
    n = max(1, len(chosen))
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(3.6 * cols, 2.9 * rows + 0.4), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, name in zip(axes.flat, chosen, strict=False):
        v, unit = _scaled(results, name)
        v = v[np.isfinite(v)]
        if by_magnitude(name):
            v = np.abs(v)
        counts, _, _ = ax.hist(v, bins=min(50, max(5, int(np.sqrt(v.size)))), color="C0")
        ax.ticklabel_format(axis="x", useOffset=False)
        # at most five intervals: six-digit values (0.2075 mrad) ran into each other
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
        # whole cases on the count axis, and room above the bars for the limit's note
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylim(0, HEADROOM * max(1.0, float(np.max(counts, initial=0.0))))
        shown = shown_name(name)
        ax.set_xlabel(f"{shown} [{unit}]" if unit else shown)
        ax.set_ylabel("cases")
        meaning = described.get(name, "")
        if by_magnitude(name):
            meaning = meaning.replace("signed peak", "magnitude of the peak")
        ax.set_title(meaning, fontsize=9)
        _mark_limit(ax, results, name, limits)
    for ax in list(axes.flat)[len(chosen) :]:
        ax.set_visible(False)
    count = f"{len(chosen)} of {len(available)} float metrics"
    if len(chosen) < len(available):
        count += " (choose with --metrics)"
    fig.suptitle(
        f"{results.manifest['spec'].get('name', 'sweep')}: {results.table.num_rows} cases; {count}"
    )
    return fig


def _mark_limit(ax, results: SweepResults, name: str, limits) -> None:
    """Draw the limit of ``name`` (red, dashed, labelled), or say it is varied or off
    scale (farther from the data than half their range)."""
    if name not in limits:
        return
    value, keys, label = limits[name]
    si_unit = _unit_of(results, name)
    factor, unit = _SCALE.get(si_unit, (1.0, si_unit))
    shown = value * factor
    lo, hi = ax.get_xlim()
    note = {"ha": "right", "va": "top", "fontsize": 7, "color": "tab:red",
            "bbox": {"facecolor": "white", "alpha": 0.8, "lw": 0, "pad": 1}}  # fmt: skip
    if any(k in results.keys for k in keys):
        ax.text(0.98, 0.95, f"{label}: varied", transform=ax.transAxes, **note)
        return
    span = hi - lo
    if not lo - 0.5 * span <= shown <= hi + 0.5 * span:
        arrow = "→" if shown > hi else "←"
        ax.text(0.98, 0.95, f"{label} {shown:g} {unit}: off scale {arrow}",
                transform=ax.transAxes, **note)  # fmt: skip
        return
    ax.axvline(shown, color="tab:red", lw=1.2, ls="--")
    left = shown > lo + 0.5 * (max(hi, shown) - min(lo, shown))
    note["ha"] = "right" if left else "left"
    ax.text(shown, 0.95, f" {label} {shown:g} {unit} ", transform=ax.get_xaxis_transform(),
            **note)  # fmt: skip


def _unit_of(results: SweepResults, name: str) -> str:
    return next((c.unit for c in results.columns if c.name == name), "")


def plot_stable_region(results: SweepResults, x: str, y: str | None = None) -> Figure:
    """Cases in the plane of two varied keys, ok or failed by kind of failure.

    With one key, the ok fraction over that key (binned for random keys).

    Parameters
    ----------
    results : SweepResults
    x : str
        Varied key on the horizontal axis.
    y : str, optional
        Varied key on the vertical axis.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax, xs = _axes_over(results, x)
    ok = results.ok()
    reasons = results.array("reason")
    if y is None:
        edges = np.unique(xs) if x in results.grid_keys else np.histogram_bin_edges(xs, 20)
        if x in results.grid_keys:
            frac = [np.mean(ok[xs == v]) for v in edges]
            ax.plot(edges, frac, "o-")
        else:
            idx = np.clip(np.digitize(xs, edges) - 1, 0, edges.size - 2)
            centres = (edges[1:] + edges[:-1]) / 2
            frac = [
                np.mean(ok[idx == k]) if np.any(idx == k) else np.nan for k in range(centres.size)
            ]
            ax.plot(centres, frac, "o-")
        ax.set_ylabel("fraction of cases ok")
        ax.set_ylim(-0.05, 1.05)
    else:
        ys, _ = _scaled(results, y)
        ax.scatter(xs[ok], ys[ok], s=10, color="C2", label=f"ok ({int(np.sum(ok))})")
        kinds = sorted({failure_kind(r) for r in reasons[~ok]})
        for k, kind in enumerate(kinds):
            sel = (~ok) & np.array([failure_kind(r) == kind for r in reasons])
            ax.scatter(
                xs[sel],
                ys[sel],
                s=16,
                marker="x",
                color=f"C{3 + k}",
                label=f"{kind} ({int(np.sum(sel))})",
            )
        ax.set_ylabel(_label(results, y))
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(_label(results, x))
    # it draws the failed cases too, by kind: the title said "cases that did not fail"
    over = x if y is None else f"{x} and {y}"
    what = "fraction of cases ok" if y is None else "cases ok and failed"
    ax.set_title(
        f"Stable region: {what} over {over} ({int(np.sum(ok))} of {ok.size} ok)", fontsize=10
    )
    ax.grid(True, alpha=0.3)
    return fig


ZERO_POWER_KEY = "controller.zero_power"
"""The varied key that switches zero-power control on and off."""


def _load_point(results: SweepResults, x: str, y: str, vx: float, vy: float):
    """(mass, x, y) of the floor load at a cell of the (x, y) keys, the rest from the
    spec's fixed ``[sweep.load]``; None if x, y are not both load keys."""
    fixed = results.manifest["spec"].get("load") or {}
    values = {f"load.{k}": float(v) for k, v in fixed.items()}
    values.setdefault("load.mass", 0.0)
    values.setdefault("load.x", 0.0)
    values.setdefault("load.y", 0.0)
    if not (x.startswith("load.") and y.startswith("load.")):
        return None
    values[x], values[y] = vx, vy
    return values["load.mass"], values["load.x"], values["load.y"]


def plot_zero_power(results: SweepResults, x: str, y: str, params=None) -> Figure:
    """Where zero-power control holds, and the holding power of both controllers.

    For a sweep that varies ``controller.zero_power`` (and records ``power.holding`` and
    ``offset_limited``): left, the zero-power cases over ``x`` and ``y`` — held without
    current (green), held at the offset limit with current carrying the rest (orange),
    failed (red cross); middle and right, the holding power [W] of the gap-integral and of
    the zero-power controller (heat maps on grids, worst per cell). With ``params`` and two
    load keys, the left panel also draws where the current-free pose's smallest gap is
    ``controller.zero_power_min_gap``, from the static root solve
    (:func:`magguide.model.equilibrium.zero_current_equilibrium`), not from the sweep.

    Raises
    ------
    ValueError
        If the sweep does not vary ``controller.zero_power`` or lacks the metrics.
    """
    names = {c.name for c in results.metric_columns}
    if ZERO_POWER_KEY not in results.keys or not {"power.holding", "offset_limited"} <= names:
        raise ValueError(
            f"the zero-power figure needs a sweep varying {ZERO_POWER_KEY} that records "
            "power.holding and offset_limited"
        )
    zp = results.array(ZERO_POWER_KEY) > 0.5
    ok = results.ok()
    xs, _ = _scaled(results, x)
    ys, _ = _scaled(results, y)
    held = results.array("offset_limited") > 0.5
    power = results.array("power.holding")
    fig = Figure(figsize=(9.5, 3.6), layout="constrained")
    ax_r, ax_g, ax_z = fig.subplots(1, 3, sharex=True, sharey=True)
    free = zp & ok & ~held
    ax_r.scatter(xs[free], ys[free], s=30, color="C2", label=f"no current ({int(free.sum())})")
    lim = zp & ok & held
    ax_r.scatter(xs[lim], ys[lim], s=30, color="C1", label=f"offset limit ({int(lim.sum())})")
    bad = zp & ~ok
    ax_r.scatter(xs[bad], ys[bad], s=30, marker="x", color="r", label=f"failed ({int(bad.sum())})")
    if params is not None:
        _draw_static_limit(ax_r, results, x, y, params)
    # below the panels, as the figure's legend: in the panel it covered the points
    fig.legend(*ax_r.get_legend_handles_labels(), loc="outside lower center", ncols=3,
               fontsize=8)  # fmt: skip
    ax_r.set_title("zero-power: how the load is held", fontsize=10)
    vmax = float(np.nanmax(power)) if np.any(np.isfinite(power)) else 1.0
    for ax, sel, title in ((ax_g, ~zp, "gap integral"), (ax_z, zp, "zero-power")):
        shown = _power_map(ax, results, xs[sel], ys[sel], power[sel], x, y, vmax)
        bad = sel & ~ok
        ax.scatter(xs[bad], ys[bad], marker="x", color="r", s=20)
        ax.set_title(f"holding power, {title}", fontsize=10)
    # one colour bar for both maps: they share the scale 0 … vmax
    fig.colorbar(shown, ax=[ax_g, ax_z], label="holding power [W]")
    for ax in (ax_r, ax_g, ax_z):
        ax.set_xlabel(_label(results, x))
        ax.grid(True, alpha=0.3)
    ax_r.set_ylabel(_label(results, y))
    return fig


def _power_map(ax, results, xs, ys, values, x, y, vmax):
    """Heat map (grids) or scatter of ``values`` on one colour scale, 0 … ``vmax``; returns
    what it drew, for the colour bar."""
    scale = {"cmap": "magma", "vmin": 0.0, "vmax": max(vmax, 1e-12)}
    if x in results.grid_keys and y in results.grid_keys and xs.size:
        ux, uy, grid = _cell_grid(xs, ys, values, np.max)
        return ax.pcolormesh(_edges(ux), _edges(uy), grid, shading="flat", **scale)
    return ax.scatter(xs, ys, c=values, s=16, **scale)


def _draw_static_limit(ax, results: SweepResults, x: str, y: str, params) -> None:
    """Contour of the current-free pose's smallest gap at the limit (root solves)."""
    from ..errors import MagGuideError
    from ..model.carbody import Load
    from ..model.equilibrium import zero_current_equilibrium

    fx, _ = _SCALE.get(_key_unit(x), (1.0, ""))
    fy, _ = _SCALE.get(_key_unit(y), (1.0, ""))
    vx = np.linspace(*np.nanpercentile(results.array(x), [0, 100]), 9)
    vy = np.linspace(*np.nanpercentile(results.array(y), [0, 100]), 9)
    if _load_point(results, x, y, vx[0], vy[0]) is None:
        return
    gap = np.full((vy.size, vx.size), np.nan)
    z = params.geometry.floor_height
    for i, a in enumerate(vx):
        for j, b in enumerate(vy):
            m, lx, ly = _load_point(results, x, y, a, b)
            loads = [Load(m, (lx, ly, z))] if m > 0 else []
            try:
                gap[j, i] = zero_current_equilibrium(params, loads).min_gap
            except MagGuideError:
                gap[j, i] = 0.0
    limit = params.controller.zero_power_min_gap
    if np.nanmin(gap) < limit < np.nanmax(gap):
        cs = ax.contour(vx * fx, vy * fy, gap, levels=[limit], colors="k", linestyles="--")
        ax.clabel(cs, fmt={limit: f"root solve: min gap {limit * 1e3:g} mm"}, fontsize=7)
