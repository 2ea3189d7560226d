"""The ``comfort`` command: magnetic against roller guides on one seeded run."""

from __future__ import annotations

import json as jsonlib
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from ..conventions import OBSERVER_KINDS
from ..errors import ConfigError
from ..validation import check_choice
from .app import (
    ConfigOption,
    JsonOption,
    OutputRateOption,
    ZeroPowerOption,
    app,
    atomic_directory,
    check_output_folder,
    choices,
    console,
    err_console,
    params_from_option,
    print_json,
    print_table,
    to_jsonable,
)
from .output import OUTPUT_FILES as RUN_FILES
from .output import print_summary, print_warning, progress_bar, write_outputs_to, write_results

if TYPE_CHECKING:
    from ..ride.compare import RideComparison

KINDS = OBSERVER_KINDS

SpeedOption = Annotated[
    float | None, typer.Option("--speed", help="Rated speed [m/s], in (0, 10] (travel.speed).")
]
HeightOption = Annotated[
    float | None,
    typer.Option("--height", help="Travel height [m], in (0, 500] (travel.height)."),
]
SeedOption = Annotated[
    int | None,
    typer.Option("--seed", help="Seed of the random rails and the sensor noise, >= 0."),
]
ObserverOption = Annotated[
    str | None,
    typer.Option("--observer", help="Observer of the realistic cases.", **choices(*KINDS)),
]
SensingOption = Annotated[
    str | None,
    typer.Option(
        "--sensing",
        help="travel: ideal (full state, the paper's reference; default) or realistic "
        "(gap and current sensors, observers, one sample of delay).",
    ),
]
NoiseOption = Annotated[
    bool,
    typer.Option(
        "--noise/--no-noise", help="travel, realistic sensing: sensor noise on (default) or off."
    ),
]
ControllersOption = Annotated[
    str | None,
    typer.Option(
        "--controller",
        help="Magnetic controllers to compare, comma-separated: paper, comfort "
        "(default: paper,comfort).",
    ),
]
TradeoffOption = Annotated[
    bool,
    typer.Option(
        "--tradeoff",
        help="Sweep the comfort weight instead: A95 and max peak-to-peak against the "
        "smallest gap and the coil power (Pareto figure with --out).",
    ),
]
WeightsOption = Annotated[
    str | None,
    typer.Option(
        "--weights",
        help="--tradeoff: comfort weights to sweep, comma-separated, each in (0, 1000] "
        "(default: 1,3,10,30,100,300,1000).",
    ),
]
ComfortOutOption = Annotated[
    Path | None,
    typer.Option(
        "--out",
        help="Folder for comfort.json and the figures (replaced atomically).",
    ),
]

OUTPUT_FILES = (
    "comfort.json",
    "comfort_accelerations.png",
    "comfort_spectra.png",
    "comfort_comparison.png",
    "comfort_comparison_whole_run.png",
)
"""Files written by ``--out``."""


CONTROLLERS = ("paper", "comfort")  # = magguide.ride.compare.CONTROLLERS, checked by a test


def parse_controllers(text: str | None) -> tuple[str, ...]:
    """``--controller paper,comfort`` → ("paper", "comfort").

    Raises
    ------
    ConfigError
        Unknown, repeated or no controller.
    """
    if text is None:
        return CONTROLLERS
    names = tuple(n.strip() for n in text.split(","))
    bad = [n for n in names if n not in CONTROLLERS]
    if bad or len(set(names)) != len(names) or not names:
        what = f"unknown controller {bad[0]!r}" if bad else "each controller once"
        raise ConfigError(f"--controller {text!r}: {what}; give paper, comfort or paper,comfort")
    return names


def parse_weights(text: str | None) -> tuple[float, ...] | None:
    """``--weights 1,10,100`` → (1.0, 10.0, 100.0); None keeps the default sweep.

    Raises
    ------
    ConfigError
        A value that is not a number in (0, 1000], or none.
    """
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) and 0 < v <= 1e3 for v in values):
        raise ConfigError(
            f"--weights {text!r}: comma-separated comfort weights, each in (0, 1000]"
        )
    return values


@app.command("comfort")
def comfort_command(
    config: ConfigOption = None,
    speed: SpeedOption = None,
    height: HeightOption = None,
    seed: SeedOption = None,
    observer: ObserverOption = None,
    zero_power: ZeroPowerOption = None,
    output_rate: OutputRateOption = None,
    controller: ControllersOption = None,
    tradeoff: TradeoffOption = False,
    weights: WeightsOption = None,
    out: ComfortOutOption = None,
    json: JsonOption = False,
) -> None:
    """Ride comfort of a run: magnetic guides against roller guides on the same seeded rails.

    All cases on one jerk-limited run and one set of rails: the paper's controller with
    ideal full-state sensing (the paper's reference) and with realistic sensing (gap and
    current sensors, observers, one sample of delay) with and without sensor noise; the
    comfort controller (designed for the run's speed; gap, current and accelerometer
    sensing, one sample of delay) with noise and its ripple feedforward, with noise
    without feedforward, and without noise; and roller guides. Metrics of the ISO 2631-1
    Wd-weighted horizontal accelerations at the passenger point: A95 and maximum
    peak-to-peak [mg] (also rms [mg], jerk [m/s³]) over the constant-speed phase and the
    whole run, and their ratios to the roller guides'.

    JSON (--json): {"run": {"speed", "rated_speed", "height", "duration", "constant_speed":
    [start, end], "seed"}, "passenger_point": [x, y, z], "cases": [{"guide": "magnetic" |
    "roller", "controller": "paper" | "comfort" | null, "feedforward": true | false | null,
    "sensing": "ideal" | "realistic" | null, "noise": true | false | null, "label",
    "constant_speed": {"start", "end", "x": {"a95_mg", "max_peak_to_peak_mg", "rms_mg",
    "max_jerk", "n_peak_to_peak"}, "y": {...}} or null, "whole_run": {...}, "touchdown",
    "contact_lost", "completed", "stop_reason", "min_gap", "events", "wall_time",
    "simulated_time", "real_time_factor", "coil_power", "ratio_to_rollers": {"a95_x",
    "a95_y", "max_peak_to_peak_x", "max_peak_to_peak_y"} or null}, ...]}, the paper's
    cases first, then the comfort controller's, the roller guides last.

    --tradeoff sweeps the comfort weight (--weights) on the same run and rails: the comfort
    controller with realistic sensing, noise and feedforward per weight; JSON {"run",
    "roller", "points": [{"weight", "a95_x_mg", "a95_y_mg", "max_peak_to_peak_x_mg",
    "max_peak_to_peak_y_mg", "min_gap", "coil_power", "ratio_to_rollers", ...}],
    "default_weight"}; --out writes tradeoff.json and tradeoff.png.
    """
    if observer is not None:
        check_choice(observer, "--observer", KINDS)
    if out is not None:
        check_output_folder(out, OUTPUT_FILES)
    chosen = parse_controllers(controller)
    sweep = parse_weights(weights)
    if sweep is not None and not tradeoff:
        raise ConfigError("--weights: applies to --tradeoff only")
    if tradeoff and controller is not None:
        raise ConfigError("--controller: --tradeoff sweeps the comfort controller only")
    from ..ride.compare import compare_ride, travel_params

    params = travel_params(
        params_from_option(config, zero_power, output_rate), speed=speed, height=height, seed=seed
    )

    def note(label: str) -> None:
        if err_console.is_terminal and not json:
            err_console.print(f"simulating {label} …", markup=False, highlight=False)

    if tradeoff:
        tradeoff_command(params, sweep, out, json, note)
        return
    with progress_bar("comfort") as progress:
        comparison = compare_ride(
            params,
            observer=observer,
            progress=progress.case,
            run_progress=lambda k, n, t, d: progress(t, d, case=k, n_cases=n),
            controllers=chosen,
        )
    written = write_outputs_to(out, lambda folder: write_outputs(comparison, folder))
    if json:
        print_json(comparison.to_dict())
    else:
        print_tables(comparison)
        for path in written:
            console.print(f"wrote {path}", highlight=False)
    unfinished = [c for c in comparison.cases if not c.completed]
    for c in unfinished:
        print_warning(f"{c.label}: the run stopped early: {c.stop_reason}")
    if unfinished:
        raise SystemExit(1)  # the outputs are written; a run did not complete


TRADEOFF_FILES = ("tradeoff.json", "tradeoff.png")
"""Files written by ``--tradeoff --out``."""


def tradeoff_command(params, weights, out: Path | None, json: bool, note) -> None:
    """``magguide comfort --tradeoff``: the comfort weight's sweep, its table and figure."""
    from ..ride.tradeoff import comfort_tradeoff

    result = comfort_tradeoff(params, weights, progress=note)
    data = result.to_dict()

    def write(folder: Path) -> list[Path]:
        from ..plotting.magnet import save_figure

        with atomic_directory(folder) as tmp:
            text = jsonlib.dumps(to_jsonable(data), indent=2)
            (tmp / "tradeoff.json").write_text(text + "\n")
            save_figure(result.plot(), tmp / "tradeoff.png")
        return [folder / name for name in TRADEOFF_FILES]

    written = write_outputs_to(out, write)
    if json:
        print_json(data)
        return
    rows = []
    for pt in data["points"]:
        r = pt.get("ratio_to_rollers") or {}
        mark = " (default)" if pt["weight"] == data["default_weight"] else ""
        gap = "–" if pt["min_gap"] is None else f"{pt['min_gap'] * 1e3:.2f}"
        rows.append([f"{pt['weight']:g}{mark}", f"{pt['a95_x_mg']:.3g}", f"{pt['a95_y_mg']:.3g}",
                     f"{pt['max_peak_to_peak_x_mg']:.3g}", f"{pt['max_peak_to_peak_y_mg']:.3g}",
                     gap, f"{pt['coil_power']:.3g}",
                     f"{min(r.values()):.2f}" if r else "–"])  # fmt: skip
    ro = data["roller"]
    rows.append(["roller guides", f"{ro['a95_x_mg']:.3g}", f"{ro['a95_y_mg']:.3g}",
                 f"{ro['max_peak_to_peak_x_mg']:.3g}", f"{ro['max_peak_to_peak_y_mg']:.3g}",
                 "–", "–", "1"])  # fmt: skip
    run = data["run"]
    print_table(
        f"Comfort weight trade-off, {run['height']:g} m at {run['rated_speed']:g} m/s, "
        f"seed {run['seed']} (mg; realistic sensing, noise, feedforward)",
        ["weight", "A95 x", "A95 y", "p-p x", "p-p y", "min gap (mm)", "coil power (W)",
         "worst ratio to rollers"],
        rows,
    )  # fmt: skip
    for path in written:
        console.print(f"wrote {path}", highlight=False)


TRAVEL = "travel"
"""Name of the travel scenario of ``magguide simulate``."""


def check_travel_options(scenario: str, **options) -> None:
    """Refuse travel-only options (given as ``--name=value``) for other scenarios.

    Raises
    ------
    ConfigError
        Naming the first travel-only option given.
    """
    if scenario == TRAVEL:
        return
    for name, value in options.items():
        flag = "--" + name.replace("_", "-")
        if name == "noise":
            if value is False:
                raise ConfigError(f"--no-noise: applies to the {TRAVEL} scenario only")
        elif value is not None:
            raise ConfigError(f"{flag}: applies to the {TRAVEL} scenario only")


def simulate_travel_command(
    params,
    *,
    controller: str,
    duration: float | None,
    speed: float | None,
    height: float | None,
    seed: int | None,
    sensing: str | None,
    noise: bool,
    observer: str | None,
    out: Path | None,
    json: bool,
) -> None:
    """``magguide simulate travel``: one run of the magnetic guides over the seeded rails.

    Prints the load-case summary of ``simulate`` and the comfort table of the run; with
    ``--json`` the metrics of ``simulate`` plus ``"comfort"``: the case entry of
    ``magguide comfort --json``. ``--out`` writes what ``simulate`` writes.
    """
    from ..ride.compare import SENSING, simulate_travel

    if controller != "digital":
        raise ConfigError(
            f"--controller {controller}: the {TRAVEL} scenario runs the digital controller"
        )
    if duration is not None:
        raise ConfigError(
            f"--duration: the {TRAVEL} scenario lasts its run (set --height and --speed)"
        )
    sensing = sensing if sensing is not None else "ideal"
    check_choice(sensing, "--sensing", SENSING)
    if observer is not None:
        check_choice(observer, "--observer", KINDS)
    if sensing != "realistic":  # the ideal case measures the full state, noise-free
        for flag, given in (("--observer", observer is not None), ("--no-noise", not noise)):
            if given:
                raise ConfigError(
                    f"{flag}: applies to --sensing realistic only (--sensing {sensing} "
                    "measures the full state without noise)"
                )
    from ..ride.compare import travel_params

    if out is not None:
        check_output_folder(out, RUN_FILES)
    p = travel_params(params, speed=speed, height=height, seed=seed)
    with progress_bar("simulating") as progress:
        run = simulate_travel(
            p, sensing=sensing, noise=noise, observer=observer, progress=progress
        )
    res = run.results
    written = write_outputs_to(out, lambda folder: write_results(res, folder))
    if json:
        print_json({**jsonlib.loads(res.metrics_json()), "comfort": run.case_dict()})
    else:
        print_summary(res, res.metrics())
        _print_run_comfort(run)
        for path in written:
            console.print(f"wrote {path}", highlight=False, soft_wrap=True, markup=False)
    if not run.completed:
        print_warning(f"the run stopped early: {run.stop_reason}")
        raise SystemExit(1)  # the outputs are written; the run did not complete


def _print_run_comfort(run) -> None:
    rows = []
    for window, name in (("constant_speed", "constant speed"), ("whole_run", "whole run")):
        w = getattr(run.comfort, window)
        if w is None:
            continue
        for axis in ("x", "y"):
            a = getattr(w, axis)
            rows.append(
                [
                    f"{name} {w.start:.2f}–{w.end:.2f} s",
                    axis,
                    f"{a.a95_mg:.3g}",
                    f"{a.max_peak_to_peak_mg:.3g}",
                    f"{a.rms_mg:.3g}",
                    f"{a.max_jerk:.3g}",
                ]
            )
    print_table(
        f"Ride comfort ({run.label}), ISO 2631-1 Wd",
        ["window", "axis", "A95 (mg)", "max p-p (mg)", "rms (mg)", "jerk (m/s³)"],
        rows,
    )
    console.print(
        f"coil copper energy per trip: {run.energy_per_trip:.4g} J "
        f"(mean {run.results.power().mean:.4g} W)",
        highlight=False,
    )
    console.print(
        f"touchdown: {'yes' if run.touchdown else 'no'}; simulated {run.simulated_time:.2f} s "
        f"in {run.wall_time:.2f} s ({run.real_time_factor:.0f}× real time)",
        highlight=False,
    )


def print_tables(comparison: RideComparison) -> None:
    """The comfort tables (constant speed and whole run) and the effect of sensor noise."""
    prof = comparison.profile
    cs = prof.constant_speed
    point = ", ".join(f"{v:g}" for v in comparison.passenger_point)
    windows = [("whole_run", f"whole run 0–{prof.duration:.2f} s")]
    if cs.duration > 0:
        windows.insert(0, ("constant_speed", f"constant speed {cs.start:.2f}–{cs.end:.2f} s"))
    for window, title in windows:
        rows = []
        for case in comparison.cases:
            w = getattr(case.comfort, window) or case.comfort.whole_run
            touch = "yes" if case.touchdown else ("lift-off" if case.contact_lost else "no")
            rows.append(
                [
                    case.label,
                    f"{w.x.a95_mg:.3g}",
                    f"{w.x.max_peak_to_peak_mg:.3g}",
                    f"{w.y.a95_mg:.3g}",
                    f"{w.y.max_peak_to_peak_mg:.3g}",
                    touch,
                ]
            )
        print_table(
            f"Ride comfort in mg, {title}",
            ["case", "A95 x", "p-p x", "A95 y", "p-p y", "contact"],
            rows,
        )
    console.print(
        f"{prof.height:g} m at {prof.peak_speed:g} m/s; ISO 2631-1 Wd-weighted accelerations "
        f"at ({point}) m; p-p: maximum peak-to-peak; contact: backup-guide touchdown "
        "(magnetic) or roller lift-off",
        highlight=False,
    )
    energy = [
        f"{c.label} {c.energy_per_trip:.4g} J" for c in comparison.cases
        if c.energy_per_trip is not None
    ]  # fmt: skip
    console.print("coil copper energy per trip: " + ", ".join(energy), highlight=False)
    _print_ratios(comparison)
    for name in ("paper", "comfort"):
        pair = _noise_pair(comparison, name)
        if pair is None:
            continue
        noisy, quiet = (c.comfort.headline for c in pair)
        change = []
        for axis in ("x", "y"):
            a, b = getattr(noisy, axis).a95_mg, getattr(quiet, axis).a95_mg
            change.append(f"{axis} {100.0 * (a - b) / b:+.1f} %" if b > 0 else f"{axis} n/a")
        console.print(
            f"effect of sensor noise on A95 ({name} controller, realistic sensing, noise "
            "against none): " + ", ".join(change),
            highlight=False,
        )


def _noise_pair(comparison: RideComparison, controller: str):
    """(noisy, quiet) realistic cases of ``controller`` (with feedforward for comfort)."""

    def find(noise: bool):
        return next(
            (c for c in comparison.cases if c.controller == controller
             and c.sensing == "realistic" and c.noise is noise
             and c.feedforward in (None, True)),
            None,
        )  # fmt: skip

    noisy, quiet = find(True), find(False)
    return None if noisy is None or quiet is None else (noisy, quiet)


def _print_ratios(comparison: RideComparison) -> None:
    rows = []
    for case in comparison.cases:
        r = comparison.ratios(case)
        if r is None:
            continue
        gap = "–" if case.min_gap is None else f"{case.min_gap * 1e3:.2f}"
        power = "–" if case.coil_power is None else f"{case.coil_power:.1f}"
        rows.append([case.label, f"{r['a95_x']:.2f}", f"{r['a95_y']:.2f}",
                     f"{r['max_peak_to_peak_x']:.2f}", f"{r['max_peak_to_peak_y']:.2f}", gap,
                     power])  # fmt: skip
    if rows:
        print_table(
            "Roller guides' values over each magnetic case's (> 1: better than rollers)",
            ["case", "A95 x", "A95 y", "p-p x", "p-p y", "min gap (mm)", "coil power (W)"],
            rows,
        )


def write_outputs(comparison: RideComparison, out: Path) -> list[Path]:
    """Write comfort.json and the figures into ``out`` atomically (a temporary sibling
    folder replaces ``out``; on an error nothing partial is left behind)."""
    out = Path(out)
    with atomic_directory(out, OUTPUT_FILES) as tmp:
        text = jsonlib.dumps(to_jsonable(comparison.to_dict()), indent=2)
        (tmp / "comfort.json").write_text(text + "\n")
        comparison.save_figures(tmp)
    return [out / name for name in OUTPUT_FILES]
