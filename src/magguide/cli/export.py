"""``magguide export c``: the digital controller as portable C99 for a test bench."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from ..errors import ConfigError, DesignError
from .app import (
    ConfigOption,
    JsonOption,
    check_writable_parent,
    choices,
    command_group,
    console,
    params_from_option,
    print_json,
    print_table,
)

export_app = command_group("export", "Export the digital controller for a test bench (C99).")


EXPORT_FILES = ("magguide_ctrl.h", "magguide_ctrl.c")
"""The files ``export c`` writes into ``--out`` (other files there are kept)."""


def write_text_atomic(path: Path, text: str) -> None:
    """Write a file all at once (a temporary sibling renamed over it)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def check_export_folder(out: Path) -> None:
    """Refuse, before any work, an ``--out`` that is a file, lies under a file or cannot be
    written into, or where a file of :data:`EXPORT_FILES` is a folder."""
    if (out.exists() or out.is_symlink()) and not out.is_dir():  # a file, a dangling link
        raise ConfigError(f"--out {out}: exists and is not a folder (MagGuide replaces no file)")
    for name in EXPORT_FILES:
        if (out / name).is_dir():
            raise ConfigError(
                f"--out {out}: {name} is a folder, expected the file MagGuide writes"
            )
    if not out.is_dir():
        check_writable_parent(out, "--out")
    elif not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {out}: cannot write into {out} (permission denied)")


@export_app.command("c")
def export_c(
    out: Annotated[
        Path, typer.Option("--out", help="Folder for magguide_ctrl.h and magguide_ctrl.c.")
    ],
    config: ConfigOption = None,
    method: Annotated[
        str | None,
        typer.Option(
            "--method",
            "-m",
            help="Design method: paper, lqr or poles.",
            **choices("paper", "lqr", "poles"),
        ),  # fmt: skip
    ] = None,
    sensing: Annotated[
        str,
        typer.Option(
            "--sensing",
            help="ideal (gaps, currents and gap rates; full state) or realistic (gaps and "
            "currents; Kalman/Luenberger observers of observer.kind, one sample of delay).",
            **choices("ideal", "realistic"),
        ),
    ] = "ideal",
    float32: Annotated[
        bool, typer.Option("--float32", help="Compute in float (the interface stays double).")
    ] = False,
    controller: Annotated[
        str,
        typer.Option(
            "--controller",
            help="digital (at controller.sample_rate; only it can be exported).",
            **choices("digital", "continuous"),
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
    check_export_folder(out)
    params = params_from_option(config)
    ctrl = digital_controller(params, sensing=sensing, method=method)
    header, source = c_source(ctrl, float32=float32)
    files = [out / name for name in EXPORT_FILES]
    try:
        out.mkdir(parents=True, exist_ok=True)
        for path, text in zip(files, (header, source), strict=True):
            write_text_atomic(path, text)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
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
