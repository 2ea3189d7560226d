"""The typer application, the ``plot`` command group and helpers shared by all commands."""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
from collections.abc import Collection, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console, ConsoleDimensions
from rich.table import Table
from typer import rich_utils as _rich_utils
from typer.core import TyperGroup

from .. import __version__
from ..errors import ConfigError
from ..jsonio import to_jsonable
from ..params import Params, load_params
from ..validation import apply_umask, check_writable_parent


class _Group(TyperGroup):
    """Typer's group with tidier help: no ``<bool>`` type column for flags.

    Typer prints a type for every option; for a flag (``--json``, ``--help``) it is the
    meaningless ``<bool>``. Every flag of the group and of its commands gets an empty
    metavar: the commands' when the command tree is built, the group's own (typer adds
    the completion options later) when its help is shown.
    """

    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        for command in self.commands.values():
            _hide_flag_types(command)

    def format_help(self, ctx: typer.Context, formatter: Any) -> None:
        _hide_flag_types(self)
        super().format_help(ctx, formatter)


def _hide_flag_types(command: Any) -> None:
    help_option = command.get_help_option(typer.Context(command))
    for param in (*command.params, help_option):
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""


def choices(*values: str) -> dict[str, Any]:
    """``typer.Option`` keywords of a text option with fixed values: the help lists them
    (``<paper|lqr|poles>``) and the shell completes them. The command still checks the
    value itself, so that a wrong one is a one-line error with exit status 2."""

    def complete(incomplete: str) -> list[str]:
        return [v for v in values if v.startswith(incomplete)]

    return {"metavar": "<" + "|".join(values) + ">", "autocompletion": complete}


# Help that is piped or captured (not a terminal) is laid out 100 columns wide instead of
# rich's 80, so that option values such as <paper|lqr|poles|comfort> are not broken.
if _rich_utils.MAX_WIDTH is None and not sys.stdout.isatty():
    _rich_utils.MAX_WIDTH = 100

# markdown help: brackets ([kg], [m/s]) stay text, ``code`` renders as code, lines reflow
app = typer.Typer(
    name="magguide",
    help="Model, design and simulate the electromagnetic guiding of a ropeless elevator car.",
    cls=_Group,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",
)
plot_app = typer.Typer(
    help="Write figures (PNG, SVG or PDF by the file's suffix).",
    cls=_Group,
    rich_markup_mode="markdown",
)
app.add_typer(plot_app, name="plot")


def command_group(name: str, help: str) -> typer.Typer:
    """A group of subcommands, ``magguide <name> …``; called without one it shows its help
    (exit status 0, as ``magguide plot``); its commands' flags show no ``<bool>``."""
    group = typer.Typer(help=help, cls=_Group, rich_markup_mode="markdown")
    group.callback(invoke_without_command=True)(_help_without_group_command)
    app.add_typer(group, name=name)
    return group


def _help_without_group_command(ctx: typer.Context) -> None:
    _help_without_command(ctx)


PIPED_WIDTH = 10_000
"""Line width when the output is not a terminal: wide enough never to cut a table cell."""


class _Console(Console):
    """A console without rich markup (units such as [kg] or [rad/s] are text) that, when
    its output is not a terminal (piped, redirected, captured), wraps and cuts nothing."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(markup=False, **kwargs)

    @property
    def size(self) -> ConsoleDimensions:
        size = super().size
        return size if self.is_terminal else ConsoleDimensions(PIPED_WIDTH, size.height)


console = _Console()
err_console = _Console(stderr=True)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"magguide {__version__}")
        raise typer.Exit()


def _help_without_command(ctx: typer.Context) -> None:
    """A group called without a command prints its help and exits with status 0."""
    if ctx.invoked_subcommand is None:
        typer.echo(ctx.get_help(), nl=False)
        raise typer.Exit(0)


@app.callback(invoke_without_command=True)
def _root(
    ctx: typer.Context,
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_print_version,
            is_eager=True,
            help="Print the MagGuide version and exit.",
        ),
    ] = False,
) -> None:
    _help_without_command(ctx)


@plot_app.callback(invoke_without_command=True)
def _plot(ctx: typer.Context) -> None:
    _help_without_command(ctx)


ConfigOption = Annotated[
    Path | None,
    typer.Option("--config", "-c", help="TOML file overriding the default parameters (SI units)."),
]
JsonOption = Annotated[
    bool, typer.Option("--json", help="Print machine-readable JSON instead of tables.")
]
OutputFileOption = Annotated[
    Path, typer.Option("--output", "-o", help="Figure file to write (.png, .svg, .pdf).")
]


PROGRESS_AFTER = 2.0
"""A progress bar appears once a run has taken this long [s]; shorter runs show none."""


class RunProgress:
    """A progress bar on stderr for long runs, in the style of the sweep's: a label, the
    bar, what is done, the elapsed time and the ETA.

    ``progress(t, duration)`` reports one run at simulated time ``t`` of ``duration``
    [s] (``duration = 0``: a run without time reports); for several runs (``magguide
    comfort``), :meth:`case` names the next one and ``progress(t, duration, case=k,
    n_cases=n)`` places it in the whole. The bar appears only after
    :data:`PROGRESS_AFTER` seconds, and only on a terminal.

    Examples
    --------
    >>> import io
    >>> from rich.console import Console
    >>> out = io.StringIO()
    >>> bar = RunProgress("simulating", after=0.0, console=Console(file=out, width=100,
    ...                   force_terminal=True))
    >>> bar(0.5, 2.0)
    >>> bar.close()
    >>> "0.50 / 2.00 s" in out.getvalue() and "ETA" in out.getvalue()
    True
    """

    def __init__(self, label: str, *, after: float = PROGRESS_AFTER, console=None) -> None:
        self.label = label
        self.after = after
        self.console = console if console is not None else err_console
        self.t0 = time.perf_counter()
        self.name = ""
        self.bar = None
        self.task = None

    def case(self, name: str) -> None:
        """Name the run that starts next (shown beside the bar)."""
        self.name = name

    def __call__(self, t: float, duration: float, case: int = 0, n_cases: int = 1) -> None:
        detail = f"{t:.2f} / {duration:.2f} s" if duration > 0 else ""
        if n_cases > 1:
            detail = ", ".join(
                filter(None, (f"case {case + 1} of {n_cases}: {self.name}", detail))
            )
        if self.bar is None:
            if time.perf_counter() - self.t0 < self.after or not self.console.is_terminal:
                return
            from rich.progress import (
                BarColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(
                TextColumn(self.label, markup=False),
                BarColumn(),
                TextColumn("{task.fields[detail]}", markup=False),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=self.console,
                transient=True,
            )
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=float(n_cases), detail=detail)
            self.bar.tasks[0].start_time -= time.perf_counter() - self.t0  # elapsed since start
        done = case + (min(t / duration, 1.0) if duration > 0 else 0.0)
        self.bar.update(self.task, completed=done, total=float(n_cases), detail=detail)

    def close(self) -> None:
        """Remove the bar (it is transient)."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


ZeroPowerOption = Annotated[
    bool | None,
    typer.Option(
        "--zero-power",
        help="Zero-power control: integrate the coil current instead of the gap, so that the "
        "permanent magnets carry static loads and the currents go to zero "
        "(default: controller.zero_power).",
    ),
]


OutputRateOption = Annotated[
    float | None,
    typer.Option(
        "--output-rate",
        help="Rate of the output samples [Hz] (simulation.output_rate, default 2000; allowed "
        "(0, 1e6]): what a run keeps in memory grows with it; lower it for long runs.",
    ),
]


def params_from_option(
    config: Path | None, zero_power: bool | None = None, output_rate: float | None = None
) -> Params:
    """Defaults, overridden by the ``--config`` file when given, ``--zero-power`` and
    ``--output-rate`` (validated like the file's values: one line naming the field)."""
    p = load_params(config)
    over: dict[str, Any] = {}
    if zero_power is not None:
        over["controller"] = {"zero_power": bool(zero_power)}
    if output_rate is not None:
        over["simulation"] = {"output_rate": output_rate}
    return p.with_overrides(over) if over else p


def print_json(value: Any) -> None:
    """Print ``value`` as indented JSON on stdout."""
    typer.echo(json.dumps(to_jsonable(value), indent=2))


def full_precision() -> bool:
    """Whether tables show every digit: when stdout is not a terminal (piped, redirected)."""
    return not console.is_terminal


def print_table(title: str, columns: list[str], rows: list[list[Any]]) -> None:
    """Print a rich table with string-formatted cells (:func:`fmt`).

    On a terminal the table fits its width; piped, nothing is cut and numbers keep every
    digit (round-trip ``repr``).
    """
    table = Table(title=title)
    for col in columns:
        table.add_column(col)
    for row in rows:
        table.add_row(*(fmt(v) for v in row))
    console.print(table)


def fmt(value: Any, digits: int = 6) -> str:
    """Human formatting of numbers and vectors: ``digits`` significant digits on a
    terminal, every digit (``repr``) when stdout is not one (:func:`full_precision`)."""
    if isinstance(value, float | np.floating):
        return repr(float(value)) if full_precision() else f"{float(value):.{digits}g}"
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(fmt(v, digits) for v in value) + "]"
    return str(value)


def check_figure_path(path: Path, flag: str = "--output") -> None:
    """Refuse, before any work is done, a figure path matplotlib cannot write: another
    suffix than .png, .svg or .pdf, a folder, or a place that cannot be written."""
    if path.suffix.lower() not in {".png", ".svg", ".pdf"}:
        raise ConfigError(f"{flag} {path}: figure suffix must be .png, .svg or .pdf")
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder, expected a figure file")
    check_writable_parent(path, flag)


def write_figure(fig: Any, path: Path, flag: str = "--output") -> Path:
    """Save a figure; an I/O error becomes one :class:`ConfigError` line."""
    from ..plotting.magnet import save_figure

    try:
        return save_figure(fig, path)
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot write: {exc.strerror or exc}") from None


def check_output_folder(out: Path, outputs: Collection[str], flag: str = "--out") -> None:
    """Refuse to replace what is not MagGuide's output: a file, or a folder that is neither
    empty nor an earlier output folder (one holding every file of ``outputs``)."""
    out = Path(out)
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise ConfigError(f"{flag} {out}: exists and is not a folder (MagGuide replaces no file)")
    if Path.cwd().resolve().is_relative_to(out.resolve()):  # '', '.', '..': found at the swap
        raise ConfigError(
            f"{flag} {str(out) or repr('')}: is the working folder or holds it, and an output "
            "folder is replaced as a whole; give a new folder (e.g. out/run1)"
        )
    if out.is_dir() and any(out.iterdir()):
        if not (outputs and all((out / f).is_file() for f in outputs)):
            first = sorted(p.name for p in out.iterdir())[0]
            raise ConfigError(
                f"{flag} {out}: the folder holds files MagGuide did not write (e.g. {first}) "
                "and would be replaced as a whole; give a new or empty folder"
            )
    check_writable_parent(out, flag)


@contextmanager
def atomic_directory(out: Path, outputs: Collection[str] = ()) -> Iterator[Path]:
    """Write an output folder all at once: yield a temporary sibling, then swap it in.

    ``out`` must be new, empty, or an earlier output folder (:func:`check_output_folder`):
    a user's file or folder is never replaced. On any error
    the temporary folder is removed and an existing ``out`` is left as it was, so no
    partial output is ever left looking like results. The folder gets the permissions of
    the umask (not the 0700 of :func:`tempfile.mkdtemp`).
    """
    out = Path(out)
    check_output_folder(out, outputs)
    parent = out.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=parent))
    try:
        apply_umask(tmp)
        yield tmp
        old = None
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=parent))
            out.rename(old / out.name)
        tmp.rename(out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
