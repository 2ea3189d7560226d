"""Commands ``sweep`` (run or resume a parameter sweep) and ``sweep-report`` (summarise it)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import ConfigError
from .app import (
    JsonOption,
    app,
    check_writable_parent,
    console,
    err_console,
    print_json,
    print_table,
    write_figure,
)


@app.command()
def sweep(
    spec: Annotated[
        Path, typer.Argument(help="Sweep specification: a TOML file with a sweep table.")
    ],
    workers: Annotated[
        int | None,
        typer.Option("--workers", "-w", help="Local worker processes (default: all cores)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="dask.distributed scheduler address, e.g. tcp://HOST:8786 (default: dask's "
            "scheduler-address configuration if set, else the local pool).",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", help="Sweep folder (default: sweeps/NAME, NAME the spec file's stem)."
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the sweep in --out, keeping finished cases.")
    ] = False,
    connect_timeout: Annotated[
        float | None,
        typer.Option(
            "--connect-timeout",
            help="Seconds to reach the --scheduler before giving up (default: 5).",
        ),
    ] = None,
    progress: Annotated[
        bool, typer.Option("--progress/--no-progress", help="Show a progress bar with ETA.")
    ] = True,
    json: JsonOption = False,
) -> None:
    """Run a parameter sweep or Monte Carlo study, streaming results into --out."""
    from ..sweep import load_sweep, run_sweep

    s = load_sweep(spec)
    folder = out if out is not None else Path("sweeps") / spec.stem
    try:
        run = run_sweep(
            s,
            folder,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            progress=progress,
            connect_timeout=connect_timeout,
        )
    except KeyboardInterrupt:
        err_console.print(
            f"interrupted: finished cases are saved in {folder}; continue with "
            f"magguide sweep {spec} --out {folder} --resume",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
        # SystemExit, not typer.Exit: the entry point drops typer's return codes
        raise SystemExit(130) from None
    data = {
        "directory": str(run.directory),
        "n_cases": run.n_cases,
        "n_skipped": run.n_skipped,
        "n_run": run.n_run,
        "n_failed": run.n_failed,
        "elapsed": run.elapsed,
        "backend": run.backend,
        "complete": run.complete,
    }
    if json:
        print_json(data)
        return
    console.print(
        f"{run.n_run} cases run ({run.n_failed} failed), {run.n_skipped} already done, "
        f"in {run.elapsed:.1f} s on {run.backend}; results in {run.directory}. "
        f"Summary: magguide sweep-report {run.directory}",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )


@app.command("sweep-report")
def sweep_report(
    directory: Annotated[Path, typer.Argument(help="Sweep folder written by magguide sweep.")],
    figures: Annotated[
        Path | None,
        typer.Option("--figures", help="Folder for the figures (default: DIR/figures)."),
    ] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Write no figures.")] = False,
    metric: Annotated[
        str | None,
        typer.Option("--metric", help="Metric of the map figure (default: max_gap_deviation)."),
    ] = None,
    x: Annotated[
        str | None, typer.Option("--x", help="Varied key on the horizontal axis.")
    ] = None,
    y: Annotated[str | None, typer.Option("--y", help="Varied key on the vertical axis.")] = None,
    metrics: Annotated[
        str | None,
        typer.Option(
            "--metrics",
            help="Metrics of histograms.png, comma-separated, or 'all' (default: the limits "
            "and the coordinates' peaks).",
        ),
    ] = None,
    json: JsonOption = False,
) -> None:
    """Summarise a sweep (failures, percentiles, worst cases) and write its figures.

    Signed peaks (x.peak …) are summarised and drawn by their magnitude, |x.peak|.
    """
    from ..sweep.report import load_results, summarize

    results = load_results(directory)
    summary = summarize(results)
    plan = _figure_plan(results, metric, x, y)
    chosen = _histogram_metrics(results, metrics)
    written: list[Path] = []
    if not no_figures and results.table.num_rows:
        written = _write_figures(results, figures or directory / "figures", *plan, chosen)
    if json:
        data = summary.to_dict()
        data["figures"] = [str(p) for p in written]
        print_json(data)
        return
    _print_summary(summary)
    for path in written:
        console.print(f"wrote {path}", markup=False, highlight=False)


def _figure_plan(results, metric: str | None, x: str | None, y: str | None):
    keys = results.keys
    for name, value in (("--x", x), ("--y", y)):
        if value is not None and value not in keys:
            varied = f"varied: {', '.join(keys)}" if keys else "this sweep varies no key"
            raise ConfigError(f"{name} {value}: not a varied key ({varied})")
    metrics = [c.name for c in results.metric_columns]
    if metric is not None and metric not in metrics:
        raise ConfigError(f"--metric {metric}: not in this sweep (recorded: {', '.join(metrics)})")
    if metric is None:
        metric = next(
            (m for m in ("max_gap_deviation", "slowest_pole") if m in metrics),
            metrics[0] if metrics else None,
        )
    rest = [k for k in keys if k not in (x, y)]
    x = x or (rest.pop(0) if rest else None)
    y = y or (rest.pop(0) if rest else None)
    return metric, x, y


def _histogram_metrics(results, text: str | None) -> list[str] | None:
    """``--metrics``: None (the default set), every float metric for ``all``, or the list."""
    from ..plotting.sweep import float_metrics

    if text is None:
        return None
    available = float_metrics(results)
    if text.strip() == "all":
        return available
    names = [m.strip().strip("|") for m in text.split(",") if m.strip()]
    unknown = [m for m in names if m not in available]
    if unknown or not names:
        what = f"{unknown[0]} is not a float metric" if unknown else "names no metric"
        raise ConfigError(
            f"--metrics {text}: {what} with values in this sweep (available: "
            f"{', '.join(available)}, or all)"
        )
    return names


def _write_figures(results, folder: Path, metric, x, y, histograms=None) -> list[Path]:
    from ..plotting.sweep import plot_histograms, plot_metric_map, plot_stable_region

    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"--figures {folder}: exists and is not a folder")
    check_writable_parent(folder / "histograms.png", "--figures")
    out = []
    if results.metric_columns:
        out.append(
            write_figure(
                plot_histograms(results, histograms), folder / "histograms.png", "--figures"
            )
        )
    if x is not None:
        fig = plot_stable_region(results, x, y)
        out.append(write_figure(fig, folder / "stable-region.png", "--figures"))
    if x is not None and y is not None and metric is not None:
        fig = plot_metric_map(results, metric, x, y)
        out.append(write_figure(fig, folder / f"map-{metric}.png", "--figures"))
    zp = _zero_power_axes(results, x, y)
    if zp is not None:
        from ..plotting.sweep import plot_zero_power
        from ..report.sweep_sections import base_params

        fig = plot_zero_power(results, *zp, params=base_params(results, None))
        out.append(write_figure(fig, folder / "zero-power.png", "--figures"))
    return out


def _zero_power_axes(results, x, y) -> tuple[str, str] | None:
    """The two axes of the zero-power figure (the first two varied keys besides
    controller.zero_power), if the sweep varies it and records what the figure needs."""
    from ..plotting.sweep import ZERO_POWER_KEY

    names = {c.name for c in results.metric_columns}
    if ZERO_POWER_KEY not in results.keys or not {"power.holding", "offset_limited"} <= names:
        return None
    axes = [k for k in (x, y, *results.keys) if k is not None and k != ZERO_POWER_KEY]
    axes = list(dict.fromkeys(axes))
    return (axes[0], axes[1]) if len(axes) >= 2 else None


def _print_summary(summary) -> None:
    from rich.table import Table

    from ..sweep.report import shown_name

    state = "complete" if summary.complete else "incomplete: resume with magguide sweep --resume"
    console.print(
        f"{summary.name}: {summary.n_recorded} of {summary.n_cases} cases recorded ({state}); "
        f"{summary.n_ok} ok, {summary.n_failed} failed",
        markup=False,
        highlight=False,
    )
    if summary.failures:
        rows = [[k, n, summary.examples.get(k, "")] for k, n in summary.failures.items()]
        print_table("Failed cases", ["kind", "cases", "example reason"], rows)
    flags = [m for m in summary.metrics.values() if m.kind == "bool"]
    if flags:
        text = ", ".join(f"{m.name} {m.mean:.1%}" for m in flags)
        console.print(f"yes in: {text} of the cases", markup=False, highlight=False)
    values = [m for m in summary.metrics.values() if m.kind != "bool"]
    if not values:
        return
    table = Table(title="Metrics over the cases where known (lengths in mm, angles in mrad)")
    for col in ("metric", "unit", "p5", "p50", "p95", "worst", "case"):
        table.add_column(col, no_wrap=col == "metric")
    for m in values:
        p = m.percentiles
        factor, unit = _DISPLAY.get(m.unit, (1.0, m.unit))
        table.add_row(
            shown_name(m.name), unit, *(_short(factor * v) for v in (p[5.0], p[50.0], p[95.0], m.worst)),
            str(m.worst_case),
        )  # fmt: skip
    console.print(table)
    if any(m.absolute for m in values):
        console.print(
            "|x.peak| …: signed peaks by their magnitude (impact and rebound are of similar "
            "size; either may be the larger)",
            highlight=False,
        )
    keys = list(next(iter(summary.worst_cases.values()), {}))
    if keys:
        worst = Table(title="Worst cases: the varied values")
        worst.add_column("metric", no_wrap=True)
        worst.add_column("case")
        for k in keys:
            worst.add_column(k)
        for m in values:
            row = summary.worst_cases.get(m.name, {})
            worst.add_row(shown_name(m.name), str(m.worst_case), *(_short(row[k]) for k in keys))
        console.print(worst)


_DISPLAY = {"m": (1e3, "mm"), "rad": (1e3, "mrad")}


def _short(value: float) -> str:
    return f"{value:.4g}"
