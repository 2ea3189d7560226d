"""Figures of a simulation run: the paper's Fig. 6 (deviations), gaps, currents, voltages,
copper power."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from ..model.topology import COORDINATES

if TYPE_CHECKING:
    from ..sim.results import Results

_LABELS = {
    "x": "x",
    "y": "y",
    "alpha": "α",
    "beta": "β",
    "gamma": "γ",
    "phi": "φ",
}


HIDDEN_FRACTION = 0.01
"""A trace whose largest excursion is below this fraction of its panel's is flagged in the
legend as hidden under the others [-]."""


LEGEND_ROOM = 0.13
"""Fraction of each package panel's height kept free at the top for its one-row legend
[-]."""


def _shade(ax, res: Results, labelled: bool = False) -> None:
    """Shade the disturbance and dot its start (with legend labels if ``labelled``)."""
    for kind, style, label in _shade_styles(res):
        draw = ax.axvspan if kind == "span" else ax.axvline
        draw(*style.pop("at"), **style, label=label if labelled else None)


def _shade_styles(res: Results) -> list[tuple[str, dict, str]]:
    start, end = res.disturbance_start, res.disturbance_end
    what = res.disturbance or "disturbance"
    out = []
    if end is not None and end > start:
        out.append(
            ("span", {"at": (start, end), "color": "0.85", "alpha": 0.6, "lw": 0},
             f"{what} ({start:g}–{end:g} s)")
        )  # fmt: skip
    out.append(
        ("line", {"at": (start,), "color": "0.5", "lw": 0.8, "ls": ":"},
         f"t = {start:g} s: disturbance starts (settling counted from here)")
    )  # fmt: skip
    return out


def _shade_handles(res: Results) -> list:
    """Legend proxies of :func:`_shade`'s span and line (nothing drawn)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = []
    for kind, style, label in _shade_styles(res):
        style.pop("at")
        if kind == "span":
            handles.append(Patch(facecolor=style["color"], alpha=style["alpha"], label=label))
        else:
            handles.append(Line2D([], [], color=style["color"], lw=style["lw"], ls=style["ls"],
                                  label=label))  # fmt: skip
    return handles


def _hidden_note(values: np.ndarray, panel_peak: float, unit: str, centre: float = 0.0) -> str:
    """`` (≤ 7e-05 mm, hidden under the others)`` for a trace too small to see, else ``""``."""
    peak = float(np.max(np.abs(values - centre), initial=0.0))
    if panel_peak > 0 and peak < HIDDEN_FRACTION * panel_peak:
        return f" (≤ {peak:.1g} {unit}, hidden under the others)"
    return ""


def _title(res: Results, what: str) -> str:
    tail = "" if res.completed else f" — stopped: {res.stop_reason}"
    return f"{what}: {res.scenario} ({res.controller}){tail}"


def plot_deviations(res: Results) -> Figure:
    """Deviation of every coordinate from the working point (paper Fig. 6).

    Translations x, y in mm (top), rotations α, β, γ and torsion φ in mrad (bottom); the
    disturbance is shaded and its start dotted (both in the legend below the panels). Each
    panel names its coordinates in one row along its top, in room kept free of the
    traces. A coordinate whose largest deviation is below 1 % of its panel's lies under
    the others: its legend entry says so and gives its size.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(8, 6.5), layout="constrained")
    ax_t, ax_r = fig.subplots(2, 1, sharex=True)
    panels = ((ax_t, (0, 1), "mm"), (ax_r, (2, 3, 4, 5), "mrad"))
    for ax, idx, unit in panels:
        values = res.q[:, idx] * 1e3
        top = float(np.max(np.abs(values), initial=0.0))
        for k, i in enumerate(idx):
            name = _LABELS[COORDINATES[i]]
            note = _hidden_note(values[:, k], top, unit)
            ax.plot(res.time, values[:, k], label=name + note, color=f"C{k}")
        _shade(ax, res)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"deviation [{unit}]")
        ax.grid(True, alpha=0.3)
        # one row along the top, in room kept free (at "upper right" it lay on the traces
        # of boarding and of a zero-power eccentric load)
        ax.legend(loc="upper center", ncols=len(idx), fontsize=8, borderaxespad=0.3,
                  handlelength=1.5, columnspacing=1.2)  # fmt: skip
        _make_room(ax, DEVIATION_LEGEND_ROOM)
    ax_r.set_xlabel("time [s]")
    fig.legend(handles=_shade_handles(res), loc="outside lower center", ncols=2, fontsize=8)
    ax_t.set_title(_title(res, "Deviation of the positioning variables"))
    return fig


DEVIATION_LEGEND_ROOM = 0.11
"""Fraction of each deviation panel's height kept free at the top for its legend [-]."""


def _make_room(ax, room: float) -> None:
    """Raise the top of ``ax`` so that the top ``room`` of its height holds no data."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + room / (1.0 - room) * (hi - lo))


def _package_places() -> dict[str, str]:
    """Where the paper's packages sit: ``{"P1": "top, rail at +y", ...}``."""
    from ..model.topology import default_topology

    places = {}
    for a in default_topology().actuators:
        height = "top" if a.position[2] > 0 else "bottom"
        places[a.package] = f"{height}, rail at {'+' if a.position[1] > 0 else '−'}y"
    return places


def _per_package(
    res: Results,
    series: np.ndarray,
    scale: float,
    unit: str,
    what: str,
    quantity: str,
    limits: list[tuple[float, str, str]],
    centre: float = 0.0,
    autoscale: bool = False,
) -> Figure:
    """One panel per package; ``limits`` are ``(value, style, label)`` lines in SI units.

    With ``autoscale`` the axes fit the traces; a limit farther than 1.5× the largest
    excursion from ``centre`` is then not drawn but listed as off scale in the legend.
    """
    names = res.magnet_names
    packages = sorted({n[:2] for n in names})
    places = _package_places()
    fig = Figure(figsize=(9, 7), layout="constrained")
    ncol = (len(packages) + 1) // 2
    axes = np.asarray(fig.subplots(2, ncol, sharex=True, sharey=True, squeeze=False))
    shown = series * scale
    c = centre * scale
    top = float(np.max(np.abs(shown - c), initial=0.0))
    for ax, pkg in zip(axes.ravel(), packages, strict=False):
        for j, n in enumerate(names):
            if n.startswith(pkg):
                note = _hidden_note(shown[:, j], top, unit, c)
                ax.plot(res.time, shown[:, j], label=n + note)
        _shade(ax, res)
        where = places.get(pkg)
        ax.set_title(f"{pkg}: {where}" if where else pkg, fontsize=9)
        ax.grid(True, alpha=0.3)
        # one row along the top, in room kept free of traces and limits (below): with
        # loc="best" the legend lay over the traces or the limit line
        n_entries = len(ax.get_legend_handles_labels()[0])
        ax.legend(fontsize=7, loc="upper center", ncols=max(1, n_entries), borderaxespad=0.3,
                  handlelength=1.5, columnspacing=1.2)  # fmt: skip
    handles = _shade_handles(res)
    view = max(top * 1.15, 1e-12)
    for value, style, label in limits:
        v = value * scale
        if autoscale and abs(v - c) > 1.5 * view:
            if label + ": off scale" not in [h.get_label() for h in handles]:
                (h,) = axes.flat[0].plot(
                    [], [], "r", lw=0.8, ls=style, label=label + ": off scale"
                )
                handles.append(h)
            continue
        for ax in axes.flat:
            line = ax.axhline(v, color="r", lw=0.8, ls=style, label=label)
        if label not in [h.get_label() for h in handles]:
            handles.append(line)
        view = max(view, abs(v - c) * 1.05)
    if autoscale:
        view /= 1.0 - 2.0 * LEGEND_ROOM  # symmetric about the centre, as fitted
        axes.flat[0].set_ylim(c - view, c + view)
    else:
        _make_room(axes.flat[0], LEGEND_ROOM)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"{quantity} [{unit}]")
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8)
    fig.suptitle(_title(res, what), fontsize=10)
    return fig


def plot_gaps(res: Results) -> Figure:
    """Air gap of every magnet [mm], one panel per guide package (where it sits on the
    car), with the backup guides' and the working gap marked."""
    return _per_package(
        res,
        res.gaps,
        1e3,
        "mm",
        "Air gaps",
        "gap",
        [
            (res.backup_gap, "--", f"backup guides touch at {res.backup_gap * 1e3:g} mm"),
            (res.nominal_gap, ":", f"working gap {res.nominal_gap * 1e3:g} mm"),
        ],
        centre=res.nominal_gap,
    )


def plot_currents(res: Results) -> Figure:
    """Coil current of every magnet [A], one panel per package, the current limit marked
    (axes fitted to the currents; a limit far outside them is listed as off scale)."""
    return _limited(res, res.currents, res.current_limit, "A", "Coil currents", "current")


def plot_voltages(res: Results) -> Figure:
    """Applied coil voltage of every magnet [V], one panel per package, the amplifier's
    voltage limit marked (axes fitted to the voltages; a limit far outside them is listed
    as off scale)."""
    return _limited(res, res.voltages, res.voltage_limit, "V", "Coil voltages", "voltage")


def _limited(res, values, lim: float, unit: str, what: str, quantity: str) -> Figure:
    """One panel per package of a coil quantity with its ±limit marked, axes fitted to it."""
    label = f"{quantity} limit ±{lim:g} {unit}"
    marks = [(lim, "--", label), (-lim, "--", label)]
    return _per_package(res, values, 1.0, unit, what, quantity, marks, autoscale=True)


def plot_power(res: Results) -> Figure:
    """Copper power Σ R·i² over time [W]: the total (with the budget, if set, and the
    holding window shaded) and each guide package's share.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(8, 5.5), layout="constrained")
    ax_t, ax_p = fig.subplots(2, 1, sharex=True)
    total = res.copper_power
    pw = res.power()
    ax_t.plot(res.time, total, color="C0", label=f"total (holding {pw.holding:.3g} W)")
    if res.power_budget is not None:
        ax_t.axhline(res.power_budget, color="r", lw=0.8, ls="--", label="budget")
    if res.time.size > 1:
        ax_t.axvspan(res.time[-1] - pw.holding_window, res.time[-1], color="C2", alpha=0.15,
                     label=f"holding window: the last {pw.holding_window:g} s")  # fmt: skip
    names = res.magnet_names
    for pkg in sorted({n[:2] for n in names}):
        cols = [j for j, n in enumerate(names) if n.startswith(pkg)]
        ax_p.plot(res.time, res.coil_power[:, cols].sum(axis=1), label=pkg)
    for ax in (ax_t, ax_p):
        _shade(ax, res)
        ax.set_ylabel("copper power [W]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    ax_p.set_xlabel("time [s]")
    ax_t.set_title(_title(res, "Copper power of the coils"))
    return fig


FIGURES = {
    "deviations": plot_deviations,
    "gaps": plot_gaps,
    "currents": plot_currents,
    "voltages": plot_voltages,
}
"""Figure name → function, as written by ``magguide simulate --out``."""

EXTRA_FIGURES = {"power": plot_power}
"""Figures of the HTML report beyond those of ``--out``."""
