from __future__ import annotations

import json
import subprocess
import sys

import pytest

from magguide.cli import main


def test_linearize_json(cli):
    code, out, _ = cli("linearize", "--json")
    assert code == 0
    data = json.loads(out)
    assert set(data) == {"F0", "F_theta", "F_delta", "Phi0", "Phi_theta", "Phi_delta", "L"}
    assert data["F0"] == pytest.approx(449.5, rel=1e-3)
    assert data["F_theta"] == pytest.approx(0.0999, rel=1e-3)
    assert data["F_delta"] == pytest.approx(-1.195e5, rel=1e-3)
    assert data["L"] == pytest.approx(3.34e-3, rel=1e-3)


def test_linearize_table(cli):
    code, out, _ = cli("linearize")
    assert code == 0 and "F_theta" in out


def test_params_json_and_config(cli, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[car]\nmass = 1100.0\n")
    code, out, _ = cli("params", "--json", "--config", str(cfg))
    assert code == 0
    assert json.loads(out)["car"]["mass"] == 1100.0
    code, out, _ = cli("params")
    assert code == 0 and "magnet.pole_area" in out


def test_topology_json(cli):
    code, out, _ = cli("topology", "--json")
    data = json.loads(out)
    assert code == 0
    assert len(data["actuators"]) == 12
    assert data["c"] == pytest.approx([4, 2, 3.92, 7.84, 1.69, 0.4225])
    assert len(data["J"]) == 6


def test_plot_magnet(cli, tmp_path):
    out_file = tmp_path / "magnet.png"
    code, _, _ = cli("plot", "magnet", "-o", str(out_file))
    assert code == 0
    assert out_file.stat().st_size > 10_000
    assert out_file.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("toml", "field"),
    [
        ("[magnet]\npole_area = -1.0", "magnet.pole_area"),
        ("[coil]\nturns = 0", "coil.turns"),
        ("[coil]\nresistance = 0", "coil.resistance"),
        ("[car]\nmass = -900", "car.mass"),
        ("[car]\ninertia = [696, -1, 255]", "car.inertia"),
        ("[gap]\nnominal = 0.07", "gap.nominal"),
        ("[gap]\nbackup = 0.004", "gap.backup"),
        ("[magnet]\nremanence = -1.0", "magnet.remanence"),
        ("[magnet]\ncoercivity = 0", "magnet.coercivity"),
        ("[car]\nmasss = 1", "car.masss"),
        ("[coil]\nturns = 'x'", "coil.turns"),
    ],
)
def test_bad_config_exits_nonzero_one_line_no_traceback(tmp_path, toml, field):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(toml)
    proc = subprocess.run(
        [sys.executable, "-m", "magguide", "linearize", "--config", str(cfg)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert field in lines[0]
    assert proc.stdout == ""


def test_bad_figure_suffix(cli, tmp_path):
    code, _, err = cli("plot", "magnet", "-o", str(tmp_path / "x.gif"))
    assert code == 2 and "suffix" in err
    assert not (tmp_path / "x.gif").exists()


def test_cli_starts_without_loading_heavy_libraries():
    # `magguide --help` and `magguide linearize` must not pay for python-control, numba, dask
    code = (
        "import sys, magguide.cli; "
        "print(sorted(m for m in ('control', 'numba', 'distributed') if m in sys.modules))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_exit_code_of_typer_exit_is_returned():
    import typer

    from magguide.cli import app

    @app.command("_exit-probe", hidden=True)
    def _probe() -> None:
        raise typer.Exit(130)

    try:
        assert main(["_exit-probe"]) == 130
    finally:
        app.registered_commands[:] = [
            c for c in app.registered_commands if c.name != "_exit-probe"
        ]
