"""``magguide simulate``."""

from __future__ import annotations

import json

import pytest

KEYS = {
    "coordinates",
    "max_gap_deviation",
    "min_gap",
    "max_current",
    "max_voltage",
    "coil_energy",
    "touchdown",
    "saturation",
}


def test_json_metrics(cli):
    code, out, _ = cli(
        "simulate",
        "wall-impact",
        "--controller",
        "continuous",
        "--duration",
        "0.6",
        "--json",
    )
    assert code == 0
    data = json.loads(out)
    assert KEYS <= set(data)
    assert set(data["coordinates"]) == {"x", "y", "alpha", "beta", "gamma", "phi"}
    x = data["coordinates"]["x"]
    assert set(x) == {"peak", "t_peak", "settling_time"}
    assert x["peak"] == pytest.approx(4.28e-4, rel=0.02)
    assert data["touchdown"] is False and data["saturation"] is False


def test_out_folder_written_and_replaced(cli, tmp_path):
    out = tmp_path / "demo"
    code, text, _ = cli("simulate", "wall-impact", "--duration", "0.4", "--out", str(out))
    assert code == 0 and "deviations.png" in text
    names = {p.name for p in out.iterdir()}
    assert names == {
        "timeseries.csv",
        "metrics.json",
        "deviations.png",
        "gaps.png",
        "currents.png",
        "voltages.png",
    }
    assert (out / "deviations.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert KEYS <= set(json.loads((out / "metrics.json").read_text()))
    (out / "stale.txt").write_text("old")
    code, _, _ = cli("simulate", "wall-impact", "--duration", "0.3", "--out", str(out))
    assert code == 0 and not (out / "stale.txt").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["demo"]  # no temporary folders left


def test_scenario_file_and_config(cli, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[car]\nmass = 1300.0\n")
    sc = tmp_path / "s.toml"
    sc.write_text(
        '[scenario]\nname = "push"\nduration = 0.3\n[[scenario.force]]\nprofile = "step"\n'
        "magnitude = 100.0\ndirection = [0, 1, 0]\npoint = [0, 0, 0]\nstart = 0.05\n"
    )
    code, out, _ = cli("simulate", str(sc), "--config", str(cfg), "--json")
    assert code == 0
    c = json.loads(out)["coordinates"]
    assert c["y"]["peak"] > 0 and abs(c["x"]["peak"]) < 1e-12


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "no-such-case"], "built-in"),
        (["simulate", "wall-impact", "--controller", "fuzzy"], "--controller"),
        (["simulate", "wall-impact", "--duration", "-1"], "--duration"),
    ],
)
def test_bad_input_exits_2_without_output(cli, tmp_path, args, needle):
    out = tmp_path / "o"
    code, _, err = cli(*args, "--out", str(out))
    assert code == 2
    assert needle in err and err.count("\n") == 1
    assert not out.exists() and not list(tmp_path.iterdir())


def test_divergence_writes_outputs_and_exits_1(cli, tmp_path):
    sc = tmp_path / "crash.toml"
    sc.write_text(
        "[scenario]\nduration = 0.3\n[[scenario.force]]\nmagnitude = 2e5\n"
        "direction = [1, 0, 0]\npoint = [0, 0, 0]\nstart = 0.01\n"
    )
    out = tmp_path / "o"
    code, _, err = cli("simulate", str(sc), "--out", str(out), "--json")
    assert code == 1 and "stopped" in err
    assert (out / "metrics.json").exists()


def test_travel_scenario_is_dispatched_and_its_options_refused_elsewhere(cli):
    code, out, _ = cli("simulate", "travel", "--height", "4", "--json")
    assert code == 0
    data = json.loads(out)
    assert KEYS <= set(data) and "comfort" in data
    code, _, err = cli("simulate", "wall-impact", "--sensing", "realistic")
    assert code == 2 and "travel" in err


def test_output_rate_sets_the_rows_kept(cli, tmp_path):
    """--output-rate 500 over 0.2 s keeps 101 rows (t = 0 … 0.2 s every 2 ms), not 401."""
    out = tmp_path / "slow"
    code, _, _ = cli("simulate", "wall-impact", "--duration", "0.2", "--output-rate", "500",
        "--out", str(out),
    )  # fmt: skip
    assert code == 0
    lines = (out / "timeseries.csv").read_text().splitlines()
    rows = [ln for ln in lines if ln and not ln.startswith("#")]
    assert len(rows) - 1 == 101  # the header row, then the samples


@pytest.mark.parametrize("rate", ["0", "-5", "2e6", "nan"])
def test_bad_output_rate_is_one_line_exit_2(cli, tmp_path, rate):
    out = tmp_path / "never"
    code, text, err = cli("simulate", "wall-impact", "--duration", "0.1", "--output-rate", rate,
        "--out", str(out),
    )  # fmt: skip
    assert code == 2
    assert "output_rate" in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err and not out.exists()


def test_travel_output_rate_below_the_comfort_filter_is_refused_up_front(
    cli, tmp_path, monkeypatch
):
    """A travel's comfort metrics filter with W_d (≥ 500 Hz): 100 Hz is refused before any
    rails, design or run (it used to fail at the end of the simulation)."""
    from magguide.ride import rails

    def no_rails(*args, **kwargs):
        raise AssertionError("rails were generated before the output rate was checked")

    monkeypatch.setattr(rails.RailSet, "for_travel", no_rails)
    out = tmp_path / "never"
    code, _, err = cli(
        "simulate", "travel", "--speed", "0.14", "--height", "500",
        "--output-rate", "100", "--out", str(out),
    )  # fmt: skip
    assert code == 2
    assert "simulation.output_rate = 100 Hz" in err and "500" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
