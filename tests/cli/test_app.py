"""What a user sees of the command line: units, help, version, completion, progress."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from importlib.metadata import version

import pytest
from rich.console import Console

import magguide
from magguide.cli.app import RunProgress

COMMANDS = [
    ["params"],
    ["linearize"],
    ["topology"],
    ["design"],
    ["simulate"],
    ["comfort"],
    ["sweep"],
    ["sweep-report"],
    ["report"],
    ["plot"],
    ["plot", "poles"],
    ["plot", "bode"],
    ["plot", "magnet"],
    ["export", "c"],  # the command groups' flags showed <bool>
    ["identify", "magnet"],
    ["identify", "coil"],
    [],
]


def help_text(cli, *command: str) -> str:
    """The help of ``command`` with the box drawing removed and whitespace collapsed, so
    that phrases wrapped over lines of the option table read as one."""
    code, out, _ = cli(*command, "--help")
    assert code == 0
    return " ".join(re.sub(r"[│╭╮╰╯─]", " ", out).split())


def test_params_table_keeps_the_units(cli):
    code, out, _ = cli("params")
    assert code == 0
    assert "meaning [unit]" in out
    for unit in ("[kg]", "[m]", "[m²]", "[Ω]", "[kg·m²]"):
        assert unit in out, unit


def test_design_table_keeps_units_and_every_digit_when_piped(cli):
    from magguide.control.design import design_controller

    code, out, _ = cli("design")
    assert code == 0
    assert "[rad/s]" in out and "k_q [V/m]" in out
    assert not re.search(r"\w…", out)  # no cell cut to a terminal width ("0.26 … ∞" is a range)
    gains = design_controller().gains
    for k in gains.ravel():
        assert repr(float(k)) in out  # full precision: the JSON's digits
    assert max(len(line) for line in out.splitlines()) > 80


@pytest.mark.parametrize(
    ("command", "phrases"),
    [
        (["comfort"], ["Rated speed [m/s], in (0, 10]", "(also rms [mg], jerk [m/s³])"]),
        (["report"], ["([travel], [rails])", "<digital|continuous>", "<png|svg>"]),
        (["design"], ["<paper|lqr|poles|comfort>", "[Hz]"]),
        (["simulate"], ["<digital|continuous>", "<ideal|realistic>", "<kalman|luenberger>"]),
        (["plot", "bode"], ["<paper|lqr|poles|comfort>"]),
        (["export", "c"], ["<paper|lqr|poles>", "<ideal|realistic>", "<digital|continuous>"]),
    ],
)
def test_help_shows_units_and_choices(cli, command, phrases):
    text = help_text(cli, *command)
    for phrase in phrases:
        assert phrase in text, phrase


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: " ".join(c) or "magguide")
def test_help_has_no_bool_metavar_no_rst_and_no_bare_str_choices(cli, command):
    text = help_text(cli, *command)
    assert "<bool>" not in text
    assert "``" not in text and ":func:" not in text and ":mod:" not in text
    assert "--help Show this message and exit." in text  # flags: no type column


def test_choice_metavars_match_the_library():
    """The values listed in --help are the ones the library accepts."""
    from magguide.cli import comfort as cli_comfort
    from magguide.control.design import METHODS
    from magguide.report.html import FigureFormat
    from magguide.ride.compare import SENSING
    from magguide.sim.simulation import CONTROLLERS

    texts = {
        "method": "<paper|lqr|poles|comfort>",
        "controller": "<digital|continuous>",
        "sensing": "<ideal|realistic>",
        "observer": "<kalman|luenberger>",
        "figures": "<png|svg>",
    }
    from typing import get_args

    library = {
        "method": METHODS,
        "controller": CONTROLLERS,
        "sensing": SENSING,
        "observer": cli_comfort.KINDS,
        "figures": get_args(FigureFormat),
    }
    for name, text in texts.items():
        assert text == "<" + "|".join(library[name]) + ">", name


def test_version(cli):
    code, out, _ = cli("--version")
    assert code == 0
    assert out.strip() == f"magguide {magguide.__version__}"
    assert magguide.__version__ == version("magguide")


@pytest.mark.parametrize(
    "group", [[], ["plot"], ["export"], ["identify"]], ids=lambda g: " ".join(g) or "magguide"
)
def test_a_group_without_command_prints_help_and_exits_0(cli, group):
    code, out, err = cli(*group)
    assert code == 0 and not err  # export, identify: exit 2 and an empty "error:" line
    assert f"Usage: magguide {' '.join(group)}".strip() in out and "Commands" in out


def _complete(words: str) -> list[str]:
    """Ask the installed console script for bash completions of ``words``."""
    env = {
        **os.environ,
        "_MAGGUIDE_COMPLETE": "complete_bash",
        "COMP_WORDS": words,
        "COMP_CWORD": str(len(words.split()) - 1),
    }
    script = os.path.join(os.path.dirname(sys.executable), "magguide")
    proc = subprocess.run([script], env=env, capture_output=True, text=True, check=True)
    return proc.stdout.split()


def test_shell_completion_of_commands_and_choices(cli):
    assert _complete("magguide sim") == ["simulate"]
    assert _complete("magguide design --method l") == ["lqr"]
    assert "--controller" in _complete("magguide simulate wall-impact --contr")
    text = help_text(cli)
    assert "--install-completion" in text and "--show-completion" in text


def _terminal() -> tuple[Console, io.StringIO]:
    out = io.StringIO()
    return Console(file=out, width=160, force_terminal=True), out


def test_run_progress_shows_cases_and_eta():
    console, out = _terminal()
    bar = RunProgress("comfort", after=0.0, console=console)
    bar.case("magnetic, ideal full state")
    bar(4.0, 16.0, case=0, n_cases=4)
    bar.case("roller guides")
    bar(0.0, 0.0, case=3, n_cases=4)
    bar.close()
    text = out.getvalue()
    assert "case 1 of 4: magnetic, ideal full state, 4.00 / 16.00 s" in text
    assert "case 4 of 4: roller guides" in text and "ETA" in text


def test_run_progress_waits_and_stays_off_a_pipe():
    console, out = _terminal()
    bar = RunProgress("simulating", after=60.0, console=console)
    bar(1.0, 2.0)
    bar.close()
    assert out.getvalue() == ""  # short runs show no bar
    piped = Console(file=io.StringIO(), force_terminal=False)
    bar = RunProgress("simulating", after=0.0, console=piped)
    bar(1.0, 2.0)
    bar.close()
    assert piped.file.getvalue() == ""


def test_compare_ride_reports_each_case_with_its_label():
    from magguide.ride import compare_ride

    labels, reports = [], []
    comparison = compare_ride(
        height=4.0,
        speed=1.0,
        seed=1,
        progress=labels.append,
        run_progress=lambda *a: reports.append(a),
    )
    assert labels == [c.label for c in comparison.cases]  # one name for each case
    n = len(comparison.cases)
    assert {r[1] for r in reports} == {n}
    assert [r[0] for r in reports] == sorted(r[0] for r in reports)  # in order
    assert {r[0] for r in reports} == set(range(n))
    for k in range(n - 1):  # every magnetic run reports its simulated time up to its end
        times = [(t, d) for c, _, t, d in reports if c == k]
        assert times[-1][0] == pytest.approx(times[-1][1])
        assert all(b[0] >= a[0] for a, b in zip(times, times[1:], strict=False))


def test_pairs_are_numbered_1_to_6_as_in_the_paper(cli):
    import json

    code, out, _ = cli("topology", "--json")
    assert code == 0
    pairs = [a["pair"] for a in json.loads(out)["actuators"]]
    assert sorted(set(pairs)) == [1, 2, 3, 4, 5, 6]
    code, out, _ = cli("topology")
    rows = [line.split("│") for line in out.splitlines() if "P1+x" in line or "P4-x" in line]
    assert [r[3].strip() for r in rows] == ["1", "4"]  # the x pairs of P1 and P4


def _commands():
    from typer.main import get_command

    from magguide.cli import app

    def walk(cmd, path):
        for name, sub in getattr(cmd, "commands", {}).items():
            if not getattr(sub, "commands", None):
                yield " ".join([*path, name]), sub
            yield from walk(sub, [*path, name])

    return dict(walk(get_command(app), []))


def test_which_commands_take_config():
    """As the README says: every command but sweep and sweep-report (a sweep's spec names
    its parameter file itself, ``config = ...`` in ``[sweep]``)."""
    taking = {
        name for name, cmd in _commands().items()
        if any("--config" in getattr(p, "opts", ()) for p in cmd.params)
    }  # fmt: skip
    assert set(_commands()) - taking == {"sweep", "sweep-report"}


def test_simulate_table_keeps_the_seconds(cli):
    code, out, _ = cli("simulate", "wall-impact", "--duration", "0.3")
    assert code == 0
    assert "t_peak [s] (in the run)" in out and "settling [s] (from t = 0.1 s)" in out
    assert "max |current|" in out and " A " in out
