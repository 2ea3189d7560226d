"""Small HTML building blocks: escaping, number formatting, tables and inline figures.

Everything here returns strings of HTML that reference nothing outside the document:
figures are embedded as base64 PNG (``<img src="data:...">``) or as inline SVG.

Examples
--------
>>> fmt_number(-1.195e5)
'−1.195 × 10<sup>5</sup>'
>>> fmt_number(0.003)
'0.003'
>>> table(["key", "value"], [["a", 1.5]])  # doctest: +NORMALIZE_WHITESPACE
'<div class="table-wrap"><table><thead><tr><th>key</th><th class="num">value</th></tr></thead><tbody><tr><td>a</td><td class="num">1.5</td></tr></tbody></table></div>'
"""

from __future__ import annotations

import base64
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from html import escape
from typing import Any, Literal

import numpy as np
from matplotlib.figure import Figure

from ..conventions import strip_unit, unit_of  # noqa: F401  (re-exported: the report's)

FigureFormat = Literal["png", "svg"]

_DIGITS = 4


def esc(text: Any) -> str:
    """HTML-escape ``str(text)``, quotes included."""
    return escape(str(text), quote=True)


def fmt_number(value: Any, digits: int = _DIGITS) -> str:
    """Format a number for a table: ``digits`` significant digits, ``× 10<sup>n</sup>``
    for very large or small magnitudes, a true minus sign; other values via ``str``.

    Complex numbers are written ``a ± bj``; ``None`` and non-finite values as ``–``/``∞``.
    """
    if value is None:
        return "–"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, complex | np.complexfloating):
        re_part, im_part = float(value.real), float(value.imag)
        if im_part == 0.0:
            return fmt_number(re_part, digits)
        sign = "+" if im_part > 0 else "−"
        return f"{fmt_number(re_part, digits)} {sign} {fmt_number(abs(im_part), digits)}j"
    if isinstance(value, int | np.integer):
        return str(int(value)).replace("-", "−")
    if isinstance(value, float | np.floating):
        v = float(value)
        if math.isnan(v):
            return "–"
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if v == 0.0:
            return "0"
        mantissa, exp_text = f"{v:.{digits - 1}e}".split("e")
        exponent = int(exp_text)
        if -3 <= exponent < 5:
            decimals = max(digits - 1 - exponent, 0)
            text = f"{float(f'{v:.{digits - 1}e}'):.{decimals}f}"
            if "." in text:
                text = text.rstrip("0").rstrip(".")
            return text.replace("-", "−")
        m = mantissa.rstrip("0").rstrip(".") if "." in mantissa else mantissa
        return f"{m} × 10<sup>{exponent}</sup>".replace("-", "−")
    if isinstance(value, list | tuple | np.ndarray):
        return "(" + ", ".join(fmt_number(v, digits) for v in np.asarray(value).ravel()) + ")"
    return esc(value)


def _is_numeric(value: Any) -> bool:
    return isinstance(value, int | float | complex | np.number) and not isinstance(value, bool)


@dataclass(frozen=True)
class Raw:
    """A cell that is already HTML (not escaped, not formatted)."""

    html: str
    numeric: bool = False


def cell(value: Any) -> tuple[str, bool]:
    """HTML of one table cell and whether it is numeric (right-aligned)."""
    if isinstance(value, Raw):
        return value.html, value.numeric
    if isinstance(value, str):
        return esc(value), False
    return fmt_number(value), _is_numeric(value) or isinstance(value, list | tuple | np.ndarray)


def table(
    columns: Sequence[str],
    rows: Sequence[Sequence[Any]],
    *,
    caption: str | None = None,
    numeric_columns: Sequence[int] | None = None,
) -> str:
    """An HTML table; numbers are formatted with :func:`fmt_number` and right-aligned.

    Parameters
    ----------
    columns : sequence of str
        Column headings (plain text; units belong in them, e.g. ``"value [N]"``).
    rows : sequence of sequences
        Cells: str (escaped), numbers, vectors, or :class:`Raw` HTML.
    caption : str, optional
        Table caption (plain text).
    numeric_columns : sequence of int, optional
        Columns to right-align regardless of content; default: decided per cell.
    """
    numeric_columns = set(numeric_columns or ())
    rendered = []
    col_numeric = [i in numeric_columns for i in range(len(columns))]
    for row in rows:
        cells = [cell(v) for v in row]
        for i, (_, numeric) in enumerate(cells):
            if numeric and i < len(col_numeric):
                col_numeric[i] = True
        rendered.append(cells)
    head = "".join(
        f'<th class="num">{esc(c)}</th>' if col_numeric[i] else f"<th>{esc(c)}</th>"
        for i, c in enumerate(columns)
    )
    body = []
    for cells in rendered:
        tds = "".join(
            f'<td class="num">{html}</td>' if col_numeric[i] else f"<td>{html}</td>"
            for i, (html, _) in enumerate(cells)
        )
        body.append(f"<tr>{tds}</tr>")
    cap = f"<caption>{esc(caption)}</caption>" if caption else ""
    return (
        f'<div class="table-wrap"><table>{cap}<thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table></div>"
    )


def matrix(values: Any, row_labels: Sequence[str], col_labels: Sequence[str]) -> str:
    """A labelled numeric matrix as a table (first column: row labels)."""
    a = np.asarray(values)
    rows = [[Raw(f"<b>{esc(r)}</b>"), *a[i].tolist()] for i, r in enumerate(row_labels)]
    return table(["", *col_labels], rows, numeric_columns=range(1, len(col_labels) + 1))


def figure(
    fig: Figure,
    caption: str,
    *,
    fmt: FigureFormat = "png",
    dpi: int = 110,
    fig_id: str | None = None,
) -> str:
    """Embed a matplotlib figure as ``<figure>`` with a caption, nothing external.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (it is rendered, not modified).
    caption : str
        Caption text (plain text, escaped).
    fmt : {"png", "svg"}
        ``"png"``: a base64 ``data:`` URI in an ``<img>``; ``"svg"``: inline ``<svg>``
        with the text as paths (no fonts needed).
    dpi : int
        Resolution of the PNG [dots per inch].
    fig_id : str, optional
        ``id`` attribute of the ``<figure>``.
    """
    ident = f' id="{esc(fig_id)}"' if fig_id else ""
    if fmt == "png":
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
        data = base64.b64encode(buf.getvalue()).decode("ascii")
        body = f'<img src="data:image/png;base64,{data}" alt="{esc(caption)}">'
    elif fmt == "svg":
        import matplotlib

        buf = io.StringIO()
        with matplotlib.rc_context({"svg.fonttype": "path", "svg.hashsalt": fig_id or caption}):
            fig.savefig(buf, format="svg", bbox_inches="tight")
        svg = buf.getvalue()
        svg = svg[svg.index("<svg") :]
        body = svg.replace("<svg ", f'<svg role="img" aria-label="{esc(caption)}" ', 1)
    else:  # pragma: no cover - guarded by the callers
        raise ValueError(f"figure format {fmt!r}: must be 'png' or 'svg'")
    return f"<figure{ident}>{body}<figcaption>{esc(caption)}</figcaption></figure>"


def definition_list(items: Sequence[tuple[str, str]]) -> str:
    """A ``<dl>`` of (term, HTML description) pairs; terms are escaped."""
    inner = "".join(f"<dt>{esc(t)}</dt><dd>{d}</dd>" for t, d in items)
    return f"<dl>{inner}</dl>"


def paragraph(text: str) -> str:
    """An escaped ``<p>``."""
    return f"<p>{esc(text)}</p>"


def note(text: str, kind: Literal["info", "warn"] = "info") -> str:
    """A highlighted note box (escaped text)."""
    return f'<p class="note {kind}">{esc(text)}</p>'
