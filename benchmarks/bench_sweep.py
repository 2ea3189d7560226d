"""Benchmark: a 10 000-case Monte Carlo of ``wall-impact`` on 1 and 2 worker processes.

The spec is ``examples/sweeps/wall-impact-mc.toml`` (payload 0–1000 kg anywhere inside the
EN 81-20 eccentricity, magnet temperature truncated-normal 40 ± 20 °C in [−20, 120] °C,
the fixed 10 kHz design, 1 s of wall impact on the car standing in its static equilibrium
under the payload). Each run starts from an empty folder and is timed from the call of
:func:`run_sweep` to its return: pool start-up (spawned workers importing MagGuide and
loading the compiled kernels from numba's cache), the fixed design, every case and the part
files on disk. With one worker the cases run in this process (no pool).

Then, on the first ``--compare`` cases, the metrics of the equilibrium start against the
former 1 s of simulated settling (``settle = 1``; how much those numbers were off) and
against 20 s of it (the reference: the slowest mode of a loaded car has decayed by e^-78).

With ``--integrator heun`` the cases run with Heun's second-order step
(``simulation.integrator``, one right-hand side less a step), and the comparison is of its
metrics against the default third-order step's, on the same first ``--compare`` cases.

Usage::

    python benchmarks/bench_sweep.py [--cases N] [--workers 1,2] [--spec FILE] [--compare N]
                                     [--integrator rk3|heun]

The machine's load average is printed before and after: other processes on the same
cores slow the parallel run more than the serial one, so measure on a quiet machine.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from magguide.sweep import load_sweep, run_sweep
from magguide.sweep.cases import Case, CaseFailure
from magguide.sweep.evaluate import build_evaluator, windowed_metrics
from magguide.sweep.sampling import case_values

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "sweeps" / "wall-impact-mc.toml"


def load_average() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


@contextlib.contextmanager
def kernel_clock():
    """Sum the thread time of the engine's chunk kernels called in this process (the
    compiled part of a serial sweep's cases) into the yielded one-element list [s]."""
    from magguide.sim import engine

    spent = [0.0]
    names = ("run_chunk_digital", "run_chunk_continuous")
    originals = {name: getattr(engine, name) for name in names}

    def timed(kernel):
        def call(*args):
            t = time.thread_time()
            try:
                return kernel(*args)
            finally:
                spent[0] += time.thread_time() - t

        return call

    for name, kernel in originals.items():
        setattr(engine, name, timed(kernel))
    try:
        yield spent
    finally:
        for name, kernel in originals.items():
            setattr(engine, name, kernel)


def _spec(spec_path: Path, cases: int, integrator: str = "rk3"):
    """The spec with ``cases`` cases and ``simulation.integrator`` in its base."""
    spec = load_sweep(spec_path)
    base = {k: dict(v) for k, v in spec.base.items()}
    base.setdefault("simulation", {})["integrator"] = integrator
    return spec.with_changes(cases=cases, base=base)


def run(spec_path: Path, cases: int, workers: int, integrator: str = "rk3") -> dict[str, float]:
    """Time one sweep of ``cases`` cases on ``workers`` workers; return its numbers (serial:
    also the engine kernels' share of the CPU time)."""
    spec = _spec(spec_path, cases, integrator)
    with tempfile.TemporaryDirectory() as tmp, kernel_clock() as kernel:
        t0 = time.perf_counter()
        c0 = time.process_time()
        outcome = run_sweep(spec, Path(tmp) / "sweep", workers=workers, progress=False)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0  # this process only: the cases' CPU time when serial
        table = pq.read_table(Path(tmp) / "sweep" / "results.parquet")
    assert outcome.complete and table.num_rows == spec.n_cases
    return {
        "workers": workers,
        "cases": spec.n_cases,
        "wall": wall,
        "cpu": cpu,
        "kernel": kernel[0],  # 0 with workers: the kernels ran in their processes
        "failed": outcome.n_failed,
        "backend": outcome.backend,
    }


COMPARED = (
    "x.peak", "beta.peak", "gamma.peak", "phi.peak", "x.settling_time", "phi.settling_time",
    "min_gap", "max_current", "max_voltage", "coil_energy",
)  # fmt: skip


def integrator_differences(spec_path: Path, cases: int) -> dict[str, tuple[float, float]]:
    """Largest and median relative difference of the metrics with Heun's step against the
    default third-order step, over the first ``cases`` cases (both from the equilibrium)."""
    spec = _spec(spec_path, cases)
    values = case_values(spec, list(range(cases)))
    runs = {}
    for integrator in ("rk3", "heun"):
        ev = build_evaluator(_spec(spec_path, cases, integrator))
        runs[integrator] = [ev(Case(i, {k: float(values[k][i]) for k in spec.keys})) for i in
                            range(cases)]  # fmt: skip
    out = {}
    for metric in COMPARED:
        ref = np.array([r[metric] for r in runs["rk3"]], dtype=float)
        got = np.array([r[metric] for r in runs["heun"]], dtype=float)
        finite = np.isfinite(ref) & np.isfinite(got)
        rel = np.abs(got[finite] - ref[finite]) / np.maximum(np.abs(ref[finite]), 1e-300)
        out[metric] = (float(rel.max()), float(np.median(rel)))
    return out


def settling_differences(spec_path: Path, cases: int) -> dict[str, dict[str, float]]:
    """Largest and median relative difference of the metrics after 1 s and after 20 s of
    simulated settling against the equilibrium start, over the first ``cases`` cases.

    All three on the same definition (``windowed_metrics``: extremes from the 2 kHz output
    samples of the scenario's window), so that only the start differs.
    """
    spec = load_sweep(spec_path).with_changes(cases=cases)
    values = case_values(spec, list(range(cases)))
    runs: dict[str, list[dict]] = {}
    for name, settle in (("equilibrium", None), ("1 s", 1.0), ("20 s", 20.0)):
        ev = build_evaluator(spec.with_changes(settle=settle))
        start = ev.scenario.disturbance_start
        rows = []
        for i in range(cases):
            case = Case(i, {k: float(values[k][i]) for k in spec.keys})
            try:
                res, s = ev.run(case)
            except CaseFailure:
                rows.append({})
                continue
            rows.append(windowed_metrics(res, s, start) if res.completed else {})
        runs[name] = rows
    ok = [i for i in range(cases) if all(runs[n][i] for n in runs)]
    out: dict[str, dict[str, float]] = {}
    for name in ("1 s", "20 s"):
        for metric in COMPARED:
            ref = np.array([runs["equilibrium"][i][metric] for i in ok], dtype=float)
            got = np.array([runs[name][i][metric] for i in ok], dtype=float)
            finite = np.isfinite(ref) & np.isfinite(got)
            rel = np.abs(got[finite] - ref[finite]) / np.maximum(np.abs(ref[finite]), 1e-300)
            out.setdefault(name, {})[metric] = (float(rel.max()), float(np.median(rel)))
    out["_n"] = {"ok": len(ok), "cases": cases}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000)
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--spec", type=Path, default=SPEC)
    parser.add_argument("--compare", type=int, default=200, help="cases compared (0: none)")
    parser.add_argument("--integrator", choices=("rk3", "heun"), default="rk3")
    args = parser.parse_args(argv)
    counts = [int(w) for w in args.workers.split(",")]
    print(
        f"sweep benchmark: {args.spec.name}, {args.cases} cases, cores {os.cpu_count()}, "
        f"integrator {args.integrator}"
    )
    print(f"load average before: {load_average()}")
    rows = []
    for w in counts:
        r = run(args.spec, args.cases, w, args.integrator)
        rows.append(r)
        print(
            f"  workers {w}: {r['wall']:7.1f} s  {r['cases'] / r['wall']:7.1f} cases/s  "
            f"{1e3 * r['wall'] * w / r['cases']:6.2f} ms/case/core  "
            f"{r['failed']} failed  ({r['backend']})",
            flush=True,
        )
        if w == 1:
            per_case = r["cpu"] / r["cases"]
            kernel = r["kernel"] / r["cases"]
            print(
                f"    CPU time per case (serial, this process): {1e3 * per_case:.2f} ms, of "
                f"which the engine's kernel {1e3 * kernel:.2f} ms, the rest "
                f"{1e3 * (per_case - kernel):.2f} ms"
            )
        print(f"    load average now: {load_average()}", flush=True)
    print(f"load average after: {load_average()}")
    base = next((r for r in rows if r["workers"] == 1), None)
    if base is not None:
        for r in rows:
            if r["workers"] > 1:
                print(f"speed-up 1 -> {r['workers']} workers: {base['wall'] / r['wall']:.2f}x")
    for r in rows:
        if r["workers"] == 2:
            verdict = "under" if r["wall"] <= 30 else "NOT under"
            print(f"{r['cases']} cases on 2 workers: {r['wall']:.1f} s ({verdict} 30 s)")
    if args.compare and args.integrator == "heun":
        d = integrator_differences(args.spec, args.compare)
        cells = ", ".join(f"{m} {a:.2g}/{b:.2g}" for m, (a, b) in d.items())
        print(
            f"metrics with heun against rk3, the first {args.compare} cases (relative "
            f"difference, largest / median): {cells}"
        )
    elif args.compare:
        d = settling_differences(args.spec, args.compare)
        n = d.pop("_n")
        print(
            f"metrics against the equilibrium start, {n['ok']} of the first {n['cases']} cases "
            "(relative difference, largest / median):"
        )
        for name, metrics in d.items():
            cells = ", ".join(f"{m} {a:.2g}/{b:.2g}" for m, (a, b) in metrics.items())
            print(f"  settle {name}: {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
