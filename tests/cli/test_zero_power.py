"""``--zero-power`` and the power block on the command line; bad input exits 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_simulate_json_has_the_power_block(cli):
    code, out, _ = cli("simulate", "eccentric-load", "--zero-power", "--duration", "2.5",
                       "--json")  # fmt: skip
    assert code == 0
    data = json.loads(out)
    power = data["power"]
    assert {"holding", "mean", "peak", "energy", "amplifier_energy", "per_magnet"} <= set(power)
    assert power["holding"] < 1e-3 < power["peak"]
    assert power["energy"] == pytest.approx(data["coil_energy"])
    assert data["zero_power"]["limited"] is False
    code, out, _ = cli("simulate", "eccentric-load", "--duration", "2.5", "--json")
    paper = json.loads(out)
    assert "zero_power" not in paper
    assert paper["power"]["holding"] == pytest.approx(147.6, abs=0.2)


def test_design_reports_the_zero_power_statics(cli):
    code, out, _ = cli("design", "--zero-power", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["zero_power"] is True and data["mimo_stable"] is True
    assert data["design_loads"][0]["mass"] == 1000.0
    m = data["mimo_margins"]
    assert m["gain_lower"] < 1.0 and m["gain_upper"] is None  # continuous: no upper limit (∞)
    assert m["return_difference"] > 0.3
    st = data["zero_power_statics"]
    assert st["limits"]["max_mass"] == pytest.approx(739.14, abs=0.05)
    assert st["zero_power"]["holding_power"] < 1e-12 and st["zero_power"]["within_limit"]
    assert st["gap_integral"]["holding_power"] == pytest.approx(147.6, abs=0.1)
    code, out, _ = cli("design", "--zero-power", "--load", "1000,0.175,0.15")
    assert code == 0 and "pairs at limit" in out


def test_budget_flags_an_event(cli, tmp_path):
    cfg = tmp_path / "b.toml"
    cfg.write_text("[power]\nbudget = 100.0\n")
    code, out, _ = cli("simulate", "eccentric-load", "--config", cfg, "--duration",
                       "1.0", "--json")  # fmt: skip
    assert code == 0
    data = json.loads(out)
    assert data["power"]["over_budget"] is True and data["power"]["budget"] == 100.0
    assert any(e["kind"] == "power_budget" for e in data["events"])


def _flat_torsion(tmp_path) -> Path:
    from magguide import default_params
    from magguide.model.linear import dof_coefficients

    co = dof_coefficients(default_params(), "phi")
    cfg = tmp_path / "flat.toml"
    cfg.write_text(f"[torsion]\nstiffness = {co.c * co.lin.negative_stiffness!r}\n")
    return cfg


@pytest.mark.parametrize(
    ("args", "config", "needle"),
    [
        (["simulate", "wall-impact"], "[power]\nbudget = 0.0\n", "power.budget"),
        (["simulate", "wall-impact"], "[power]\nbudget = -3.0\n", "power.budget"),
        (["design", "--zero-power"], "[controller]\nzero_power_min_gap = 0.2e-3\n",
         "zero_power_min_gap"),
        (["design", "--zero-power"], None, "controller.zero_power: phi"),
        (["simulate", "eccentric-load", "--zero-power"], None, "controller.zero_power: phi"),
    ],
)  # fmt: skip
def test_bad_input_exits_2_with_one_line(cli, tmp_path, args, config, needle):
    if config is None:
        cfg = _flat_torsion(tmp_path)
    else:
        cfg = tmp_path / "c.toml"
        cfg.write_text(config)
    code, _, err = cli(*args, "--config", cfg)
    assert code == 2
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_example_zero_power_sweep_runs(cli, tmp_path):
    spec = tmp_path / "zp.toml"
    text = (EXAMPLES / "sweeps" / "zero-power-payload.toml").read_text()
    hold = (EXAMPLES / "scenarios" / "hold.toml").resolve()
    text = text.replace('"../scenarios/hold.toml"', f'"{hold}"')
    text = text.replace("[0.0, 200.0, 400.0, 630.0, 800.0, 1000.0]", "[630.0, 1000.0]")
    text = text.replace("[0.0, 0.06, 0.12, 0.18, 0.24, 0.30]", "[0.15]")
    spec.write_text(text)
    out = tmp_path / "sw"
    code, _, err = cli("sweep", spec, "--out", out, "--workers", "1", "--no-progress")
    assert code == 0, err
    from magguide.sweep.report import load_results

    r = load_results(out)
    zp = r.array("controller.zero_power") > 0.5
    mass = r.array("load.mass")
    power = r.array("power.holding")
    limited = r.array("offset_limited") > 0.5
    # 630 kg: zero-power holds it without current; the paper controller pays 148 W
    sel = mass == 630.0
    assert power[sel & zp][0] < 1e-6 and not limited[sel & zp][0]
    assert power[sel & ~zp][0] == pytest.approx(147.6, abs=0.5)
    # 1000 kg: beyond the limit, held at it with current — far less than the gap integral
    sel = (mass == 1000.0) & zp
    assert limited[sel][0] and 1.0 < power[sel][0] < 100.0
    code, _, _ = cli("sweep-report", out)
    assert code == 0 and (out / "figures" / "zero-power.png").stat().st_size > 10_000


def test_a_drawn_or_non_boolean_zero_power_is_refused(cli, tmp_path):
    for dim in ('{distribution = "uniform", low = 0.0, high = 1.0}', "[0.0, 0.5]"):
        spec = tmp_path / "s.toml"
        spec.write_text(f'[sweep]\ncases = 2\n[sweep.vary]\n"controller.zero_power" = {dim}\n')
        code, _, err = cli("sweep", spec, "--out", tmp_path / "o")
        assert code == 2 and "controller.zero_power" in err and err.count("\n") == 1
