"""Report sections on the system model: parameters, magnet linearisation, topology, car body."""

from __future__ import annotations

import re

import numpy as np

from ..model.carbody import mass_matrix
from ..model.magnet import linearize
from ..model.topology import Topology
from ..params import Params, default_params
from .html import FigureFormat, Raw, esc, figure, matrix, strip_unit, table, unit_of
from .template import Section

COORDINATE_LABELS = ("x", "y", "α", "β", "γ", "φ")
"""Display names of the six coordinates q = (x, y, α, β, γ, φ)."""

COORDINATE_UNITS = ("m", "m", "rad", "rad", "rad", "rad")
"""SI units of the six coordinates."""


_ROLE_RE = re.compile(r":[\w:]+:`~?([^`<]+?)(?:\s*<[^>]*>)?`")


def plain_text(doc: str) -> str:
    """A docstring paragraph as plain text: Sphinx roles reduced to their target (its
    last part with ``~``), double backticks removed, lines joined.

    Examples
    --------
    >>> plain_text("Rails (see :mod:`magguide.ride.rails`), ``x`` and :func:`~a.b`.")
    'Rails (see magguide.ride.rails), x and b.'
    """

    def target(m: re.Match) -> str:
        name = m.group(1)
        return (
            name.rsplit(".", 1)[-1] if m.group(0).startswith(":") and "`~" in m.group(0) else name
        )

    return " ".join(_ROLE_RE.sub(target, doc).replace("``", "").split())


def parameters_section(params: Params) -> Section:
    """Every parameter in use, by section, with unit, meaning and a mark where it
    differs from the built-in default."""
    defaults = default_params().to_dict()
    current = params.to_dict()
    parts = [
        "<p>All values in SI units. Values that differ from MagGuide's defaults "
        "(docs/model.md §7) are marked <b>changed</b>.</p>"
    ]
    for name, values in current.items():
        model = type(getattr(params, name))
        rows = _parameter_rows(name, model, values, defaults[name])
        doc = plain_text((model.__doc__ or "").strip().split("\n\n")[0])
        parts.append(f"<h3>[{esc(name)}]</h3><p>{esc(doc)}</p>")
        parts.append(table(["key", "value", "unit", "meaning", ""], rows))
    return Section("parameters", "Parameters", "\n".join(parts))


def _parameter_rows(prefix: str, model, values: dict, defaults: dict) -> list[list]:
    """Rows (key, value, unit, meaning, changed) of one parameter table. A nested table
    (``controller.comfort``, ``sensors.accelerometers``) gets a row of its own and one row
    per key under it, ``controller.comfort.weight`` …: written as one value, its dict ran
    to 300 characters on one line and pushed the table's other columns out of view."""
    rows = []
    for key, value in values.items():
        info = model.model_fields[key]
        sub = info.annotation
        nested = isinstance(value, dict) and hasattr(sub, "model_fields")
        changed = value != defaults.get(key)
        if isinstance(value, dict) and not nested:
            value = "; ".join(f"{k}: {fmt_text(v)}" for k, v in value.items()) or "none"
        rows.append(
            [
                Raw(f"<code>{esc(prefix)}.{esc(key)}</code>"),
                Raw("table, below") if nested else value,
                Raw(esc(unit_of(info.description)) or "–"),
                Raw(f'<span class="desc">{esc(strip_unit(info.description))}</span>'),
                Raw('<b class="yes">changed</b>' if changed else ""),
            ]
        )
        if nested:
            rows += _parameter_rows(f"{prefix}.{key}", sub, value, defaults.get(key) or {})
    return rows


def fmt_text(value) -> str:
    """A value of a plain (not parameter-model) dict as short text."""
    if isinstance(value, list | tuple):
        return "[" + ", ".join(fmt_text(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)


_LIN_ROWS = (
    ("F0", "F_0", "force of one magnet at the working point", "N"),
    ("F_theta", "F_Θ", "force per current linkage ∂F/∂Θ", "N/A"),
    ("F_delta", "F_δ", "force per gap ∂F/∂δ (negative stiffness of one magnet)", "N/m"),
    ("Phi0", "Φ_0", "flux at the working point", "Wb"),
    ("Phi_theta", "Φ_Θ", "flux per current linkage ∂Φ/∂Θ", "Wb/A"),
    ("Phi_delta", "Φ_δ", "flux per gap ∂Φ/∂δ", "Wb/m"),
    ("L", "L", "differential inductance N²·Φ_Θ", "H"),
)


def linearisation_section(params: Params, fmt: FigureFormat = "png") -> Section:
    """The magnet's working point and analytic Taylor coefficients (paper eq. 10, 11),
    with the force characteristic."""
    from ..plotting.magnet import plot_force_characteristic

    lin = linearize(params)
    data = lin.to_dict()
    rows = [
        [Raw(f"<i>{esc(sym)}</i>"), data[key], unit, desc] for key, sym, desc, unit in _LIN_ROWS
    ]
    rows.append(
        [
            Raw("<i>k</i><sub>n</sub>"),
            lin.negative_stiffness,
            "N/m",
            "negative stiffness of one opposed pair, −2·F_δ",
        ]
    )
    tau = lin.L / params.coil.resistance
    rows.append([Raw("<i>τ</i>"), tau, "s", "coil time constant L/R"])
    intro = (
        f"<p>One hybrid U-core magnet linearised at the working gap "
        f"δ<sub>0</sub> = {params.gap.nominal * 1e3:g} mm and Θ<sub>0</sub> = {lin.theta0:g} A "
        f"(the permanent magnets carry the bias force). Coefficients are analytic "
        f"(docs/model.md §3).</p>"
    )
    fig = plot_force_characteristic(params)
    body = intro + table(["symbol", "value", "unit", "meaning"], rows)
    body += figure(
        fig,
        "Force of one magnet over the air gap for several current linkages; dashed: the "
        "linearisation at the working point; dotted: the backup guides.",
        fmt=fmt,
        fig_id="fig-magnet",
    )
    return Section("linearisation", "Magnet linearisation", body)


def topology_section(params: Params, topology: Topology) -> Section:
    """Actuator layout, pair Jacobian J (s = J q) and the car's mass matrix."""
    rows = [
        [
            a["name"],
            a["package"],
            a["pair"],
            "+" if a["sign"] > 0 else "−",
            tuple(a["position"]),
            tuple(a["direction"]),
        ]
        for a in topology.table()
    ]
    actuators = table(
        ["magnet", "package", "pair", "sign", "position [m]", "pull direction [-]"], rows
    )
    j = matrix(
        topology.J,
        [f"s{k + 1}" for k in range(topology.n_pairs)],
        [f"{c} [{u}]" for c, u in zip(COORDINATE_LABELS, COORDINATE_UNITS, strict=True)],
    )
    c = table(
        ["coordinate", "c = diag(JᵀJ)", "unit"],
        [
            [c, v, "-" if u == "m" else "m²"]
            for c, v, u in zip(COORDINATE_LABELS, topology.c, COORDINATE_UNITS, strict=True)
        ],
    )
    M = mass_matrix(params)
    mass = matrix(M, list(COORDINATE_LABELS), list(COORDINATE_LABELS))
    body = (
        f"<p>{topology.n_actuators} magnets in {topology.n_pairs} opposed pairs. Gap sensor k "
        "measures s<sub>k</sub>, the car's displacement along pair k's positive direction "
        "[m]; s = J q with q = (x, y, α, β, γ, φ) in m and rad. "
        f"The columns of J are {'orthogonal: the six coordinates decouple' if topology.decoupled else 'not orthogonal: the coordinates couple'} "
        "in the linear model.</p>"
        f"{actuators}<h3>Pair Jacobian J</h3>{j}"
        f'<div class="tables"><div><h3>Column norms</h3>{c}</div>'
        f"<div><h3>Mass matrix M of the empty car</h3><p>kg, kg·m and kg·m².</p>{mass}</div></div>"
    )
    return Section("topology", "Guide topology and car body", body)


def finite(values) -> bool:
    """Whether every entry of ``values`` is finite."""
    return bool(np.all(np.isfinite(np.asarray(values, dtype=complex))))
