"""Sweeps under bad input and damage (issue 15, classes 7–10): specs refused in one line,
strict JSON, lazy cases, damaged part files quarantined and rerun, a cluster that cannot be
reached refused quickly without leaving a folder, orphaned workers ending themselves."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from sweep_helpers import LevitatedMass
from test_execute import SCRIPT, alive, descendants_of, mc_spec

from magguide.errors import ConfigError, MagGuideWarning
from magguide.sweep import load_sweep, run_sweep, sweep_from_dict
from magguide.sweep.execute import pending_batches
from magguide.sweep.store import open_store


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


# -- 7: sweep specs ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ("sweep = 5\n", "must be a table"),
        ('sweep = "abc"\n', "must be a table"),
        ('[sweep]\nbase = "x"\n', "base"),
        ("[sweep]\nbase = {car = 5}\n", "base.car"),
        ("[sweep]\nbase = {car = 5}\n[car]\nmass = 900.0\n", "base.car"),
        ('[sweep]\n[sweep.vary."car.mass"]\nstart = nan\nstop = 2\nnum = 3\n', "start"),
        ('[sweep]\n[sweep.vary."car.mass"]\nstart = 1\nstop = inf\nnum = 3\n', "stop"),
        (
            '[sweep]\ncases = 2\n[sweep.vary."car.mass"]\ndistribution = "normal"\nmean = nan\nstd = 1\n',
            "mean",
        ),
        (
            '[sweep]\ncases = 2\n[sweep.vary."car.mass"]\ndistribution = "uniform"\nlow = -inf\nhigh = 1\n',
            "low",
        ),
        ("[sweep]\n[sweep.load]\nx = nan\n", "load.x"),
        ("[sweep]\n[sweep.load]\nmass = inf\n", "load.mass"),
        ("[sweep]\ncases = true\n", "cases"),
        ('[sweep]\n[sweep.vary."car.mass"]\nvalues = [1.0, true]\n', "values"),
    ],
)
def test_class07_bad_specs_are_one_line(cli, tmp_path, text, expect):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    assert expect in str(info.value) and "\n" not in str(info.value)
    code, _, err = cli("sweep", path, "--out", tmp_path / "out")
    assert code == 2 and expect in one_error_line(err)
    assert not (tmp_path / "out").exists()


def test_class07_unreadable_spec_files(cli, tmp_path):
    (tmp_path / "dir.toml").mkdir()
    (tmp_path / "bin.toml").write_bytes(bytes(range(256)))
    for name in ("dir.toml", "bin.toml"):
        code, _, err = cli("sweep", tmp_path / name)
        assert code == 2 and name in one_error_line(err)


def test_class07_manifest_is_strict_json_and_results_hold_no_nan_input(tmp_path):
    spec = mc_spec(cases=3)
    run_sweep(spec, tmp_path, workers=1, evaluator=LevitatedMass(), progress=False)

    def refuse(token):
        raise AssertionError(f"sweep.json holds {token}")

    json.loads((tmp_path / "sweep.json").read_text(), parse_constant=refuse)
    table = pq.read_table(tmp_path / "results.parquet")
    for key in spec.keys:
        assert all(math.isfinite(v) for v in table.column(key).to_pylist())


def test_class07_cases_are_generated_lazily():
    tracemalloc.start()
    t0 = time.perf_counter()
    batches = pending_batches(100_000_000, {5, 7}, 100)
    first, second = next(batches), next(batches)
    elapsed = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert first == [i for i in range(102) if i not in (5, 7)] and second[0] == 102
    assert elapsed < 1.0 and peak < 20e6  # the whole list would be > 2 GB


def test_class07_a_sweep_of_the_largest_allowed_size_starts_at_once(tmp_path):
    spec = sweep_from_dict(
        {
            "cases": 100_000_000,
            "outputs": ["slowest_pole", "stable"],
            "vary": {"car.mass": {"distribution": "uniform", "low": 800, "high": 1000}},
        }
    )

    class Stop:
        calls = 0

        def __call__(self, case):
            Stop.calls += 1
            if Stop.calls > 250:
                raise KeyboardInterrupt
            return {"slowest_pole": -1.0, "stable": True}

    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, workers=1, evaluator=Stop(), progress=False)
    elapsed = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert elapsed < 30 and peak < 100e6
    assert len(open_store(tmp_path).done_cases()) == 200  # two batches of 100 written


# -- 8: damaged part files ------------------------------------------------------------------


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "garbage":
        path.write_bytes(os.urandom(len(data)))
    elif how == "cut":
        path.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "columns":  # a CSV part without the metric columns
        path.write_text("case,status,reason\n0,ok,\n")


@pytest.mark.parametrize(
    ("fmt", "how"),
    [
        ("parquet", "garbage"),
        ("parquet", "cut"),
        ("parquet", "empty"),
        ("csv", "cut"),
        ("csv", "empty"),
        ("csv", "columns"),
    ],
)
def test_class08_damaged_parts_are_quarantined_and_their_cases_rerun(cli, tmp_path, fmt, how):
    spec = mc_spec(cases=5, batch_size=3, format=fmt)
    out = tmp_path / "run"
    run_sweep(spec, out, workers=1, evaluator=LevitatedMass(), progress=False)
    reference = pq.read_table(out / "results.parquet") if fmt == "parquet" else None
    store = open_store(out)
    victim = store.part_files()[1]
    _damage(victim, how)
    # the reports skip it, say so in one line, and still work
    code, text, err = cli("sweep-report", out, "--no-figures")
    assert code == 0 and "Traceback" not in err
    warning = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1 and victim.name in warning[0] and "quarantine" in warning[0]
    assert (out / "quarantine" / victim.name).is_file() and not victim.exists()
    assert f"{spec.n_cases - 3} of {spec.n_cases} cases recorded" in text
    # resume runs exactly its cases again
    with _no_warning():
        again = run_sweep(
            spec, out, workers=1, resume=True, evaluator=LevitatedMass(), progress=False
        )
    assert again.n_run == 3 and again.complete
    cases = [c for p in store.part_files() for c in store.read_part(p).column("case").to_pylist()]
    assert sorted(cases) == list(range(spec.n_cases))
    if reference is not None:
        assert pq.read_table(out / "results.parquet").equals(reference)


class _no_warning:
    """Context in which a MagGuideWarning fails the test (the part was quarantined before)."""

    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("error", MagGuideWarning)

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


def test_class08_a_part_that_repeats_cases_is_quarantined(tmp_path):
    spec = mc_spec(cases=2, batch_size=2)
    run_sweep(spec, tmp_path, workers=1, evaluator=LevitatedMass(), progress=False)
    store = open_store(tmp_path)
    first = store.part_files()[0]
    copy = first.with_name(first.name.replace(first.name.split("-")[3], "deadbeef.parquet"))
    copy.write_bytes(first.read_bytes())
    with pytest.warns(MagGuideWarning, match="repeats cases"):
        done = store.done_cases()
    assert sorted(done) == list(range(spec.n_cases))


# -- 9: the cluster -----------------------------------------------------------------------------


def test_class09_unknown_protocol_is_refused_at_once(cli, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ncases = 2\n[sweep.vary."car.mass"]\nvalues = [900.0]\n')
    t0 = time.perf_counter()
    code, _, err = cli("sweep", spec, "--scheduler", "foo://bar", "--out", tmp_path / "o")
    assert code == 2 and "unknown protocol 'foo'" in one_error_line(err)
    assert time.perf_counter() - t0 < 5 and not (tmp_path / "o").exists()


def test_class09_unreachable_scheduler_fails_quickly_and_leaves_nothing(cli, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ncases = 2\n[sweep.vary."car.mass"]\nvalues = [900.0]\n')
    out = tmp_path / "o"
    t0 = time.perf_counter()
    code, _, err = cli("sweep", spec, "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1",
        "--out", out,
    )  # fmt: skip
    assert code == 2 and "cannot connect within 1 s" in one_error_line(err)
    assert time.perf_counter() - t0 < 10  # 1 s to connect, the rest is start-up
    assert not out.exists()  # a plain rerun is not refused as "already holds a sweep"
    code, _, err = cli("sweep", spec, "--scheduler", "tcp://x", "--connect-timeout", "0")
    assert code == 2 and "--connect-timeout" in one_error_line(err)


def test_class09_a_failed_start_removes_only_what_it_created(tmp_path):
    class Broken:
        def __call__(self, case):
            raise SystemExit("not a case failure")  # escapes the case handling

    spec = mc_spec(cases=1)
    with pytest.raises(SystemExit):
        run_sweep(spec, tmp_path / "new", workers=1, evaluator=Broken(), progress=False)
    assert not (tmp_path / "new").exists()
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit):
        run_sweep(spec, tmp_path / "empty", workers=1, evaluator=Broken(), progress=False)
    assert (tmp_path / "empty").is_dir()  # it was there before


# -- 10: orphaned workers ------------------------------------------------------------------


def test_class10_workers_end_within_2_s_of_their_parents_death_even_unreaped(tmp_path):
    """kill -9 of the sweep's process: while that process is a zombie (its parent has not
    reaped it, as a shell running it in the background may not), os.kill(pid, 0) still
    succeeds; the pool's server, workers and resource tracker must end anyway."""
    spec = mc_spec(cases=100, batch_size=4)
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, spec.model_dump_json(), str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list((out / "parts").glob("part-*"))) < 3:
        assert proc.poll() is None
        time.sleep(0.02)
    family = descendants_of(proc.pid)
    assert len(family) >= 3
    os.kill(proc.pid, signal.SIGKILL)
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 2.0 and any(alive(p) for p in family):
            time.sleep(0.05)
        assert not any(alive(p) for p in family), "orphans still running 2 s after the kill"
        assert not alive(proc.pid)  # a zombie: not yet reaped
    finally:
        proc.wait()


def test_class07_sweep_loads_off_the_floor_and_cases_too_large(cli, tmp_path):
    from magguide import default_params
    from magguide.sweep.cases import Case, CaseFailure
    from magguide.sweep.evaluate import SimulationEvaluator

    for text, expect in (
        ("[sweep.load]\nmass = 100\nx = 5\n", "off the floor"),
        ("duration = 3600\nsettle = 3600\n", "memory"),
    ):
        spec = tmp_path / "s.toml"
        spec.write_text(f'[sweep]\n{text}[sweep.vary."magnet.temperature"]\nvalues = [20.0]\n')
        code, _, err = cli("sweep", spec, "--out", tmp_path / "o")
        assert code == 2 and expect in one_error_line(err) and not (tmp_path / "o").exists()
    # a varied load point off the floor fails its own case, with the reason
    spec = sweep_from_dict({"load": {"mass": 100.0}, "vary": {"load.x": [0.1, 3.0]}})
    ev = SimulationEvaluator(spec=spec, base=default_params(), scenario=None, feedback=None)
    p = default_params()
    assert ev.case_load(Case(0, {"load.x": 0.1}), p).position[0] == 0.1
    with pytest.raises(CaseFailure, match="off the floor"):
        ev.case_load(Case(1, {"load.x": 3.0}), p)


def test_class07_workers_are_capped(capsys, tmp_path):
    with pytest.raises(ConfigError, match="at most"):
        run_sweep(mc_spec(cases=1), tmp_path / "w", workers=10**6, evaluator=LevitatedMass())
    with pytest.raises(ConfigError, match="integer"):
        run_sweep(mc_spec(cases=1), tmp_path / "w", workers="2", evaluator=LevitatedMass())
    assert not (tmp_path / "w").exists()


def test_class07_a_crash_mid_stream_loses_no_lazily_generated_case(tmp_path):
    """More tasks than the pool keeps in flight: after a worker dies the pool is replaced
    and the rest of the lazy stream still runs, every case exactly once."""
    masses = [500.0 + 10.0 * k for k in range(24)]
    spec = mc_spec(vary={"car.mass": masses}, cases=None, batch_size=1)
    ev = LevitatedMass(die_at_mass=masses[3], k_n=0.0, backup=1.0)
    outcome = run_sweep(spec, tmp_path, workers=2, evaluator=ev, progress=False)
    assert outcome.complete and outcome.n_failed == 1
    store = open_store(tmp_path)
    cases = [c for p in store.part_files() for c in store.read_part(p).column("case").to_pylist()]
    assert sorted(cases) == list(range(24))
