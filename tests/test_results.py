"""Results: settling metric, events, files, figures."""

from __future__ import annotations

import builtins
import csv
import json

import numpy as np
import pytest
from matplotlib.figure import Figure

from magguide.errors import MagGuideError
from magguide.sim.results import Event, _events_from_transitions, settling
from magguide.sim.simulation import simulate


@pytest.fixture(scope="module")
def wall():
    return simulate("wall-impact", controller="continuous", duration=0.6)


def test_settling_of_an_exponential_and_of_a_signal_that_never_settles():
    t = np.linspace(0.0, 2.0, 20001)
    m = settling(t, -3.0 * np.exp(-5.0 * (t - 0.5)) * (t >= 0.5), start=0.5)
    assert m.peak == -3.0 and m.t_peak == pytest.approx(0.5)
    assert m.settling_time == pytest.approx(np.log(50) / 5, abs=1e-4)
    assert settling(t, np.sin(10 * t), 0.0).settling_time is None
    assert settling(t, np.zeros_like(t), 0.0).settling_time == 0.0


def test_events_merge_close_intervals_and_keep_open_ones():
    names = ("A", "B")
    step = 1e-4
    tr = [(10, 0, 0, 1), (20, 0, 0, 0), (25, 0, 0, 1), (40, 0, 0, 0), (100, 1, 1, 1)]
    ev = _events_from_transitions(tr, names, step)
    assert ev[0] == Event("touchdown", "A", 10 * step, 40 * step)  # gap of 0.5 ms merged
    assert ev[1].kind == "voltage_saturation" and ev[1].end is None


def test_metrics_and_json_layout(wall):
    m = wall.metrics()
    d = json.loads(wall.metrics_json())
    assert set(d["coordinates"]) == {"x", "y", "alpha", "beta", "gamma", "phi"}
    for c in d["coordinates"].values():
        assert set(c) == {"peak", "t_peak", "settling_time"}
    for key in ("max_gap_deviation", "min_gap", "max_current", "max_voltage", "coil_energy"):
        assert isinstance(d[key], float) and d[key] > 0
    assert d["touchdown"] is False and d["saturation"] is False
    # the step extremes bound the output samples
    assert m.min_gap <= wall.gaps.min() + 1e-15
    assert m.max_current >= np.abs(wall.currents).max() - 1e-12
    assert m.max_gap_deviation == pytest.approx(np.abs(wall.gap_deviation).max(), rel=1e-3)
    # coil energy: the engine's integral agrees with the output samples' trapezoid
    trap = np.trapezoid(wall.coil_power.sum(axis=1), wall.time)
    assert m.coil_energy == pytest.approx(trap, rel=1e-4)


def test_csv_round_trip(wall, tmp_path):
    path = wall.to_csv(tmp_path / "ts.csv")
    with path.open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:2] == ["time [s]", "x [m]"]
    assert "gap P1+x [m]" in header and "current P4-y [A]" in header
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (len(wall.time), len(header))
    assert np.array_equal(data[:, header.index("x [m]")], wall.q[:, 0])


def test_parquet_round_trip_and_missing_pyarrow(wall, tmp_path, monkeypatch):
    pq = pytest.importorskip("pyarrow.parquet")
    path = wall.to_parquet(tmp_path / "ts.parquet")
    table = pq.read_table(path)
    assert np.array_equal(table.column("gap P2-x [m]").to_numpy(), wall.gaps[:, 4])
    real_import = builtins.__import__

    def no_pyarrow(name, *args, **kw):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    with pytest.raises(MagGuideError, match="pip install"):
        wall.to_parquet(tmp_path / "x.parquet")


def test_figures(wall):
    for fig in (
        wall.plot_deviations(),
        wall.plot_gaps(),
        wall.plot_currents(),
        wall.plot_voltages(),
    ):
        assert isinstance(fig, Figure)
        assert any(ax.lines for ax in fig.axes)
    ax = wall.plot_deviations().axes[0]
    x_line = ax.lines[0]
    assert np.allclose(x_line.get_ydata(), wall.q[:, 0] * 1e3)  # millimetres


@pytest.mark.parametrize("start", [None, 0.05])
def test_metrics_without_per_magnet_power_are_the_same_numbers(wall, start):
    """The sweep's metrics (no per-magnet power integrals) equal the full ones otherwise."""
    import dataclasses

    full, lean = wall.power(start=start), wall._power(start, per_magnet=False)
    assert lean.per_magnet == {} and len(full.per_magnet) == 12
    assert dataclasses.replace(full, per_magnet={}) == lean
    m, quick = wall.metrics(), wall._metrics(0.02, per_magnet=False)
    assert dataclasses.replace(m, power=dataclasses.replace(m.power, per_magnet={})) == quick
