"""``magguide comfort``: JSON shape, tables, figures, and one-line errors."""

from __future__ import annotations

import json
import math

import pytest

from magguide.cli import main

# a short run that still has a constant-speed phase (2 m/s reached after 2.7 m)
SHORT = ["--height", "8", "--speed", "2", "--seed", "5"]
WINDOW_KEYS = {"start", "end", "x", "y"}
AXIS_KEYS = {"a95_mg", "max_peak_to_peak_mg", "rms_mg", "max_jerk", "n_peak_to_peak"}


@pytest.fixture(scope="module")
def json_and_out(tmp_path_factory):
    """One JSON run with --out, shared by the tests below (captured by hand: module scope)."""
    import contextlib
    import io

    out_dir = tmp_path_factory.mktemp("comfort") / "figs"
    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = main(["comfort", *SHORT, "--json", "--out", str(out_dir)])
    return code, buf.getvalue(), out_dir


def test_json_shape(json_and_out):
    code, out, _ = json_and_out
    assert code == 0
    data = json.loads(out)
    assert set(data) == {"run", "passenger_point", "cases"}
    assert data["run"]["height"] == 8.0 and data["run"]["rated_speed"] == 2.0
    assert data["run"]["seed"] == 5
    cases = data["cases"]
    assert [(c["guide"], c["sensing"], c["noise"]) for c in cases] == [
        ("magnetic", "ideal", False),
        ("magnetic", "realistic", True),
        ("magnetic", "realistic", False),
        ("magnetic", "realistic", True),
        ("magnetic", "realistic", True),
        ("magnetic", "realistic", False),
        ("roller", None, None),
    ]
    assert [(c["controller"], c["feedforward"]) for c in cases] == [
        ("paper", None), ("paper", None), ("paper", None),
        ("comfort", True), ("comfort", False), ("comfort", True),
        (None, None),
    ]  # fmt: skip
    for c in cases:
        assert c["completed"] is True and c["touchdown"] is False
        for window in ("constant_speed", "whole_run"):
            assert set(c[window]) == WINDOW_KEYS
            for axis in ("x", "y"):
                entry = c[window][axis]
                assert set(entry) == AXIS_KEYS
                assert math.isfinite(entry["a95_mg"]) and entry["a95_mg"] > 0
                assert entry["max_peak_to_peak_mg"] >= entry["a95_mg"]
    # sensor noise is the only difference between cases 1 and 2
    assert cases[1]["constant_speed"] != cases[2]["constant_speed"]


def test_out_folder_has_the_json_and_figures(json_and_out):
    _, out, out_dir = json_and_out
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == sorted(
        [
            "comfort.json",
            "comfort_accelerations.png",
            "comfort_spectra.png",
            "comfort_comparison.png",
            "comfort_comparison_whole_run.png",
        ]
    )
    assert json.loads((out_dir / "comfort.json").read_text()) == json.loads(out)
    for p in out_dir.glob("*.png"):
        assert p.read_bytes()[:4] == b"\x89PNG"


def test_table_output(cli):
    code, out, _ = cli("comfort", *SHORT)
    assert code == 0
    assert "Ride comfort in mg, constant speed" in out and "whole run" in out
    # the cases' one name (TravelRun.label), as in the figures and the JSON
    for name in (
        "magnetic, ideal full state",
        "magnetic, kalman observers, sensor noise",
        "magnetic, kalman observers, no sensor noise",
    ):
        assert name in out
    assert "roller guides" in out and "effect of sensor noise on A95" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--speed", "12"], "travel.speed"),
        (["--height", "-1"], "travel.height"),
        (["--seed", "-3"], "simulation.seed"),
        (["--observer", "oracle"], "--observer"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(cli, tmp_path, args, message):
    out_dir = tmp_path / "never"
    code, out, err = cli("comfort", *args, "--out", str(out_dir))
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert out == "" and not out_dir.exists()


def test_out_that_is_a_file_is_refused(cli, tmp_path):
    f = tmp_path / "file.txt"
    f.write_text("keep")
    code, _, err = cli("comfort", *SHORT, "--out", str(f))
    assert code == 2 and "not a folder" in err
    assert f.read_text() == "keep"


def test_bad_config_key(cli, tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[observer]\nkind = 'particle'\n")
    code, _, err = cli("comfort", "--config", str(cfg))
    assert code == 2 and "observer.kind" in err


def test_a_run_that_stops_early_still_reports_and_exits_1(cli, tmp_path):
    """Joint steps of 3 mm, tolerance not enforced: the backup guides touch, a gap closes
    and the engine stops; the table still comes (finite values), the exit code is 1."""
    cfg = tmp_path / "steps.toml"
    cfg.write_text("[rails]\njoint_step = 3e-3\nenforce_tolerance = false\n")
    code, out, err = cli("comfort", "--config", str(cfg), "--height", "12", "--json")
    assert code == 1
    data = json.loads(out)
    magnetic = [c for c in data["cases"] if c["guide"] == "magnetic"]
    assert all(c["touchdown"] for c in magnetic)
    assert any(not c["completed"] for c in magnetic) and "stopped early" in err
    for c in data["cases"]:
        w = c["whole_run"]
        assert all(math.isfinite(w[a][k]) for a in "xy" for k in ("a95_mg", "max_peak_to_peak_mg"))


# -- magguide simulate travel (dispatched to the ride helpers of cli/comfort.py) -------------


def test_simulate_travel_json_and_out(cli, tmp_path):
    out_dir = tmp_path / "travel"
    code, out, _ = cli("simulate", "travel", *SHORT, "--sensing", "realistic", "--no-noise",
        "--json", "--out", str(out_dir),
    )  # fmt: skip
    assert code == 0
    data = json.loads(out)
    assert data["completed"] is True and data["touchdown"] is False
    c = data["comfort"]
    assert (c["guide"], c["sensing"], c["noise"]) == ("magnetic", "realistic", False)
    assert set(c["constant_speed"]["x"]) == AXIS_KEYS
    assert "kalman observers" in c["label"]
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == sorted(
        ["timeseries.csv", "metrics.json", "deviations.png", "gaps.png", "currents.png",
         "voltages.png"]
    )  # fmt: skip
    header = (out_dir / "timeseries.csv").read_text().splitlines()[0]
    assert header.startswith("time [s],x [m]")


def test_simulate_travel_table(cli):
    code, out, _ = cli("simulate", "travel", *SHORT, "--observer", "luenberger",
                       "--sensing", "realistic")  # fmt: skip
    assert code == 0
    assert "Ride comfort (magnetic, luenberger observers, sensor noise)" in out
    assert "real time" in out


def refused(cli, tmp_path, *args):
    """Run with ``--out`` a new folder: exit 2, one error line and no traceback on stderr,
    nothing written; (stdout, stderr)."""
    out_dir = tmp_path / "never"
    code, out, err = cli(*args, "--out", str(out_dir))
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out_dir.exists()
    return out, err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["wall-impact", "--speed", "3"], "--speed: applies to the travel scenario only"),
        (["wall-impact", "--no-noise"], "--no-noise: applies to the travel scenario only"),
        (["travel", "--duration", "2"], "--duration"),
        (["travel", "--controller", "continuous"], "digital controller"),
        (["travel", "--sensing", "telepathic"], "--sensing"),
        (["travel", "--observer", "oracle"], "--observer"),
        (["travel", "--height", "600"], "travel.height"),
        # ignored before: ideal sensing has neither observers nor noise
        (["travel", "--observer", "kalman"], "--observer: applies to --sensing realistic only"),
        (["travel", "--sensing", "ideal", "--no-noise"], "--no-noise: applies to --sensing"),
    ],
)
def test_simulate_travel_bad_input(cli, tmp_path, args, message):
    _, err = refused(cli, tmp_path, "simulate", *args)
    assert message in err


def test_cli_observer_kinds_match_the_observer_module():
    from magguide.cli import comfort as cli_comfort
    from magguide.control.observer import KINDS

    assert tuple(cli_comfort.KINDS) == tuple(KINDS)


# -- the comfort controller ----------------------------------------------------------------


def test_comfort_controller_only(cli):
    code, out, _ = cli("comfort", *SHORT, "--controller", "comfort", "--json")
    assert code == 0
    cases = json.loads(out)["cases"]
    assert [(c["guide"], c["controller"], c["feedforward"], c["sensing"], c["noise"])
            for c in cases] == [
        ("magnetic", "comfort", True, "realistic", True),
        ("magnetic", "comfort", False, "realistic", True),
        ("magnetic", "comfort", True, "realistic", False),
        ("roller", None, None, None, None),
    ]  # fmt: skip
    for c in cases[:3]:
        assert set(c["ratio_to_rollers"]) == {"a95_x", "a95_y", "max_peak_to_peak_x",
                                              "max_peak_to_peak_y"}  # fmt: skip


def test_comfort_tables_name_both_controllers(cli):
    code, out, _ = cli("comfort", *SHORT)
    assert code == 0
    for name in (
        "magnetic, comfort, realistic sensing, sensor noise, feedforward",
        "magnetic, comfort, realistic sensing, sensor noise, no feedforward",
        "magnetic, comfort, realistic sensing, no sensor noise, feedforward",
    ):
        assert name in out
    assert "Roller guides' values over each magnetic case's" in out
    assert "comfort controller, realistic sensing" in out


def test_tradeoff_json_and_out(cli, tmp_path):
    out_dir = tmp_path / "trade"
    code, out, _ = cli("comfort", *SHORT, "--tradeoff", "--weights", "30,3", "--json",
                       "--out", str(out_dir))  # fmt: skip
    assert code == 0
    data = json.loads(out)
    assert set(data) == {"run", "roller", "points", "default_weight"}
    assert [p["weight"] for p in data["points"]] == [3.0, 30.0]
    assert data["default_weight"] == 10.0
    assert sorted(p.name for p in out_dir.iterdir()) == ["tradeoff.json", "tradeoff.png"]
    assert json.loads((out_dir / "tradeoff.json").read_text()) == data


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controller", "pid"], "--controller"),
        (["--controller", "paper,paper"], "each controller once"),
        (["--weights", "1,10"], "--tradeoff only"),
        (["--tradeoff", "--weights", "0,10"], "--weights"),
        (["--tradeoff", "--weights", "abc"], "--weights"),
        (["--tradeoff", "--controller", "comfort"], "--tradeoff sweeps"),
    ],
)
def test_comfort_bad_options(cli, tmp_path, args, message):
    out, err = refused(cli, tmp_path, "comfort", *args)
    assert message in err and out == ""


def test_cli_controllers_match_the_ride_module():
    from magguide.cli import comfort as cli_comfort
    from magguide.ride.compare import CONTROLLERS

    assert tuple(cli_comfort.CONTROLLERS) == tuple(CONTROLLERS)


def test_simulate_a_load_case_with_the_comfort_controller(cli, tmp_path):
    """controller.method = "comfort": the load cases run its standstill behaviour."""
    cfg = tmp_path / "comfort.toml"
    cfg.write_text('[controller]\nmethod = "comfort"\n[controller.comfort]\nspeed = 5.0\n')
    code, out, _ = cli("simulate", "wall-impact", "--config", str(cfg), "--json")
    assert code == 0
    data = json.loads(out)
    assert data["touchdown"] is False and data["saturation"] is False
    code, out, _ = cli("simulate", "wall-impact", "--config", str(cfg))
    assert code == 0 and "wall-impact (comfort, digital 10 kHz" in out.replace("\n", " ")
