"""Shapes shared by the engine, its kernels and the results: the state and output
layouts, status and event codes, the step grid and the raw run. No numba here, so
:mod:`magguide.sim.results` reads a run without loading the compiler.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..errors import SimulationError

CURRENT_LIMIT_BAND = 0.05
"""Width of the current-limit foldback as a fraction of ``amplifier.current_limit`` [-]."""

CONTACT_DAMPING_DEPTH = 10e-6
"""Penetration over which a backup guide's damping ramps in [m] (continuous contact force)."""

N_ACC = 7
"""Number of energy accumulators in the state."""

ACCUMULATORS: tuple[str, ...] = (
    "electrical_input",
    "coil_loss",
    "external_work",
    "structural_dissipation",
    "contact_work",
    "gyroscopic_work",
    "rail_work",
)
"""Names of the energy accumulators [J]: ∫ΣU·i, ∫ΣR·i², ∫Q_ext·q̇, ∫q̇ᵀC_s q̇,
∫Q_contact·q̇, ∫g·q̇, ∫ΣF_j·ḋ_j."""

EVENT_KINDS: tuple[str, ...] = ("touchdown", "voltage_saturation", "current_limit")
"""Event kinds tracked per magnet."""

STATUS_OK, STATUS_GAP, STATUS_NONFINITE = 0, 1, 2
STATUS_TEXT = {
    STATUS_OK: "completed",
    STATUS_GAP: "a gap closed to zero (pole face on the rail): outside the model's range",
    STATUS_NONFINITE: "the state became non-finite",
}

# indices of the constants vector
_C_DELTA0, _C_RM_PM, _C_RM_GAP, _C_THETA_PM, _C_INV_MU0A, _C_TURNS, _C_RES = range(7)
_C_UMAX, _C_IMAX, _C_SLOPE, _C_BACKUP, _C_KB, _C_CB, _C_STEP, _C_NPTS = range(7, 15)
_N_CONST = 15

# istate layout
_I_SEG, _I_STATUS, _I_NEV, _I_DROPPED, _I_STOP = range(5)

EVENT_CAPACITY = 4096
"""Transitions recorded per chunk; more are counted as dropped."""


# ---------------------------------------------------------------------------------------------
# what the kernels are called with (the array layouts are described in magguide.sim._kernels)
# ---------------------------------------------------------------------------------------------


class KernelModel(NamedTuple):
    """The static arrays of one run: plant, mass segments, controller, sensor chain."""

    cols: np.ndarray  # (8, nm) magnets as columns: r (3), half, n (3), 0
    mag: np.ndarray  # (nm, 4) axis row, sign along the axis (unread), pair, sign in the pair
    pairs: np.ndarray  # (np, 2) int64 positive, negative magnet of each pair
    consts: np.ndarray  # (_N_CONST,) constants, the step h included
    snz: np.ndarray  # (n_nz, 4) structural nonzeros: row, column, K_s, C_s
    seg_start: np.ndarray  # (n_seg,) int64 first step of each mass segment
    body: np.ndarray  # (n_seg, 96) M⁻¹, first moments, inertia, jump of each segment
    ctl: np.ndarray  # (nxc + np, nxc + ny + np [+ 1]) controller matrix [, state limits]
    sens: np.ndarray  # (3, ny) sensor filter coefficient, quantisation, processing flag
    fpieces: np.ndarray  # (n, 3) piecewise-linear force columns: start, value, slope
    fptr: np.ndarray  # (n_col + 1,) int64 first piece of each column
    funits: np.ndarray  # (n_col, 6) generalised force per unit of each column
    acc: np.ndarray  # (n_acc, 8) accelerometers of an extended controller (0 rows: none)
    cend: np.ndarray  # (nxc + np,) int64 one past the last nonzero (x_c, y) column of ctl's rows


class KernelState(NamedTuple):
    """What a run carries from one chunk to the next (updated in place by the kernel)."""

    X: np.ndarray  # continuous state
    xc: np.ndarray  # digital controller state
    Upair: np.ndarray  # pair voltages (held between digital samples) [V]
    yf: np.ndarray  # sensor filter states
    istate: np.ndarray  # int64: segment, status, events in this chunk, dropped events, -
    flags: np.ndarray  # int64 per magnet: event bits at the last step
    extremes: np.ndarray  # (3, nm): min gap, max |i|, max |U|
    events: np.ndarray  # (EVENT_CAPACITY, 4) int64 transitions: step, magnet, kind, on


class KernelWork(NamedTuple):
    """Scratch arrays of the step kernels (which allocate nothing themselves)."""

    wm: np.ndarray  # (8, nm) magnet quantities
    Q: np.ndarray  # (8,) generalised force, contact and rail power
    y: np.ndarray  # (ny,) measurements
    v: np.ndarray  # controller work vector (x_c, y, U_sat − U)
    K: np.ndarray  # (3, nx) stage derivatives
    Xs: np.ndarray  # (nx,) stage state
    qd: np.ndarray  # (6,) velocities when a load joins


class ChunkInputs(NamedTuple):
    """The inputs of the steps of one chunk."""

    grid: np.ndarray  # int64: k0, n_steps, final, n_sub, n_out, continuous, ixc, nxc, iacc,
    #                   sample0, stages (StepGrid.stages)
    qext: np.ndarray  # (n, 3, 6) generalised external force at the stages (0 rows: none)
    d_in: np.ndarray  # (n, 3, nm) rail offsets at the stages (0 rows: none)
    dd_in: np.ndarray  # their rates
    noise: np.ndarray  # (n_samples, ny) measurement noise rows (or (1, ny) unused)
    has_noise: bool
    sin: np.ndarray  # (n_samples, 1 + n_inputs) per-sample inputs: ρ, input channels


@dataclass(frozen=True)
class StepGrid:
    """Fixed step grid: h = T/n_sub, outputs every ``output_every`` steps.

    Attributes
    ----------
    step : float
        h [s].
    substeps : int
        n_sub, steps per controller sample.
    output_every : int
        Steps per output row.
    n_steps : int
        Number of steps (a multiple of ``output_every``).
    stages : int
        Right-hand sides per step: 3, Kutta's third-order Runge–Kutta (stages at the step's
        start, midpoint and end), or 2, Heun's second-order method (start and end).
    """

    step: float
    substeps: int
    output_every: int
    n_steps: int
    stages: int = 3

    @classmethod
    def build(
        cls,
        sample_time: float,
        max_step: float,
        output_rate: float,
        duration: float,
        integrator: str = "rk3",
    ) -> StepGrid:
        """Grid for a run of ``duration`` s: n_sub = ⌈T/max_step⌉, outputs near output_rate;
        ``integrator`` ``"rk3"`` or ``"heun"`` (``simulation.integrator``).

        The duration is rounded up to a whole number of output intervals.
        """
        if not duration > 0:
            raise SimulationError(f"duration = {duration!r}: must be > 0 s")
        if integrator not in INTEGRATOR_STAGES:
            raise SimulationError(f"integrator = {integrator!r}: must be 'rk3' or 'heun'")
        h, n_sub, every = cls._steps(sample_time, max_step, output_rate)
        n_out = math.ceil(duration / (every * h) - 1e-9)
        return cls(h, n_sub, every, n_out * every, INTEGRATOR_STAGES[integrator])

    @staticmethod
    def _steps(sample_time: float, max_step: float, output_rate: float) -> tuple[float, int, int]:
        """(h [s], n_sub, steps per output row) of a grid."""
        n_sub = max(1, math.ceil(sample_time / max_step - 1e-9))
        h = sample_time / n_sub
        return h, n_sub, max(1, round(1.0 / (output_rate * h)))

    @classmethod
    def row_interval(cls, sample_time: float, max_step: float, output_rate: float) -> float:
        """Time between output rows [s] of the grids :meth:`build` makes with these settings."""
        h, _, every = cls._steps(sample_time, max_step, output_rate)
        return every * h

    @property
    def sample_time(self) -> float:
        """Controller sample period T = n_sub·h [s]."""
        return self.step * self.substeps

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return self.n_steps * self.step

    @property
    def n_rows(self) -> int:
        """Number of output rows (including t = 0 and the end)."""
        return self.n_steps // self.output_every + 1

    def step_of(self, t: float) -> int:
        """Index of the step boundary nearest to t [s] (input edges are snapped to it)."""
        return int(round(t / self.step))


def stage_times(k0: int, n: int, h: float) -> np.ndarray:
    """Times (n, 3) of the Runge–Kutta stages of steps k0..k0+n−1: start (right limit), mid,
    end (left).

    The limits are taken by offsetting the edges by 1e-9·h, so that a step profile whose
    edge lies on a step boundary is seen "on" in the step after the edge only.
    """
    k = np.arange(k0, k0 + n, dtype=float)
    eps = 1e-9 * h
    return np.stack([k * h + eps, (k + 0.5) * h, (k + 1.0) * h - eps], axis=1)


# ---------------------------------------------------------------------------------------------
# output layout
# ---------------------------------------------------------------------------------------------


INTEGRATOR_STAGES = {"rk3": 3, "heun": 2}
"""Right-hand sides per step of each ``simulation.integrator``."""


@dataclass(frozen=True)
class OutputLayout:
    """Column slices of the kernel's output rows."""

    n_magnets: int
    n_pairs: int

    def _offsets(self) -> dict[str, slice]:
        nm, npair = self.n_magnets, self.n_pairs
        sizes = [
            ("q", 6),
            ("qd", 6),
            ("flux", nm),
            ("gap", nm),
            ("current", nm),
            ("voltage", nm),
            ("force", nm),
            ("contact", nm),
            ("energy", N_ACC),
            ("pair_command", npair),
        ]
        out, i = {}, 0
        for name, n in sizes:
            out[name] = slice(i, i + n)
            i += n
        out["_width"] = slice(i, i)
        return out

    def __getitem__(self, name: str) -> slice:
        return self._offsets()[name]

    @property
    def width(self) -> int:
        """Number of columns."""
        return self._offsets()["_width"].start


# ---------------------------------------------------------------------------------------------
# Python driver
# ---------------------------------------------------------------------------------------------


@dataclass
class RawRun:
    """What the engine produced (SI units); :mod:`magguide.sim.results` turns it into Results."""

    time: np.ndarray
    rows: np.ndarray
    layout: OutputLayout
    events: list[tuple[int, int, int, int]]
    dropped_events: int
    extremes: np.ndarray
    status: int
    stop_time: float | None
    grid: StepGrid
    wall_time: float = 0.0
    final_state: np.ndarray = field(default_factory=lambda: np.zeros(0))
    final_controller_state: np.ndarray = field(default_factory=lambda: np.zeros(0))
