"""Benchmark of the travel simulation and the comfort table (issues 5 and 12).

Speed: a 4 m/s run over 60 m of default rails. The magnetic guides on the nonlinear engine
with the 10 kHz digital controller, in each sensing mode (the paper's controller with
realistic sensing: Kalman or Luenberger observers, sensor noise, one sample of delay; ideal:
full state; the comfort controller: both gaps, accelerometers with noise, bias and drift,
ripple feedforward), and the roller-guide baseline. For each the best of several
repetitions of

- the engine run alone (the compiled kernel, the rail/motor inputs it asks for, the sensor
  noise and the comfort controller's per-sample inputs, the 1 s settling standstill
  included in the simulated time), and
- the whole call of :func:`magguide.ride.simulate_travel` (design, observers, engine,
  results, passenger accelerations and comfort metrics; rails generated beforehand; the
  comfort design is made once, before),

as "× real time" = simulated time / wall time (the engine run also as the median of the
repetitions and by processor time, which other processes on the same cores disturb less).

Comfort table: the comfort controller (realistic sensing with noise; with and without its
feedforward) and the paper's (realistic sensing with noise) against the roller guides on
the same rails, at 2.5, 5, 8 and 10 m/s (60, 80, 120 and 150 m) for several seeds drawn
afresh unless given, as the rollers' A95 (constant speed) and max peak-to-peak (whole run)
over each controller's, with the smallest gap and the mean coil power, checked against the
requirements of issue 12. The machine's load average is printed before and after: other
processes on the same cores slow every number here.

Usage::

    python benchmarks/bench_comfort.py [--repeat N] [--height H] [--speed V]
                                       [--seeds 3 | --seeds 11,21,...] [--no-table] [--table-only]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from magguide import default_params, default_topology
from magguide.ride import compare_ride, simulate_roller_travel, simulate_travel, travel_params
from magguide.ride.compare import magnetic_controller
from magguide.ride.rails import RailSet
from magguide.ride.travel import TravelProfile
from magguide.sim import engine as engine_module

CASES = (
    ("realistic, Kalman, noise", {"sensing": "realistic", "noise": True, "observer": "kalman"}),
    ("realistic, Kalman, no noise", {"sensing": "realistic", "noise": False}),
    ("realistic, Luenberger, noise", {"sensing": "realistic", "observer": "luenberger"}),
    ("ideal full state", {"sensing": "ideal"}),
    ("comfort, realistic, noise, FF", {"sensing": "realistic", "controller": "comfort"}),
)

SPEEDS = ((2.5, 60.0), (5.0, 80.0), (8.0, 120.0), (10.0, 150.0))
"""(rated speed [m/s], travel height [m]) of the comfort table."""


def load_average() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _row(
    case: str, simulated: float, engine: list[float], total: list[float], cpu: list[float]
) -> dict[str, float | str]:
    """Best and median wall times [s] of one case and their real-time factors."""
    best, median = min(engine), float(np.median(engine))
    return {
        "case": case,
        "simulated": simulated,
        "engine": best,
        "engine_median": median,
        "total": min(total),
        "x_engine": simulated / best,
        "x_engine_median": simulated / median,
        "x_engine_cpu": simulated / min(cpu),
        "x_total": simulated / min(total),
    }


class _CpuClock:
    """Processor time of the last :meth:`Engine.run` (wraps it while in use)."""

    def __enter__(self):
        self.last = 0.0
        self._run = engine_module.Engine.run
        clock = self

        def run(engine, *args, **kwargs):
            t0 = time.process_time()
            try:
                return clock._run(engine, *args, **kwargs)
            finally:
                clock.last = time.process_time() - t0

        engine_module.Engine.run = run
        return self

    def __exit__(self, *exc):
        engine_module.Engine.run = self._run


def bench(repeat: int, height: float, speed: float) -> list[dict[str, float | str]]:
    """Best-of-``repeat`` timings of every case on one run and one set of rails."""
    p = default_params().with_overrides({"travel": {"height": height, "speed": speed}})
    topo = default_topology(p.geometry)
    prof = TravelProfile.from_params(p.travel)
    rails = RailSet.for_travel(p, prof, topo)
    comfort = magnetic_controller(p, topo, "realistic", controller="comfort")
    short = TravelProfile(height=2.0)
    simulate_travel(p, profile=short, sensing="realistic")  # load the compiled kernels
    simulate_travel(p, profile=short, sensing="ideal")
    simulate_travel(p, profile=short, sensing="realistic", controller=comfort)
    rows: list[dict[str, float | str]] = []
    with _CpuClock() as clock:
        for name, kw in CASES:
            kw = dict(kw)
            if kw.get("controller") == "comfort":
                kw["controller"] = comfort
            engine, total, cpu = [], [], []
            for _ in range(repeat):
                t0 = time.perf_counter()
                run = simulate_travel(p, profile=prof, rails=rails, **kw)
                total.append(time.perf_counter() - t0)
                engine.append(run.wall_time)
                cpu.append(clock.last)
            rows.append(_row(f"magnetic, {name}", run.simulated_time, engine, total, cpu))
    total = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run = simulate_roller_travel(p, profile=prof, rails=rails)
        total.append(time.perf_counter() - t0)
    # the roller model has no separate engine: its engine time is the whole call
    rows.append(_row("roller guides", run.simulated_time, total, total, total))
    return rows


def comfort_table(seeds: list[int]) -> list[dict]:
    """One row per (speed, seed): ratios, smallest gaps and coil powers (see the module
    docstring); each row's ``passes`` lists the requirements met."""
    rows = []
    for speed, height in SPEEDS:
        for seed in seeds:
            p = travel_params(default_params(), speed=speed, height=height, seed=seed)
            t0 = time.perf_counter()
            comp = compare_ride(p)
            wall = time.perf_counter() - t0
            by = {(c.controller, c.feedforward, c.noise, c.sensing): c for c in comp.cases}
            ff = by[("comfort", True, True, "realistic")]
            no_ff = by[("comfort", False, True, "realistic")]
            paper = by[("paper", None, True, "realistic")]
            r_ff, r_no, r_paper = comp.ratios(ff), comp.ratios(no_ff), comp.ratios(paper)
            a95x_needed = 3.0 if speed >= 5.0 else 2.5
            checks = {
                "ff A95 x": r_ff["a95_x"] >= a95x_needed,
                "ff A95 y": r_ff["a95_y"] >= 3.0,
                "ff p-p x": r_ff["max_peak_to_peak_x"] >= 3.0,
                "ff p-p y": r_ff["max_peak_to_peak_y"] >= 3.0,
                "no-ff A95 y": r_no["a95_y"] >= 3.0,
                "no-ff p-p x": r_no["max_peak_to_peak_x"] >= 3.0,
                "no-ff p-p y": r_no["max_peak_to_peak_y"] >= 3.0,
                "gap >= 1.5 mm": min(ff.min_gap, no_ff.min_gap) >= 1.5e-3,
                "no touchdown": not (ff.touchdown or no_ff.touchdown),
            }
            rows.append({
                "speed": speed, "height": height, "seed": seed, "ff": r_ff, "no_ff": r_no,
                "paper": r_paper, "gap_ff": ff.min_gap, "gap_no_ff": no_ff.min_gap,
                "gap_paper": paper.min_gap, "power_ff": ff.coil_power,
                "power_paper": paper.coil_power, "x_engine": ff.real_time_factor,
                "checks": checks, "wall": wall,
            })  # fmt: skip
    return rows


def print_speed(rows) -> None:
    print(
        f"{'case':40s} {'simulated':>10s} {'engine':>8s} {'×rt':>6s} {'median':>8s} {'×rt':>6s} "
        f"{'×cpu':>6s} {'total':>8s} {'×rt':>6s}"
    )
    for r in rows:
        print(
            f"{r['case']:40s} {r['simulated']:9.2f}s {r['engine']:7.3f}s {r['x_engine']:6.1f} "
            f"{r['engine_median']:7.3f}s {r['x_engine_median']:6.1f} {r['x_engine_cpu']:6.1f} "
            f"{r['total']:7.3f}s {r['x_total']:6.1f}"
        )
    for r in rows:
        if r["case"].startswith("magnetic, comfort"):
            print(
                f"comfort run: engine {r['x_engine']:.1f}× best, {r['x_engine_median']:.1f}× "
                f"median, whole call {r['x_total']:.1f}× (issue 12 asks ≥ 50× in the engine; "
                "issue 14 ≥ 100× in the engine and ≥ 80× for the call)"
            )


def print_table(rows) -> None:
    print("ratios roller / magnetic: A95 x, A95 y (constant speed); max p-p x, y (whole run)")
    print(
        f"{'v':>4s} {'seed':>10s} | {'comfort + FF':^23s} | {'comfort, no FF':^23s} | "
        f"{'paper':^23s} | {'min gap [mm]':^17s} | {'power [W]':^11s} | ok"
    )
    for r in rows:
        cells = []
        for key in ("ff", "no_ff", "paper"):
            q = r[key]
            cells.append(
                f"{q['a95_x']:5.1f} {q['a95_y']:5.1f} {q['max_peak_to_peak_x']:5.1f} "
                f"{q['max_peak_to_peak_y']:5.1f}"
            )
        gaps = f"{r['gap_ff'] * 1e3:5.2f} {r['gap_no_ff'] * 1e3:5.2f} {r['gap_paper'] * 1e3:5.2f}"
        power = f"{r['power_ff']:5.1f} {r['power_paper']:5.1f}"
        failed = [k for k, ok in r["checks"].items() if not ok]
        print(
            f"{r['speed']:4g} {r['seed']:10d} | {cells[0]} | {cells[1]} | {cells[2]} | {gaps} | "
            f"{power} | {'yes' if not failed else 'NO: ' + ', '.join(failed)}"
        )
    worst = {
        k: min(r[key][m] for r in rows)
        for key in ("ff", "no_ff")
        for k, m in ((f"{key} {m}", m) for m in
                     ("a95_x", "a95_y", "max_peak_to_peak_x", "max_peak_to_peak_y"))
    }  # fmt: skip
    print("worst ratios:", ", ".join(f"{k} {v:.1f}" for k, v in worst.items()))
    print(f"smallest gap of the comfort controller: {min(r['gap_ff'] for r in rows) * 1e3:.2f} mm")


def parse_seeds(text: str) -> list[int]:
    """``"3"``: three seeds drawn afresh from the OS's entropy; ``"11,21"``: those."""
    if "," not in text and text.isdigit() and int(text) < 50:
        rng = np.random.default_rng()
        return [int(s) for s in rng.integers(0, 2**31 - 1, size=int(text))]
    return [int(s) for s in text.split(",")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--height", type=float, default=60.0)
    parser.add_argument("--speed", type=float, default=4.0)
    parser.add_argument("--seeds", default="3", help="count of fresh seeds, or a list")
    parser.add_argument("--no-table", action="store_true")
    parser.add_argument("--table-only", action="store_true")
    args = parser.parse_args(argv)
    print(f"load average before: {load_average()}")
    if not args.table_only:
        print(f"travel benchmark: {args.height:g} m at {args.speed:g} m/s, default rails")
        print_speed(bench(args.repeat, args.height, args.speed))
    if not args.no_table:
        seeds = parse_seeds(args.seeds)
        print(f"comfort table, seeds {seeds}")
        print_table(comfort_table(seeds))
    print(f"load average after: {load_average()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
