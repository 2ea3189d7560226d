"""Compiled simulation engine: the nonlinear guided car under a linear controller.

The state of the continuous part is ``X = (q [6], q̇ [6], Φ [n_magnets], x_c [continuous
controller], E [7 energy accumulators])``. One right-hand side (MODEL.md §3–4):

- Kinematics, exact for planar rail faces: a car half rotates by
  ``R = Rz(ψ)·Ry(β)·Rx(α)`` (ψ = γ ± φ/2, see :func:`magguide.carbody.rotation_matrix`),
  a car point moves by ``u(r) = t + (R − I) r`` and magnet j's gap is
  ``δ_j = δ0 − n_j·u(r_j) + d_j(t)`` with ``d_j`` a rail-surface offset input.
- Magnets: ``Θ = Φ·Rm(δ) − 2·Hc·hPM``, ``i = Θ/N``, ``F = Φ²/(μ0·A)`` along ``n_j``,
  ``dΦ/dt = (U − R·i)/N``. Generalised forces with the *exact* ``∂u/∂q`` at the current
  pose, so that the magnets' mechanical power equals ``−Σ F_j (δ̇_j − ḋ_j)`` exactly.
- Backup guides: a one-sided contact at each magnet, ``F_c = max(0, k_b·p + c_b·r(p)·ṗ)``
  for a penetration ``p = δ_backup − δ > 0``, pushing along ``−n_j``; the damping ramps in,
  ``r(p) = min(1, p/10 µm)`` (:data:`CONTACT_DAMPING_DEPTH`), so that the force does not jump
  at first contact (a Kelvin–Voigt contact would, and would make the RHS discontinuous).
- Amplifiers: coil voltage clipped at ±U_max; current limit as a foldback of the voltage
  bound, which falls linearly from U_max at ``|i| = i_max − Δi`` to ``R·i`` (no more
  push) at ``|i| = i_max`` and below it beyond, with ``Δi = 5 %·i_max``
  (:data:`CURRENT_LIMIT_BAND`); the result is clipped at ±U_max again. The voltage bound
  is Lipschitz in the state, so both integrators see a well-posed ODE.
- Car body: ``M q̈ = Q_mag + Q_contact + Q_ext − K_s q − C_s q̇ − g(q̇)`` with M piecewise
  constant (loads join at step boundaries; generalised momentum ``M q̇`` is conserved at the
  join: the load is at rest in the shaft) and g the gyroscopic terms of
  :func:`magguide.carbody.gyroscopic_force` (Newton–Euler per car half). M and the first
  moments in g are those of the reference orientation: their change with the pose is
  of relative order 1e-4 at these angles and is neglected, like the small-angle Jacobian
  ``(∂u/∂q)ᵀ F`` used for the external forces and the loads' weights (precomputed inputs
  Q_ext(t)); the difference to the exact Jacobian is second order.

The controller is a generic linear system from the measurements
``y = (s [pairs], ṡ [pairs], Θd [pairs])`` (``s_k = δ0 − δ_pos,k``, ``Θd = Θ_pos − Θ_neg``)
to the pair voltages U (positive magnet ``+U_k``, negative ``−U_k``)::

    continuous:  ẋc = Ac xc + Bc y + Bw (U_sat − U),   U = Cc xc + Dc y
    digital:     xc⁺ = Ac xc + Bc y + Bw (U_sat − U),   U = Cc xc + Dc y   (at samples, ZOH)

with ``U_sat`` the pair voltage the amplifiers actually deliver (the mean of the positive
coil's delivered voltage and the negated negative coil's). The digital path adds seeded (or
precomputed) measurement noise, an optional first-order sensor filter and quantisation
(:class:`SensorChain`).

Fixed-step classical RK4 with step ``h = T/n_sub`` (T the sample period), inputs evaluated
at each step's start (right limit), midpoint and end (left limit), so force and load edges
on step boundaries are exact. Outputs are decimated; events (touchdown, saturation) and
extremes are tracked at every step. Divergence (a gap ≤ 0 or a non-finite state) stops the
run with a status instead of writing NaN.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol

import numpy as np
from numba import njit

from .carbody import (
    Load,
    half_bodies,
    mass_matrix_from_halves,
    structural_damping,
    structural_stiffness,
)
from .controller import StateFeedback
from .errors import SimulationError
from .magnet import HybridMagnet
from .params import MU0, Params
from .topology import Topology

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
# model data
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantModel:
    """Arrays describing magnets, amplifiers, backup guides and structure (SI units).

    Build with :func:`plant_model`.
    """

    points: np.ndarray  # (n_pts, 3) distinct magnet positions relative to O [m]
    point_half: np.ndarray  # (n_pts,) +1 top / −1 bottom, float
    mag_point: np.ndarray  # (nm,) index into points
    mag_normal: np.ndarray  # (nm, 3) unit pull direction
    mag_pair: np.ndarray  # (nm,) pair index
    mag_sign: np.ndarray  # (nm,) ±1.0
    pair_pos: np.ndarray  # (np,) magnet index of each pair's positive magnet
    pair_neg: np.ndarray  # (np,) magnet index of each pair's negative magnet
    consts: np.ndarray  # (_N_CONST,)
    Ks: np.ndarray  # (6, 6) structural stiffness
    Cs: np.ndarray  # (6, 6) structural damping
    names: tuple[str, ...]
    magnet: HybridMagnet
    flux0: float  # Φ at δ0, Θ = 0 [Wb]

    @property
    def n_magnets(self) -> int:
        """Number of magnets."""
        return int(self.mag_normal.shape[0])

    @cached_property
    def index(self) -> np.ndarray:
        """CSR index (int64) of the kernel's loops: axes per point, magnets per axis.

        ``[pt_ptr (n_pts + 1), ax_ptr (n_ax + 1), magnet order (n_magnets)]``; axes are
        numbered by point already (see :attr:`packed`).
        """
        geo, mag, _, _ = self.packed
        npts = self.points.shape[0]
        ax_point = geo[npts:, 3].astype(np.int64)
        mag_axis = mag[:, 0].astype(np.int64) - npts
        order = np.argsort(mag_axis, kind="stable")
        pt_ptr = np.searchsorted(ax_point, np.arange(npts + 1))
        ax_ptr = np.searchsorted(mag_axis[order], np.arange(ax_point.shape[0] + 1))
        return np.ascontiguousarray(np.concatenate([pt_ptr, ax_ptr, order]), dtype=np.int64)

    @cached_property
    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(geo, mag, pairs, snz) in the kernels' layouts (see the kernel section)."""
        npts = self.points.shape[0]
        axes: list[tuple[float, float, float, int]] = []
        mag_axis, mag_axis_sign = [], []
        for j in range(self.n_magnets):
            n = tuple(float(v) for v in self.mag_normal[j])
            p = int(self.mag_point[j])
            neg = tuple(-v for v in n)
            if (*n, p) in axes:
                mag_axis.append(axes.index((*n, p)))
                mag_axis_sign.append(1.0)
            elif (*neg, p) in axes:
                mag_axis.append(axes.index((*neg, p)))
                mag_axis_sign.append(-1.0)
            else:
                axes.append((*n, p))
                mag_axis.append(len(axes) - 1)
                mag_axis_sign.append(1.0)
        # number the axes point by point (the kernel loops over each point's axes)
        by_point = sorted(range(len(axes)), key=lambda k: (axes[k][3], k))
        renumber = {old: new for new, old in enumerate(by_point)}
        axes = [axes[k] for k in by_point]
        mag_axis = [renumber[k] for k in mag_axis]
        geo = np.vstack([np.column_stack([self.points, self.point_half]), np.array(axes)])
        geo = np.ascontiguousarray(geo, dtype=float)
        mag = np.column_stack(
            [np.array(mag_axis) + npts, mag_axis_sign, self.mag_pair, self.mag_sign]
        )
        mag = np.ascontiguousarray(mag, dtype=float)
        pairs = np.ascontiguousarray(np.column_stack([self.pair_pos, self.pair_neg]))
        rows, cols = np.nonzero((self.Ks != 0) | (self.Cs != 0))
        snz = np.column_stack([rows, cols, self.Ks[rows, cols], self.Cs[rows, cols]])
        snz = np.ascontiguousarray(snz.reshape(-1, 4), dtype=float)
        if snz.shape[0] == 0:
            snz = np.zeros((1, 4))
        return geo, mag, pairs.astype(np.int64), snz

    @property
    def n_pairs(self) -> int:
        """Number of opposed pairs."""
        return int(self.pair_pos.shape[0])

    @property
    def n_measurements(self) -> int:
        """Size of the measurement vector y = (s, ṡ, Θd)."""
        return 3 * self.n_pairs

    @property
    def nominal_gap(self) -> float:
        """δ0 [m]."""
        return float(self.consts[_C_DELTA0])


def plant_model(params: Params, topology: Topology) -> PlantModel:
    """Collect the arrays of the plant from parameters and topology."""
    mag = HybridMagnet.from_params(params)
    keys: list[tuple[float, float, float, int]] = []
    mag_point = []
    for a in topology.actuators:
        key = (*(float(v) for v in a.position), int(a.half))
        if key not in keys:
            keys.append(key)
        mag_point.append(keys.index(key))
    points = np.array([k[:3] for k in keys], dtype=float)
    point_half = np.array([k[3] for k in keys], dtype=float)
    n_pairs = topology.n_pairs
    pair_pos = np.array([topology._pair_members(k)[0] for k in range(n_pairs)], dtype=np.int64)
    pair_neg = np.array([topology._pair_members(k)[1] for k in range(n_pairs)], dtype=np.int64)
    consts = np.zeros(_N_CONST)
    consts[_C_DELTA0] = params.gap.nominal
    consts[_C_RM_PM] = mag.magnet_reluctance
    consts[_C_RM_GAP] = 2.0 / (MU0 * mag.pole_area)
    consts[_C_THETA_PM] = mag.magnet_mmf
    consts[_C_INV_MU0A] = 1.0 / (MU0 * mag.pole_area)
    consts[_C_TURNS] = float(mag.turns)
    consts[_C_RES] = mag.resistance
    consts[_C_UMAX] = params.amplifier.voltage_limit
    consts[_C_IMAX] = params.amplifier.current_limit
    # foldback slope U_max/Δi [V/A]
    consts[_C_SLOPE] = params.amplifier.voltage_limit / (
        CURRENT_LIMIT_BAND * params.amplifier.current_limit
    )
    consts[_C_BACKUP] = params.gap.backup
    consts[_C_KB] = params.gap.backup_stiffness
    consts[_C_CB] = params.gap.backup_damping
    consts[_C_NPTS] = points.shape[0]
    return PlantModel(
        points=points,
        point_half=point_half,
        mag_point=np.array(mag_point, dtype=np.int64),
        mag_normal=np.array([a.direction for a in topology.actuators], dtype=float),
        mag_pair=topology.pair_of.astype(np.int64),
        mag_sign=topology.sign_of.astype(float),
        pair_pos=pair_pos,
        pair_neg=pair_neg,
        consts=consts,
        Ks=structural_stiffness(params),
        Cs=structural_damping(params),
        names=tuple(a.name for a in topology.actuators),
        magnet=mag,
        flux0=float(mag.flux(params.gap.nominal, 0.0)),
    )


@dataclass(frozen=True)
class MassSegments:
    """Piecewise-constant mass properties: segment s holds from step ``start[s]`` on.

    Attributes
    ----------
    start : ndarray of int64, shape (n_seg,)
        First step of each segment (``start[0] = 0``).
    M, Minv : ndarray, shape (n_seg, 6, 6)
        Mass matrix and its inverse.
    jump : ndarray, shape (n_seg, 6, 6)
        ``M_s⁻¹ M_{s−1}``: q̇ after a load joins (the load at rest in the shaft).
    first_moment : ndarray, shape (n_seg, 2, 3)
    inertia : ndarray, shape (n_seg, 2, 3, 3)
    loads : tuple of tuple of Load
        Loads aboard in each segment.
    """

    start: np.ndarray
    M: np.ndarray
    Minv: np.ndarray
    jump: np.ndarray
    first_moment: np.ndarray
    inertia: np.ndarray
    loads: tuple[tuple[Load, ...], ...]

    @property
    def n_segments(self) -> int:
        """Number of segments."""
        return int(self.start.shape[0])

    @cached_property
    def packed(self) -> np.ndarray:
        """(n_seg, 96): M⁻¹, S (top, bottom), I (top, bottom), jump — the kernels' layout."""
        n = self.n_segments
        return np.ascontiguousarray(
            np.hstack(
                [
                    self.Minv.reshape(n, 36),
                    self.first_moment.reshape(n, 6),
                    self.inertia.reshape(n, 18),
                    self.jump.reshape(n, 36),
                ]
            )
        )


def mass_segments(params: Params, joins: Sequence[tuple[int, Load]]) -> MassSegments:
    """Mass segments from loads joining at step indices (0 = aboard from the start)."""
    by_step: dict[int, list[Load]] = {}
    for step, load in joins:
        if step < 0:
            raise SimulationError(f"load join step {step}: must be >= 0")
        by_step.setdefault(int(step), []).append(load)
    starts = sorted(set(by_step) | {0})
    aboard: list[Load] = []
    M, Minv, S, inertia, loads, jump = [], [], [], [], [], []
    for s in starts:
        aboard = aboard + by_step.get(s, [])
        hb = half_bodies(params, aboard)
        m = mass_matrix_from_halves(hb)
        M.append(m)
        Minv.append(np.linalg.inv(m))
        S.append(hb.first_moment)
        inertia.append(hb.inertia)
        loads.append(tuple(aboard))
        jump.append(np.eye(6) if len(M) == 1 else Minv[-1] @ M[-2])
    return MassSegments(
        start=np.array(starts, dtype=np.int64),
        M=np.array(M),
        Minv=np.array(Minv),
        jump=np.array(jump),
        first_moment=np.array(S),
        inertia=np.array(inertia),
        loads=tuple(loads),
    )


@dataclass(frozen=True)
class LinearController:
    """Generic linear controller from y = (s, ṡ, Θd) [m, m/s, A] to pair voltages U [V].

    Continuous when ``sample_time`` is None (``ẋc = Ac xc + Bc y + Bw (U_sat − U)``),
    otherwise the difference equation at the samples, output held (zero-order hold).
    Build from a :class:`~magguide.controller.StateFeedback` with :meth:`from_feedback`.
    """

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    Bw: np.ndarray
    sample_time: float | None = None
    state_labels: tuple[str, ...] = ()
    tracking_time: np.ndarray | None = None

    @property
    def digital(self) -> bool:
        """Sampled (ZOH) controller."""
        return self.sample_time is not None

    @property
    def n_states(self) -> int:
        """Number of controller states."""
        return int(self.Ac.shape[0])

    @cached_property
    def packed(self) -> np.ndarray:
        """``[[Ac, Bc, Bw], [Cc, Dc, 0]]``: rows act on the vector (x_c, y, U_sat − U)."""
        nxc, npair = self.n_states, self.Cc.shape[0]
        top = np.hstack([self.Ac, self.Bc, self.Bw]).reshape(nxc, -1)
        bottom = np.hstack([self.Cc.reshape(npair, nxc), self.Dc, np.zeros((npair, npair))])
        return np.ascontiguousarray(np.vstack([top, bottom]), dtype=float)

    @property
    def csr(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:attr:`packed` in CSR form (indptr, indices, values), exact zeros dropped."""
        A = self.packed
        ptr, idx, val = [0], [], []
        for row in A:
            nz = np.flatnonzero(row)
            idx.extend(nz.tolist())
            val.extend(row[nz].tolist())
            ptr.append(len(idx))
        if not idx:
            idx, val = [0], [0.0]
        return (
            np.array(ptr, dtype=np.int64),
            np.array(idx, dtype=np.int64),
            np.array(val, dtype=float),
        )

    @classmethod
    def from_feedback(
        cls, feedback: StateFeedback, topology: Topology, anti_windup: bool = True
    ) -> LinearController:
        """The law of :mod:`magguide.controller` as a linear system through the topology.

        Global values ``q̃ = J⁺ s``, ``q̃̇ = J⁺ ṡ``, ``Θ̃ = J⁺ Θd`` and pair voltages
        ``U = J Ũ``. Anti-windup by back-calculation of the integrators:
        ``ż_i = q̃_i − (Ũ_sat,i − Ũ_i)/(K_z,i·T_t,i)`` (digital: times T), with the tracking
        time ``T_t = √(T_i·T_d)``, ``T_i = K_q/K_z``, ``T_d = K_v/K_q`` (Åström–Hägglund's
        rule; ``T_t = T_i`` if ``T_d ≤ 0``).

        Examples
        --------
        >>> import numpy as np
        >>> from magguide.topology import default_topology
        >>> fb = StateFeedback(np.tile([1e5, 1e4, 300.0, 1e-3], (6, 1)))
        >>> ctrl = LinearController.from_feedback(fb, default_topology())
        >>> ctrl.Dc.shape, ctrl.digital
        ((6, 18), False)
        """
        J = topology.J
        P = topology.J_pinv
        npair = J.shape[0]
        K = feedback.gains
        kz, kq, kv, kth = K[:, 0], K[:, 1], K[:, 2], K[:, 3]
        tt = tracking_times(K)
        aw = np.where(np.isfinite(tt) & (kz != 0), 1.0 / (kz * tt), 0.0) if anti_windup else 0 * kz
        Dc_glob = -np.hstack([kq[:, None] * P, kv[:, None] * P, kth[:, None] * P])
        ny = 3 * npair
        Bc_z = np.hstack([P, np.zeros((6, 2 * npair))])
        labels_z = tuple(f"int_{c}" for c in feedback.labels)
        if not feedback.digital:
            return cls(
                Ac=np.zeros((6, 6)),
                Bc=Bc_z,
                Cc=-J * kz[None, :],
                Dc=J @ Dc_glob,
                Bw=-aw[:, None] * P,
                sample_time=None,
                state_labels=labels_z,
                tracking_time=tt,
            )
        T = float(feedback.sample_time)
        if not feedback.delay:
            return cls(
                Ac=np.eye(6),
                Bc=T * Bc_z,
                Cc=-J * kz[None, :],
                Dc=J @ Dc_glob,
                Bw=-T * aw[:, None] * P,
                sample_time=T,
                state_labels=labels_z,
                tracking_time=tt,
            )
        k4 = K[:, 4]
        Ac = np.zeros((12, 12))
        Ac[:6, :6] = np.eye(6)
        Ac[6:, :6] = -np.diag(kz)
        Ac[6:, 6:] = -np.diag(k4)
        Bc = np.zeros((12, ny))
        Bc[:6] = T * Bc_z
        Bc[6:] = Dc_glob
        Cc = np.zeros((npair, 12))
        Cc[:, 6:] = J
        Bw = np.zeros((12, npair))
        Bw[:6] = -T * aw[:, None] * P
        return cls(
            Ac=Ac,
            Bc=Bc,
            Cc=Cc,
            Dc=np.zeros((npair, ny)),
            Bw=Bw,
            sample_time=T,
            state_labels=labels_z + tuple(f"u_prev_{c}" for c in feedback.labels),
            tracking_time=tt,
        )


def tracking_times(gains: np.ndarray) -> np.ndarray:
    """Anti-windup tracking time T_t [s] per coordinate (inf where undefined)."""
    K = np.asarray(gains, dtype=float)
    kz, kq, kv = K[:, 0], K[:, 1], K[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ti = np.where((kz > 0) & (kq > 0), kq / np.where(kz > 0, kz, 1.0), np.inf)
        td = np.where(kq > 0, kv / np.where(kq > 0, kq, 1.0), 0.0)
        tt = np.where(td > 0, np.sqrt(ti * np.where(td > 0, td, 1.0)), ti)
    return tt


@dataclass(frozen=True)
class SensorChain:
    """Digital measurement path: y + noise → first-order filter → quantisation.

    Attributes
    ----------
    noise_rms : ndarray, shape (n_y,)
        Standard deviation of white noise added to each measurement per sample [SI].
    filter_coefficient : ndarray, shape (n_y,)
        a in ``y_f⁺ = a·y_f + (1 − a)·y`` (0: no filter); ``a = exp(−2π f_c T)``.
    quantization : ndarray, shape (n_y,)
        Quantisation step (0: none) [SI].
    seed : int
        Seed of the noise generator.
    samples : ndarray, shape (n_samples, n_y), optional
        Precomputed noise, row k added to y at sample k (instead of the generator's white
        noise); samples beyond its last row get none [SI].
    """

    noise_rms: np.ndarray
    filter_coefficient: np.ndarray
    quantization: np.ndarray
    seed: int = 0
    samples: np.ndarray | None = None

    @classmethod
    def ideal(cls, n_y: int) -> SensorChain:
        """No noise, no filter, no quantisation."""
        z = np.zeros(n_y)
        return cls(z, z.copy(), z.copy(), 0)

    @staticmethod
    def filter_from_bandwidth(bandwidth: float, sample_time: float) -> float:
        """Coefficient a = exp(−2π·f_c·T) of a first-order filter of bandwidth f_c [Hz]."""
        return math.exp(-2.0 * math.pi * bandwidth * sample_time)

    @property
    def noisy(self) -> bool:
        """Whether any measurement carries noise."""
        return self.samples is not None or bool(np.any(self.noise_rms > 0))

    def noise_rows(self, rng: np.random.Generator, first: int, n: int) -> np.ndarray:
        """Noise (n, n_y) of samples first .. first+n−1 (draws the generator in order)."""
        if self.samples is None:
            return rng.standard_normal((n, self.noise_rms.shape[0])) * self.noise_rms
        out = np.zeros((n, self.samples.shape[1]))
        rows = self.samples[first : first + n]
        out[: rows.shape[0]] = rows
        return out


class InputSchedule(Protocol):
    """External inputs, evaluated vectorised on the step grid."""

    def generalized_force(self, t: np.ndarray) -> np.ndarray:
        """Q_ext [N, N·m], shape ``t.shape + (6,)``, at times t [s] (see :func:`stage_times`)."""

    def rail_offsets(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(d, ḋ) per magnet [m, m/s], shape ``t.shape + (n_magnets,)``, or None if zero."""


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
    """

    step: float
    substeps: int
    output_every: int
    n_steps: int

    @classmethod
    def build(
        cls, sample_time: float, max_step: float, output_rate: float, duration: float
    ) -> StepGrid:
        """Grid for a run of ``duration`` s: n_sub = ⌈T/max_step⌉, outputs near output_rate.

        The duration is rounded up to a whole number of output intervals.
        """
        if not duration > 0:
            raise SimulationError(f"duration = {duration!r}: must be > 0 s")
        n_sub = max(1, math.ceil(sample_time / max_step - 1e-9))
        h = sample_time / n_sub
        every = max(1, round(1.0 / (output_rate * h)))
        n_out = math.ceil(duration / (every * h) - 1e-9)
        return cls(h, n_sub, every, n_out * every)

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
    """Times (n, 3) of RK4 stages of steps k0..k0+n−1: start (right limit), mid, end (left).

    The limits are taken by offsetting the edges by 1e-9·h, so that a step profile whose
    edge lies on a step boundary is seen "on" in the step after the edge only.
    """
    k = np.arange(k0, k0 + n, dtype=float)
    eps = 1e-9 * h
    return np.stack([k * h + eps, (k + 0.5) * h, (k + 1.0) * h - eps], axis=1)


# ---------------------------------------------------------------------------------------------
# output layout
# ---------------------------------------------------------------------------------------------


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
# numba kernels
# ---------------------------------------------------------------------------------------------
#
# Packed layouts (few arguments per kernel, so numba inlines them):
#   geo  (n_pts + n_ax, 4): points: r_x, r_y, r_z, half (±1) of each distinct magnet
#                         position; then axes: n_x, n_y, n_z, point index — an axis is a
#                         point and a pull direction, shared by opposed magnets (n = ±n_axis)
#   mag  (nm, 4):         axis row, sign along the axis, pair index, sign in the pair
#   pairs (np, 2) int64:  positive, negative magnet of each pair
#   ctl  (nxc + np, nxc + ny + np): [[Ac, Bc, Bw], [Cc, Dc, 0]] acting on v = (x_c, y, U_sat − U)
#   body (n_seg, 96):     M⁻¹ (36), S_top, S_bottom (6), I_top, I_bottom (18), jump (36)
#   snz  (n_nz, 4):       row, column, K_s, C_s of the structural matrices' nonzeros
#   tix  int64:           CSR index: axes per point, magnets per axis (PlantModel.index)
#   wm   (8, nm):         δ, δ̇, Θ, i, F, F_c, U_cmd, U_eff of each magnet

_W_DELTA, _W_DDELTA, _W_THETA, _W_CUR, _W_FORCE, _W_FC, _W_UCMD, _W_UEFF = range(8)
_B_MINV, _B_S, _B_I, _B_JUMP, _B_WIDTH = 0, 36, 42, 60, 96

# Fused multiply-adds ("contract") are allowed: the one place where they would break an
# exact cancellation, the moments of mirror-image points, sums by sign (_add_signed).
_FASTMATH = {"reassoc", "nsz", "arcp", "contract"}
_JIT = {"cache": True, "error_model": "numpy", "fastmath": _FASTMATH}
_INLINE = {"cache": True, "error_model": "numpy", "inline": "always"}


_I6, _I12, _I20, _I30, _I42, _I56, _I72, _I90 = (
    1.0 / 6.0,
    1.0 / 12.0,
    1.0 / 20.0,
    1.0 / 30.0,
    1.0 / 42.0,
    1.0 / 56.0,
    1.0 / 72.0,
    1.0 / 90.0,
)


@njit(**_INLINE)
def _sincos(x):
    """(sin x, cos x), by their Taylor series (exact to rounding) for |x| < 0.05 rad."""
    if abs(x) < 0.05:
        x2 = x * x
        s = x * (1.0 - x2 * _I6 * (1.0 - x2 * _I20 * (1.0 - x2 * _I42 * (1.0 - x2 * _I72))))
        c = 1.0 - x2 * 0.5 * (
            1.0 - x2 * _I12 * (1.0 - x2 * _I30 * (1.0 - x2 * _I56 * (1.0 - x2 * _I90)))
        )
        return s, c
    return math.sin(x), math.cos(x)


@njit(**_INLINE)
def _add_signed(pos, neg, x):
    """(pos, neg) with x added to the sum of its sign.

    Mirror-image points contribute x and −x exactly; summed apart, they cancel exactly in
    pos + neg whatever order or fused multiply-add the compiler chose for the rest.
    """
    return pos + max(x, 0.0), neg + min(x, 0.0)


@njit(**_INLINE)
def _amplifier(u, i, umax, imax, slope, r):
    """Coil voltage [V] delivered for a command u [V] at current i [A].

    ``umax`` voltage limit [V], ``imax`` current limit [A], ``slope`` foldback gain [V/A],
    ``r`` coil resistance [Ω] (scalars, so that no parameter is re-read after a store).
    """
    hi = r * i + slope * (imax - i)
    lo = r * i - slope * (imax + i)
    if u > hi:
        u = hi
    if u < lo:
        u = lo
    if u > umax:
        u = umax
    if u < -umax:
        u = -umax
    return u


@njit(**_INLINE)
def _magnets(X, d_in, dd_in, row, stage, has_rail, geo, mag, c, tix, wm, Q, full):
    """Kinematics and magnet quantities at state X.

    Q[0:6] = generalised magnet + contact force, Q[6] = power into the contacts [W],
    Q[7] = power the rails' motion feeds into the magnets [W]. Loops point by point (its
    rotation in registers), then over the point's axes and each axis' magnets (``tix``: the
    CSR index of axes per point and magnets per axis). ``full`` (a literal at each call, so
    the branch compiles away): store every row of ``wm``; otherwise only the currents,
    which is all the later RK4 stages need.
    """
    sa, ca = _sincos(X[2])
    sb, cb = _sincos(X[3])
    st, ct = _sincos(X[4] + 0.5 * X[5])
    sm, cm = _sincos(X[4] - 0.5 * X[5])
    npts = int(c[_C_NPTS])
    nax = geo.shape[0] - npts
    o_ax = npts + 1  # tix: pt_ptr (npts+1), ax_ptr (nax+1), magnet order (nm)
    o_mag = o_ax + nax + 1
    d0 = c[_C_DELTA0]
    rm_pm = c[_C_RM_PM]
    rm_gap = c[_C_RM_GAP]
    th_pm = c[_C_THETA_PM]
    inv_mu0a = c[_C_INV_MU0A]
    inv_n = 1.0 / c[_C_TURNS]
    backup = c[_C_BACKUP]
    kb = c[_C_KB]
    cbk = c[_C_CB]
    inv_pdepth = 1.0 / CONTACT_DAMPING_DEPTH
    v0 = X[6]
    v1 = X[7]
    v2 = X[8]
    v3 = X[9]
    v4 = X[10]
    v5 = X[11]
    q0 = 0.0
    q1 = 0.0
    q2 = 0.0
    q3 = 0.0
    q4 = 0.0
    q5 = 0.0
    q2n = 0.0  # negative parts of the moments, see _add_signed
    q3n = 0.0
    q4n = 0.0
    q5n = 0.0
    p_contact = 0.0
    p_rail = 0.0
    for p in range(npts):
        hs = geo[p, 3]
        if hs > 0:
            cp = ct
            sp = st
        else:
            cp = cm
            sp = sm
        r0 = geo[p, 0]
        r1 = geo[p, 1]
        r2 = geo[p, 2]
        # a = Rx r, b = Ry a, c = Rz b; u = t + c − r
        a1 = ca * r1 - sa * r2
        a2 = sa * r1 + ca * r2
        b0 = cb * r0 + sb * a2
        b2 = -sb * r0 + cb * a2
        c0 = cp * b0 - sp * a1
        c1 = sp * b0 + cp * a1
        u0 = X[0] + (c0 - r0)
        u1 = X[1] + (c1 - r1)
        u2 = b2 - r2
        # ∂u/∂α = Rz·Ry·(e_x × a), ∂u/∂β = Rz·(e_y × b), ∂u/∂ψ = e_z × c (ψ = γ ± φ/2)
        da0 = cp * sb * a1 + sp * a2
        da1 = sp * sb * a1 - cp * a2
        da2 = cb * a1
        db0 = cp * b2
        db1 = sp * b2
        db2 = -b0
        dp0 = -c1
        dp1 = c0
        # velocity of the point, u̇ = (∂u/∂q) q̇
        wp = v4 + 0.5 * hs * v5
        w0 = v0 + da0 * v2 + db0 * v3 + dp0 * wp
        w1 = v1 + da1 * v2 + db1 * v3 + dp1 * wp
        w2 = da2 * v2 + db2 * v3
        # net magnet + contact force on the point, accumulated over its axes
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        for a in range(tix[p], tix[p + 1]):
            gr = npts + a
            n0 = geo[gr, 0]
            n1 = geo[gr, 1]
            n2 = geo[gr, 2]
            nu = n0 * u0 + n1 * u1 + n2 * u2
            vel = n0 * w0 + n1 * w1 + n2 * w2
            net = 0.0
            for e in range(tix[o_ax + a], tix[o_ax + a + 1]):
                j = tix[o_mag + e]
                sg = mag[j, 1]
                dl = d0 - sg * nu
                ddl_car = -sg * vel
                ddl = ddl_car
                rail_rate = 0.0
                if has_rail:
                    dl += d_in[row, stage, j]
                    rail_rate = dd_in[row, stage, j]
                    ddl += rail_rate
                phi = X[12 + j]
                th = phi * (rm_pm + rm_gap * dl) - th_pm
                f = phi * phi * inv_mu0a
                pen = backup - dl
                fcj = 0.0
                if pen > 0.0:
                    # damping ramps in over the first CONTACT_DAMPING_DEPTH of penetration
                    ramp = pen * inv_pdepth
                    if ramp > 1.0:
                        ramp = 1.0
                    fcj = kb * pen - cbk * ramp * ddl
                    if fcj < 0.0:
                        fcj = 0.0
                net += sg * (f - fcj)
                p_contact += fcj * ddl_car
                p_rail += f * rail_rate
                wm[_W_CUR, j] = th * inv_n
                if full:
                    wm[_W_DELTA, j] = dl
                    wm[_W_DDELTA, j] = ddl
                    wm[_W_THETA, j] = th
                    wm[_W_FORCE, j] = f
                    wm[_W_FC, j] = fcj
            f0 += net * n0
            f1 += net * n1
            f2 += net * n2
        # generalised force: Q = (∂u/∂q)ᵀ f
        q0 += f0
        q1 += f1
        q2, q2n = _add_signed(q2, q2n, f0 * da0 + f1 * da1 + f2 * da2)
        q3, q3n = _add_signed(q3, q3n, f0 * db0 + f1 * db1 + f2 * db2)
        g4 = f0 * dp0 + f1 * dp1
        q4, q4n = _add_signed(q4, q4n, g4)
        q5, q5n = _add_signed(q5, q5n, 0.5 * hs * g4)
    Q[0] = q0
    Q[1] = q1
    Q[2] = q2 + q2n
    Q[3] = q3 + q3n
    Q[4] = q4 + q4n
    Q[5] = q5 + q5n
    Q[6] = p_contact
    Q[7] = p_rail


@njit(**_INLINE)
def _measure(wm, pairs, d0, y, o):
    """y[o:o+ny] = (s, ṡ, Θd) from the magnet quantities."""
    npair = pairs.shape[0]
    for k in range(npair):
        jp = pairs[k, 0]
        y[o + k] = d0 - wm[_W_DELTA, jp]
        y[o + npair + k] = -wm[_W_DDELTA, jp]
        y[o + 2 * npair + k] = wm[_W_THETA, jp] - wm[_W_THETA, pairs[k, 1]]


@njit(**_INLINE)
def _magnet_command(Upair, mag, j):
    """Voltage command [V] of magnet j from the pair voltages Upair [V]."""
    return mag[j, 3] * Upair[int(mag[j, 2])]


@njit(**_INLINE)
def _magnet_commands(Upair, mag, wm):
    """wm[_W_UCMD] = every magnet's voltage command [V] (held between digital samples)."""
    for j in range(mag.shape[0]):
        wm[_W_UCMD, j] = _magnet_command(Upair, mag, j)


@njit(**_INLINE)
def _row_dot(A, r, v):
    """Row r of matrix A times v."""
    s = 0.0
    for e in range(A.shape[1]):
        s += A[r, e] * v[e]
    return s


@njit(**_INLINE)
def _finish(
    X, qext, row, stage, continuous, ixc, nxc, iacc, Upair, ctl, mag, pairs, c, snz, body,
    seg, wm, Q, v, K, kr,
):  # fmt: skip
    """Controller (continuous), amplifiers, coils, mechanics and power accumulators.

    ``v`` is the controller's work vector (x_c, y, U_sat − U); the controller matrix ``ctl``
    is dense with rows (x_c update, pair voltages). ``Q`` comes from :func:`_magnets`
    (generalised force, contact and rail power).
    """
    nmag = mag.shape[0]
    npair = pairs.shape[0]
    ny = 3 * npair
    if continuous:
        for m in range(nxc):
            v[m] = X[ixc + m]
        _measure(wm, pairs, c[_C_DELTA0], v, nxc)
        for k in range(npair):
            Upair[k] = _row_dot(ctl, nxc + k, v)
    inv_n = 1.0 / c[_C_TURNS]
    res = c[_C_RES]
    umax = c[_C_UMAX]
    imax = c[_C_IMAX]
    slope = c[_C_SLOPE]
    p_in = 0.0
    p_coil = 0.0
    for j in range(nmag):
        i = wm[_W_CUR, j]
        if continuous:  # formed here: a separate pass over wm cost the kernel 15 %
            u = _magnet_command(Upair, mag, j)
            wm[_W_UCMD, j] = u
        else:
            u = wm[_W_UCMD, j]  # held between samples, set by _magnet_commands
        ue = _amplifier(u, i, umax, imax, slope, res)
        wm[_W_UEFF, j] = ue
        K[kr, 12 + j] = (ue - res * i) * inv_n
        p_in += ue * i
        p_coil += res * i * i
    if continuous:
        for k in range(npair):
            ue_p = wm[_W_UEFF, pairs[k, 0]]
            ue_n = wm[_W_UEFF, pairs[k, 1]]
            v[nxc + ny + k] = 0.5 * (ue_p - ue_n) - Upair[k]
        for m in range(nxc):
            K[kr, ixc + m] = _row_dot(ctl, m, v)
    # gyroscopic terms of the two halves (0 top, 1 bottom)
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    g3 = 0.0
    g4 = 0.0
    g5 = 0.0
    for h in range(2):
        hs = 1.0 - 2.0 * h
        w0 = X[8]
        w1 = X[9]
        w2 = X[10] + 0.5 * hs * X[11]
        s0 = body[seg, _B_S + 3 * h]
        s1 = body[seg, _B_S + 3 * h + 1]
        s2 = body[seg, _B_S + 3 * h + 2]
        # ω × S, then ω × (ω × S)
        e0 = w1 * s2 - w2 * s1
        e1 = w2 * s0 - w0 * s2
        e2 = w0 * s1 - w1 * s0
        f0 = w1 * e2 - w2 * e1
        f1 = w2 * e0 - w0 * e2
        o = _B_I + 9 * h
        l0 = body[seg, o] * w0 + body[seg, o + 1] * w1 + body[seg, o + 2] * w2
        l1 = body[seg, o + 3] * w0 + body[seg, o + 4] * w1 + body[seg, o + 5] * w2
        l2 = body[seg, o + 6] * w0 + body[seg, o + 7] * w1 + body[seg, o + 8] * w2
        t0 = w1 * l2 - w2 * l1
        t1 = w2 * l0 - w0 * l2
        t2 = w0 * l1 - w1 * l0
        g0 += f0
        g1 += f1
        g2 += t0
        g3 += t1
        g4 += t2
        g5 += 0.5 * hs * t2
    Q[0] -= g0
    Q[1] -= g1
    Q[2] -= g2
    Q[3] -= g3
    Q[4] -= g4
    Q[5] -= g5
    p_gyro = g0 * X[6] + g1 * X[7] + g2 * X[8] + g3 * X[9] + g4 * X[10] + g5 * X[11]
    p_ext = 0.0
    p_damp = 0.0
    for m in range(6):
        qm = qext[row, stage, m]
        p_ext += qm * X[6 + m]
        Q[m] += qm
    for e in range(snz.shape[0]):
        m = int(snz[e, 0])
        l = int(snz[e, 1])
        cv = snz[e, 3] * X[6 + l]
        Q[m] -= snz[e, 2] * X[l] + cv
        p_damp += X[6 + m] * cv
    for m in range(6):
        K[kr, m] = X[6 + m]
        s = 0.0
        for l in range(6):
            s += body[seg, _B_MINV + 6 * m + l] * Q[l]
        K[kr, 6 + m] = s
    K[kr, iacc + 0] = p_in
    K[kr, iacc + 1] = p_coil
    K[kr, iacc + 2] = p_ext
    K[kr, iacc + 3] = p_damp
    K[kr, iacc + 4] = Q[6]
    K[kr, iacc + 5] = p_gyro
    K[kr, iacc + 6] = Q[7]


@njit(**_INLINE)
def _sample(y, noise, srow, has_noise, sens, yf, xc, ctl, Upair, wm, pairs, c, v):
    """One digital controller update from the true measurement y.

    ``sens`` (3, ny): first-order filter coefficient and quantisation step per channel, and
    ``sens[2, 0] > 0`` if any filter or quantisation is on; ``v`` the work vector
    (x_c, y). The anti-windup term Bw (U_sat − U) is added only for pairs whose amplifiers
    limit.
    """
    ny = y.shape[0]
    nxc = xc.shape[0]
    npair = Upair.shape[0]
    for m in range(nxc):
        v[m] = xc[m]
    if has_noise or sens[2, 0] > 0.0:
        for m in range(ny):
            w = y[m]
            if has_noise:
                w += noise[srow, m]
            a = sens[0, m]
            if a > 0.0:
                yf[m] = a * yf[m] + (1.0 - a) * w
                w = yf[m]
            qs = sens[1, m]
            if qs > 0.0:
                w = qs * math.floor(w / qs + 0.5)
            v[nxc + m] = w
    else:  # ideal sensors
        for m in range(ny):
            v[nxc + m] = y[m]
    # one pass over all rows: x_c(k+1) without anti-windup (v holds x_c(k)) and U
    nout = nxc + ny
    for r in range(nxc + npair):
        s = 0.0
        for e in range(nout):
            s += ctl[r, e] * v[e]
        if r < nxc:
            xc[r] = s
        else:
            Upair[r - nxc] = s
    umax = c[_C_UMAX]
    imax = c[_C_IMAX]
    slope = c[_C_SLOPE]
    res = c[_C_RES]
    for k in range(npair):
        up = _amplifier(Upair[k], wm[_W_CUR, pairs[k, 0]], umax, imax, slope, res)
        un = _amplifier(-Upair[k], wm[_W_CUR, pairs[k, 1]], umax, imax, slope, res)
        du = 0.5 * (up - un) - Upair[k]
        if du != 0.0:  # anti-windup, only while the pair's amplifiers limit
            for m in range(nxc):
                xc[m] += ctl[m, nout + k] * du


@njit(**_INLINE)
def _stage(
    X, qext, d_in, dd_in, row, stage, has_rail, continuous, ixc, nxc, iacc, Upair, ctl,
    geo, mag, pairs, c, snz, body, seg, tix, wm, Q, v, K, kr, full,
):  # fmt: skip
    """Full right-hand side K[kr] = f(X) (continuous controller inside, digital held).

    ``full``: fill every row of ``wm`` (the continuous controller measures from them).
    """
    _magnets(X, d_in, dd_in, row, stage, has_rail, geo, mag, c, tix, wm, Q, full)
    _finish(
        X, qext, row, stage, continuous, ixc, nxc, iacc, Upair, ctl, mag, pairs, c, snz,
        body, seg, wm, Q, v, K, kr,
    )  # fmt: skip


@njit(**_INLINE)
def _chunk(
    continuous, X, xc, Upair, yf, istate, flags, extremes, grid, qext, d_in, dd_in, has_rail,
    noise, has_noise, sens, geo, mag, pairs, c, snz, seg_start, body_all, ctl, out, events, tix,
):  # fmt: skip
    """Advance the steps of one chunk (and, if final, evaluate the outputs at its end).

    ``grid`` (int64): k0, n_steps, final, n_sub, n_out, continuous, ixc, nxc, iacc, sample0;
    the step h is ``c[_C_STEP]``; ``continuous`` is a compile-time constant (two kernels,
    :func:`run_chunk_continuous` and :func:`run_chunk_digital`, so that the dead controller
    path costs nothing). Returns the number of steps taken; ``istate`` carries the
    mass segment, the status, the events recorded in this chunk and the dropped ones.
    """
    k0 = grid[0]
    n_steps = grid[1]
    final = grid[2] != 0
    n_sub = grid[3]
    n_out = grid[4]
    ixc = grid[6]
    nxc = grid[7]
    iacc = grid[8]
    sample0 = grid[9]
    h = c[_C_STEP]
    nx = X.shape[0]
    nmag = mag.shape[0]
    npair = pairs.shape[0]
    ny = 3 * npair
    # work arrays (allocated once per chunk)
    wm = np.zeros((8, nmag))
    Q = np.zeros(8)
    y = np.zeros(ny)
    vw = np.zeros(max(nxc, xc.shape[0]) + ny + npair)
    K = np.zeros((4, nx))  # RK4 stage derivatives
    Xs = np.zeros(nx)
    qd_tmp = np.zeros(6)
    umax = c[_C_UMAX]
    backup = c[_C_BACKUP]
    seg = istate[_I_SEG]
    nseg = seg_start.shape[0]
    n_total = n_steps + (1 if final else 0)
    taken = 0
    sub_count = k0 % n_sub
    sample_idx = k0 // n_sub
    out_count = k0 % n_out
    out_idx = k0 // n_out
    for it in range(n_total):
        k = k0 + it
        row = it if it < n_steps else n_steps - 1
        # loads joining at this step boundary: M q̇ conserved
        while seg + 1 < nseg and k >= seg_start[seg + 1]:
            seg += 1
            for m in range(6):
                s = 0.0
                for l in range(6):
                    s += body_all[seg, _B_JUMP + 6 * m + l] * X[6 + l]
                qd_tmp[m] = s
            for m in range(6):
                X[6 + m] = qd_tmp[m]
        istate[_I_SEG] = seg
        st0 = 0 if it < n_steps else 2
        # stage 1 (state at t_k)
        _magnets(X, d_in, dd_in, row, st0, has_rail, geo, mag, c, tix, wm, Q, True)
        gmin = wm[_W_DELTA, 0]
        for j in range(nmag):
            if wm[_W_DELTA, j] < gmin:
                gmin = wm[_W_DELTA, j]
        if not gmin > 0.0:
            istate[_I_STATUS] = STATUS_GAP
            break
        if (not continuous) and sub_count == 0:
            _measure(wm, pairs, c[_C_DELTA0], y, 0)
            srow = sample_idx - sample0 if has_noise else 0
            _sample(y, noise, srow, has_noise, sens, yf, xc, ctl, Upair, wm, pairs, c, vw)
            _magnet_commands(Upair, mag, wm)
        _finish(
            X, qext, row, st0, continuous, ixc, nxc, iacc, Upair, ctl, mag, pairs, c, snz,
            body_all, seg, wm, Q, vw, K, 0,
        )  # fmt: skip
        # events and extremes at t_k
        for j in range(nmag):
            dl = wm[_W_DELTA, j]
            uc = wm[_W_UCMD, j]
            ue = wm[_W_UEFF, j]
            ij = abs(wm[_W_CUR, j])
            uclip = min(max(uc, -umax), umax)
            state = 0
            if dl < backup:
                state |= 1
            if abs(uc) > umax:
                state |= 2
            if abs(uclip - ue) > 1e-9 * umax:
                state |= 4
            if state != flags[j]:
                for kind in range(3):
                    on = (state >> kind) & 1
                    if on != (flags[j] >> kind) & 1:
                        ne = istate[_I_NEV]
                        if ne < events.shape[0]:
                            events[ne, 0] = k
                            events[ne, 1] = j
                            events[ne, 2] = kind
                            events[ne, 3] = on
                            istate[_I_NEV] = ne + 1
                        else:
                            istate[_I_DROPPED] += 1
                flags[j] = state
            if dl < extremes[0, j]:
                extremes[0, j] = dl
            if ij > extremes[1, j]:
                extremes[1, j] = ij
            if abs(ue) > extremes[2, j]:
                extremes[2, j] = abs(ue)
        if out_count == 0:
            r = out_idx
            for m in range(12):
                out[r, m] = X[m]
            o = 12
            for j in range(nmag):
                out[r, o + j] = X[12 + j]
                out[r, o + nmag + j] = wm[_W_DELTA, j]
                out[r, o + 2 * nmag + j] = wm[_W_CUR, j]
                out[r, o + 3 * nmag + j] = wm[_W_UEFF, j]
                out[r, o + 4 * nmag + j] = wm[_W_FORCE, j]
                out[r, o + 5 * nmag + j] = wm[_W_FC, j]
            o += 6 * nmag
            for m in range(N_ACC):
                out[r, o + m] = X[iacc + m]
            o += N_ACC
            for m in range(npair):
                out[r, o + m] = Upair[m]
        if it >= n_steps:
            break
        # stages 2..4: midpoint, midpoint, end
        for kr in range(1, 4):
            coef = h if kr == 3 else 0.5 * h
            for m in range(nx):
                Xs[m] = X[m] + coef * K[kr - 1, m]
            _stage(
                Xs, qext, d_in, dd_in, row, 2 if kr == 3 else 1, has_rail, continuous, ixc,
                nxc, iacc, Upair, ctl, geo, mag, pairs, c, snz, body_all, seg, tix, wm, Q, vw,
                K, kr, continuous,
            )  # fmt: skip
        total = 0.0
        for m in range(nx):
            xn = X[m] + (h / 6.0) * (K[0, m] + 2.0 * K[1, m] + 2.0 * K[2, m] + K[3, m])
            total += xn
            X[m] = xn
        finite = math.isfinite(total)  # a NaN or inf anywhere makes the sum non-finite
        taken += 1
        if not finite:
            istate[_I_STATUS] = STATUS_NONFINITE
            break
        sub_count += 1
        if sub_count == n_sub:
            sub_count = 0
            sample_idx += 1
        out_count += 1
        if out_count == n_out:
            out_count = 0
            out_idx += 1
    return taken


@njit(**_JIT)
def run_chunk_continuous(
    X, xc, Upair, yf, istate, flags, extremes, grid, qext, d_in, dd_in, has_rail, noise,
    has_noise, sens, geo, mag, pairs, c, snz, seg_start, body_all, ctl, out, events, tix,
):  # fmt: skip
    """:func:`_chunk` with the continuous controller integrated with the plant."""
    return _chunk(
        True, X, xc, Upair, yf, istate, flags, extremes, grid, qext, d_in, dd_in, has_rail,
        noise, has_noise, sens, geo, mag, pairs, c, snz, seg_start, body_all, ctl, out, events,
        tix,
    )  # fmt: skip


@njit(**_JIT)
def run_chunk_digital(
    X, xc, Upair, yf, istate, flags, extremes, grid, qext, d_in, dd_in, has_rail, noise,
    has_noise, sens, geo, mag, pairs, c, snz, seg_start, body_all, ctl, out, events, tix,
):  # fmt: skip
    """:func:`_chunk` with the sampled controller (updated at the samples, output held)."""
    return _chunk(
        False, X, xc, Upair, yf, istate, flags, extremes, grid, qext, d_in, dd_in, has_rail,
        noise, has_noise, sens, geo, mag, pairs, c, snz, seg_start, body_all, ctl, out, events,
        tix,
    )  # fmt: skip


@njit(**_JIT)
def rhs_once(
    continuous, X, qext, d_in, dd_in, has_rail, Upair, ctl, geo, mag, pairs, c, snz, body, seg,
    tix,
):  # fmt: skip
    """One evaluation of the right-hand side (stage inputs row 0, stage 0); for tests."""
    nx = X.shape[0]
    npair = pairs.shape[0]
    ny = 3 * npair
    nxc = ctl.shape[0] - npair
    ixc = 12 + mag.shape[0]
    iacc = ixc + (nxc if continuous else 0)
    wm = np.zeros((8, mag.shape[0]))
    Q = np.zeros(8)
    v = np.zeros(nxc + ny + npair)
    K = np.zeros((4, nx))
    U = Upair.copy()
    if not continuous:
        _magnet_commands(U, mag, wm)
    _stage(
        X, qext, d_in, dd_in, 0, 0, has_rail, continuous, ixc, nxc if continuous else 0, iacc,
        U, ctl, geo, mag, pairs, c, snz, body, seg, tix, wm, Q, v, K, 0, True,
    )  # fmt: skip
    return K[0].copy(), wm.copy(), U


# ---------------------------------------------------------------------------------------------
# Python driver
# ---------------------------------------------------------------------------------------------


@dataclass
class RawRun:
    """What the engine produced (SI units); :mod:`magguide.results` turns it into Results."""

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


@dataclass
class Engine:
    """Runs the compiled kernel over a :class:`StepGrid` in chunks.

    Parameters
    ----------
    plant : PlantModel
    controller : LinearController
    segments : MassSegments
    inputs : InputSchedule
    sensors : SensorChain, optional
        Digital measurement path; ideal by default.
    """

    plant: PlantModel
    controller: LinearController
    segments: MassSegments
    inputs: InputSchedule
    sensors: SensorChain | None = None

    def __post_init__(self) -> None:
        if self.sensors is None:
            self.sensors = SensorChain.ideal(self.plant.n_measurements)
        ny = self.plant.n_measurements
        c = self.controller
        if c.Bc.shape[1] != ny or c.Dc.shape != (self.plant.n_pairs, ny):
            raise SimulationError(
                f"controller expects {c.Bc.shape[1]} measurements, the topology gives {ny}"
            )

    @property
    def continuous(self) -> bool:
        """Whether the controller is continuous (integrated with the plant)."""
        return not self.controller.digital

    def derivative(
        self,
        X: np.ndarray,
        t: float = 0.0,
        pair_voltages: np.ndarray | None = None,
        segment: int = 0,
    ) -> np.ndarray:
        """dX/dt of the compiled right-hand side at state X and time t [s] (for checks).

        ``pair_voltages``: the held output of a digital controller [V] (ignored when the
        controller is continuous).
        """
        p, ctrl = self.plant, self.controller
        nm = p.n_magnets
        ts = np.full((1, 3), float(t))
        qext = np.ascontiguousarray(self.inputs.generalized_force(ts), dtype=float)
        rail = self.inputs.rail_offsets(ts)
        if rail is None:
            d_in = dd_in = np.zeros((1, 3, nm))
        else:
            d_in = np.ascontiguousarray(rail[0], dtype=float)
            dd_in = np.ascontiguousarray(rail[1], dtype=float)
        geo, mag, pairs, snz = p.packed
        U = np.zeros(p.n_pairs) if pair_voltages is None else np.asarray(pair_voltages, float)
        dX, _, _ = rhs_once(
            self.continuous, np.ascontiguousarray(X, dtype=float), qext, d_in, dd_in,
            rail is not None, U, ctrl.packed, geo, mag, pairs, p.consts, snz,
            self.segments.packed, segment, p.index,
        )  # fmt: skip
        return dX

    def initial_state(self) -> np.ndarray:
        """Car at rest at the working point: q = 0, Φ = Φ0 (Θ = 0), controller at 0."""
        nm = self.plant.n_magnets
        nxc = self.controller.n_states if self.continuous else 0
        X = np.zeros(12 + nm + nxc + N_ACC)
        X[12 : 12 + nm] = self.plant.flux0
        return X

    def run(
        self,
        grid: StepGrid,
        chunk_steps: int | None = None,
        progress: Callable[[float], None] | None = None,
    ) -> RawRun:
        """Integrate over the grid; ``progress`` is called with the simulated time [s]."""
        p, ctrl, seg, sens = self.plant, self.controller, self.segments, self.sensors
        assert sens is not None
        if ctrl.digital and not math.isclose(ctrl.sample_time, grid.sample_time, rel_tol=1e-9):
            raise SimulationError(
                f"controller sample time {ctrl.sample_time:g} s differs from the grid's "
                f"{grid.sample_time:g} s"
            )
        nm, npair, ny = p.n_magnets, p.n_pairs, p.n_measurements
        layout = OutputLayout(nm, npair)
        X = self.initial_state()
        nxc = ctrl.n_states if self.continuous else 0
        ixc = 12 + nm
        iacc = ixc + nxc
        xc = np.zeros(0 if self.continuous else ctrl.n_states)
        Upair = np.zeros(npair)
        yf = np.zeros(ny)
        istate = np.zeros(5, dtype=np.int64)
        flags = np.zeros(nm, dtype=np.int64)
        extremes = np.zeros((3, nm))
        extremes[0] = np.inf
        out = np.zeros((grid.n_rows, layout.width))
        events_buf = np.zeros((EVENT_CAPACITY, 4), dtype=np.int64)
        events: list[tuple[int, int, int, int]] = []
        dropped = 0
        if chunk_steps is None:
            chunk_steps = max(grid.output_every, int(round(0.05 / grid.step)))
        chunk = max(grid.output_every, (chunk_steps // grid.output_every) * grid.output_every)
        # digital sample count must align: a chunk starting at k0 samples at k0 % n_sub == 0
        chunk = max(chunk, grid.substeps)
        if chunk % grid.substeps:
            chunk += grid.substeps - chunk % grid.substeps
        rng = np.random.default_rng(sens.seed)
        ctl = ctrl.packed
        geo, mag, pairs, snz = p.packed
        body = seg.packed
        consts = p.consts.copy()
        consts[_C_STEP] = grid.step
        processing = float(np.any(sens.filter_coefficient > 0) or np.any(sens.quantization > 0))
        sens_arr = np.ascontiguousarray(
            np.stack([sens.filter_coefficient, sens.quantization, np.full(ny, processing)]),
            dtype=float,
        )
        empty3 = np.zeros((1, 3, max(1, nm)))
        t_start = time.perf_counter()
        k0 = 0
        stop_step = None
        while True:
            n = min(chunk, grid.n_steps - k0)
            final = k0 + n >= grid.n_steps
            m = max(n, 1)
            ts = stage_times(k0, m, grid.step)
            qext = np.ascontiguousarray(self.inputs.generalized_force(ts), dtype=float)
            rail = self.inputs.rail_offsets(ts)
            if rail is None:
                d_in, dd_in, has_rail = empty3, empty3, False
            else:
                d_in = np.ascontiguousarray(rail[0], dtype=float)
                dd_in = np.ascontiguousarray(rail[1], dtype=float)
                has_rail = True
            # samples taken in this chunk: steps k0 .. k0+n−1 (and k0+n when final); chunks
            # start on samples, so each sample draws its noise row exactly once
            sample0 = -(-k0 // grid.substeps)
            last = (k0 + n if final else k0 + n - 1) // grid.substeps
            n_samples = max(1, last - sample0 + 1)
            if sens.noisy and ctrl.digital:
                noise = np.ascontiguousarray(sens.noise_rows(rng, sample0, n_samples))
                has_noise = True
            else:
                noise = np.zeros((1, ny))
                has_noise = False
            istate[_I_NEV] = 0
            gridv = np.array(
                [k0, n, int(final), grid.substeps, grid.output_every, int(self.continuous),
                 ixc, nxc, iacc, sample0],
                dtype=np.int64,
            )  # fmt: skip
            kernel = run_chunk_continuous if self.continuous else run_chunk_digital
            taken = kernel(
                X, xc, Upair, yf, istate, flags, extremes, gridv, qext, d_in, dd_in, has_rail,
                noise, has_noise, sens_arr, geo, mag, pairs, consts, snz, seg.start, body,
                ctl, out, events_buf, p.index,
            )  # fmt: skip
            events.extend(tuple(int(v) for v in e) for e in events_buf[: istate[_I_NEV]])
            dropped = int(istate[_I_DROPPED])
            if istate[_I_STATUS] != STATUS_OK:
                stop_step = k0 + taken
                break
            k0 += n
            if progress is not None:
                progress(k0 * grid.step)
            if final:
                break
        wall = time.perf_counter() - t_start
        n_rows = grid.n_rows
        if stop_step is not None:
            # rows written so far: those at k <= stop_step (state at stop_step is the last
            # finite one only if the gap check stopped it before stepping)
            last = stop_step if istate[_I_STATUS] == STATUS_GAP else stop_step - 1
            n_rows = max(1, last // grid.output_every + 1)
        t = np.arange(n_rows) * grid.output_every * grid.step
        return RawRun(
            time=t,
            rows=out if n_rows == out.shape[0] else out[:n_rows].copy(),
            layout=layout,
            events=events,
            dropped_events=dropped,
            extremes=extremes,
            status=int(istate[_I_STATUS]),
            stop_time=None if stop_step is None else stop_step * grid.step,
            grid=grid,
            wall_time=wall,
            final_state=X.copy(),
        )


__all__ = [
    "ACCUMULATORS",
    "CURRENT_LIMIT_BAND",
    "EVENT_KINDS",
    "Engine",
    "InputSchedule",
    "LinearController",
    "MassSegments",
    "OutputLayout",
    "PlantModel",
    "RawRun",
    "SensorChain",
    "StepGrid",
    "mass_segments",
    "plant_model",
    "stage_times",
    "tracking_times",
]
