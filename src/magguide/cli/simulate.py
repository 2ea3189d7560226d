"""The ``simulate`` command: run a load case, write time series, metrics and figures."""

from __future__ import annotations

import json as jsonlib
from pathlib import Path
from typing import Annotated

import typer

from ..validation import check_choice, check_number
from .app import (
    ConfigOption,
    JsonOption,
    OutputRateOption,
    ZeroPowerOption,
    app,
    check_output_folder,
    choices,
    console,
    params_from_option,
    print_json,
)
from .comfort import TRAVEL, check_travel_options, simulate_travel_command
from .output import (
    OUTPUT_FILES,
    print_summary,
    print_warning,
    progress_bar,
    write_outputs_to,
    write_results,
)

ControllerOption = Annotated[
    str,
    typer.Option(
        "--controller",
        help="digital (zero-order hold at controller.sample_rate) or continuous (the paper's law).",
        **choices("digital", "continuous"),
    ),
]
DurationOption = Annotated[
    float | None,
    typer.Option("--duration", help="Simulated time in seconds instead of the scenario's."),
]
OutOption = Annotated[
    Path | None,
    typer.Option(
        "--out",
        help="Folder for timeseries.csv, metrics.json and the figures (replaced atomically).",
    ),
]


@app.command("simulate")
def simulate_command(
    scenario: Annotated[
        str,
        typer.Argument(
            help="Built-in scenario (wall-impact, eccentric-load, boarding, travel) or a "
            "scenario TOML."
        ),
    ],
    config: ConfigOption = None,
    controller: ControllerOption = "digital",
    zero_power: ZeroPowerOption = None,
    output_rate: OutputRateOption = None,
    duration: DurationOption = None,
    out: OutOption = None,
    json: JsonOption = False,
    speed: Annotated[
        float | None, typer.Option("--speed", help="travel: rated speed in m/s.")
    ] = None,
    height: Annotated[
        float | None, typer.Option("--height", help="travel: travel height in m.")
    ] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="travel: seed of the rails.")] = None,
    sensing: Annotated[
        str | None,
        typer.Option(
            "--sensing",
            help="travel: ideal or realistic sensing.",
            **choices("ideal", "realistic"),
        ),
    ] = None,
    noise: Annotated[
        bool, typer.Option("--noise/--no-noise", help="travel, realistic sensing: sensor noise.")
    ] = True,
    observer: Annotated[
        str | None,
        typer.Option(
            "--observer",
            help="travel, realistic sensing: the observers.",
            **choices("kalman", "luenberger"),
        ),
    ] = None,
) -> None:
    """Simulate a load case on the nonlinear car under the designed controller (SI units).

    ``travel`` is the ride over the seeded rails (see ``magguide comfort``) and takes the
    travel options; the other scenarios refuse them.
    """

    travel = dict(
        speed=speed, height=height, seed=seed, sensing=sensing, noise=noise, observer=observer
    )
    check_travel_options(scenario, **travel)
    if scenario == TRAVEL:
        simulate_travel_command(
            params_from_option(config, zero_power, output_rate),
            controller=controller,
            duration=duration,
            out=out,
            json=json,
            **travel,
        )
        return
    from ..sim.simulation import CONTROLLERS
    from ..sim.simulation import simulate as run_simulation

    check_choice(controller, "--controller", CONTROLLERS)
    if duration is not None:
        check_number(duration, "--duration", gt=0, le=1e6, unit="s")
    if out is not None:
        check_output_folder(out, OUTPUT_FILES)
    params = params_from_option(config, zero_power, output_rate)
    with progress_bar("simulating") as progress:
        res = run_simulation(
            scenario, params=params, controller=controller, duration=duration, progress=progress
        )
    metrics = res.metrics()
    written = write_outputs_to(out, lambda folder: write_results(res, folder))
    if json:
        print_json(jsonlib.loads(res.metrics_json()))
    else:
        print_summary(res, metrics)
        for path in written:
            console.print(f"wrote {path}", highlight=False, soft_wrap=True, markup=False)
    if not res.completed:
        print_warning(f"the run stopped at t = {res.events[-1].start:g} s: {res.stop_reason}")
        raise SystemExit(1)  # the outputs are written; the run did not complete
