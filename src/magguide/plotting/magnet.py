"""Figures of the hybrid magnet."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..model.magnet import HybridMagnet
from ..params import Params, default_params
from . import (
    minus,
    save_figure,  # noqa: F401  (re-exported: its old home)
)


def plot_force_characteristic(
    params: Params | None = None, thetas: tuple[float, ...] | None = None
) -> Figure:
    """F(δ) of one magnet for several current linkages Θ, with the tangent plane at δ0.

    Parameters
    ----------
    params : Params, optional
        Parameter set; defaults to :func:`~magguide.params.default_params`.
    thetas : tuple of float, optional
        Current linkages Θ [A] to draw; default ±N·i_max/2, ±N·i_max/4 and 0.

    Returns
    -------
    matplotlib.figure.Figure
    """
    p = params if params is not None else default_params()
    mag = HybridMagnet.from_params(p)
    d0 = p.gap.nominal
    theta_max = p.coil.turns * p.amplifier.current_limit
    if thetas is None:
        thetas = tuple(theta_max * f for f in (-0.5, -0.25, 0.0, 0.25, 0.5))
    lin = mag.linearize(d0)
    delta = np.linspace(max(p.gap.backup * 0.5, 1e-5), 2.0 * d0, 300)
    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    for theta in thetas:
        (line,) = ax.plot(delta * 1e3, mag.force(delta, theta), label=f"Θ = {_signed(theta)} A")
        near = np.abs(delta - d0) < 0.6 * d0
        f_lin = lin.F0 + lin.F_theta * (theta - lin.theta0) + lin.F_delta * (delta[near] - d0)
        ax.plot(delta[near] * 1e3, f_lin, "--", color=line.get_color(), lw=1)
    ax.plot([d0 * 1e3], [lin.F0], "ko", label=f"working point, F0 = {lin.F0:.1f} N")
    ax.axvline(p.gap.backup * 1e3, color="0.5", ls=":",
               label=f"backup guides touch at {p.gap.backup * 1e3:g} mm")  # fmt: skip
    ax.set_xlabel("air gap δ [mm]")
    ax.set_ylabel("force F [N]")
    ax.set_ylim(0, 3 * lin.F0 * 2)
    ax.set_title(f"Hybrid magnet force F(δ, Θ); dashed: linearisation at δ0 = {d0 * 1e3:g} mm")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _signed(value: float) -> str:
    """``+1250``, ``0``, ``−2500``: a typographic minus, as on the axes, and no sign on 0."""
    text = f"{value:+.0f}"
    return "0" if text in ("+0", "-0") else minus(text)
