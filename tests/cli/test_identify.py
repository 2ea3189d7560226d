from __future__ import annotations

import json

import numpy as np
import pytest

from magguide import default_params, load_params
from magguide.identify.coil import response
from magguide.model.magnet import HybridMagnet

KEYS = {"parameters", "fixed", "not_identifiable", "rms_residual", "n_points"}


def write_csv(path, header, *columns):
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="")
    return path


@pytest.fixture
def force_map(tmp_path):
    p = default_params().with_overrides({"magnet": {"pole_area": 1.05e-3}})
    mag = HybridMagnet.from_params(p)
    G, I = np.meshgrid(np.linspace(1.5e-3, 4.5e-3, 6), np.linspace(-20, 20, 7))
    g, i = G.ravel(), I.ravel()
    F = mag.force(g, 200 * i) + 0.3 * np.random.default_rng(0).standard_normal(g.size)
    return write_csv(tmp_path / "map.csv", "gap [m],current [A],force [N]", g, i, F)


@pytest.fixture
def step(tmp_path):
    t = np.arange(400) * 1e-4
    u = np.where(t >= 3e-3, 4.0, 0.0)
    i = response(0.34, 3.3e-3, 0.0, t, u) + 0.01 * np.random.default_rng(1).standard_normal(t.size)
    gap = np.full(t.size, 3e-3)
    return write_csv(tmp_path / "step.csv", "time,voltage,current,gap", t, u, i, gap)


def identify_json(cli, kind, path, frag):
    """``magguide identify <kind> <path> --json --toml-out <frag>``: exit 0, the JSON keys."""
    code, out, _ = cli("identify", kind, str(path), "--json", "--toml-out", str(frag))
    assert code == 0
    data = json.loads(out)
    assert set(data) == KEYS
    return data


def test_identify_magnet_json_and_a_fragment_every_command_accepts(cli, tmp_path, force_map):
    frag = tmp_path / "fitted.toml"
    data = identify_json(cli, "magnet", force_map, frag)
    assert data["n_points"] == 42
    area = data["parameters"]["magnet.pole_area"]
    assert set(area) == {"value", "std", "unit"} and area["unit"] == "m²"
    assert abs(area["value"] - 1.05e-3) < 4 * area["std"]
    assert "magnet.height" in data["fixed"] and data["not_identifiable"] == []
    assert load_params(frag).magnet.pole_area == area["value"]
    for command in (
        ["params"],
        ["linearize"],
        ["design"],
        ["export", "c", "--out", str(tmp_path)],
    ):
        code, _, err = cli(*command, "--config", str(frag))
        assert code == 0, (command, err)


def test_identify_magnet_table_names_what_cannot_be_fitted(cli, force_map):
    code, out, _ = cli("identify", "magnet", str(force_map), "--fit", "magnet.coercivity",
        "--fit", "magnet.height",
    )  # fmt: skip
    assert code == 0
    assert "not identifiable" in out and "product" in out


def test_identify_coil(cli, tmp_path, step):
    frag = tmp_path / "coil.toml"
    data = identify_json(cli, "coil", step, frag)
    assert data["n_points"] == 400
    r = data["parameters"]["coil.resistance"]
    assert abs(r["value"] - 0.34) < 4 * r["std"] and r["unit"] == "Ω"
    assert data["parameters"]["inductance"]["unit"] == "H"
    assert load_params(frag).coil.resistance == r["value"]
    code, out, _ = cli("identify", "coil", str(step))
    assert code == 0 and "magnet model gives" in out


@pytest.mark.parametrize(
    ("command", "text", "message"),
    [
        ("magnet", "gap,current\n0.003,1\n", "missing column(s) 'force'"),
        ("magnet", "gap,current,force\n0.003,1,nan\n", "not a finite number"),
        ("magnet", "gap,current,force\n0.003,1,400\n0.004,1,300\n", "2 data point(s)"),
        (  # all-zero forces: a RuntimeWarning and "inf %" of the rms force, exit 0
            "magnet",
            "gap,current,force\n0.002,0,0\n0.003,0,0\n0.004,0,0\n0.003,5,0\n0.003,-5,0\n",
            "column 'force' is 0 N in every row",
        ),
        ("coil", "time,voltage,current,gap\n0,1,0,0.003\n0,1,0.1,0.003\n", "increase strictly"),
        ("coil", "time,current,gap\n0,0,0.003\n", "missing column(s) 'voltage'"),
    ],
)
def test_identify_bad_input_one_line_exit_2(cli, tmp_path, command, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code, _, err = cli("identify", command, str(path))
    assert code == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_identify_refuses_a_fragment_outside_the_allowed_ranges(cli, tmp_path):
    """A remanence fitted above 2 T (here: data of an impossible magnet) is not written."""
    p = default_params()
    mag = HybridMagnet(p.magnet.pole_area, 2.6, 2.2e6, 5e-3, 200, 0.32)
    G, I = np.meshgrid(np.linspace(1.5e-3, 4.5e-3, 6), np.linspace(-20, 20, 7))
    g, i = G.ravel(), I.ravel()
    path = write_csv(tmp_path / "map.csv", "gap,current,force", g, i, mag.force(g, 200 * i))
    frag = tmp_path / "f.toml"
    code, _, err = cli("identify", "magnet", str(path), "--toml-out", str(frag))
    assert code == 2 and "magnet.remanence" in err and not frag.exists()
