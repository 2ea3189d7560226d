"""``magguide export c``: the digital controller as portable C99 for a test bench."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import DesignError
from .app import (
    ConfigOption,
    JsonOption,
    command_group,
    console,
    params_from_option,
    print_json,
    print_table,
)

export_app = command_group("export", "Export the digital controller for a test bench (C99).")


def write_text_atomic(path: Path, text: str) -> None:
    """Write a file all at once (a temporary sibling renamed over it)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


@export_app.command("c")
def export_c(
    out: Annotated[
        Path, typer.Option("--out", help="Folder for magguide_ctrl.h and magguide_ctrl.c.")
    ],
    config: ConfigOption = None,
    method: Annotated[
        str | None,
        typer.Option("--method", "-m", help="Design method: paper, lqr or poles."),
    ] = None,
    sensing: Annotated[
        str,
        typer.Option(
            "--sensing",
            help="ideal (gaps, currents and gap rates; full state) or realistic (gaps and "
            "currents; Kalman/Luenberger observers of observer.kind, one sample of delay).",
        ),
    ] = "ideal",
    float32: Annotated[
        bool, typer.Option("--float32", help="Compute in float (the interface stays double).")
    ] = False,
    controller: Annotated[
        str,
        typer.Option(
            "--controller", help="digital (at controller.sample_rate; only it can be exported)."
        ),
    ] = "digital",
    json: JsonOption = False,
) -> None:
    """Write the controller the simulation applies as C99 (no heap, no libm), for a bench."""
    from ..export.ccode import c_source
    from ..export.controller import digital_controller

    if controller != "digital":
        raise DesignError(
            f"--controller {controller}: only a digital controller can be exported (a "
            "continuous law has no samples to step); use --controller digital"
        )
    params = params_from_option(config)
    ctrl = digital_controller(params, sensing=sensing, method=method)
    header, source = c_source(ctrl, float32=float32)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "magguide_ctrl.h", out / "magguide_ctrl.c"]
    for path, text in zip(files, (header, source), strict=True):
        write_text_atomic(path, text)
    summary = {
        "files": [str(f) for f in files],
        "ny": ctrl.n_inputs,
        "nu": ctrl.n_outputs,
        "nx": ctrl.n_states,
        "sample_time": ctrl.sample_time,
        "float32": float32,
        "description": ctrl.description,
        "inputs": [c.name for c in ctrl.measurements.channels],
    }
    if json:
        print_json(summary)
        return
    print_table(
        "Exported controller",
        ["item", "value"],
        [
            ["files", ", ".join(summary["files"])],
            ["design", ctrl.description],
            ["inputs (MAGGUIDE_NY)", f"{ctrl.n_inputs}: gaps in m, currents in A"
             + (", gap rates in m/s" if ctrl.n_inputs > 24 else "")],
            ["outputs (MAGGUIDE_NU)", f"{ctrl.n_outputs} coil voltages in V"],
            ["states", ctrl.n_states],
            ["sample time", f"{ctrl.sample_time:g} s"],
            ["arithmetic", "float" if float32 else "double"],
        ],
    )  # fmt: skip
    console.print("Measurement order and units: see the header's comment.")
