"""Benchmark of the simulation (issues 4 and 14).

1. Compile time of the numba kernels on the first call (fresh cache folder) and the start
   time of a later process that loads them from the cache, each in its own subprocess.
2. The public call ``magguide.simulate("wall-impact", duration=1.0)`` in a warm process,
   digital (10 kHz) and continuous, end to end and split into ``prepare`` (design from the
   cache, set-up) and the run (engine and results); against the plain small-angle numpy +
   LSODA script of ``small_angle_lsoda.py`` (30 states, rtol 1e-8, atol 1e-11), timed in
   the same run.
3. The engine alone (``Engine.run``: the compiled kernel and its inputs) on 2 s of the wall
   impact: × real time and ns per 100 µs step, wall and thread time, one core.
   Items 2 and 3 also with ``simulation.integrator = "heun"`` (Heun's second-order step:
   one right-hand side less, gaps within 1.2e-8 m of the tight reference instead of
   7.7e-11 m), marked "heun".
4. The engine against the exact equations' ``solve_ivp`` (:mod:`magguide.sim.reference`,
   LSODA rtol 1e-8, atol 1e-11) on 1 s of the continuous case: ratio and gap difference.

Timings are the best of several repetitions; the machine's load average is printed, since
other processes on the same cores slow every number here (the thread time of the engine
counts only its own core's time, so it moves less with the load).

Usage::

    python benchmarks/bench_simulate.py [--repeat N] [--skip-compile]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

import magguide
from magguide.sim.reference import simulate_reference
from magguide.sim.simulation import prepare, run_setup

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from small_angle_lsoda import small_angle_wall_impact  # noqa: E402

_PROBE = textwrap.dedent(
    """
    import time
    t0 = time.perf_counter()
    import magguide
    from magguide.sim.scenarios import Scenario
    from magguide.sim.simulation import prepare, run_setup
    t_import = time.perf_counter() - t0
    out = [t_import]
    for controller in ("continuous", "digital"):
        setup = prepare(Scenario("probe", 0.02), controller=controller)
        t = time.perf_counter(); run_setup(setup); first = time.perf_counter() - t
        t = time.perf_counter(); run_setup(setup); again = time.perf_counter() - t
        out += [first, again]
    print(" ".join(repr(v) for v in out))
    """
)


def load_average() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _probe(cache_dir: str) -> list[float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    res = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compile probe failed:\n{res.stderr}")
    return [float(v) for v in res.stdout.split()[-5:]]


def compile_times() -> dict[str, float]:
    """First-call compile time per kernel (empty cache) and the cached first-call time."""
    with tempfile.TemporaryDirectory(prefix="magguide-numba-") as cache:
        cold = _probe(cache)
        warm = _probe(cache)
    return {
        "import": warm[0],
        "compile_continuous": cold[1] - cold[2],
        "compile_digital": cold[3] - cold[4],
        "cached_first_call_continuous": warm[1],
        "cached_first_call_digital": warm[3],
        "steady_call": warm[4],
    }


def _best(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _params(integrator: str):
    """The defaults with ``simulation.integrator``."""
    return magguide.default_params().with_overrides({"simulation": {"integrator": integrator}})


def public_call(repeat: int, integrator: str = "rk3") -> dict[str, float]:
    """``magguide.simulate`` of 1 s of wall impact against the small-angle LSODA script."""
    out: dict[str, float] = {}
    p = _params(integrator)
    for controller in ("digital", "continuous"):
        magguide.simulate("wall-impact", params=p, controller=controller, duration=1.0)  # warm
        total = prep = run = engine = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            setup = prepare("wall-impact", params=p, controller=controller, duration=1.0)
            t1 = time.perf_counter()
            res = run_setup(setup)
            t2 = time.perf_counter()
            total, prep = min(total, t2 - t0), min(prep, t1 - t0)
            run, engine = min(run, t2 - t1), min(engine, res.wall_time)
        t_api, _ = _best(
            lambda c=controller: magguide.simulate(
                "wall-impact", params=p, controller=c, duration=1.0
            ),
            repeat,
        )
        out.update(
            {
                f"{controller}_call": t_api,
                f"{controller}_split": total,
                f"{controller}_prepare": prep,
                f"{controller}_run": run,
                f"{controller}_engine": engine,
            }
        )
    lsoda = np.inf
    for _ in range(max(3, repeat // 3)):
        _, q, _, wall = small_angle_wall_impact(1.0)
        lsoda = min(lsoda, wall)
    out["lsoda"] = lsoda
    out["lsoda_x_peak"] = float(q[:, 0].max())
    return out


def continuous_vs_solve_ivp(repeat: int) -> dict[str, float]:
    """Engine vs LSODA (rtol 1e-8, atol 1e-11) on 1 s of wall-impact, continuous control."""
    setup = prepare("wall-impact", controller="continuous", duration=1.0)
    run_setup(setup)  # load the kernels
    t_engine, res = _best(lambda: run_setup(setup), repeat)
    t_ref, ref = _best(
        lambda: simulate_reference(setup, method="LSODA", rtol=1e-8, atol=1e-11),
        max(1, repeat // 3),
    )
    n = len(ref.time)
    gap_diff = float(np.abs(res.gaps[:n] - ref.gaps).max())
    return {
        "simulated": setup.grid.duration,
        "engine": t_engine,
        "solve_ivp": t_ref,
        "ratio": t_ref / t_engine,
        "max_gap_difference": gap_diff,
        "max_gap_deviation": float(np.abs(res.gap_deviation).max()),
        "rhs_evaluations": ref.n_rhs,
    }


def engine_vs_real_time(
    repeat: int, controller: str = "digital", duration: float = 2.0, integrator: str = "rk3"
) -> dict[str, float]:
    """Simulated time per wall (and thread) time of ``Engine.run`` on the wall impact."""
    p = _params(integrator)
    setup = prepare("wall-impact", params=p, controller=controller, duration=duration)
    engine, grid = setup.engine, setup.grid
    engine.run(grid)
    wall = cpu = np.inf
    for _ in range(repeat):
        t, c = time.perf_counter(), time.thread_time()
        engine.run(grid, chunk_steps=int(round(0.5 / grid.step)))
        wall = min(wall, time.perf_counter() - t)
        cpu = min(cpu, time.thread_time() - c)
    return {
        "simulated": grid.duration,
        "sample_rate": 1.0 / grid.sample_time,
        "steps": grid.n_steps,
        "wall": wall,
        "cpu": cpu,
        "ns_per_step": 1e9 * wall / grid.n_steps,
        "ns_per_step_cpu": 1e9 * cpu / grid.n_steps,
        "real_time_factor": grid.duration / wall,
        "real_time_factor_cpu": grid.duration / cpu,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--repeat",
        type=int,
        default=25,
        help="repetitions per timing, best kept (this VM's timings swing by ±40 %% from run "
        "to run: 7 were too few)",
    )
    ap.add_argument("--skip-compile", action="store_true", help="skip the compile-time probe")
    args = ap.parse_args(argv)
    print("== simulation engine (wall-impact) ==")
    print(f"load average before: {load_average()}")
    if not args.skip_compile:
        c = compile_times()
        print(
            f"numba compile on first call: continuous {c['compile_continuous']:.1f} s, "
            f"digital {c['compile_digital']:.1f} s (fresh cache)"
        )
        print(
            f"cached start (new process, kernels from the cache): import {c['import']:.2f} s, "
            f"first call continuous {c['cached_first_call_continuous']:.2f} s, "
            f"digital {c['cached_first_call_digital']:.2f} s"
        )
    for integrator in ("rk3", "heun"):
        p = public_call(args.repeat, integrator)
        mark = "" if integrator == "rk3" else ", heun"
        print(
            f"small-angle numpy + LSODA script (benchmarks/small_angle_lsoda.py), 1 s wall "
            f"impact: {p['lsoda'] * 1e3:.1f} ms"
        )
        for c in ("digital", "continuous"):
            call = p[f"{c}_call"]
            print(
                f"public call magguide.simulate('wall-impact', controller={c!r}, duration=1.0"
                f"{mark}): {call * 1e3:.2f} ms -> {1.0 / call:.0f}x real time, "
                f"{p['lsoda'] / call:.1f}x faster than the LSODA script; prepare "
                f"{p[f'{c}_prepare'] * 1e3:.2f} ms, run {p[f'{c}_run'] * 1e3:.2f} ms (of it the "
                f"engine {p[f'{c}_engine'] * 1e3:.2f} ms)"
            )
    for integrator in ("rk3", "heun"):
        mark = "" if integrator == "rk3" else ", heun"
        for c in ("digital", "continuous"):
            d = engine_vs_real_time(args.repeat, c, integrator=integrator)
            print(
                f"engine, {c} controller{mark} ({d['sample_rate'] / 1e3:g} kHz samples), "
                f"{d['simulated']:g} s ({d['steps']} steps): wall {d['wall'] * 1e3:.2f} ms -> "
                f"{d['real_time_factor']:.0f}x real time, {d['ns_per_step']:.0f} ns/step "
                f"(thread time: {d['real_time_factor_cpu']:.0f}x, {d['ns_per_step_cpu']:.0f} "
                f"ns/step), one core"
            )
    r = continuous_vs_solve_ivp(args.repeat)
    print(
        f"continuous controller, {r['simulated']:g} s simulated: engine {r['engine'] * 1e3:.1f} ms, "
        f"solve_ivp LSODA of the same equations (rtol 1e-8, atol 1e-11) {r['solve_ivp']:.2f} s "
        f"({r['rhs_evaluations']} RHS calls) -> {r['ratio']:.0f}x faster; "
        f"max gap difference {r['max_gap_difference'] * 1e6:.3g} um "
        f"(gaps moved by up to {r['max_gap_deviation'] * 1e3:.2f} mm)"
    )
    print(f"load average after: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
