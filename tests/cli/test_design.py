from __future__ import annotations

import json

import numpy as np
import pytest

from magguide.model.topology import COORDINATES

COORD_KEYS = {"open_loop_poles", "closed_loop_poles", "gains", "margins"}
MARGIN_KEYS = {"gain_margin", "phase_margin_deg", "gain_crossover", "phase_crossover"}


def test_design_json_shape_and_values(cli):
    code, out, _ = cli("design", "--json")
    assert code == 0
    data = json.loads(out)
    assert set(data) == {
        "method",
        "sample_rate",
        "coordinates",
        "mimo_closed_loop_poles",
        "mimo_stable",
        "mimo_slowest_pole",
    }
    assert data["method"] == "paper" and data["sample_rate"] is None
    assert list(data["coordinates"]) == list(COORDINATES)
    for c in data["coordinates"].values():
        assert set(c) == COORD_KEYS and set(c["margins"]) == MARGIN_KEYS
        assert len(c["gains"]) == 4 and len(c["closed_loop_poles"]) == 4
        assert all(len(p) == 2 for p in c["open_loop_poles"] + c["closed_loop_poles"])
    x = data["coordinates"]["x"]
    ol = sorted(p[0] for p in x["open_loop_poles"])
    assert ol == pytest.approx([-79.83144, -44.56559, 28.59984], rel=1e-6)
    cl = sorted(p[0] for p in x["closed_loop_poles"])
    assert cl == pytest.approx([-79.83144, (-79.83144 - 28.59984) / 2, -44.56559, -28.59984])
    assert data["mimo_stable"] is True and len(data["mimo_closed_loop_poles"]) == 30
    # the torsion's lightly damped pair; −5.77402 before the bias forces' tension stiffness
    # F0·b on φ (docs/model.md) entered the model
    assert data["mimo_slowest_pole"][0] == pytest.approx(-5.77334, rel=1e-5)


def test_design_json_digital_lqr_with_load(cli):
    code, out, _ = cli(
        "design",
        "--json",
        "--method",
        "lqr",
        "--sample-rate",
        "10000",
        "--delay",
        "--load",
        "630,0.2,0.15",
    )
    assert code == 0
    data = json.loads(out)
    assert data["method"] == "lqr" and data["sample_rate"] == 10000.0
    assert all(len(c["gains"]) == 5 for c in data["coordinates"].values())
    assert data["mimo_stable"] is True
    # 24 car + 6 integrators + 6 delayed outputs
    assert len(data["mimo_closed_loop_poles"]) == 36
    pm = [c["margins"]["phase_margin_deg"] for c in data["coordinates"].values()]
    assert min(pm) > 30


def test_design_poles_from_config(cli, tmp_path):
    cfg = tmp_path / "p.toml"
    lines = ["[controller]", 'method = "poles"', "[controller.poles]"]
    lines += [f"{c} = [-30, -45, [-55, 20], [-55, -20]]" for c in COORDINATES]
    cfg.write_text("\n".join(lines) + "\n")
    code, out, _ = cli("design", "--json", "--config", str(cfg))
    assert code == 0
    data = json.loads(out)
    assert data["method"] == "poles"
    cl = np.array([complex(*p) for p in data["coordinates"]["gamma"]["closed_loop_poles"]])
    assert sorted(cl.real) == pytest.approx([-55, -55, -45, -30])
    assert sorted(cl.imag) == pytest.approx([-20, 0, 0, 20], abs=1e-6)


def test_design_tables(cli):
    code, out, _ = cli("design")
    assert code == 0
    assert "closed-loop poles" in out and "MIMO check" in out and "stable" in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["--method", "hinf"], "method"),
        (["--delay"], "sample rate"),
        (["--sample-rate", "-5"], "sample_rate"),
        (["--load", "630"], "--load"),
        (["--method", "poles"], "controller.poles"),
    ],
)
def test_design_bad_input(cli, args, message):
    code, out, err = cli("design", *args)
    assert code == 2 and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and out == ""


def test_bad_pole_table_config(cli, tmp_path):
    cfg = tmp_path / "p.toml"
    lines = ["[controller.poles]"] + [f"{c} = [-30, -45, -55, -80]" for c in COORDINATES[1:]]
    lines.append("x = [-30, -45, [-55, 20], -80]")
    cfg.write_text("\n".join(lines) + "\n")
    code, _, err = cli("design", "--method", "poles", "--config", str(cfg))
    assert code == 2 and "conjugat" in err and "controller.poles.x" in err
    cfg.write_text("[controller.poles]\nz = [-30, -45, -55, -80]\n")
    code, _, err = cli("design", "--config", str(cfg))
    assert code == 2 and "unknown coordinate" in err


@pytest.mark.parametrize("kind", ["poles", "bode"])
def test_plots_written(cli, tmp_path, kind):
    path = tmp_path / f"{kind}.png"
    code, out, _ = cli("plot", kind, "-o", str(path), "--sample-rate", "10000")
    assert code == 0 and "wrote" in out
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000


def test_plot_bad_suffix_writes_nothing(cli, tmp_path):
    path = tmp_path / "poles.bmp"
    code, _, err = cli("plot", "poles", "-o", str(path))
    assert code == 2 and not path.exists()


# -- method comfort --------------------------------------------------------------------------


def test_comfort_design_json(cli):
    code, out, _ = cli("design", "--method", "comfort", "--speed", "5", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["method"] == "comfort" and data["speed"] == 5.0 and data["mimo_stable"] is True
    assert data["sample_rate"] == 1e4 and data["schedule_speed"] == 1.0
    assert list(data["coordinates"]) == list(COORDINATES)
    for c in data["coordinates"].values():
        assert {"closed_loop_poles", "standstill_poles", "gains", "margins",
                "standstill_margins", "modulus_margins", "cost"} <= set(c)  # fmt: skip
        assert all(p[0] < 0 for p in c["closed_loop_poles"] + c["standstill_poles"])
        assert min(c["modulus_margins"]) >= 0.5
    assert {(m["rho"], m["stable"]) for m in data["mimo_checks"]} == {
        (0.0, True),
        (0.5, True),
        (1.0, True),
    }
    assert data["controller"] == {"states": 24, "inputs": 39, "outputs": 6}


def test_comfort_design_tables(cli):
    code, out, _ = cli("design", "--method", "comfort", "--speed", "8")
    assert code == 0
    assert "Comfort design for 8 m/s" in out and "MIMO check on the full car" in out
    assert "UNSTABLE" not in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--method", "comfort", "--speed", "12"], "outside the comfort schedule"),
        (["--method", "comfort", "--speed", "0"], "outside the comfort schedule"),
        (["--method", "comfort", "--weight", "0"], "controller.comfort.weight"),
        (["--method", "comfort", "--weight", "1e6"], "controller.comfort.weight"),
        (["--method", "comfort", "--no-delay"], "--no-delay"),
        (["--speed", "5"], "--method comfort only"),
        (["--method", "psychic"], "method"),
    ],
)
def test_comfort_design_bad_input(cli, args, message):
    code, out, err = cli("design", *args)
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ("[sensors.accelerometers]\nnoise_density = -2.5e-4\n", "noise_density"),
        (
            "[sensors.accelerometers]\npoints = [[0.0, 0.0, 3.0]]\naxes = [[1.0, 0.0, 0.0]]\n",
            "off the car",
        ),
        ("[controller.comfort]\nweight = -1.0\n", "controller.comfort.weight"),
        ("[controller.comfort]\nspeed = 11.0\n", "controller.comfort.speed"),
    ],
)
def test_comfort_config_bad_input(cli, tmp_path, toml, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(toml)
    code, _, err = cli("design", "--method", "comfort", "--config", str(cfg))
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_plots_refuse_the_comfort_design(cli, tmp_path):
    code, _, err = cli("plot", "poles", "-m", "comfort", "-o", str(tmp_path / "p.png"))
    assert code == 2 and "comfort" in err
