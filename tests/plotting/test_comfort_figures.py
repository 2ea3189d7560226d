"""The comfort figures: coinciding traces stay visible and are named, phases are labelled."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from magguide.plotting.comfort import (
    plot_acceleration_spectra,
    plot_comfort_comparison,
    plot_tradeoff,
    plot_weighted_accelerations,
)
from magguide.ride.comfort import comfort_metrics
from magguide.ride.travel import TravelProfile


def _traces():
    t = np.arange(0.0, 10.0, 1e-3)
    a = np.column_stack([0.01 * np.sin(2 * np.pi * 3 * t), 0.02 * np.sin(2 * np.pi * 1.5 * t)])
    return {
        "magnetic, ideal full state": (t, a),
        "magnetic, kalman observers, sensor noise": (t, 1.01 * a),  # 1 % apart
        "roller guides": (t, 2.0 * a),
    }


def test_coinciding_traces_are_layered_and_named():
    fig = plot_weighted_accelerations(_traces(), TravelProfile(10.0, dwell=0.5).phases)
    ax = fig.axes[0]
    widths = [line.get_linewidth() for line in ax.lines]
    assert len(widths) == 3 and widths == sorted(widths, reverse=True)  # first underneath
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[0] == "magnetic, ideal full state"
    assert labels[1].startswith("magnetic, kalman observers, sensor noise (≈ magnetic, ideal")
    assert "mg rms apart in x / y" in labels[1]
    assert labels[2] == "roller guides"  # twice as large: not the same trace


def test_phases_are_named_and_no_literal_subscript():
    phases = TravelProfile(10.0, dwell=0.5).phases
    fig = plot_weighted_accelerations(_traces(), phases)
    for ax in fig.axes:
        names = [t.get_text() for t in ax.texts]
        assert names == [p.name for p in phases if p.duration > 0]
    texts = [fig.get_suptitle(), *(ax.get_ylabel() for ax in fig.axes)]
    spectra = plot_acceleration_spectra(_traces())
    texts += [ax.get_ylabel() for ax in spectra.axes]
    assert all("W_d" not in t and "a_w" not in t for t in texts)
    assert r"$W_\mathrm{d}$" in fig.get_suptitle()


def _overlap(a, b) -> bool:
    """Whether two display-space bounding boxes share more than a pixel's area."""
    return min(a.x1, b.x1) - max(a.x0, b.x0) > 1 and min(a.y1, b.y1) - max(a.y0, b.y0) > 1


def test_spectra_legend_is_below_the_axes_not_over_the_spectra():
    fig = plot_acceleration_spectra(_traces())
    assert all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == list(_traces())
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    box = legend.get_window_extent()
    assert not any(_overlap(box, ax.get_window_extent()) for ax in fig.axes)
    assert "Welch" in fig.get_suptitle() and r"$W_\mathrm{d}$" in fig.get_suptitle()
    first = min(float(line.get_xdata()[0]) for line in fig.axes[0].lines)
    assert fig.axes[0].get_xlim()[0] == first == 0.25  # 4 s Welch segments: no empty band


SEVEN = [
    "magnetic, ideal full state",
    "magnetic, kalman observers, sensor noise",
    "magnetic, kalman observers, no sensor noise",
    "magnetic, comfort, realistic sensing, sensor noise, feedforward",
    "magnetic, comfort, realistic sensing, sensor noise, no feedforward",
    "magnetic, comfort, realistic sensing, no sensor noise, feedforward",
    "roller guides",
]


def test_comparison_names_read_horizontally_and_fit_a_report_column():
    """The seven cases of magguide comfort: the names were x tick labels rotated by 20° on
    a 14 in figure that the report shrank to 5 pt text; now horizontal, wrapped, apart."""
    t = np.arange(0.0, 10.0, 1e-3)
    a = np.column_stack([np.sin(2 * np.pi * 3 * t), np.sin(2 * np.pi * 1.5 * t)]) * 0.05
    metrics = {lab: comfort_metrics(t, (1 + k) * a, (2.0, 8.0)) for k, lab in enumerate(SEVEN)}
    fig = plot_comfort_comparison(metrics)
    assert fig.get_figwidth() <= 9.5
    ax = fig.axes[-1]
    names = [tick.get_text().replace("\n", " ") for tick in ax.get_xticklabels()]
    assert names == SEVEN
    assert all(tick.get_rotation() == 0 for tick in ax.get_xticklabels())
    heights = [p.get_height() for p in fig.axes[0].patches]  # x on top, the values as bars
    assert heights[0] == metrics[SEVEN[0]].constant_speed.x.a95_mg
    assert "A95" in fig.get_suptitle() and "constant speed" in fig.get_suptitle()
    assert all("[mg]" in a.get_ylabel() for a in fig.axes)
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    boxes = [tick.get_window_extent() for tick in ax.get_xticklabels()]
    assert all(b.x0 - a.x1 >= 4 for a, b in zip(boxes, boxes[1:], strict=False))
    (legend,) = fig.legends  # below the panels: inside, it covered the bars' values
    assert not any(_overlap(legend.get_window_extent(), a.get_window_extent()) for a in fig.axes)
    assert not any(_overlap(legend.get_window_extent(), b) for b in boxes)


def test_tradeoff_weights_do_not_overlap():
    """Close weights (1, 3, 10 at nearly the same gap) had their labels on top of each other."""
    weights = [1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0]  # magguide comfort --tradeoff's
    gaps = [2.255e-3, 2.243e-3, 2.207e-3, 2.18e-3, 2.14e-3, 1.987e-3, 1.915e-3]
    pts = [
        {
            "weight": w,
            "min_gap": g,
            "coil_power": 15.0 + 0.2 * k,
            "a95_x_mg": 0.6,
            "a95_y_mg": 0.5 - 0.05 * k,
            "max_peak_to_peak_x_mg": 0.9,
            "max_peak_to_peak_y_mg": 0.7,
        }
        for k, (w, g) in enumerate(zip(weights, gaps, strict=True))
    ]
    roller = {"a95_x_mg": 4.4, "a95_y_mg": 9.3, "max_peak_to_peak_x_mg": 35.8,
              "max_peak_to_peak_y_mg": 11.2}  # fmt: skip
    run = {"height": 60.0, "rated_speed": 4.0, "seed": 0}
    data = {"points": pts, "roller": roller, "run": run, "default_weight": 10.0}
    fig = plot_tradeoff(data, 3e-3)
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    for ax in fig.axes:
        labels = [t for t in ax.texts if t.get_text().startswith("w=")]
        assert [t.get_text() for t in labels] == [f"w={w:g}" for w in weights]
        boxes = [t.get_window_extent() for t in labels]
        assert not any(_overlap(p, q) for i, p in enumerate(boxes) for q in boxes[i + 1 :])
