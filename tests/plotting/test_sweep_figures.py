"""Sweep histograms (chosen metrics, names, units, limits, |peak|) and rectangular tables."""

from __future__ import annotations

from html.parser import HTMLParser

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from magguide.cli import main
from magguide.errors import ConfigError
from magguide.plotting.sweep import (
    default_histograms,
    float_metrics,
    plot_histograms,
    plot_metric_map,
    plot_stable_region,
    plot_zero_power,
)
from magguide.report import build_report
from magguide.sweep.execute import run_sweep
from magguide.sweep.report import load_results
from magguide.sweep.spec import SweepSpec

SPEC = {
    "name": "toy",
    "vary": {
        "car.mass": {"start": 500.0, "stop": 1500.0, "num": 6},
        "magnet.temperature": {"values": [20.0, 60.0]},
    },
    "outputs": ["max_current", "min_gap", "x.peak", "x.t_peak", "slowest_pole", "stable"],
}


def saturating(case):
    """Currents that pile up at the 25 A limit above 1000 kg; a peak of either sign."""
    m = case.values["car.mass"]
    return {
        "max_current": min(25.0, 0.025 * m),
        "min_gap": 3e-3 - 1e-6 * m,
        "x.peak": (-1.0 if m > 900 else 1.0) * 1e-7 * m,
        "x.t_peak": 0.15,
        "slowest_pole": -1e4 / m,
        "stable": True,
    }


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("toy")
    spec = SweepSpec.model_validate(SPEC)
    run_sweep(spec, out, workers=1, evaluator=saturating, progress=False)
    return load_results(out)


def test_default_metrics_say_how_many_and_can_be_chosen(results):
    assert float_metrics(results) == ["max_current", "min_gap", "x.peak", "x.t_peak",
                                      "slowest_pole"]  # fmt: skip
    assert default_histograms(results) == ["max_current", "min_gap", "x.peak", "slowest_pole"]
    fig = plot_histograms(results)
    assert fig.get_suptitle().endswith("4 of 5 float metrics (choose with --metrics)")
    fig = plot_histograms(results, ["x.t_peak"])
    assert [ax.get_xlabel() for ax in fig.axes if ax.get_visible()] == ["x.t_peak [s]"]
    with pytest.raises(ConfigError, match="'coil_energy' is not a float metric"):
        plot_histograms(results, ["coil_energy"])


def test_names_units_limits_and_peak_magnitude(results):
    fig = plot_histograms(results)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_xlabel() for ax in axes] == [
        "max_current [A]", "min_gap [mm]", "|x.peak| [mm]", "slowest_pole [rad/s]"
    ]  # fmt: skip
    assert axes[0].get_title() == "largest |coil current|"
    assert axes[2].get_title() == "magnitude of the peak deviation of x"
    limit = [line.get_xdata()[0] for line in axes[0].lines]
    assert limit == [25.0]  # the current limit, where max_current piles up
    texts = [t.get_text() for ax in axes for t in ax.texts]
    assert any("current limit 25 A" in t for t in texts)
    # the gaps stay within 1.5–2.5 mm: the backup guides are far off, said, not drawn
    assert len(axes[1].lines) == 0 and [t.get_text() for t in axes[1].texts] == [
        "backup guides 0.5 mm: off scale ←"
    ]
    # |x.peak|: every bar is on the positive side although half the peaks are negative
    edges = [p.get_x() for p in axes[2].patches]
    assert min(edges) > 0
    assert np.sum([p.get_height() for p in axes[2].patches]) == 12


def test_histograms_count_whole_cases_and_keep_notes_off_the_bars(results):
    """The count axis had ticks at 2.5 cases, and the limit's note at the top right covered
    the tallest bar (min_gap of a 40-case Monte Carlo)."""
    fig = plot_histograms(results)
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    for ax in (ax for ax in fig.axes if ax.get_visible()):
        ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks), ax.get_xlabel()
        bars = [p.get_window_extent() for p in ax.patches]
        for text in ax.texts:
            box = text.get_window_extent()
            assert not any(box.overlaps(b) for b in bars), (ax.get_xlabel(), text.get_text())


def test_a_key_whose_range_follows_its_unit_is_drawn_in_its_unit(tmp_path):
    """``sensors.gap_noise_rms`` is described "[m], in [0, 1e-3]": the axis was labelled
    with the range, "[0, 1e-3]", in metres; the report's unit column said "0, 1e-3"."""
    spec = SweepSpec.model_validate(
        {
            "name": "noise",
            "vary": {
                "car.mass": {"values": [600.0, 1200.0]},
                "sensors.gap_noise_rms": {"values": [0.0, 2e-6, 1e-5]},
            },
            "outputs": SPEC["outputs"],
        }
    )
    run_sweep(spec, tmp_path, workers=1, evaluator=saturating, progress=False)
    noisy = load_results(tmp_path)
    fig = plot_metric_map(noisy, "max_current", "car.mass", "sensors.gap_noise_rms")
    assert fig.axes[0].get_ylabel() == "sensors.gap_noise_rms [mm]"
    assert fig.axes[0].get_ylim()[1] == pytest.approx(0.0125, rel=0.3)  # 10 µm in mm
    region = plot_stable_region(noisy, "sensors.gap_noise_rms")
    assert region.axes[0].get_xlabel() == "sensors.gap_noise_rms [mm]"
    assert region.axes[0].get_title() == (
        "Stable region: fraction of cases ok over sensors.gap_noise_rms (6 of 6 ok)"
    )
    region = plot_stable_region(noisy, "car.mass", "sensors.gap_noise_rms")
    assert region.axes[0].get_title().startswith("Stable region: cases ok and failed over")
    html = build_report(sweep=tmp_path)
    assert "<code>sensors.gap_noise_rms</code></td><td>m</td>" in html


def holding(case):
    """Zero power holds up to 600 kg without current, the gap integral pays for any load."""
    m, zp = case.values["load.mass"], bool(case.values["controller.zero_power"])
    return {"stable": True, "touchdown": False, "offset_limited": zp and m > 600,
            "power.holding": 0.0 if zp else 0.5 * m}  # fmt: skip


def test_zero_power_figure_fits_a_report_column_with_readable_titles(tmp_path):
    """At 14 in the report shrank it to 60 % (5 pt legend); its legend lay on the points
    and each map had a colour bar of its own for one shared scale."""
    spec = SweepSpec.model_validate(
        {
            "name": "zp",
            "vary": {
                "load.mass": {"values": [0.0, 500.0, 1000.0]},
                "load.y": {"values": [0.0, 0.1, 0.2]},
                "controller.zero_power": {"values": [False, True]},
            },
            "outputs": ["stable", "touchdown", "offset_limited", "power.holding"],
        }
    )
    run_sweep(spec, tmp_path, workers=1, evaluator=holding, progress=False)
    fig = plot_zero_power(load_results(tmp_path), "load.mass", "load.y")
    assert fig.get_figwidth() <= 9.5
    panels, bars = fig.axes[:3], fig.axes[3:]
    assert len(bars) == 1 and bars[0].get_ylabel() == "holding power [W]"
    assert all(ax.get_legend() is None for ax in panels)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [
        "no current (6)", "offset limit (3)", "failed (0)"
    ]  # fmt: skip
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    titles = [ax.title.get_window_extent() for ax in panels]
    assert not any(a.overlaps(b) for a, b in zip(titles, titles[1:], strict=False))
    assert not any(legend.get_window_extent().overlaps(ax.get_window_extent()) for ax in panels)


def narrow(case):
    """Peaks within a narrow band, as the torsion's in a grid study (0.2050–0.2175)."""
    return {**saturating(case), "x.peak": 2.05e-4 + 1.25e-8 * (case.values["car.mass"] - 500)}


def test_histogram_tick_labels_do_not_run_into_each_other(tmp_path):
    spec = SweepSpec.model_validate(SPEC)
    run_sweep(spec, tmp_path, workers=1, evaluator=narrow, progress=False)
    fig = plot_histograms(load_results(tmp_path), ["x.peak"] * 3)
    FigureCanvasAgg(fig).draw()  # lays the figure out as saved
    ax = fig.axes[0]
    lo, hi = ax.get_xlim()
    shown = [
        t for t, v in zip(ax.get_xticklabels(), ax.get_xticks(), strict=True) if lo <= v <= hi
    ]
    boxes = [t.get_window_extent() for t in shown]
    assert len(boxes) >= 3
    assert all(b.x0 - a.x1 >= 4 for a, b in zip(boxes, boxes[1:], strict=False))  # 4 px apart


def test_cli_metrics_option(results, tmp_path, capsys):
    folder = tmp_path / "figs"
    args = ["sweep-report", str(results.directory), "--figures", str(folder)]
    assert main([*args, "--metrics", "x.t_peak,|x.peak|"]) == 0
    out = capsys.readouterr().out
    assert "|x.peak|" in out and "signed peaks by their magnitude" in out
    assert (folder / "histograms.png").stat().st_size > 10_000
    assert main([*args, "--metrics", "all"]) == 0
    assert main([*args, "--metrics", "nonsense"]) == 2
    err = capsys.readouterr().err
    assert "--metrics nonsense" in err and err.count("\n") == 1


class _Tables(HTMLParser):
    """Cells per row of every table: [(header cells, [cells of each body row]), ...]."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[tuple[int, list[int]]] = []
        self._row: int | None = None
        self._head = False

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append((0, []))
        elif tag == "thead":
            self._head = True
        elif tag == "tbody":
            self._head = False
        elif tag == "tr":
            self._row = 0
        elif tag in ("td", "th") and self._row is not None:
            self._row += 1

    def handle_endtag(self, tag):
        if tag == "tr" and self._row is not None:
            head, rows = self.tables[-1]
            if self._head:
                self.tables[-1] = (self._row, rows)
            else:
                rows.append(self._row)
            self._row = None


def assert_rectangular(html: str) -> int:
    parser = _Tables()
    parser.feed(html)
    for head, rows in parser.tables:
        assert rows and all(n == head for n in rows), (head, rows)
    return len(parser.tables)


def test_sweep_report_tables_are_rectangular(results):
    html = build_report(sweep=results.directory)
    assert assert_rectangular(html) >= 5
    assert "<code>car.mass</code></td><td>kg</td>" in html  # the unit column has its cells
    assert "<code>|x.peak|</code>" in html and "summarised by their magnitude" in html


def test_model_report_tables_are_rectangular():
    assert assert_rectangular(build_report()) >= 8
