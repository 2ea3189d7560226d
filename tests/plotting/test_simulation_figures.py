"""The figures of a simulation run say what they show: legends, limits, packages."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from magguide.params import default_params
from magguide.sim.simulation import simulate


@pytest.fixture(scope="module")
def wall():
    return simulate("wall-impact", controller="continuous", duration=0.6)


def _zero_power():
    p = default_params()
    return p.model_copy(
        update={"controller": p.controller.model_copy(update={"zero_power": True})}
    )


def labels(legend) -> list[str]:
    return [t.get_text() for t in legend.get_texts()]


def test_deviations_legend_has_the_impact_its_start_and_the_hidden_coordinates(wall):
    fig = wall.plot_deviations()
    top, bottom = (labels(ax.get_legend()) for ax in fig.axes)
    shared = labels(fig.legends[0])  # below the panels
    assert "impact: 1000 N pulse, 0.2 s (0.1–0.3 s)" in shared  # the shaded band
    assert any(t.startswith("t = 0.1 s: disturbance starts") for t in shared)  # dotted line
    # y and α stay at rounding level under the others: the legend says so and how small
    assert top[0] == "x" and top[1].startswith("y (≤ ") and "hidden under the others" in top[1]
    assert bottom[0].startswith("α (≤ ") and "hidden" in bottom[0]
    assert bottom[1:] == ["β", "γ", "φ"]
    assert np.allclose(fig.axes[0].lines[0].get_ydata(), wall.q[:, 0] * 1e3)


def test_gaps_name_the_packages_and_the_marked_gaps(wall):
    fig = wall.plot_gaps()
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == [
        "P1: top, rail at +y",
        "P2: top, rail at −y",
        "P3: bottom, rail at +y",
        "P4: bottom, rail at −y",
    ]
    shared = labels(fig.legends[0])
    assert "backup guides touch at 0.5 mm" in shared and "working gap 3 mm" in shared
    assert "impact: 1000 N pulse, 0.2 s (0.1–0.3 s)" in shared
    levels = {round(line.get_ydata()[0], 9) for line in fig.axes[0].lines[3:]}
    assert {0.5, 3.0} <= levels  # both drawn, in mm


def test_voltages_fit_the_signals_and_list_the_far_limit(wall):
    fig = wall.plot_voltages()
    peak = float(np.max(np.abs(wall.voltages)))
    low, high = fig.axes[0].get_ylim()
    assert peak < high < 2 * peak and low == pytest.approx(-high)  # not ±48 V
    assert "voltage limit ±48 V: off scale" in labels(fig.legends[0])


def test_currents_keep_a_near_limit_in_view(wall):
    fig = wall.plot_currents()
    assert float(np.max(np.abs(wall.currents))) > 25 / 1.5 * 0.75  # the case tested here
    drawn = {line.get_ydata()[0] for line in fig.axes[0].lines if len(line.get_ydata()) == 2}
    assert {25.0, -25.0} <= drawn
    assert fig.axes[0].get_ylim()[1] >= 25.0
    assert "current limit ±25 A" in labels(fig.legends[0])


@pytest.mark.parametrize("kind", ["gaps", "currents", "voltages"])
def test_package_legends_cover_no_trace_and_no_limit(wall, kind):
    """Each panel's legend had loc="best": on the currents it lay over the 25 A limit, on
    the gaps over the backup guides' line, on eccentric-load over the steady currents."""
    fig = getattr(wall, f"plot_{kind}")()
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    for ax in fig.axes:
        assert len(ax.get_legend().get_texts()) == 3
        assert _legend_covers(ax) == [], ax.get_title()


def _legend_covers(ax) -> list[str]:
    """Labels of the traces (and lines across the axes) that the legend of ``ax`` covers."""
    box = ax.get_legend().get_window_extent()
    covered = []
    for line in ax.lines:
        y = np.asarray(line.get_ydata(), dtype=float)
        if len(y) == 2 and y[0] == y[1]:  # a limit or the working gap, across the axes
            level = ax.transData.transform([(0.0, y[0])])[0, 1]
            if box.y0 <= level <= box.y1 and y[0] != 0.0:  # (the zero line: no data)
                covered.append(line.get_label())
        elif len(y) > 2:
            xy = ax.transData.transform(line.get_xydata())
            inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0)
            if np.any(inside & (xy[:, 1] < box.y1)):
                covered.append(line.get_label())
    return covered


def test_deviation_legends_cover_no_trace():
    """At "upper right" the legends lay on boarding's largest peaks (x, y at 4.2 s) and on
    a zero-power eccentric load's α, which stays at 0.93 mrad."""
    for res in (simulate("boarding", controller="continuous", duration=4.5),
                simulate("eccentric-load", params=_zero_power(), duration=1.0)):  # fmt: skip
        fig = res.plot_deviations()
        FigureCanvasAgg(fig).draw()  # lays the figure out as saved
        for ax in fig.axes:
            assert _legend_covers(ax) == [], (res.scenario, ax.get_ylabel())


def test_power_legend_names_the_holding_window(wall):
    """The green band of the holding window was drawn but not named."""
    top = labels(wall.plot_power().axes[0].get_legend())
    assert top[0].startswith("total (holding ") and "holding window: the last 0.2 s" in top
