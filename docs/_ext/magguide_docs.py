"""Sphinx directives that generate MagGuide's reference pages from the code at build time.

``.. magguide-config::``
    The configuration reference: every section of :class:`magguide.params.Params`, every
    key with its type, default, unit, allowed range and meaning, read from the pydantic
    models.
``.. magguide-cli::``
    The command-line reference: every command of the typer application with its usage,
    arguments and options, read from the application itself.
``.. magguide-linearisation::``
    The magnet linearisation at the default working point, computed.
``.. magguide-design-poles::``
    Open- and closed-loop poles of the default design (method ``paper``), computed.

These directives produce reStructuredText and parse it, so use them in ``.rst`` pages.
"""

from __future__ import annotations

import math
import re
import types
import typing
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles


def _unit_and_text(description: str | None) -> tuple[str, str]:
    from magguide.conventions import strip_unit, unit_of

    return unit_of(description), strip_unit(description)


def _literal(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    if value is None:
        text = "None"
    text = text.replace("`", "'")
    return f"``{text}``" if text else "``''``"


def _type_name(annotation: Any) -> str:
    text = getattr(annotation, "__name__", None) or str(annotation)
    text = text.replace("typing.", "")
    return text


def _constraints(info) -> str:
    parts = []
    for meta in info.metadata:
        for attr, sym in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
            value = getattr(meta, attr, None)
            if value is not None:
                parts.append(f"{sym} {value:g}" if isinstance(value, float) else f"{sym} {value}")
    return ", ".join(parts)


def _cell(text: str) -> list[str]:
    """A list-table cell: ``text`` may be empty."""
    return [text if text else "–"]


def _list_table(header: list[str], rows: list[list[str]], widths: str) -> list[str]:
    lines = [".. list-table::", "   :header-rows: 1", f"   :widths: {widths}", ""]
    for row in [header, *rows]:
        first = True
        for cell in row:
            bullet = "   * - " if first else "     - "
            lines.append(bullet + (cell if cell else "–"))
            first = False
    lines.append("")
    return lines


def _sections(model, prefix: str = ""):
    """(dotted section name, model) of every section and nested table, parents first."""
    from pydantic import BaseModel

    for name, field in model.model_fields.items():
        sub = field.annotation
        if isinstance(sub, type) and issubclass(sub, BaseModel):
            path = f"{prefix}{name}"
            yield path, sub
            yield from _sections(sub, f"{path}.")


def config_reference_lines() -> list[str]:
    """reStructuredText of the configuration reference (nested tables such as
    ``[sensors.accelerometers]`` after their parent section)."""
    from magguide.params import Params

    lines: list[str] = []
    for section, model in _sections(Params):
        doc = (model.__doc__ or "").strip()
        title = f"[{section}]"
        lines += [title, "-" * len(title), "", doc, ""]
        rows = []
        for key, info in model.model_fields.items():
            unit, text = _unit_and_text(info.description)
            if info.default_factory is not None:
                default = info.default_factory()
            else:
                default = info.default
            if isinstance(default, float) and math.isfinite(default):
                default_text = f"``{default:g}``"
            elif hasattr(type(default), "model_fields"):  # a nested table
                default_text = f"see ``[{section}.{key}]``"
            else:
                default_text = _literal(default)
            rows.append(
                [
                    f"``{key}``",
                    f"``{_type_name(info.annotation)}``",
                    default_text,
                    unit.replace("*", r"\*"),
                    _constraints(info),
                    text.replace("*", r"\*").replace("|", r"\|"),
                ]
            )
        lines += _list_table(
            ["key", "type", "default", "unit", "allowed", "meaning"], rows, "auto"
        )
    return lines


class ConfigReference(SphinxDirective):
    """``.. magguide-config::`` — the generated configuration reference."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        return _parse(self, config_reference_lines())


def cli_reference_lines() -> list[str]:
    """reStructuredText of every command of the ``magguide`` typer application."""
    from typer.main import get_command

    import magguide.cli as cli

    root = get_command(cli.app)
    context_cls = type(root).context_class
    root_ctx = context_cls(root, info_name="magguide")
    lines: list[str] = []
    for path, cmd, ctx in _walk(root, root_ctx, ["magguide"], context_cls):
        if cmd is root:
            continue
        title = " ".join(path)
        lines += [title, "-" * len(title), ""]
        help_text = (cmd.help or "").strip()
        lines += [_rst_text(help_text), ""]
        usage = cmd.get_usage(ctx).removeprefix("Usage: ").strip()
        lines += [".. code-block:: console", "", f"   $ {usage}", ""]
        records = []
        for param in cmd.params:
            if getattr(param, "hidden", False):
                continue
            record = param.get_help_record(ctx)
            if record is None:
                continue
            term, text = record
            records.append((term, text))
        if records:
            lines += ["**Arguments and options**", ""]
            for term, text in records:
                lines += [f"``{term}``", f"   {_rst_text(text) or '–'}", ""]
        if hasattr(cmd, "commands"):
            subs = ", ".join(f"``{name}``" for name in cmd.commands)
            lines += [f"Sub-commands: {subs}.", ""]
    return lines


def _walk(cmd, ctx, path, context_cls):
    yield path, cmd, ctx
    for name, sub in getattr(cmd, "commands", {}).items():
        sub_ctx = context_cls(sub, info_name=name, parent=ctx)
        yield from _walk(sub, sub_ctx, [*path, name], context_cls)


def _rst_text(text: str) -> str:
    """Help text as one safe reStructuredText paragraph (markup characters escaped)."""
    text = " ".join(text.split())
    return re.sub(r"([*`|_\\])", r"\\\1", text)


class CliReference(SphinxDirective):
    """``.. magguide-cli::`` — the generated command-line reference."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        return _parse(self, cli_reference_lines())


def _fmt(value: float, digits: int = 4) -> str:
    return f"{value:.{digits}g}"


def linearisation_lines() -> list[str]:
    """The default magnet linearisation as a table."""
    import magguide

    lin = magguide.linearize()
    rows = [
        ["F₀", _fmt(lin.F0), "N"],
        ["F_Θ", _fmt(lin.F_theta), "N/A"],
        ["F_δ", _fmt(lin.F_delta), "N/m"],
        ["Φ₀", _fmt(lin.Phi0), "Wb"],
        ["Φ_Θ", _fmt(lin.Phi_theta), "Wb/A"],
        ["Φ_δ", _fmt(lin.Phi_delta), "Wb/m"],
        ["L", _fmt(lin.L), "H"],
        ["k_n = −2 F_δ", _fmt(lin.negative_stiffness), "N/m"],
    ]
    return _list_table(["coefficient", "value", "unit"], rows, "30 30 20")


class LinearisationTable(SphinxDirective):
    """``.. magguide-linearisation::`` — computed linearisation coefficients."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        return _parse(self, linearisation_lines())


def _poles_text(values) -> str:
    import numpy as np

    out = []
    vals = sorted(np.asarray(values, dtype=complex), key=lambda z: (z.real, -z.imag))
    for z in vals:
        if z.imag < -1e-9:
            continue
        if z.imag > 1e-9:
            out.append(f"{z.real:.2f} ± {z.imag:.2f}j")
        else:
            out.append(f"{z.real:.2f}")
    return ", ".join(out)


def design_pole_lines() -> list[str]:
    """Open- and closed-loop poles of the default continuous design (method paper)."""
    from magguide.control.design import design_controller

    design = design_controller()
    rows = [
        [
            f"``{cd.coordinate}``",
            _poles_text(cd.open_loop_poles),
            _poles_text(cd.closed_loop_poles),
        ]
        for cd in design.coordinates
    ]
    return _list_table(
        ["coordinate", "open loop [rad/s]", "closed loop [rad/s]"], rows, "14 40 46"
    )


class DesignPoles(SphinxDirective):
    """``.. magguide-design-poles::`` — computed poles of the default design."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        return _parse(self, design_pole_lines())


def scenario_lines() -> list[str]:
    """The built-in scenarios, read from their TOML files."""
    from magguide.sim.scenarios import builtin_scenarios, load_scenario

    rows = []
    for name in sorted(builtin_scenarios()):
        sc = load_scenario(name)
        parts = []
        for f in sc.forces:
            parts.append(
                f"{f.profile} {f.magnitude:g} N along {tuple(round(v, 3) for v in f.direction)} "
                f"at {f.point} m from {f.start:g} s"
                + (f" for {f.duration:g} s" if f.duration is not None else "")
            )
        for ld in sc.loads:
            where = (
                f"floor fraction {ld.floor_fraction}"
                if ld.floor_fraction is not None
                else f"{ld.position} m"
            )
            parts.append(f"{ld.mass:g} kg at {where} from {ld.start:g} s")
        rows.append(
            [
                f"``{name}``",
                _rst_text(sc.description),
                f"{sc.duration:g}",
                _rst_text("; ".join(parts)),
            ]
        )
    return _list_table(
        ["scenario", "description", "duration [s]", "forces and loads"], rows, "auto"
    )


class ScenarioTable(SphinxDirective):
    """``.. magguide-scenarios::`` — the built-in scenarios."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        return _parse(self, scenario_lines())


def scenario_metric_lines() -> list[str]:
    """Measured peaks, settling times and limits of every built-in scenario under both
    controllers (simulated when the documentation is built)."""
    import magguide
    from magguide.model.topology import COORDINATE_UNITS, COORDINATES
    from magguide.sim.scenarios import builtin_scenarios

    lines: list[str] = []
    for name in sorted(builtin_scenarios()):
        runs = {
            c: magguide.simulate(name, controller=c).metrics() for c in ("continuous", "digital")
        }
        rows = []
        for coord, unit in zip(COORDINATES, COORDINATE_UNITS, strict=True):
            row = [f"``{coord}``", "mm" if unit == "m" else "mrad"]
            for m in runs.values():
                cm = m.coordinates[coord]
                row += [
                    f"{cm.peak * 1e3:+.4g}",
                    f"{cm.t_peak:.3f}",
                    "not settled" if cm.settling_time is None else f"{cm.settling_time:.3f}",
                ]
            rows.append(row)
        lines += [f".. rubric:: {name}", ""]
        lines += _list_table(
            ["coordinate", "unit", "peak, continuous", "at [s]", "settling [s]",
             "peak, digital", "at [s]", "settling [s]"],
            rows,
            "auto",
        )  # fmt: skip
        limits = [
            ["smallest gap [mm]", *(f"{m.min_gap * 1e3:.3f}" for m in runs.values())],
            ["largest current [A]", *(f"{m.max_current:.2f}" for m in runs.values())],
            ["largest voltage [V]", *(f"{m.max_voltage:.2f}" for m in runs.values())],
            ["coil energy [J]", *(f"{m.coil_energy:.3g}" for m in runs.values())],
            ["touchdown", *("yes" if m.touchdown else "no" for m in runs.values())],
            ["saturation", *("yes" if m.saturation else "no" for m in runs.values())],
        ]
        lines += _list_table(["", "continuous", "digital 10 kHz"], limits, "auto")
    return lines


class ScenarioMetrics(SphinxDirective):
    """``.. magguide-scenario-metrics::`` — every built-in scenario simulated."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        return _parse(self, scenario_metric_lines())


def _figure_wall_impact(controller: str):
    import magguide

    return magguide.simulate("wall-impact", controller=controller).plot_deviations()


def _figure_pole_map():
    import magguide
    from magguide.plotting.design import plot_poles

    return plot_poles(magguide.design_controller())


FIGURES = {
    "wall-impact-continuous": lambda: _figure_wall_impact("continuous"),
    "wall-impact-digital": lambda: _figure_wall_impact("digital"),
    "pole-map": _figure_pole_map,
}
"""Figures a page can embed with ``.. magguide-figure:: NAME`` (computed at build time)."""


class GeneratedFigure(SphinxDirective):
    """``.. magguide-figure:: NAME`` — a figure computed at build time, embedded in the
    HTML as a base64 PNG; the directive's content is its caption."""

    required_arguments = 1
    has_content = True

    def run(self) -> list[nodes.Node]:
        import base64
        import io
        from html import escape

        name = self.arguments[0]
        if name not in FIGURES:
            raise self.error(f"unknown figure {name!r} (known: {', '.join(FIGURES)})")
        buf = io.BytesIO()
        FIGURES[name]().savefig(buf, format="png", dpi=100, bbox_inches="tight")
        data = base64.b64encode(buf.getvalue()).decode("ascii")
        caption = " ".join(self.content)
        html = (
            f'<figure class="magguide-figure"><img src="data:image/png;base64,{data}" '
            f'alt="{escape(caption or name)}" style="max-width:100%">'
            f"<figcaption>{escape(caption)}</figcaption></figure>"
        )
        return [nodes.raw("", html, format="html")]


API_GROUPS: dict[str, tuple[str, ...]] = {
    "model": ("params", "magnet", "topology", "carbody", "errors"),
    "design": ("controller", "linear", "design", "analysis", "observer"),
    "simulation": ("scenarios", "simulation", "engine", "results", "reference"),
    "comfort": ("travel", "rails", "motor", "ride", "comfort", "rollerguide"),
    "sweep": ("sweep",),
    "report": ("report", "plotting"),
}
"""API page → module name prefixes (below ``magguide.``); modules matching none of them are
listed on the ``other`` page, so every module is documented without editing these pages."""


def package_modules() -> list[str]:
    """Every public module of the package (the CLI is documented on its own page)."""
    import pkgutil

    import magguide

    names = []
    for info in pkgutil.walk_packages(magguide.__path__, prefix="magguide."):
        parts = info.name.split(".")
        if any(part.startswith("_") for part in parts) or parts[1] == "cli":
            continue
        names.append(info.name)
    return names


def _group_of(module: str) -> str:
    rest = module.removeprefix("magguide.")
    for group, prefixes in API_GROUPS.items():
        if any(rest == p or rest.startswith(p + ".") for p in prefixes):
            return group
    return "other"


def api_lines(group: str) -> list[str]:
    """``automodule`` sections of the modules of one API group, in the group's order."""
    modules = [m for m in package_modules() if _group_of(m) == group]
    order = API_GROUPS.get(group, ())

    def rank(m: str) -> tuple[int, str]:
        rest = m.removeprefix("magguide.")
        for i, p in enumerate(order):
            if rest == p or rest.startswith(p + "."):
                return i, m
        return len(order), m

    lines: list[str] = []
    for module in sorted(modules, key=rank):
        lines += [f"``{module}``", "-" * (len(module) + 4), ""]
        lines += [f".. automodule:: {module}", ""]
        if any(module == f"magguide.{p}" for p in ("sweep", "report", "plotting")):
            lines += ["   :no-members:", ""]
    if not lines:
        lines = ["No module in this group.", ""]
    return lines


class ApiGroup(SphinxDirective):
    """``.. magguide-api:: GROUP`` — the API reference of one group of modules."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        group = self.arguments[0]
        if group not in (*API_GROUPS, "other"):
            raise self.error(f"unknown API group {group!r}")
        return _parse(self, api_lines(group))


def _parse(directive: SphinxDirective, lines: list[str]) -> list[nodes.Node]:
    container = nodes.container()
    content = StringList(lines, source="<magguide generated>")
    nested_parse_with_titles(directive.state, content, container)
    return container.children


_SPAN_RE = re.compile(r"(``.+?``|:?[\w:]*`[^`]+`_?)")


def _escape_plain(text: str) -> str:
    """Escape ``|`` and unpaired ``*`` in plain (non-literal) docstring text.

    Docstrings write absolute values as ``|a|`` and unpacking as ``(2, *z.shape)``; in
    reStructuredText those start substitutions and emphasis. A single ``*`` is kept only
    when the next single ``*`` closes it (``*word*``); text inside backticks is left alone.
    """
    text = text.replace("|", "\\|")
    stars = [
        k
        for k, ch in enumerate(text)
        if ch == "*" and text[k - 1 : k] != "*" and text[k + 1 : k + 2] != "*"
    ]
    escape: set[int] = set()
    n = 0
    while n < len(stars):
        k = stars[n]
        opens = k + 1 < len(text) and not text[k + 1].isspace()
        nxt = stars[n + 1] if n + 1 < len(stars) else None
        closes = nxt is not None and not text[nxt - 1].isspace()
        if opens and closes:
            n += 2
            continue
        if opens:
            escape.add(k)
        n += 1
    return "".join("\\*" if k in escape else ch for k, ch in enumerate(text))


def escape_docstring_lines(lines: list[str]) -> None:
    """Make plain-text math in docstrings safe for reStructuredText, in place."""
    in_literal_block = False
    for n, line in enumerate(lines):
        stripped = line.strip()
        if stripped.startswith(">>>") or stripped.startswith("..."):
            continue
        if in_literal_block and stripped and not line.startswith((" ", "\t")):
            in_literal_block = False
        if stripped.endswith("::"):
            in_literal_block = True
        if in_literal_block and not stripped.endswith("::"):
            continue
        parts = _SPAN_RE.split(line)
        lines[n] = "".join(p if k % 2 else _escape_plain(p) for k, p in enumerate(parts))


def _process_docstring(app, what, name, obj, options, lines) -> None:
    escape_docstring_lines(lines)


def _skip_type_aliases(app, what, name, obj, skip, options):
    """Skip module-level type aliases (``Outcome = tuple[...]``): autodoc would document
    them as classes and fail on their signature."""
    alias_types = (types.GenericAlias, types.UnionType, type(typing.List[int]))  # noqa: UP006
    if isinstance(obj, alias_types):
        return True
    return None


def setup(app) -> dict[str, Any]:
    app.connect("autodoc-process-docstring", _process_docstring)
    app.connect("autodoc-skip-member", _skip_type_aliases)
    app.add_directive("magguide-config", ConfigReference)
    app.add_directive("magguide-cli", CliReference)
    app.add_directive("magguide-linearisation", LinearisationTable)
    app.add_directive("magguide-design-poles", DesignPoles)
    app.add_directive("magguide-scenarios", ScenarioTable)
    app.add_directive("magguide-scenario-metrics", ScenarioMetrics)
    app.add_directive("magguide-figure", GeneratedFigure)
    app.add_directive("magguide-api", ApiGroup)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
