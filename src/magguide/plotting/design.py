"""Figures of a per-DOF design: pole-zero map and Bode plot of the loops."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..control.analysis import frequency_response
from ..control.design import Design
from . import minus

_LABELS = {"x": "x", "y": "y", "alpha": "α", "beta": "β", "gamma": "γ", "phi": "φ"}


def _title(design: Design) -> str:
    if design.sample_rate is None:
        return f"method '{design.method}', continuous"
    delay = ", one sample delay" if design.delay else ""
    return f"method '{design.method}', digital {design.sample_rate:g} Hz{delay}"


def plot_poles(design: Design) -> Figure:
    """Pole map per coordinate: open-loop plant poles and closed-loop poles (s-plane).

    Like the paper's pole-zero diagram, one panel per coordinate; the transfer Ũ → q̃ has
    no finite zeros, so only poles appear. Digital designs show the s-plane equivalents
    ``ln(z)/T`` of their z-plane poles (a deadbeat pole at z = 0 is counted in the title,
    not drawn); poles far outside the cluster (LQR's fast pole) are listed at the left
    edge (◄ value) instead of squeezing the axes.

    Parameters
    ----------
    design : Design
        The six per-DOF designs.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> fig = plot_poles(design_controller())
    >>> len(fig.axes)
    6
    """
    fig = Figure(figsize=(9.5, 6.2), layout="constrained")
    axes = fig.subplots(2, 3)
    for ax, cd in zip(axes.ravel(), design.coordinates, strict=True):
        ol, cl = cd.open_loop_poles, cd.closed_loop_poles
        finite = cl[np.isfinite(cl.real)]
        both = np.concatenate([ol, finite])
        view = _view_radius(np.abs(both))
        ax.axvline(0.0, color="0.3", lw=0.8)
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.axvspan(0.0, 10 * view, color="tab:red", alpha=0.06, lw=0)
        # one test decides drawn or listed, with a tolerance: ln(z)/T of a digital pole and
        # its continuous twin may differ in the last bits (a tie once put a pole in both)
        edge = view * (1.0 + 1e-9)
        ol_in, cl_in = (p[np.abs(p) <= edge] for p in (ol, finite))
        ax.plot(ol_in.real, ol_in.imag, "x", ms=10, mew=2, color="tab:red", label="open loop")
        ax.plot(
            cl_in.real,
            cl_in.imag,
            "o",
            ms=8,
            mfc="none",
            mew=1.8,
            color="tab:blue",
            label="closed loop",
        )
        x_left = -1.15 * view - 0.02 * view
        x_right = max(float(np.max(ol_in.real, initial=0.0)), 0.0) * 1.2 + 0.08 * view
        ax.set_xlim(x_left, x_right)
        im = np.abs(np.concatenate([ol_in.imag, cl_in.imag]))
        ylim = max(float(np.max(im, initial=0.0)) * 1.25, 0.25 * view)
        ax.set_ylim(-ylim, ylim)
        off = [(p, "tab:blue") for p in finite[np.abs(finite) > edge] if p.imag >= 0]
        off += [(p, "tab:red") for p in ol[np.abs(ol) > edge] if p.imag >= 0]
        for k, (p, color) in enumerate(sorted(off, key=lambda v: v[0].real, reverse=True)):
            ax.annotate(
                minus(f"◄ {p.real:.4g}" + (f"±{p.imag:.3g}j" if p.imag else "")),
                (x_left, 0.0),
                xytext=(4, 8 + 12 * k),
                textcoords="offset points",
                fontsize=8,
                color=color,
            )
        n_deadbeat = int(np.sum(~np.isfinite(cl.real)))
        extra = f"  (+{n_deadbeat} at z = 0)" if n_deadbeat else ""
        ax.set_title(f"{_LABELS[cd.coordinate]}{extra}", fontsize=11)
        ax.set_xlabel("Re s [rad/s]")
        ax.set_ylabel("Im s [rad/s]")
        ax.grid(True, alpha=0.3)
    # below the panels: in the x panel it covered an LQR design's closed-loop pole
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncols=2,
               fontsize=9)  # fmt: skip
    plane = "" if design.sample_rate is None else " (s = ln z / T)"
    fig.suptitle(f"Pole map per coordinate — {_title(design)}{plane}")
    return fig


def _view_radius(mags: np.ndarray, gap: float = 4.0) -> float:
    """Radius of the pole cluster; poles beyond the highest gap of ``gap``× are off-scale."""
    m = np.sort(mags[mags > 0])
    if m.size == 0:
        return 1.0
    jumps = np.nonzero(m[1:] > gap * m[:-1])[0]
    return float(m[jumps[-1]] if jumps.size else m[-1])


STYLES = {
    "x": ("tab:blue", "-"),
    "y": ("tab:orange", "-"),
    "alpha": ("tab:green", "--"),
    "beta": ("tab:red", "-"),
    "gamma": ("tab:purple", ":"),
    "phi": ("tab:brown", "-."),
}
"""Colour and line style per coordinate: x, α and γ have nearly the same loop, so they
differ in dash pattern as well as colour."""


def _frequencies(design: Design, n_points: int) -> np.ndarray:
    w_hi = 1e4 if design.sample_rate is None else np.pi * design.sample_rate
    return np.geomspace(1.0, w_hi, n_points)


def plot_bode(design: Design, n_points: int = 600) -> Figure:
    """Bode plot of each coordinate's loop ``L = K (sI − A)⁻¹ B`` with the margins marked.

    Gain crossovers are marked on the magnitude (dots at 0 dB) and the phase margins on the
    phase (vertical bars from −180° to the phase at crossover); digital loops are drawn up
    to the Nyquist frequency. The coordinates differ in colour and dash pattern, and an
    inset magnifies the crossovers, where the nearly equal loops of x, α and γ separate.

    Parameters
    ----------
    design : Design
        The six per-DOF designs.
    n_points : int
        Frequency points per curve.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> fig = plot_bode(design_controller(method="lqr"))
    >>> len(fig.axes), len(fig.axes[0].child_axes)  # magnitude, phase; the inset
    (2, 1)
    """
    fig = Figure(figsize=(9, 7.5), layout="constrained")
    ax_mag, ax_ph = fig.subplots(2, 1, sharex=True)
    w = _frequencies(design, n_points)
    crossovers = [cd.margins.gain_crossover for cd in design.coordinates]
    crossovers = [c for c in crossovers if np.isfinite(c)]
    drawn = []  # (ω, |L| [dB], style, crossover) of each loop, for the inset
    for cd in design.coordinates:
        color, style = STYLES[cd.coordinate]
        L = frequency_response(cd.loop_transfer, w)
        phase = np.degrees(np.unwrap(np.angle(L)))
        # bring the phase near the crossover into (−360°, 0°] for reading off the margin
        m = cd.margins
        ref = np.degrees(np.angle(frequency_response(cd.loop_transfer, m.gain_crossover)[0]))
        ref = ref - 360.0 if ref > 0 else ref
        i_c = int(np.argmin(np.abs(w - m.gain_crossover)))
        phase = phase + 360.0 * np.round((ref - phase[i_c]) / 360.0)
        label = f"{_LABELS[cd.coordinate]}: PM {m.phase_margin_deg:.0f}°, GM {_gm_text(m)}"
        db = 20 * np.log10(np.abs(L))
        kw = {"color": color, "ls": style, "lw": 1.6}
        ax_mag.semilogx(w, db, label=label, **kw)
        ax_ph.semilogx(w, phase, **kw)
        drawn.append((w, db, kw, m.gain_crossover))
        if np.isfinite(m.gain_crossover):
            ax_mag.plot([m.gain_crossover], [0.0], "o", color=color, ms=6)
            ax_ph.plot([m.gain_crossover] * 2, [-180.0, ref], color=color, lw=2.5, alpha=0.8)
    ax_mag.axhline(0.0, color="0.3", lw=0.8)
    if crossovers:
        inset = ax_mag.inset_axes(_inset_bounds(ax_mag, drawn))
        for w_, db, kw, crossover in drawn:
            inset.semilogx(w_, db, **kw)
            if np.isfinite(crossover):
                inset.plot([crossover], [0.0], "o", color=kw["color"], ms=5)
        _zoom_on_crossovers(inset, crossovers)
    ax_ph.axhline(-180.0, color="0.3", lw=0.8, ls="--")
    ax_mag.set_ylabel("|L| [dB]")
    ax_ph.set_ylabel("phase of L [deg]")
    ax_ph.set_xlabel("ω [rad/s]")
    ax_ph.set_ylim(-360, 0)
    ax_ph.set_yticks(np.arange(-360, 1, 45))
    for ax in (ax_mag, ax_ph):
        ax.grid(True, which="both", alpha=0.3)
    ax_mag.legend(fontsize=8, ncols=2, loc="upper right")
    fig.suptitle(f"Loop transfer at the plant input — {_title(design)}")
    return fig


INSET_SIZE = (0.34, 0.36)
"""Width and height of the Bode plot's crossover inset [fraction of the magnitude axes]."""

INSET_PLACES = ((0.07, 0.08), (0.07, 0.16), (0.07, 0.24), (0.36, 0.08), (0.36, 0.16))
"""Lower-left corners the inset may take [fraction of the magnitude axes], in order of
preference; :func:`_inset_bounds` takes the first that no curve crosses."""

_INSET_TITLE = 0.09
_INSET_TICKS = 0.07
"""Room above the inset for its title and below it for its tick labels [axes fraction]."""


def _inset_bounds(ax, drawn) -> tuple[float, float, float, float]:
    """Where the crossover inset covers no curve, and its title sits on no curve and not
    on the 0 dB line: the first of :data:`INSET_PLACES` that is clear, else the one
    crossed by the fewest curve points (with the axes' final limits)."""
    ax.autoscale_view()
    to_axes = ax.transData + ax.transAxes.inverted()
    points = np.vstack([to_axes.transform(np.column_stack([w, db])) for w, db, *_ in drawn])
    zero = to_axes.transform([(1.0, 0.0)])[0, 1]
    width, height = INSET_SIZE
    best, best_cost = None, np.inf
    for x0, y0 in INSET_PLACES:
        x_in = (points[:, 0] >= x0) & (points[:, 0] <= x0 + width)
        y_in = (points[:, 1] >= y0 - _INSET_TICKS) & (points[:, 1] <= y0 + height + _INSET_TITLE)
        cost = int(np.sum(x_in & y_in))
        cost += 1000 * int(y0 + height <= zero <= y0 + height + _INSET_TITLE)
        if cost < best_cost:
            best, best_cost = (x0, y0, width, height), cost
        if cost == 0:
            break
    return best


def _zoom_on_crossovers(ax, crossovers: list[float]) -> None:
    """±12 % around the median gain crossover and ±1.5 dB: where nearly equal loops part."""
    centre = float(np.median(crossovers))
    lo, hi = centre / 1.12, centre * 1.12
    ax.set_xlim(lo, hi)
    ax.set_ylim(-1.5, 1.5)
    ticks = [t for t in np.linspace(lo, hi, 5)]
    ax.set_xticks(ticks, [f"{t:.0f}" for t in ticks])
    ax.minorticks_off()
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.grid(True, alpha=0.3)
    ax.tick_params(labelsize=7)
    ax.set_title("zoom on the crossovers: |L| [dB] over ω [rad/s]", fontsize=7)


NYQUIST_RADIUS = 2.0
"""The Nyquist plot shows |L| true up to this radius and logarithmically compressed
beyond it (angles kept), so that −1 and the large arcs fit one panel."""

NYQUIST_MAX = 30.0
"""The Nyquist curves start where |L| falls below this value (towards ω → 0 the
integrator's pole sends them to infinity) [-]."""


NYQUIST_TICKS = (-30.0, -10.0, -2.0, 0.0, 2.0, 10.0, 30.0)
"""Tick values of the Nyquist axes: true values of Re L and Im L on the axes [-]."""

NYQUIST_RINGS = (2.0, 5.0, 10.0)
"""Circles of constant |L| drawn faintly in the Nyquist plots [-]."""


def _compress_radius(r: float) -> float:
    """The drawn radius of a true |L| = ``r``."""
    if r <= NYQUIST_RADIUS:
        return float(r)
    return float(NYQUIST_RADIUS * (1.0 + np.log(r / NYQUIST_RADIUS)))


def _compress(L: np.ndarray) -> np.ndarray:
    r = np.abs(L)
    big = r > NYQUIST_RADIUS
    scale = np.ones_like(r)
    scale[big] = NYQUIST_RADIUS * (1.0 + np.log(r[big] / NYQUIST_RADIUS)) / r[big]
    return L * scale


def plot_nyquist(design: Design, n_points: int = 2000) -> Figure:
    """Nyquist plot of each coordinate's loop, with the encirclement count of −1.

    The plants are open-loop unstable (P poles of L in the right half plane; the torsion
    has none), so the Nyquist criterion ``Z = N + P`` is what shows the closed loop
    stable: each panel gives P, the clockwise encirclements N of −1
    (:func:`magguide.control.analysis.nyquist_check`, on the full contour) and Z. Solid:
    ω > 0 (arrow: increasing ω, at the gain crossover), dashed: ω < 0; the circle around
    −1 has the stability margin as radius (the curve's closest approach). Radii beyond
    |L| = 2 are compressed logarithmically (angles kept), and the curves start where
    |L| < 30: towards ω → 0 the integrator's pole closes them through an arc at infinity.

    Parameters
    ----------
    design : Design
        The six per-DOF designs.
    n_points : int
        Frequency points per curve.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> fig = plot_nyquist(design_controller())
    >>> fig.axes[0].get_title()
    'x: P = 1, N = −1 → Z = 0, stable'
    """
    from ..control.analysis import nyquist_check

    fig = Figure(figsize=(9.5, 7.2), layout="constrained")
    axes = fig.subplots(2, 3)
    w = np.geomspace(1e-3, 1e4 if design.sample_rate is None else np.pi * design.sample_rate,
                     n_points)  # fmt: skip
    edge = NYQUIST_RADIUS * (1.0 + np.log(NYQUIST_MAX / NYQUIST_RADIUS))
    for ax, cd in zip(axes.ravel(), design.coordinates, strict=True):
        color, _ = STYLES[cd.coordinate]
        L = frequency_response(cd.loop_transfer, w)
        keep = np.abs(L) <= NYQUIST_MAX
        Lc = _compress(L[keep])
        ax.plot(Lc.real, Lc.imag, color=color, lw=1.6, label="ω > 0")
        ax.plot(Lc.real, -Lc.imag, color=color, lw=1.0, ls="--", label="ω < 0")
        m = cd.margins
        if np.isfinite(m.gain_crossover):
            a, b = _compress(frequency_response(cd.loop_transfer, [m.gain_crossover,
                                                                   m.gain_crossover * 1.05]))  # fmt: skip
            ax.annotate("", xy=(b.real, b.imag), xytext=(a.real, a.imag),
                        arrowprops={"arrowstyle": "->", "color": color, "lw": 1.6})  # fmt: skip
        t = np.linspace(0, 2 * np.pi, 200)
        ax.plot(np.cos(t), np.sin(t), color="0.6", lw=0.6, ls=":", label="|L| = 1")
        ax.plot(-1 + m.stability_margin * np.cos(t), m.stability_margin * np.sin(t),
                color="tab:red", lw=0.8, ls="--", label="stability margin")  # fmt: skip
        ax.plot([-1.0], [0.0], "+", color="tab:red", ms=12, mew=2)
        ax.axhline(0.0, color="0.3", lw=0.6)
        ax.axvline(0.0, color="0.3", lw=0.6)
        check = nyquist_check(cd.model, cd.gains)
        verdict = "stable" if check.stable else "UNSTABLE"
        ax.set_title(
            f"{_LABELS[cd.coordinate]}: P = {check.unstable_open_loop}, "
            f"N = {check.encirclements:d} → Z = {check.unstable_closed_loop}, {verdict}".replace(
                "-", "−"
            ),
            fontsize=10,
        )
        for r in NYQUIST_RINGS:  # circles of true |L|: the compression keeps them round
            ax.plot(*(_compress_radius(r) * np.array([np.cos(t), np.sin(t)])), color="0.88",
                    lw=0.6, zorder=0)  # fmt: skip
        ax.set_xlim(-edge, edge)
        ax.set_ylim(-edge, edge)
        ax.set_aspect("equal")
        # ticks at the true values of L on the axes: beyond |L| = 2 the plot's own
        # coordinates are compressed radii and would read as wrong values
        ticks = [_compress_radius(abs(v)) * np.sign(v) for v in NYQUIST_TICKS]
        labels = [minus(f"{v:g}") for v in NYQUIST_TICKS]
        ax.set_xticks(ticks, labels, fontsize=8)
        ax.set_yticks(ticks, labels, fontsize=8)
        ax.set_xlabel("Re L")
        ax.set_ylabel("Im L")
    # one legend for all panels, below them (in a panel it covered the curve); in grey,
    # since each panel has its coordinate's colour
    handles = [
        Line2D([], [], color="0.3", lw=1.6, label="ω > 0 (arrow: increasing ω)"),
        Line2D([], [], color="0.3", lw=1.0, ls="--", label="ω < 0"),
        Line2D([], [], color="0.6", lw=0.6, ls=":", label="|L| = 1"),
        Line2D(
            [],
            [],
            color="0.88",
            lw=0.6,
            label=f"|L| = {', '.join(f'{r:g}' for r in NYQUIST_RINGS)}",
        ),  # fmt: skip
        Line2D([], [], color="tab:red", lw=0.8, ls="--", label="stability margin around −1"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    fig.suptitle(
        f"Nyquist plots of the loops at the plant input — {_title(design)}\n"
        f"Z = N + P closed-loop poles in the RHP (N: clockwise encirclements of −1); "
        f"radius compressed beyond |L| = {NYQUIST_RADIUS:g}",
        fontsize=10,
    )
    return fig


def plot_sensitivity(design: Design, n_points: int = 600) -> Figure:
    """Sensitivity ``|S| = |1/(1 + L)|`` of each loop at the plant input, peaks marked.

    The peak ``M_s = max |S|`` is the inverse of the stability margin (the Nyquist curve's
    closest approach to −1): a disturbance at the plant input is amplified by at most
    ``M_s``. With full-state feedback the loops here keep ``M_s`` close to 1, reached
    towards high frequencies (digital: at the Nyquist frequency).

    Parameters
    ----------
    design : Design
        The six per-DOF designs.
    n_points : int
        Frequency points per curve.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> fig = plot_sensitivity(design_controller())
    >>> len(fig.axes[0].get_legend().get_texts())
    6
    """
    fig = Figure(figsize=(9, 5), layout="constrained")
    ax = fig.add_subplot()
    w = _frequencies(design, n_points)
    for cd in design.coordinates:
        color, style = STYLES[cd.coordinate]
        S = 1.0 / (1.0 + frequency_response(cd.loop_transfer, w))
        db = 20 * np.log10(np.abs(S))
        k = int(np.argmax(db))
        ms = 1.0 / cd.margins.stability_margin
        ms_db = 20 * np.log10(ms)
        ms_db = 0.0 if abs(ms_db) < 0.005 else ms_db  # no "−0.00 dB"
        # a continuous loop's |S| still rises at the plot's end: its peak is approached
        # as ω → ∞, not reached at the last frequency drawn
        at = ("as ω → ∞" if design.sample_rate is None and k == w.size - 1
              else f"at {w[k]:.3g} rad/s")  # fmt: skip
        ax.semilogx(w, db, color=color, ls=style, lw=1.6,
                    label=f"{_LABELS[cd.coordinate]}: M_s = {ms:.4f} "
                          f"({ms_db:+.2f} dB) {at}")  # fmt: skip
        ax.plot([w[k]], [db[k]], "o", color=color, ms=6)
    ax.axhline(0.0, color="0.3", lw=0.8)
    worst = max(1.0 / cd.margins.stability_margin for cd in design.coordinates)
    # right, below the curves' plateau and above the legend: at the top left it sat on
    # the 0 dB line
    ax.text(0.98, 0.80, f"largest M_s = {worst:.4f}: a disturbance at\nthe plant input is "
            "amplified at most\nby this factor (full-state loops;\nwith observers the loop "
            "there differs)", transform=ax.transAxes, ha="right", va="top", fontsize=8,
            bbox={"facecolor": "white", "alpha": 0.85, "lw": 0})  # fmt: skip
    ax.set_xlabel("ω [rad/s]")
    ax.set_ylabel("|S| [dB]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right", title="peak M_s = 1 / stability margin",
              title_fontsize=8)  # fmt: skip
    fig.suptitle(f"Sensitivity at the plant input, |S| = |1/(1 + L)| — {_title(design)}")
    return fig


def _gm_text(m) -> str:
    parts = []
    if m.gain_margin_lower > 0:
        parts.append(f"×{m.gain_margin_lower:.2g}")
    if np.isfinite(m.gain_margin_upper):
        parts.append(f"×{m.gain_margin_upper:.3g}")
    if not parts:
        return "∞"
    return (
        " … ".join(parts)
        if len(parts) == 2
        else (f"{parts[0]} … ∞" if m.gain_margin_lower > 0 else f"0 … {parts[0]}")
    )
