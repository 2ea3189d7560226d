"""Figures of ride comfort: weighted accelerations, their spectra, a comparison bar chart.

Inputs are plain arrays and :class:`~magguide.ride.comfort.ComfortMetrics`, so any guide model
(roller guides, the magnetic guide's simulation) can be drawn side by side. A *trace* is a
``label → (t [s], a [m/s²] of shape (n, 2))`` mapping of Wd-weighted x and y accelerations.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from scipy import signal

from ..ride.comfort import MILLI_G, ComfortMetrics
from ..ride.travel import Phase

Traces = Mapping[str, tuple[np.ndarray, np.ndarray]]

_AXES = ("x", "y")


WD = r"$W_\mathrm{d}$"
"""The ISO 2631-1 weighting's name, typeset."""

COINCIDE = 0.1
"""A trace whose rms difference from an earlier one is below this fraction of its rms is
said to coincide with it (legend) [-]."""


def _coincidence(a: np.ndarray, earlier: dict[str, np.ndarray]) -> str:
    """``" (≈ <other>: 0.12 / 0.08 mg rms apart in x / y)"`` if the (n, 2) trace ``a`` [mg]
    nearly repeats an earlier one on both axes, else ``""``."""
    for other, b in earlier.items():
        if b.shape != a.shape:
            continue
        apart = np.sqrt(np.mean((a - b) ** 2, axis=0))
        if np.all(apart < COINCIDE * np.sqrt(np.mean(a**2, axis=0))):
            return f" (≈ {other}: {apart[0]:.2g} / {apart[1]:.2g} mg rms apart in x / y)"
    return ""


def _label_phases(ax, phases: Sequence[Phase]) -> None:
    """Shade the run's phases and name them at the top of the axes."""
    for ph, shade in zip(phases, ("0.93", "0.97", "0.93"), strict=False):
        if ph.duration <= 0:
            continue
        ax.axvspan(ph.start, ph.end, color=shade, lw=0)
        ax.text((ph.start + ph.end) / 2, 1.0, ph.name, transform=ax.get_xaxis_transform(),
                ha="center", va="bottom", fontsize=7, color="0.35")  # fmt: skip


def plot_weighted_accelerations(traces: Traces, phases: Sequence[Phase] = ()) -> Figure:
    """Wd-weighted x and y accelerations over time [mg], one line per trace.

    Traces that nearly coincide stay visible: each is drawn thinner than the one before
    (the first widest, underneath), and the legend (below the axes) says which trace
    another repeats and by how much they differ (rms). The run's phases are shaded and
    named.

    Parameters
    ----------
    traces : mapping
        ``label → (t, a_w)`` with t [s] of shape (n,) and a_w [m/s²] of shape (n, 2).
    phases : sequence of Phase
        Run phases to shade and name (for example ``TravelProfile.phases``).
    """
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    n = max(1, len(traces))
    widths = np.linspace(2.6, 0.6, n) if n > 1 else [0.8]
    shown: dict[str, np.ndarray] = {}
    labels = []
    for label, (_, a) in traces.items():
        mg = np.asarray(a) / MILLI_G
        labels.append(label + _coincidence(mg, shown))
        shown[label] = mg
    for k, ax in enumerate(axes):
        _label_phases(ax, phases)
        for (t, _), mg, lw, label in zip(traces.values(), shown.values(), widths, labels,
                                         strict=True):  # fmt: skip
            ax.plot(t, mg[:, k], lw=lw, alpha=0.85, label=label)
        ax.set_ylabel(f"{WD}-weighted $a_{_AXES[k]}$ [mg]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize=7)
    fig.suptitle(f"ISO 2631-1 {WD}-weighted car accelerations at the passenger point")
    return fig


def plot_acceleration_spectra(traces: Traces, segment_seconds: float = 4.0) -> Figure:
    """Welch power spectral densities of the weighted accelerations [(mg)²/Hz].

    Parameters
    ----------
    traces : mapping
        ``label → (t, a_w)`` as for :func:`plot_weighted_accelerations`.
    segment_seconds : float
        Welch segment length [s]; sets the frequency resolution.
    """
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    top = np.zeros(2)
    lowest = np.inf  # the lowest frequency drawn (the first Welch bin above 0)
    for label, (t, a) in traces.items():
        t = np.asarray(t, dtype=float)
        fs = 1.0 / (t[1] - t[0])
        nper = int(min(len(t), max(16, segment_seconds * fs)))
        f, pxx = signal.welch(np.asarray(a) / MILLI_G, fs=fs, nperseg=nper, axis=0)
        lowest = min(lowest, float(f[1])) if f.size > 1 else lowest
        for k, ax in enumerate(axes):
            ax.loglog(f[1:], pxx[1:, k], lw=0.8, label=label)
            top[k] = max(top[k], float(np.max(pxx[1:, k])))
    for k, ax in enumerate(axes):
        if top[k] > 0:
            ax.set_ylim(top[k] * 1e-8, top[k] * 3)
        ax.set_ylabel(f"PSD of {WD}-weighted $a_{_AXES[k]}$ [mg²/Hz]")
        ax.grid(True, which="both", alpha=0.3)
        # from the first frequency drawn: 0.1 Hz left an empty band below 0.25 Hz
        ax.set_xlim(lowest if np.isfinite(lowest) else 0.1, 200.0)
    axes[-1].set_xlabel("frequency [Hz]")
    # below the axes, as in plot_weighted_accelerations: inside, it hid the low spectra
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize=7)
    fig.suptitle(f"Spectra (Welch) of the ISO 2631-1 {WD}-weighted car accelerations")
    return fig


COMPARISON_WIDTH = 9.5
"""Width of the comparison bar chart [in]: it fits the report's column (110 dpi) unshrunk."""


def plot_comfort_comparison(
    metrics: Mapping[str, ComfortMetrics], window: str = "constant_speed"
) -> Figure:
    """Bar chart of A95 and max peak-to-peak [mg], x and y, one group per entry.

    x above y on one scale, the case names under the groups, horizontal and wrapped to the
    group's width (rotated, they were unreadable at the report's size).

    Parameters
    ----------
    metrics : mapping
        ``label → ComfortMetrics``, e.g. ``"roller guides"``, ``"magnetic, 2 µm noise"``.
    window : {'constant_speed', 'whole_run'}
        Which window to show; entries without a constant-speed phase use the whole run.
    """
    labels = list(metrics)
    chars = max(12, int((COMPARISON_WIDTH - 0.8) / max(1, len(labels)) / 0.062))
    wrapped = [textwrap.fill(lab, chars) for lab in labels]
    lines = max((w.count("\n") + 1 for w in wrapped), default=1)
    fig = Figure(figsize=(COMPARISON_WIDTH, 5.4 + 0.14 * lines), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True, sharey=True)
    width = 0.38
    pos = np.arange(len(labels))
    shown = window.replace("_", " ")
    for k, ax in enumerate(axes):
        a95, p2p = [], []
        for lab in labels:
            m = metrics[lab]
            w = m.constant_speed if window == "constant_speed" else m.whole_run
            w = w if w is not None else m.whole_run
            axis = w.x if k == 0 else w.y
            a95.append(axis.a95_mg)
            p2p.append(axis.max_peak_to_peak_mg)
        b1 = ax.bar(pos - width / 2, a95, width, label="A95")
        b2 = ax.bar(pos + width / 2, p2p, width, label="max peak-to-peak")
        ax.bar_label(b1, fmt="%.1f", fontsize=7)
        ax.bar_label(b2, fmt="%.1f", fontsize=7)
        ax.set_title(f"{_AXES[k]} ({shown})", fontsize=10)
        ax.set_ylabel(f"{WD}-weighted $a_{_AXES[k]}$ [mg]")
        ax.grid(True, axis="y", alpha=0.3)
        ax.margins(y=0.15)
    axes[-1].set_xticks(pos, wrapped, fontsize=8)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2,
               fontsize=8)  # fmt: skip
    fig.suptitle(
        f"Ride comfort per case: ISO 2631-1 A95 and maximum peak-to-peak, {shown}", fontsize=11
    )
    return fig


def plot_tradeoff(data: Mapping, nominal_gap: float) -> Figure:
    """The comfort weight's Pareto figure from :meth:`magguide.ride.tradeoff.Tradeoff.to_dict`.

    Left: A95 (constant speed) and max peak-to-peak (whole run), x and y [mg], against the
    gap used, δ0 minus the smallest gap [mm]; right: the same against the mean coil power
    [W]. Points carry their weight; the default weight is ringed; dashed lines are the
    roller guides' values, dotted ones a third of them (the comfort requirement).

    Parameters
    ----------
    data : mapping
        The trade-off's JSON document.
    nominal_gap : float
        δ0 [m].
    """
    pts = list(data["points"])
    roller = data["roller"]
    fig = Figure(figsize=(11, 5.2), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    series = (
        ("a95_x_mg", "A95 x", "C0", "o"),
        ("a95_y_mg", "A95 y", "C1", "o"),
        ("max_peak_to_peak_x_mg", "max p-p x", "C0", "s"),
        ("max_peak_to_peak_y_mg", "max p-p y", "C1", "s"),
    )
    gap_use = np.array([1e3 * (nominal_gap - (p["min_gap"] or nominal_gap)) for p in pts])
    power = np.array([p["coil_power"] or 0.0 for p in pts])
    default = data.get("default_weight")
    for ax, xs, xlabel in (
        (axes[0], gap_use, "gap used, δ0 − smallest gap [mm]"),
        (axes[1], power, "mean coil power, all coils [W]"),
    ):
        for key, label, color, marker in series:
            ys = np.array([p[key] for p in pts])
            fill = color if marker == "o" else "none"
            ax.plot(xs, ys, marker=marker, color=color, mfc=fill, lw=0.8, label=label)
            for x, y, p in zip(xs, ys, pts, strict=True):
                if default is not None and p["weight"] == default:
                    ax.plot([x], [y], marker="o", ms=13, mfc="none", mec="k", lw=0)
        # the weights, upright above each point's highest value: neighbouring points can
        # lie closer than a label is wide (beside the points they overlapped each other)
        highest = np.max([[p[key] for key, *_ in series] for p in pts], axis=1)
        for x, y, p in zip(xs, highest, pts, strict=True):
            ax.annotate(f"w={p['weight']:g}", (x, y), textcoords="offset points",
                        xytext=(0, 9), rotation=90, ha="center", va="bottom",
                        fontsize=7)  # fmt: skip
        for key, _, color, marker in series:
            ls = "--" if marker == "o" else "-."
            ax.axhline(roller[key], color=color, ls=ls, lw=0.6, alpha=0.6)
            ax.axhline(roller[key] / 3.0, color=color, ls=":", lw=0.6, alpha=0.6)
        ax.set_xlabel(xlabel)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel(f"ISO 2631-1 {WD}-weighted acceleration [mg]")
    axes[0].legend(fontsize=8, loc="upper right")
    run = data["run"]
    fig.suptitle(
        f"Comfort weight trade-off, {run['height']:g} m at {run['rated_speed']:g} m/s, seed "
        f"{run['seed']} (dashed: roller guides; dotted: a third of them; ringed: default)",
        fontsize=10,
    )
    return fig
