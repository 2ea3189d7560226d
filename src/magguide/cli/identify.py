"""``magguide identify magnet|coil``: fit model parameters to bench measurements."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import (
    ConfigOption,
    JsonOption,
    command_group,
    console,
    err_console,
    params_from_option,
    print_json,
    print_table,
)
from .export import write_text_atomic

identify_app = command_group(
    "identify", "Fit model parameters to measurements (nonlinear least squares)."
)

DataArgument = Annotated[Path, typer.Argument(help="CSV file of the measurements.")]
TomlOutOption = Annotated[
    Path | None,
    typer.Option("--toml-out", help="Write the fitted values as a configuration fragment."),
]


def _report(result, data: Path, params, json: bool, toml_out: Path | None) -> None:
    """Print the result (table or JSON), warnings on stderr, and write the fragment."""
    if toml_out is not None:
        text = result.to_toml(str(data), params)  # validates before anything is written
        write_text_atomic(toml_out, text)
    for w in result.warnings:
        err_console.print(f"warning: {w}", markup=False, highlight=False, soft_wrap=True)
    if json:
        print_json(result.to_dict())
        return
    print_table(
        f"Identified from {data} ({result.n_points} points, rms residual "
        f"{result.rms_residual:.4g} {result.residual_unit})",
        ["parameter", "value", "std", "unit", "status"],
        result.summary_rows(),
    )
    for note in result.notes:
        console.print(f"- {note}", markup=False, highlight=False, soft_wrap=True)
    if toml_out is not None:
        console.print(f"configuration fragment: {toml_out}", markup=False)


@identify_app.command("magnet")
def identify_magnet_command(
    data: DataArgument,
    config: ConfigOption = None,
    json: JsonOption = False,
    toml_out: TomlOutOption = None,
    fit: Annotated[
        list[str] | None,
        typer.Option(
            "--fit",
            help="Parameter to fit (repeatable): magnet.pole_area, magnet.remanence, "
            "magnet.coercivity, magnet.height. Default the first three; the rest and "
            "coil.turns come from --config.",
        ),
    ] = None,
) -> None:
    """Fit the hybrid magnet to a static force map (CSV: gap [m], current [A], force [N],
    optional flux [Wb])."""
    from ..identify.magnet import DEFAULT_FIT, identify_magnet

    params = params_from_option(config)
    result = identify_magnet(data, params, fit=tuple(fit) if fit else DEFAULT_FIT)
    _report(result, data, params, json, toml_out)


@identify_app.command("coil")
def identify_coil_command(
    data: DataArgument,
    config: ConfigOption = None,
    json: JsonOption = False,
    toml_out: TomlOutOption = None,
) -> None:
    """Fit coil.resistance and the inductance to a voltage step at a fixed gap (CSV: time
    [s], voltage [V], current [A], gap [m]); the inductance is checked against the magnet
    model at that gap."""
    from ..identify.coil import identify_coil

    params = params_from_option(config)
    result = identify_coil(data, params)
    _report(result, data, params, json, toml_out)
