"""Bad input, class by class (issue 15): each is refused with one line and exit code 2, or
accepted with finite results; never a traceback, never a lost file. The sweep classes
(7–10) are in tests/sweep/test_hardening.py, the property-based battery in
tests/test_properties.py."""

from __future__ import annotations

import math
import os
import stat

import numpy as np
import pytest

import magguide
from magguide.errors import ArgumentTypeError, ConfigError, DesignError
from magguide.params import load_params, params_from_dict
from magguide.sim.scenarios import ForceSpec, LoadSpec, Scenario, load_scenario


def refused(cli, *args, expect: str = "") -> str:
    """Exit code 2, one line on stderr starting with 'error:', no traceback."""
    code, _, err = cli(*args)
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err and expect in lines[0], err
    return lines[0]


# -- 1: unreadable files ---------------------------------------------------------------------


@pytest.fixture
def unreadable(tmp_path):
    """A folder, a binary file, a Latin-1 file and (unless root) a file without permission."""
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    binary = tmp_path / "binary.toml"
    binary.write_bytes(bytes(range(256)))
    latin = tmp_path / "latin.toml"
    latin.write_bytes("[car]\n# Gewicht in kg, geprüft\nmass = 900.0\n".encode("latin-1"))
    paths = {"folder": folder, "binary": binary, "latin-1": latin}
    locked = tmp_path / "locked.toml"
    locked.write_text("[car]\n")
    locked.chmod(0)
    if not os.access(locked, os.R_OK):  # root reads anything
        paths["permission"] = locked
    return paths


def test_class01_unreadable_config_and_scenario_files(cli, unreadable):
    for kind, path in unreadable.items():
        line = refused(cli, "params", "--config", path)
        assert str(path) in line, kind
        refused(cli, "simulate", path, "--duration", "0.01")
        with pytest.raises(ConfigError):
            load_params(path)
        with pytest.raises(ConfigError):
            load_scenario(path)


def test_class01_permission_and_other_io_errors_are_one_line(monkeypatch, tmp_path):
    """Permission denied (also for root, by simulation) and any other I/O error."""
    from pathlib import Path

    path = tmp_path / "c.toml"
    path.write_text("[car]\n")
    for exc, expect in (
        (PermissionError(13, "denied"), "permission denied"),
        (OSError(5, "I/O error"), "I/O error"),
    ):

        def refuse(self, *args, exc=exc, **kwargs):
            raise exc

        monkeypatch.setattr(Path, "open", refuse)  # read_bytes reads through Path.open
        with pytest.raises(ConfigError, match=expect) as info:
            load_params(path)
        assert "\n" not in str(info.value)
        monkeypatch.undo()


def test_class01_unreadable_force_tables(cli, tmp_path):
    (tmp_path / "binary.csv").write_bytes(b"\x00\xff\xfe" * 50)
    (tmp_path / "dir.csv").mkdir()
    for table, expect in (("binary.csv", "UTF-8"), ("dir.csv", "folder"), ("", "path")):
        case = tmp_path / f"case-{table or 'empty'}.toml"
        case.write_text(
            f'[scenario]\n[[scenario.force]]\nprofile = "table"\ntable = "{table}"\n'
            "point = [0, 0, 0]\ndirection = [1, 0, 0]\n"
        )
        refused(cli, "simulate", case, expect=expect)


# -- 2: NaN, inf and bool ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("section", "key", "value"),
    [
        ("car", "center_of_gravity", [math.nan, 0.0, 0.0]),
        ("car", "center_of_gravity", [math.inf, 0.0, 0.0]),
        ("torsion", "stiffness", math.inf),
        ("rails", "joint_offset", math.nan),
        ("sensors", "gap_noise_rms", math.inf),
        ("motor", "phases", [0.0, math.nan]),
        ("comfort", "passenger_point", [math.nan, 0.0, 0.0]),
        ("car", "mass", True),
        ("coil", "turns", True),
        ("travel", "direction", True),
        ("controller", "integrator_pole", math.nan),
    ],
)
def test_class02_nan_inf_and_bool_are_refused_naming_the_field(section, key, value):
    with pytest.raises(ConfigError) as info:
        params_from_dict({section: {key: value}})
    text = str(info.value)
    assert text.startswith(f"{section}.{key}") and "\n" not in text


def test_class02_a_bool_option_still_takes_a_bool():
    assert (
        params_from_dict({"rails": {"enforce_tolerance": False}}).rails.enforce_tolerance is False
    )


def test_class02_cli_numbers_are_finite(cli):
    refused(cli, "design", "--load", "630,nan,0", expect="finite")
    refused(cli, "design", "--load", "630,inf,0,0", expect="finite")
    refused(cli, "design", "--sample-rate", "nan")
    refused(cli, "simulate", "wall-impact", "--duration", "inf", expect="--duration")
    refused(cli, "comfort", "--speed", "nan", expect="travel.speed")
    with pytest.raises(ConfigError, match="finite"):
        magguide.Load(math.inf, (0.0, 0.0, 0.0))


# -- 3: scenario values that crash or are absurd ----------------------------------------------


@pytest.mark.parametrize(
    ("entry", "expect"),
    [
        (
            "[[scenario.force]]\nmagnitude = 1\npoint = [0,0,0]\ndirection = [1,0,0]\nstart = 1e305",
            "start",
        ),
        ("duration = 1e308", "duration"),
        ("[[scenario.load]]\nmass = 10\nposition = 5", "position"),
        ("[[scenario.load]]\nmass = 10\nfloor_fraction = 5", "floor_fraction"),
        ("[[scenario.force]]\nmagnitude = 1\npoint = 5\ndirection = [1,0,0]", "point"),
        (
            "[[scenario.force]]\nmagnitude = 1\npoint = [9,0,0]\ndirection = [1,0,0]",
            "outside the car",
        ),
        ("[[scenario.load]]\nmass = 10\nposition = [0.1, 3.0]", "off the floor"),
        ("[[scenario.load]]\nmass = 10\nposition = [0.1, 0.0, 7.0]", "outside the car"),
        ("[[scenario.load]]\nmass = 1e9\nposition = [0.1, 0.0]", "mass"),
        (
            "[[scenario.force]]\nmagnitude = 1e300\npoint = [0,0,0]\ndirection = [1,0,0]",
            "magnitude",
        ),
    ],
)
def test_class03_scenario_values_are_refused_naming_the_field(cli, tmp_path, entry, expect):
    path = tmp_path / "case.toml"
    path.write_text(f"[scenario]\n{entry}\n")
    refused(cli, "simulate", path, "--duration", "0.01", expect=expect)


def test_class03_the_car_geometry_decides_what_is_outside(params):
    wide = params.with_overrides({"geometry": {"car_width": 4.0}})
    sc = Scenario("s", 0.1, forces=(ForceSpec((1.5, 0.0, 0.0), (1, 0, 0), 10.0),))
    with pytest.raises(ConfigError, match="outside the car"):
        sc.resolve(params)
    assert sc.resolve(wide).scenario is sc
    with pytest.raises(ConfigError, match="off the floor"):
        LoadSpec(10.0, position=(0.0, 0.7)).resolve(params.geometry)


# -- 4: duration and memory -----------------------------------------------------------------


def test_class04_runs_that_cannot_fit_in_memory_are_refused_before_allocating(cli):
    line = refused(cli, "simulate", "wall-impact", "--duration", "1e5", expect="memory")
    assert "output rows" in line and "simulation.output_rate" in line
    line = refused(cli, "comfort", "--speed", "0.01", "--height", "500", expect="memory")
    assert "travel.height" in line


def test_class04_the_estimate_counts_the_rows_kept():
    from magguide.validation import check_run_memory, rows_memory

    assert rows_memory(1000, 97) == 1000 * 97 * 8 * 3
    check_run_memory(1000, 97, "a short run")  # fits
    with pytest.raises(ConfigError, match="2e\\+15 output rows"):
        check_run_memory(2 * 10**15, 97, "a long run")


def test_class04_long_runs_warn_with_the_estimated_computing_time():
    from magguide.errors import MagGuideWarning
    from magguide.validation import warn_long_run

    with pytest.warns(MagGuideWarning, match="about 2.5 h of computing"):
        warn_long_run(10**10, "simulating 1e6 s")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", MagGuideWarning)
        assert warn_long_run(10**4, "a short run") < 1.0


# -- 5: never lose a user's file; the umask ---------------------------------------------------


def test_class05_out_never_replaces_a_users_file_or_folder(cli, tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    refused(cli, "simulate", "wall-impact", "--duration", "0.01", "--out", precious)
    assert precious.read_text() == "keep me"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me too")
    refused(cli, "simulate", "wall-impact", "--duration", "0.01", "--out", mine)
    refused(cli, "comfort", "--height", "5", "--out", mine, expect="did not write")
    assert (mine / "thesis.tex").read_text() == "keep me too"


def test_class05_output_folders_follow_the_umask(cli, tmp_path):
    old = os.umask(0o022)
    try:
        code, _, _ = cli("simulate", "wall-impact", "--duration", "0.01", "--out", tmp_path / "o")
    finally:
        os.umask(old)
    assert code == 0
    assert stat.S_IMODE((tmp_path / "o").stat().st_mode) == 0o755


# -- 6: figure outputs ------------------------------------------------------------------------


def test_class06_plot_outputs_that_cannot_be_written(cli, tmp_path):
    folder = tmp_path / "d.png"
    folder.mkdir()
    refused(cli, "plot", "magnet", "-o", folder, expect="folder")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    refused(cli, "plot", "magnet", "-o", blocker / "x.png", expect="is a file")
    refused(cli, "plot", "poles", "-o", "/proc/magguide/x.png")
    refused(cli, "plot", "bode", "-o", tmp_path / "x.gif", expect="suffix")


# -- 11: the Python API checks its argument types ----------------------------------------------


@pytest.mark.parametrize(
    ("call", "kwargs"),
    [
        (magguide.simulate, {"scenario": "wall-impact", "params": "x"}),
        (magguide.simulate, {"scenario": "wall-impact", "params": {"car": {}}}),
        (magguide.simulate, {"scenario": "wall-impact", "params": 5}),
        (magguide.simulate, {"scenario": 5}),
        (magguide.simulate, {"scenario": "wall-impact", "duration": "long"}),
        (magguide.design_controller, {"params": "x"}),
        (magguide.design_controller, {"sample_rate": "fast"}),
        (magguide.design_controller, {"loads": [5]}),
        (magguide.load_params, {"path": 5}),
        (magguide.linearize, {"params": 3}),
        (magguide.default_topology, {"geometry": "b"}),
        (magguide.mass_matrix, {"params": None, "loads": [1.0]}),
        (magguide.run_sweep, {"spec": "x", "out": "o"}),
    ],
)
def test_class11_wrong_argument_types_raise_magguide_errors(call, kwargs):
    with pytest.raises(ArgumentTypeError) as info:
        call(**kwargs)
    assert isinstance(info.value, TypeError) and "\n" not in str(info.value)


# -- 12: messages ------------------------------------------------------------------------------


def test_class12_too_low_a_sample_rate_says_what_rate_the_design_needs(cli):
    line = refused(cli, "design", "--sample-rate", "1", expect="too low")
    assert "needs at least 39.2 Hz" in line and "requested" not in line
    with pytest.raises(DesignError, match="needs at least"):
        magguide.design_controller(sample_rate=30.0, method="lqr")
    assert magguide.design_controller(sample_rate=40.0).sample_rate == 40.0


def test_class12_no_type_paths_and_capped_echo(cli, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[car]\ninertia = [1.0, 2.0]\n")
    line = refused(cli, "params", "--config", cfg, expect="car.inertia")
    assert "tuple[" not in line and "too few values" in line
    cfg.write_text("[car]\ninertia = [" + ", ".join(["1.0"] * 200_000) + "]\n")
    line = refused(cli, "params", "--config", cfg, expect="car.inertia")
    assert len(line) < 400 and "200000 items" in line and "at most 100000" in line
    with pytest.raises(ConfigError) as info:  # the 10⁶ values: a 5-MB line before
        params_from_dict({"car": {"inertia": [1.0] * 10**6}})
    assert len(str(info.value)) < 400 and "1000000 items" in str(info.value)


def test_class12_usage_errors_take_one_line(cli):
    refused(cli, "design", "--no-such-flag", expect="--help")
    refused(cli, "no-such-command")
    refused(cli, "simulate")
    refused(cli, "design", "--sample-rate", "abc")


def test_accepted_edge_values_run_with_finite_results(cli, tmp_path):
    """At the edge of the allowed ranges the run is accepted and its numbers are finite."""
    case = tmp_path / "edge.toml"
    case.write_text(
        "[scenario]\nduration = 0.05\n[[scenario.force]]\nmagnitude = 1e6\nprofile = 'step'\n"
        "point = [0.7, 0.65, 1.4]\ndirection = [1, 1, 0]\n"
    )
    code, out, err = cli("simulate", case, "--json")
    assert code in (0, 1) and "Traceback" not in err  # 1: stopped (a gap closed), outputs kept
    import json

    data = json.loads(out)
    assert all(np.isfinite(v) for v in (data["min_gap"], data["max_current"]))


def test_check_memory_reads_again_unless_far_below_a_recent_reading(monkeypatch):
    """A small request after a recent reading is not read again; a larger one, or one after
    the reading changed hands (a patched available_memory), is, and is refused by it."""
    from magguide import validation

    reads = []

    def fake():
        reads.append(1)
        return 1000 * 2**20

    monkeypatch.setattr(validation, "available_memory", fake)
    validation.check_memory(2**20, "a", "b")  # a new source: read
    validation.check_memory(2**20, "a", "b")  # 1 MiB ≤ 1 % of 1000 MiB a moment ago
    assert len(reads) == 1
    validation.check_memory(100 * 2**20, "a", "b")  # above 1 %: read again, fits
    assert len(reads) == 2
    with pytest.raises(ConfigError, match="would need about 600 MiB"):
        validation.check_memory(600 * 2**20, "a", "b")
    monkeypatch.setattr(validation, "available_memory", lambda: 2**20)
    with pytest.raises(ConfigError):
        validation.check_memory(2**20, "a", "b")  # another source: read, refused


# -- 13: found by fuzzing the command line ---------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ('outputs = ["min_gap", "min_gap"]\n', "outputs: metric 'min_gap' is given twice"),
        ('[sweep.vary."car.mass"]\nvalues = [nan]\n', "values[0] = nan: Input should be a finite"),
        ('[sweep.vary."car.mass"]\nvalues = [1.0, "a"]\n', "values[1] = 'a': Input should be a"),
        ('[sweep.vary."coil.turns"]\nvalues = [200.5]\n', "integer parameter takes whole-number"),
        (
            'cases = 2\n[sweep.vary."coil.turns"]\ndistribution = "uniform"\nlow = 190\nhigh = 210\n',
            "integer parameter takes whole-number",
        ),
        ("[sweep.controller]\nsample_rate = 1e300\n", "controller.sample_rate = 1e+300"),
        ("[sweep.load]\nmass = 1e30\n", "load.mass = 1e+30"),  # every case failed
    ],
)
def test_class13_sweep_specs_refused_before_any_case(cli, tmp_path, text, expect):
    # duplicate outputs ran and then crashed with a pyarrow traceback; a number grid's bad
    # value said "should be a valid boolean"; an integer key drawn from a distribution or
    # on fractions failed every case; a huge sample rate failed without naming it
    spec = tmp_path / "s.toml"
    spec.write_text("[sweep]\nduration = 0.05\n" + text)
    line = refused(cli, "sweep", spec, "--out", tmp_path / "o", "--workers", "1", expect=expect)
    assert "boolean" not in line.replace("true/false for a boolean key", "")
    assert not (tmp_path / "o").exists()


def test_class13_integer_keys_on_whole_numbers_and_boolean_grids_still_parse():
    from magguide.sweep import sweep_from_dict

    spec = sweep_from_dict({"vary": {"coil.turns": {"start": 100, "stop": 200, "num": 3}}})
    assert spec.vary["coil.turns"].points.tolist() == [100.0, 150.0, 200.0]
    grid = sweep_from_dict({"vary": {"controller.zero_power": [False, True]}}).vary
    assert grid["controller.zero_power"].values == (False, True)


def test_class13_design_sample_rate_names_its_range(cli):
    refused(cli, "design", "--sample-rate", "1e300", expect="sample_rate = 1e+300: must be > 0")
    code, _, err = cli("design", "--sample-rate", "1e7")
    assert code == 0, err


def test_class13_export_out_that_is_a_file_is_refused(cli, tmp_path):
    f = tmp_path / "f"
    f.write_text("mine\n")
    refused(cli, "export", "c", "--out", f, expect="exists and is not a folder")
    refused(cli, "export", "c", "--out", f / "sub", expect="is a file, not a folder")
    assert f.read_text() == "mine\n"
    d = tmp_path / "d"
    (d / "magguide_ctrl.c").mkdir(parents=True)
    refused(cli, "export", "c", "--out", d, expect="magguide_ctrl.c is a folder")
    assert sorted(p.name for p in d.iterdir()) == ["magguide_ctrl.c"]  # nothing half-written


@pytest.mark.parametrize("address", ["not a url", "tcp://x", "tcp://host:abc", "tcp://h:70000"])
def test_class13_scheduler_without_host_and_port_is_refused_at_once(cli, tmp_path, address):
    # dask's client timed out on them after 5 s and printed a traceback at exit
    import time

    spec = tmp_path / "s.toml"
    spec.write_text("[sweep]\nduration = 0.05\n")
    t0 = time.perf_counter()
    refused(cli, "sweep", spec, "--scheduler", address, "--out", tmp_path / "o",
            expect="needs a host and a port in 1 … 65535")  # fmt: skip
    assert time.perf_counter() - t0 < 3 and not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("section", "text", "expect", "touchdown"),
    [
        ("[controller]", 'zero_power = "no"', "controller.zero_power = 'no': must be true or",
         '"no"'),
        ("[rails]", 'enforce_tolerance = "off"', "rails.enforce_tolerance = 'off'", '"no"'),
        ("[controller.comfort]", 'feedforward = "yes"', "controller.comfort.feedforward", '"no"'),
        ("[controller]", "zero_power = 1", "controller.zero_power = 1: must be true or false",
         "0"),
        ("[rails]", "enforce_tolerance = 0", "rails.enforce_tolerance = 0: must be true or", "0"),
        ("[controller.comfort]", "feedforward = 1.0", "controller.comfort.feedforward = 1.0",
         "0"),
    ],
)  # fmt: skip
def test_class13_a_string_or_a_number_is_not_a_boolean(
    cli, tmp_path, section, text, expect, touchdown
):
    # pydantic read "no", "off" and 0 as false, "yes" and 1 as true: a quoted word or a
    # number was a setting
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"{section}\n{text}\n")
    refused(cli, "params", "--config", cfg, expect=expect)
    spec = tmp_path / "s.toml"
    spec.write_text(f"[sweep]\n[sweep.failure]\ntouchdown = {touchdown}\n")
    refused(cli, "sweep", spec, "--out", tmp_path / "o", expect=f"failure.touchdown = {touchdown}"
            .replace('"', "'"))  # fmt: skip
    assert not (tmp_path / "o").exists()
    cfg.write_text(f"{section}\n{text.split('=')[0]}= true\n")  # a TOML boolean is taken
    assert cli("params", "--config", cfg)[0] == 0


def test_class13_report_under_a_file_is_refused_before_the_run(cli, tmp_path, monkeypatch):
    # was found only at the write, after the simulation: "cannot write (File exists)"
    import magguide.sim.simulation as simulation

    def no_run(*args, **kwargs):
        raise AssertionError("simulated although the report could not be written")

    monkeypatch.setattr(simulation, "simulate", no_run)
    f = tmp_path / "f"
    f.write_text("mine\n")
    refused(cli, "report", "wall-impact", "--output", f / "r.html", expect="is a file, not a")
    assert f.read_text() == "mine\n"


def test_class13_a_swept_boolean_reaches_the_parameters_as_a_boolean():
    # the sweep's grid holds 0.0 and 1.0; the parameters take only true or false
    from magguide import default_params
    from magguide.sweep.cases import Case

    case = Case(0, {"controller.zero_power": 1.0, "car.mass": 900.0})
    over = case.param_overrides()
    assert over == {"controller": {"zero_power": True}, "car": {"mass": 900.0}}
    assert over["controller"]["zero_power"] is True  # not 1.0, which equals True
    assert case.params(default_params()).controller.zero_power is True


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ('[car]\nmass = "900"\n', "car.mass = '900': must be a number, not a string"),
        ('[coil]\nturns = "200"\n', "coil.turns = '200': must be a number, not a string"),
        ('[power]\nbudget = "100"\n', "power.budget = '100': must be a number"),
    ],
)
def test_class13_a_string_is_not_a_number(cli, tmp_path, text, expect):
    # pydantic read "900" as 900 kg; a quoted number is a TOML string (words were refused)
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    refused(cli, "params", "--config", cfg, expect=expect)
    cfg.write_text('[controller]\nintegrator_pole = "geometric"\n')  # text fields still take text
    assert cli("params", "--config", cfg)[0] == 0


@pytest.mark.parametrize("out", ["", ".", ".."])
def test_class13_out_that_is_the_working_folder_is_refused_before_the_run(
    cli, tmp_path, monkeypatch, out
):
    # was found at the swap, after the simulation: "cannot write: Device or resource busy"
    import magguide.sim.simulation as simulation

    def no_run(*args, **kwargs):
        raise AssertionError("simulated although --out cannot be replaced")

    monkeypatch.setattr(simulation, "simulate", no_run)
    (tmp_path / "empty").mkdir()
    monkeypatch.chdir(tmp_path / "empty")
    refused(cli, "simulate", "wall-impact", "--out", out, expect="is the working folder")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_class13_an_endless_input_file_is_refused(cli):
    # was read to the end: a MemoryError traceback (or all of the memory)
    refused(cli, "params", "--config", "/dev/zero", expect="larger than 64 MiB")
    refused(cli, "identify", "magnet", "/dev/zero", expect="larger than 64 MiB")  # CSV reader


def test_class13_a_configuration_with_a_byte_order_mark_reads_as_without(tmp_path):
    # it was refused as "Invalid statement (at line 1, column 1)"
    from magguide import load_params

    text = "[car]\nmass = 900.0\n"
    plain, bom = tmp_path / "plain.toml", tmp_path / "bom.toml"
    plain.write_text(text, encoding="utf-8")
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_params(bom) == load_params(plain)
    assert load_params(bom).car.mass == 900.0
