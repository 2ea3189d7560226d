"""Reading measurement tables (CSV) for identification, with one-line errors.

A table has a header row of column names, optionally with a unit in brackets
(``gap [m]``, as MagGuide writes its time series); the unit, when given, must be the SI
unit the column is read in. Lines starting with ``#`` and blank lines are skipped; extra
columns are ignored. Every value must be a finite number.

Examples
--------
>>> import tempfile, os
>>> with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
...     _ = f.write("gap [m],current,force\\n0.003,0,449.5\\n0.003,5,549.0\\n")
>>> cols = read_columns(f.name, {"gap": "m", "current": "A", "force": "N"})
>>> cols["force"].tolist()
[449.5, 549.0]
>>> os.unlink(f.name)
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..validation import read_csv_text

_HEADER = re.compile(r"^\s*([A-Za-z_][\w ]*?)\s*(?:\[([^\]]*)\])?\s*$")


def _describe(columns: Mapping[str, str]) -> str:
    return ", ".join(f"{k} [{u}]" for k, u in columns.items())


def _header(path: Path, row: list[str], wanted: Mapping[str, str]) -> dict[str, int]:
    """Column index of every wanted name present in the header row."""
    index: dict[str, int] = {}
    for j, cell in enumerate(row):
        m = _HEADER.match(cell)
        if not m:
            continue
        name, unit = m.group(1).strip().lower(), m.group(2)
        if name not in wanted:
            continue
        if name in index:
            raise DataError(f"{path}: column '{name}' appears twice")
        if unit is not None and unit.strip() != wanted[name]:
            raise DataError(
                f"{path}: column '{cell.strip()}': {name} is read in {wanted[name]}, "
                f"not {unit.strip()} (convert the column or drop the unit)"
            )
        index[name] = j
    return index


def read_columns(
    path: str | Path, required: Mapping[str, str], optional: Mapping[str, str] | None = None
) -> dict[str, np.ndarray]:
    """The named columns of a CSV file as float arrays (SI units).

    Parameters
    ----------
    path : path
        The CSV file.
    required : mapping
        Column name → SI unit, all needed.
    optional : mapping, optional
        Column name → SI unit, read when present.

    Returns
    -------
    dict of str to ndarray
        One array per column found (the required ones always).

    Raises
    ------
    DataError
        Missing file, missing column, a wrong unit, an empty table, a cell that is not a
        finite number.
    """
    p = Path(path)
    opt = dict(optional or {})
    wanted = {**required, **opt}
    text = read_csv_text(p, DataError)
    rows = [
        (n, row)
        for n, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    if not rows:
        raise DataError(f"{p}: empty file (need a header row with {_describe(required)})")
    index = _header(p, rows[0][1], wanted)
    missing = [k for k in required if k not in index]
    if missing:
        raise DataError(
            f"{p}: missing column(s) {', '.join(repr(k) for k in missing)} "
            f"(need {_describe(required)}" + (f"; optional {_describe(opt)})" if opt else ")")
        )
    if len(rows) < 2:
        raise DataError(f"{p}: no data rows below the header")
    out = {k: np.empty(len(rows) - 1) for k in index}
    for r, (line, row) in enumerate(rows[1:]):
        for name, j in index.items():
            cell = row[j].strip() if j < len(row) else ""
            try:
                value = float(cell)
            except ValueError:
                raise DataError(
                    f"{p}: line {line}, column '{name}': {cell!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise DataError(
                    f"{p}: line {line}, column '{name}': {cell} is not a finite number "
                    "(remove or fill the row)"
                )
            out[name][r] = value
    return out


def require_points(path: str | Path, n_points: int, n_parameters: int) -> None:
    """Refuse a fit with no more points than parameters (no residual, no standard errors).

    Raises
    ------
    DataError
    """
    if n_points <= n_parameters:
        raise DataError(
            f"{path}: {n_points} data point(s) for {n_parameters} parameters; need at least "
            f"{n_parameters + 1} (more points than parameters, for the standard errors)"
        )


def require_increasing(path: str | Path, name: str, values: np.ndarray, unit: str) -> None:
    """Refuse a column that does not increase strictly (a time axis).

    Raises
    ------
    DataError
    """
    bad = np.flatnonzero(np.diff(values) <= 0)
    if bad.size:
        k = int(bad[0])
        raise DataError(
            f"{path}: column '{name}' must increase strictly; row {k + 2} has "
            f"{values[k + 1]:g} {unit} after {values[k]:g} {unit}"
        )


__all__ = ["read_columns", "require_increasing", "require_points"]
