"""CLI: magguide sweep / sweep-report."""

from __future__ import annotations

import json


def test_bad_spec_exits_2_with_one_line_and_writes_nothing(cli, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ncases = 3\n[sweep.vary."car.mas"]\nvalues = [1.0]\n')
    code, out, err = cli("sweep", spec, "--out", tmp_path / "out")
    assert code == 2
    assert err.strip().count("\n") == 0
    assert 'vary."car.mas": unknown key in [car]' in err
    assert not (tmp_path / "out").exists()


def test_missing_spec_and_not_a_sweep_folder(cli, tmp_path):
    code, _, err = cli("sweep", tmp_path / "nope.toml")
    assert code == 2 and "not found" in err
    code, _, err = cli("sweep-report", tmp_path)
    assert code == 2 and "not a sweep folder" in err


def test_report_options_are_checked(cli, tmp_path):
    from magguide.sweep import SweepSpec, run_sweep

    spec = SweepSpec.model_validate(
        {"outputs": ["slowest_pole", "stable"], "vary": {"car.mass": [800.0, 900.0]}}
    )

    def toy(case):
        return {"slowest_pole": -1e4 / case.values["car.mass"], "stable": True}

    run_sweep(spec, tmp_path, workers=1, evaluator=toy, progress=False)
    code, _, err = cli("sweep-report", tmp_path, "--x", "car.masss")
    assert code == 2 and "--x car.masss: not a varied key" in err
    code, _, err = cli("sweep-report", tmp_path, "--metric", "bogus")
    assert code == 2 and "--metric bogus" in err
    code, out, _ = cli("sweep-report", tmp_path, "--json")
    assert code == 0
    data = json.loads(out)
    assert data["n_ok"] == 2 and data["metrics"]["slowest_pole"]["worst"] == -1e4 / 900
    assert sorted(p.rsplit("/", 1)[1] for p in data["figures"]) == [
        "histograms.png",
        "stable-region.png",
    ]
    code, out, _ = cli("sweep-report", tmp_path, "--no-figures")
    assert code == 0 and "2 of 2 cases recorded (complete)" in out


SPEC = """
[sweep]
name = "cli-mc"
scenario = "wall-impact"
cases = {cases}
seed = 4
duration = 0.5
settle = 0.3
batch_size = 3
outputs = ["stable", "slowest_pole", "max_gap_deviation", "min_gap", "touchdown", "x.peak"]

[sweep.vary."load.mass"]
distribution = "uniform"
low = 0.0
high = 900.0

[sweep.vary."magnet.temperature"]
distribution = "truncnormal"
mean = 40.0
std = 20.0
low = -20.0
high = 120.0
"""


def test_sweep_runs_end_to_end_and_reports(cli, tmp_path):
    spec = tmp_path / "mc.toml"
    spec.write_text(SPEC.format(cases=8))
    out = tmp_path / "out"
    code, stdout, _ = cli("sweep", spec, "--out", out, "--workers", "2", "--json")
    assert code == 0
    data = json.loads(stdout)
    assert data["n_run"] == 8 and data["complete"] and data["backend"] == "local:2"
    code, _, err = cli("sweep", spec, "--out", out)
    assert code == 2 and "already holds a sweep" in err
    code, stdout, _ = cli("sweep-report", out, "--json")
    assert code == 0
    report = json.loads(stdout)
    assert report["n_recorded"] == 8 and report["complete"]
    peak = report["metrics"]["x.peak"]
    assert peak["unit"] == "m" and peak["absolute"]
    assert 0.3e-3 < peak["percentiles"]["p50"] < 0.6e-3  # the paper's wall impact: ~0.43 mm
    assert {p.rsplit("/", 1)[1] for p in report["figures"]} == {
        "histograms.png",
        "stable-region.png",
        "map-max_gap_deviation.png",
    }


def test_interrupted_cli_sweep_resumes_without_losing_or_repeating_a_case(cli, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from magguide.sweep import evaluate_batch, load_sweep
    from magguide.sweep.evaluate import build_evaluator
    from magguide.sweep.store import open_store

    spec_path = tmp_path / "mc.toml"
    # enough cases that the sweep is far from done when its first part file appears
    n = 300
    spec_path.write_text(SPEC.format(cases=n))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "magguide", "sweep", str(spec_path), "--out", str(out)]
    # SIGINT as a terminal delivers it: a child inherits an ignored SIGINT (as under some
    # pytest-xdist workers), and Python then leaves it ignored
    proc = subprocess.Popen(
        [*cmd, "--workers", "2"],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list((out / "parts").glob("part-*")):
        assert proc.poll() is None
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert "--resume" in err and "Traceback" not in err
    store = open_store(out)
    first = [c for p in store.part_files() for c in store.read_part(p).column("case").to_pylist()]
    assert 0 < len(first) < n and len(set(first)) == len(first)

    code, stdout, _ = cli("sweep", spec_path, "--out", out, "--resume", "--workers", "1", "--json")
    assert code == 0
    data = json.loads(stdout)
    assert data["n_skipped"] == len(first) and data["n_run"] == n - len(first)
    cases = [c for p in store.part_files() for c in store.read_part(p).column("case").to_pylist()]
    assert sorted(cases) == list(range(n))  # every case exactly once
    # spot-check finished cases of both runs against a direct evaluation
    spec = load_sweep(spec_path)
    table = store.read()
    picks = [first[0], first[-1], next(c for c in range(n) if c not in first)]
    direct = evaluate_batch(build_evaluator(spec), spec, picks)
    for j, case in enumerate(picks):
        row = table.slice(case, 1).to_pylist()[0]
        assert row["case"] == case
        assert all(row[k] == direct[k][j] for k in direct), case


def test_report_option_messages_read_well_without_varied_keys(cli, tmp_path):
    """Were: '--x foo: not a varied key (varied: )', '--metrics ,: no metric is not a float
    metric'; the sweep's --out help lost '<spec file name>' to the markdown renderer."""
    from magguide.sweep import SweepSpec, run_sweep

    spec = SweepSpec.model_validate({"outputs": ["slowest_pole", "stable"]})
    run_sweep(spec, tmp_path, workers=1, evaluator=lambda case: {"slowest_pole": -1.0,
              "stable": True}, progress=False)  # fmt: skip
    code, _, err = cli("sweep-report", tmp_path, "--x", "foo")
    assert code == 2 and "--x foo: not a varied key (this sweep varies no key)" in err
    code, _, err = cli("sweep-report", tmp_path, "--metrics", ",")
    assert code == 2 and "--metrics ,: names no metric with values in this sweep" in err
    code, out, _ = cli("sweep", "--help")
    assert code == 0 and "sweeps/NAME" in out
