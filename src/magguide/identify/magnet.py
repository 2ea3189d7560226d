"""Fit the hybrid magnet's parameters to a static force map measured on one magnet.

The model is the one the simulation uses (``docs/model.md``, :mod:`magguide.model.magnet`)::

    Θ = N·i,   θ = 2·H_c·h_PM,   D = μ0·θ/B_R + 2δ
    Φ = μ0·A·(Θ + θ)/D,          F = Φ²/(μ0·A)

With the coil turns N known, the force depends on the magnet's parameters only through the
pole area A, the magnets' mmf θ = 2·H_c·h_PM and the equivalent length μ0·θ/B_R: **H_c and
h_PM enter only as their product**, so at most one of them can be fitted (by default the
height ``magnet.height`` is known from the configuration and the coercivity is fitted).
Which parameters a data set determines is decided from the Jacobian at the fit
(:mod:`magguide.identify.fit`): all points at one gap cannot separate A from B_R (unless the
optional flux column is measured), all at one current cannot separate θ from A.

B_R is fitted at the magnet's temperature ``magnet.temperature`` and reported (and written)
at ``magnet.reference_temperature`` through ``magnet.remanence_temperature_coefficient``.

Examples
--------
>>> import numpy as np
>>> from magguide import default_params
>>> from magguide.model.magnet import HybridMagnet
>>> p = default_params()
>>> gap, current = (a.ravel() for a in np.meshgrid(np.linspace(2e-3, 4e-3, 5), np.linspace(-15, 15, 7)))
>>> force = HybridMagnet.from_params(p).force(gap, p.coil.turns * current)
>>> res = identify_magnet(ForceMap(gap, current, force * (1 + 1e-4 * np.sin(7 * gap / 1e-3))), p)
>>> sorted(res.parameters), res.not_identifiable
(['magnet.coercivity', 'magnet.pole_area', 'magnet.remanence'], ())
>>> round(res.parameters["magnet.pole_area"].value * 1e3, 3)
1.0
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DataError
from ..params import MU0, Params, default_params
from .data import read_columns, require_points
from .fit import RUNS_P_VALUE, fit_log_parameters, runs_test
from .result import Estimate, Identification

KEYS: dict[str, str] = {
    "magnet.pole_area": "m²",
    "magnet.remanence": "T",
    "magnet.coercivity": "A/m",
    "magnet.height": "m",
}
"""Parameters the force map can be fitted for, with their units (order of the model)."""

DEFAULT_FIT: tuple[str, ...] = ("magnet.pole_area", "magnet.remanence", "magnet.coercivity")
"""Fitted by default; ``magnet.height`` and ``coil.turns`` come from the configuration."""

TEMPERATURE_KEYS: tuple[str, ...] = (
    "magnet.temperature",
    "magnet.reference_temperature",
    "magnet.remanence_temperature_coefficient",
)

COLUMNS = {"gap": "m", "current": "A", "force": "N"}
OPTIONAL = {"flux": "Wb"}


@dataclass(frozen=True)
class ForceMap:
    """A static force map of one magnet (SI): gap δ [m], coil current i [A], pull F [N],
    optionally the flux Φ [Wb] (both poles' common flux)."""

    gap: np.ndarray
    current: np.ndarray
    force: np.ndarray
    flux: np.ndarray | None = None

    @classmethod
    def from_csv(cls, path: str | Path) -> ForceMap:
        """Read columns ``gap`` [m], ``current`` [A], ``force`` [N] (optional ``flux`` [Wb]).

        Raises
        ------
        DataError
            Missing columns, non-finite cells, gaps that are not positive.
        """
        cols = read_columns(path, COLUMNS, OPTIONAL)
        if np.any(cols["gap"] <= 0):
            raise DataError(f"{path}: column 'gap' must be > 0 m (the air gap)")
        return cls(cols["gap"], cols["current"], cols["force"], cols.get("flux"))

    @property
    def n_points(self) -> int:
        """Rows."""
        return int(self.gap.size)


def model(values: np.ndarray, turns: float, gap, current):
    """Force [N] and flux [Wb] and their derivatives with respect to ln of
    (pole area, effective remanence, coercivity, height), each (n, 4)."""
    A, B, Hc, h = values
    theta_pm = 2.0 * Hc * h
    g = MU0 * theta_pm / B
    D = g + 2.0 * gap
    mmf = turns * current + theta_pm
    phi = MU0 * A * mmf / D
    F = phi * phi / (MU0 * A)
    dphi = np.column_stack(
        [
            phi,
            phi * g / D,
            MU0 * A * theta_pm / D - phi * g / D,
            MU0 * A * theta_pm / D - phi * g / D,
        ]
    )
    dF = 2.0 * phi[:, None] * dphi / (MU0 * A)
    dF[:, 0] -= F
    return F, phi, dF, dphi


def identify_magnet(
    data: ForceMap | str | Path,
    params: Params | None = None,
    fit: Sequence[str] = DEFAULT_FIT,
) -> Identification:
    """Fit the magnet's parameters to a force map by nonlinear least squares.

    Parameters
    ----------
    data : ForceMap or path
        The measurements (a CSV path: see :meth:`ForceMap.from_csv`).
    params : Params, optional
        Known values (``coil.turns``, the parameters not fitted, the temperatures) and the
        start values; default the defaults.
    fit : sequence of str
        Keys of :data:`KEYS` to fit.

    Returns
    -------
    Identification

    Raises
    ------
    ConfigError
        An unknown key in ``fit``.
    DataError
        Bad data or fewer points than parameters.
    """
    source = str(data) if not isinstance(data, ForceMap) else "data"
    fm = data if isinstance(data, ForceMap) else ForceMap.from_csv(data)
    p = params if params is not None else default_params()
    free = _free(fit)
    require_points(source, fm.n_points, len(free))
    if not np.any(fm.force):
        raise DataError(f"{source}: column 'force' is 0 N in every row (no pull to fit)")
    m = p.magnet
    start = np.array([m.pole_area, m.effective_remanence, m.coercivity, m.height])
    cols = [list(KEYS).index(k) for k in free]
    turns = float(p.coil.turns)
    sigma = _sigmas(fm, None)
    result = None
    for _ in range(2 if fm.flux is not None else 1):  # then with the residuals' own scale
        res_fn, jac_fn = _problem(fm, turns, start, cols, sigma)
        result = fit_log_parameters(res_fn, jac_fn, start[cols])
        start = start.copy()
        start[cols] = result.values
        sigma = _sigmas(fm, _channel_residuals(fm, turns, start))
    assert result is not None
    return _identification(fm, p, free, start, result, turns)


def _free(fit: Sequence[str]) -> list[str]:
    free = list(dict.fromkeys(fit))
    unknown = [k for k in free if k not in KEYS]
    if unknown or not free:
        raise ConfigError(
            f"--fit {unknown[0] if unknown else '(none)'}: must be one or more of "
            f"{', '.join(KEYS)}"
        )
    return [k for k in KEYS if k in free]


def _channel_residuals(fm: ForceMap, turns: float, values: np.ndarray):
    F, phi, _, _ = model(values, turns, fm.gap, fm.current)
    return F - fm.force, (None if fm.flux is None else phi - fm.flux)


def _sigmas(fm: ForceMap, residuals) -> tuple[float, float]:
    """Weights: the channels' rms first, then their residuals' rms (two channels only)."""
    if residuals is None or fm.flux is None:
        sf = float(np.sqrt(np.mean(fm.force**2))) or 1.0
        sp = 1.0 if fm.flux is None else float(np.sqrt(np.mean(fm.flux**2))) or 1.0
        return sf, sp
    rf, rp = residuals
    return float(np.sqrt(np.mean(rf**2))) or 1.0, float(np.sqrt(np.mean(rp**2))) or 1.0


def _problem(fm: ForceMap, turns: float, base: np.ndarray, cols: list[int], sigma):
    sf, sp = sigma

    def full(v):
        x = base.copy()
        x[cols] = v
        return model(x, turns, fm.gap, fm.current)

    def residuals(v):
        F, phi, _, _ = full(v)
        r = [(F - fm.force) / sf]
        if fm.flux is not None:
            r.append((phi - fm.flux) / sp)
        return np.concatenate(r)

    def jacobian(v):
        _, _, dF, dphi = full(v)
        J = [dF[:, cols] / sf]
        if fm.flux is not None:
            J.append(dphi[:, cols] / sp)
        return np.vstack(J)

    return residuals, jacobian


def _identification(fm, p, free, values, result, turns) -> Identification:
    m = p.magnet
    k_temp = m.effective_remanence / m.remanence  # B_R(T) = k·B_R(T_ref)
    rf, rp = _channel_residuals(fm, turns, values)
    parameters, missing = {}, []
    for j, key in enumerate(free):
        if not result.identifiable[j]:
            missing.append(key)
            continue
        scale = 1.0 / k_temp if key == "magnet.remanence" else 1.0
        parameters[key] = Estimate(
            float(result.values[j] * scale), float(result.std[j] * scale), KEYS[key]
        )
    fixed = ["coil.turns", *(k for k in KEYS if k not in free), *TEMPERATURE_KEYS]
    notes = _notes(fm, free, result, values)
    rms_f = float(np.sqrt(np.mean(rf**2)))
    notes.append(
        f"rms force residual {rms_f:.4g} N ({rms_f / np.sqrt(np.mean(fm.force**2)):.2%} of the "
        "rms force)"
        + ("" if rp is None else f", rms flux residual {np.sqrt(np.mean(rp**2)):.4g} Wb")
    )
    warnings = []
    order = np.lexsort((fm.current, fm.gap))
    p_runs = runs_test(rf[order])
    if p_runs < RUNS_P_VALUE:
        warnings.append(
            f"the force residuals are systematic, not noise (runs test p = {p_runs:.1e}): the "
            "hybrid-magnet model does not describe these data (saturation, fringing, iron?); "
            "the values are a best compromise, not measurements of the parameters"
        )
    config = _config(p, parameters)
    return Identification(
        parameters,
        tuple(fixed),
        tuple(missing),
        rms_f,
        fm.n_points,
        "N",
        tuple(notes),
        tuple(warnings),
        config,
    )


def _notes(fm, free, result, values) -> list[str]:
    notes = []
    names = np.array(free)
    for v in result.null_vectors:
        involved = set(names[np.abs(v) > 1e-6].tolist())
        if involved == {"magnet.coercivity", "magnet.height"}:
            notes.append(
                "magnet.coercivity and magnet.height enter the force only as their product "
                f"2·H_c·h_PM = {2 * values[2] * values[3]:.6g} A (the magnets' mmf): fix one of "
                "them in the configuration to fit the other"
            )
        elif involved:
            notes.append(
                f"{', '.join(sorted(involved))}: the data determine only a combination of them"
                + _why(fm)
            )
    for j, key in enumerate(free):
        if not result.structural[j] and not result.identifiable[j]:
            notes.append(f"{key}: its standard error exceeds half its value; not determined")
    return notes


def _why(fm: ForceMap) -> str:
    if np.unique(fm.gap).size == 1:
        return f" (every point is at the gap {fm.gap[0]:g} m: measure several gaps, or the flux)"
    if np.unique(fm.current).size == 1:
        return f" (every point is at the current {fm.current[0]:g} A: vary the current)"
    return ""


def _config(p: Params, parameters: dict[str, Estimate]) -> dict[str, dict[str, tuple]]:
    """The [magnet] and [coil] keys the fit used: fitted, fixed, or kept (not identifiable)."""
    m = p.magnet
    units = {**KEYS, "magnet.temperature": "°C", "magnet.reference_temperature": "°C"}
    units["magnet.remanence_temperature_coefficient"] = "1/K"
    magnet: dict[str, tuple] = {}
    for key in (*KEYS, *TEMPERATURE_KEYS):
        name = key.split(".", 1)[1]
        if key in parameters:
            e = parameters[key]
            magnet[name] = (e.value, f"{units[key]}, fitted, std {e.std:.3g}")
        else:
            magnet[name] = (getattr(m, name), f"{units[key]}, from the configuration")
    if "remanence" in magnet and "magnet.remanence" in parameters:
        v, c = magnet["remanence"]
        magnet["remanence"] = (v, c + f" (at {m.reference_temperature:g} °C)")
    coil = {"turns": (p.coil.turns, "-, from the configuration")}
    return {"magnet": magnet, "coil": coil}


__all__ = ["DEFAULT_FIT", "KEYS", "ForceMap", "identify_magnet", "model"]
