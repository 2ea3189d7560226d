"""What the commands that run simulations share: the summary tables, the output folder of
one run, the progress bar around a run (:class:`magguide.cli.app.RunProgress`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..conventions import COORDINATE_UNITS, COORDINATES
from ..errors import ConfigError
from .app import RunProgress, atomic_directory, err_console, print_table

FIGURE_FILES = ("deviations.png", "gaps.png", "currents.png", "voltages.png")
"""Figures written by ``--out``."""

OUTPUT_FILES = ("timeseries.csv", "metrics.json", *FIGURE_FILES)
"""Everything ``--out`` writes (a folder holding only these may be replaced)."""


@contextmanager
def progress_bar(label: str) -> Iterator[RunProgress]:
    """A :class:`RunProgress` for the block, removed when it ends (also on an error)."""
    progress = RunProgress(label)
    try:
        yield progress
    finally:
        progress.close()


def write_outputs_to(out: Path | None, write: Callable[[Path], list[Path]]) -> list[Path]:
    """The files ``write(out)`` wrote (none when ``out`` is None); an I/O error becomes one
    :class:`ConfigError` line naming ``--out``."""
    if out is None:
        return []
    try:
        return write(out)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write: {exc.strerror or exc}") from None


def print_warning(message: str) -> None:
    """``warning: <message>`` on stderr, as plain text (no markup, no highlighting)."""
    err_console.print(f"warning: {message}", markup=False, highlight=False)


def write_results(res, out: Path) -> list[Path]:
    """Write timeseries.csv, metrics.json and the figures into ``out`` atomically.

    Everything goes to a temporary sibling folder first, which then replaces ``out``; on an
    error no partial output is left behind.
    """
    from ..plotting import save_figure

    out = Path(out)
    with atomic_directory(out, OUTPUT_FILES) as tmp:
        res.to_csv(tmp / "timeseries.csv")
        (tmp / "metrics.json").write_text(res.metrics_json() + "\n")
        for name in FIGURE_FILES:
            fig = getattr(res, f"plot_{name.removesuffix('.png')}")()
            save_figure(fig, tmp / name)
    return [out / "timeseries.csv", out / "metrics.json", *(out / n for n in FIGURE_FILES)]


def print_summary(res, m) -> None:
    """The peaks, settling times and limits of a run as two tables."""
    rows = []
    for name, unit in zip(COORDINATES, COORDINATE_UNITS, strict=True):
        c = m.coordinates[name]
        scale, shown = (1e3, "mm") if unit == "m" else (1e3, "mrad")
        settle = "not settled" if c.settling_time is None else f"{c.settling_time:.3f}"
        rows.append([name, f"{c.peak * scale:+.4g} {shown}", f"{c.t_peak:.4f}", settle])
    print_table(
        f"{res.scenario} ({res.controller}): peaks and 2 % settling times",
        [
            "coordinate",
            "peak",
            "t_peak [s] (in the run)",
            f"settling [s] (from t = {m.disturbance_start:g} s)",
        ],
        rows,
    )
    summary = [
        ["max gap deviation", f"{m.max_gap_deviation * 1e3:.4g} mm"],
        ["min gap", f"{m.min_gap * 1e3:.4g} mm"],
        ["max |current|", f"{m.max_current:.4g} A"],
        ["max |voltage|", f"{m.max_voltage:.4g} V"],
        ["coil energy", f"{m.coil_energy:.4g} J"],
        ["touchdown", str(m.touchdown)],
        ["saturation", str(m.saturation)],
    ]
    print_table("Limits", ["metric", "value"], summary)
    pw = m.power
    rows = [
        [f"holding (last {pw.holding_window:g} s)", f"{pw.holding:.4g} W"],
        ["mean", f"{pw.mean:.4g} W"],
        ["peak", f"{pw.peak:.4g} W"],
        ["copper energy", f"{pw.energy:.4g} J"],
        ["amplifier energy", f"{pw.amplifier_energy:.4g} J"],
    ]
    if pw.budget is not None:
        rows.append(["over the budget", f"{pw.time_over_budget:.4g} s of {pw.budget:g} W"])
    if m.offset_limit is not None:
        held = ", ".join(str(k) for k in m.offset_limit.limited_pairs) or "none"
        rows.append(["pairs at the zero-power offset limit", held])
    print_table("Copper power of the coils", ["metric", "value"], rows)
