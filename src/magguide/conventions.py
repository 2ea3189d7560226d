"""Conventions shared by every stage: the generalised coordinates, their units, and the
observer kinds. No dependencies, so every module may import it.

Examples
--------
>>> from magguide.conventions import COORDINATES, COORDINATE_UNITS
>>> dict(zip(COORDINATES, COORDINATE_UNITS))["beta"]
'rad'
"""

from __future__ import annotations

import re

COORDINATES: tuple[str, ...] = ("x", "y", "alpha", "beta", "gamma", "phi")
"""Names of the generalised coordinates q = (x, y, α, β, γ, φ), in order (docs/model.md §1)."""

COORDINATE_UNITS: tuple[str, ...] = ("m", "m", "rad", "rad", "rad", "rad")
"""SI unit of each coordinate."""

OBSERVER_KINDS: tuple[str, ...] = ("kalman", "luenberger")
"""Observers of realistic sensing (``[observer] kind``)."""

_UNIT_RE = re.compile(r"\s*\[([^\[\]]*)\]")


def _unit_match(description: str | None) -> re.Match | None:
    """The ``[...]`` that holds the unit: the last one without a comma, so that a range
    after it (``in [1e-9, 0.05]``) or a list (``[re, im]``) is not taken for it."""
    matches = [m for m in _UNIT_RE.finditer(description or "") if "," not in m.group(1)]
    return matches[-1] if matches else None


def unit_of(description: str | None) -> str:
    """The unit of a parameter's description: its last ``[...]`` that is not a range, or
    ``""`` (every field of :class:`magguide.params.Params` names its unit so).

    Examples
    --------
    >>> unit_of("working air gap δ0 [m], in (0, 50 mm)")
    'm'
    >>> unit_of("coil resistance R [Ω]")
    'Ω'
    >>> unit_of("Bryson: allowed gap deviation [m], in [1e-9, 0.05]")
    'm'
    """
    m = _unit_match(description)
    return m.group(1) if m else ""


def strip_unit(description: str | None) -> str:
    """``description`` without its ``[unit]`` (see :func:`unit_of`).

    Examples
    --------
    >>> strip_unit("working air gap δ0 [m], in (0, 50 mm)")
    'working air gap δ0, in (0, 50 mm)'
    >>> strip_unit("Bryson: allowed gap deviation [m], in [1e-9, 0.05]")
    'Bryson: allowed gap deviation, in [1e-9, 0.05]'
    """
    m = _unit_match(description)
    if m is None:
        return description or ""
    return (description[: m.start()] + description[m.end() :]).strip()
