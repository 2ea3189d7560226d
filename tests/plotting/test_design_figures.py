"""Figures of a design: pole map, Bode, Nyquist (with the criterion checked), sensitivity."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from magguide.cli import main
from magguide.control.analysis import frequency_response, nyquist_check
from magguide.control.design import design_controller
from magguide.plotting.design import (
    _compress_radius,
    plot_bode,
    plot_nyquist,
    plot_poles,
    plot_sensitivity,
)


@pytest.fixture(scope="module", params=[None, 10e3], ids=["continuous", "digital"])
def design(request):
    return design_controller(sample_rate=request.param)


def _unstable_eigenvalues(cd, gain: float) -> int:
    A = np.asarray(cd.model.A) - gain * np.asarray(cd.model.B) @ cd.gains[None, :]
    eig = np.linalg.eigvals(A)
    return int(np.sum(np.abs(eig) > 1 + 1e-9) if cd.digital else np.sum(eig.real > 1e-9))


@pytest.mark.parametrize("gain", [0.1, 0.2, 0.5, 1.0, 2.0, 10.0])
def test_nyquist_count_agrees_with_the_closed_loop_eigenvalues(design, gain):
    """Z = N + P (encirclements counted by python-control on the contour) equals the
    number of unstable eigenvalues of A − g·B·K, for loop gains below and above the lower
    gain margin (0.22–0.30 here)."""
    for cd in design.coordinates:
        check = nyquist_check(cd.model, cd.gains, gain=gain)
        assert check.unstable_closed_loop == _unstable_eigenvalues(cd, gain), cd.coordinate
        assert check.unstable_open_loop == (0 if cd.coordinate == "phi" else 1)
    below = [cd for cd in design.coordinates if gain < cd.margins.gain_margin_lower]
    assert all(not nyquist_check(cd.model, cd.gains, gain=gain).stable for cd in below)


def test_nyquist_figure_states_the_criterion(design):
    fig = plot_nyquist(design)
    titles = [ax.get_title() for ax in fig.axes]
    assert len(titles) == 6
    for title, name in zip(titles, ("x", "y", "α", "β", "γ"), strict=False):
        assert title == f"{name}: P = 1, N = −1 → Z = 0, stable"
    assert titles[5] == "φ: P = 0, N = 0 → Z = 0, stable"


def test_sensitivity_peak_is_the_inverse_stability_margin(design):
    fig = plot_sensitivity(design)
    ax = fig.axes[0]
    curves = [line for line in ax.lines if len(line.get_xdata()) > 2]
    assert len(curves) == 6
    for cd, line in zip(design.coordinates, curves, strict=True):
        w, db = line.get_xdata(), line.get_ydata()
        S = 1.0 / (1.0 + frequency_response(cd.loop_transfer, w))
        assert np.allclose(db, 20 * np.log10(np.abs(S)))
        assert 10 ** (db.max() / 20) == pytest.approx(1 / cd.margins.stability_margin, rel=1e-3)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert all("M_s = " in t for t in labels)


def test_bode_traces_differ_in_colour_and_dash(design):
    fig = plot_bode(design)
    assert len(fig.axes) == 2 and len(fig.axes[0].child_axes) == 1  # the inset
    curves = [line for line in fig.axes[0].lines if len(line.get_xdata()) > 2]
    styles = {(line.get_color(), line.get_linestyle()) for line in curves}
    assert len(styles) == 6
    x, alpha, gamma = curves[0], curves[2], curves[4]
    assert len({x.get_linestyle(), alpha.get_linestyle(), gamma.get_linestyle()}) == 3
    lo, hi = fig.axes[0].child_axes[0].get_xlim()
    crossings = [cd.margins.gain_crossover for cd in design.coordinates[:5:2]]
    assert all(lo < c < hi for c in crossings)  # the inset shows x, α and γ crossing


def _drawn_and_listed(ax):
    markers = [line for line in ax.lines if line.get_marker() in ("x", "o")]
    drawn = [complex(a, b) for line in markers for a, b in line.get_xydata()]
    return drawn, [t.get_text() for t in ax.texts]


def test_pole_map_draws_or_lists_each_pole_never_both():
    """The digital β panel once listed −68.94±32.4j off scale although it was drawn: a
    floating-point tie between ln(z)/T and the continuous pole."""
    digital = plot_poles(design_controller(sample_rate=10e3))
    for ax in digital.axes:
        drawn, listed = _drawn_and_listed(ax)
        assert listed == [], (ax.get_title(), listed)
        assert len(drawn) in (7, 6)  # 3 open-loop + 4 closed-loop poles (φ: both pairs)
    lqr = plot_poles(design_controller(method="lqr"))
    for ax, cd in zip(lqr.axes, design_controller(method="lqr").coordinates, strict=True):
        drawn, listed = _drawn_and_listed(ax)
        fast = [p for p in cd.closed_loop_poles if abs(p) > 500 and p.imag >= 0]
        assert len(listed) == len(fast) >= 1
        assert all(abs(p) < 500 for p in drawn)


@pytest.mark.parametrize("kind", ["nyquist", "sensitivity"])
def test_cli_writes_the_new_figures(tmp_path, capsys, kind):
    out = tmp_path / f"{kind}.png"
    assert main(["plot", kind, "--sample-rate", "10000", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


def test_nyquist_ticks_read_true_values_and_the_legend_covers_no_curve(design):
    """Beyond |L| = 2 the drawn radius is compressed: the default ticks (2.5, 5.0, 7.5)
    were compressed radii read as values of L (7.4 stood for |L| = 30); and the legend in
    the x panel lay on the curves of an LQR design."""
    fig = plot_nyquist(design)
    for ax in fig.axes:
        for ticks, labels in ((ax.get_xticks(), ax.get_xticklabels()),
                              (ax.get_yticks(), ax.get_yticklabels())):  # fmt: skip
            values = [float(t.get_text().replace("−", "-")) for t in labels]
            assert {30.0, 10.0, 0.0, -30.0} <= set(values)
            drawn = [np.sign(v) * _compress_radius(abs(v)) for v in values]
            assert np.allclose(ticks, drawn)
        assert ax.get_legend() is None
    assert _compress_radius(30.0) == pytest.approx(fig.axes[0].get_xlim()[1])
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    boxes = [t.get_window_extent() for t in fig.axes[0].get_xticklabels()]
    assert all(b.x0 - a.x1 >= 6 for a, b in zip(boxes, boxes[1:], strict=False))  # (−10 −5)
    (legend,) = fig.legends
    assert "ω > 0" in legend.get_texts()[0].get_text()


@pytest.mark.parametrize("method", ["paper", "lqr"])
@pytest.mark.parametrize("rate", [None, 10e3], ids=["continuous", "digital"])
def test_bode_inset_covers_no_curve_and_its_title_no_line(method, rate):
    """The inset's title sat on the 0 dB line of the paper design's magnitude plot."""
    fig = plot_bode(design_controller(method=method, sample_rate=rate))
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    ax = fig.axes[0]
    (inset,) = ax.child_axes
    box, title = inset.get_window_extent(), inset.title.get_window_extent()
    zero = ax.transData.transform([(1.0, 0.0)])[0, 1]
    assert not title.y0 - 2 <= zero <= title.y1 + 2
    for line in ax.lines:
        if len(line.get_xdata()) <= 2:
            continue  # the crossover dots, the 0 dB line
        xy = ax.transData.transform(line.get_xydata())
        for b in (box, title):
            inside = (xy[:, 0] > b.x0) & (xy[:, 0] < b.x1) & (xy[:, 1] > b.y0) & (xy[:, 1] < b.y1)
            assert not inside.any(), line.get_label()


def test_sensitivity_legend_has_no_negative_zero(design):
    fig = plot_sensitivity(design)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels and not any("-0.00 dB" in t or "−0.00 dB" in t for t in labels)
    # continuous: |S| → M_s as ω → ∞ ("at 1e+04 rad/s" named the plot's end as the peak);
    # digital: at the Nyquist frequency
    tail = "as ω → ∞" if design.sample_rate is None else "at 3.14e+04 rad/s"
    assert all(t.endswith(tail) for t in labels)


def test_sensitivity_note_sits_on_no_line(design):
    """The note on the largest M_s lay on the 0 dB line at the top left."""
    fig = plot_sensitivity(design)
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    ax = fig.axes[0]
    (note,) = ax.texts
    box = note.get_bbox_patch().get_window_extent()
    for line in ax.lines:
        xy = ax.transData.transform(line.get_xydata())
        if len(xy) == 2 and xy[0, 1] == xy[1, 1]:  # the 0 dB line, across the axes
            assert not box.y0 <= xy[0, 1] <= box.y1
            continue
        inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0)
        assert not np.any(inside & (xy[:, 1] < box.y1)), line.get_label()
    assert not box.overlaps(ax.get_legend().get_window_extent())


@pytest.mark.parametrize("method", ["paper", "lqr"])
def test_pole_map_legend_covers_no_pole_and_fits_a_report_column(method):
    """The legend in the x panel covered the LQR design's closed-loop pole at −40 + 20j;
    at 11 in wide the report (110 dpi, ~970 px) shrank the map to 80 %."""
    fig = plot_poles(design_controller(method=method))
    assert fig.get_figwidth() <= 9.5 and plot_nyquist(design_controller()).get_figwidth() <= 9.5
    assert all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["open loop", "closed loop"]
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    box = legend.get_window_extent()
    assert not any(box.overlaps(ax.get_window_extent()) for ax in fig.axes)
