"""The control law that the design produces and the simulation applies.

This is the contract between :mod:`magguide.control.design` (which computes gains) and the
simulation engine (which applies them). It is the paper's DOF control (docs/model.md §6):
six state feedbacks in parallel, one per global coordinate ``i`` of
``q = (x, y, α, β, γ, φ)``, each on the state ``(∫q̃_i, q̃_i, q̃̇_i, Θ̃_i)``.

Global values come from the local ones through the pair Jacobian J of the topology:
``q̃ = J⁺ s`` (s: pair gap displacements), ``Θ̃ = J⁺ Θd`` (Θd: differential current
linkage of each pair, positive magnet minus negative one), and the pair voltages are
``U = J Ũ``; each pair's positive magnet is driven with ``+U_k``, its negative one with
``−U_k``, both clipped at the amplifier's limits.

Continuous law (the paper's)::

    d/dt z_i = q̃_i,          Ũ_i = −K_i · (z_i, q̃_i, q̃̇_i, Θ̃_i)

Digital law at sample instants ``t_k = k·T``, ``T = 1/sample_rate``, zero-order hold::

    u_k   = −K_i[:4] · (z_k, q̃_k, q̃̇_k, Θ̃_k)  [− K_i[4] · u_{k−1}   with delay]
    z_k+1 = z_k + T · q̃_k                       (forward-Euler integrator)
    applied on [t_k, t_k+1)  without delay,  on [t_k+1, t_k+2) with one sample of delay.

Zero-power law (``zero_power=True``): the integrator integrates the current linkage
instead of the gap, ``d/dt z_i = Θ̃_i`` (digital ``z_k+1 = z_k + T·Θ̃_k``), on the state
``(∫Θ̃_i, q̃_i, q̃̇_i, Θ̃_i)``. In steady state Θ̃ = 0, so U = 0 gives
``k_z,i z_i + k_q,i q̃_i = 0``: the integrator state fixes the pose the car holds without
current. The engine's controller therefore carries it as the six *pair offsets* of that
pose, ``w = J diag(−k_z/k_q) z`` (a similarity transform, the same law), and clamps each to
``|w_k| ≤ offset_limit`` (``gap.nominal − controller.zero_power_min_gap``): a static load
that would push a gap below the limit is held there and the rest carried by current.
Digital: the clamp follows each update; continuous: the integration stops while a state
is at its limit and would move outward, and each step ends with the state put back
within its limit (it may pass it inside a step).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from .._cache import Memo
from ..conventions import COORDINATES
from ..errors import DesignError

if TYPE_CHECKING:
    from ..model.topology import Topology


@dataclass(frozen=True)
class StateFeedback:
    """Per-DOF state feedback with integral action for the six coordinates.

    Parameters
    ----------
    gains : ndarray, shape (6, 4) or (6, 5)
        Row i is K_i in SI units, acting on (∫q̃_i [m·s or rad·s], q̃_i [m or rad],
        q̃̇_i [m/s or rad/s], Θ̃_i [A]) and, with ``delay``, on the previous output Ũ_i [V].
    sample_rate : float or None
        Controller sample rate [Hz]; ``None`` for the continuous (paper's) law.
    delay : bool
        One sample of computation delay (digital only); then ``gains`` has 5 columns.
    zero_power : bool
        The first gain acts on ∫Θ̃ [A·s] instead of ∫q̃ (zero-power control).
    offset_limit : float or None
        Zero-power only: the largest pair offset |s_k| [m] of the current-free pose the
        controller steers to (None: unlimited).
    """

    gains: np.ndarray
    sample_rate: float | None = None
    delay: bool = False
    labels: tuple[str, ...] = field(default=COORDINATES)
    zero_power: bool = False
    offset_limit: float | None = None

    def __post_init__(self) -> None:
        k = np.array(self.gains, dtype=float)
        k.setflags(write=False)
        object.__setattr__(self, "gains", k)
        expected = 5 if self.delay else 4
        if k.shape != (6, expected):
            raise DesignError(f"gains must have shape (6, {expected}), got {k.shape}")
        if not np.all(np.isfinite(k)):
            raise DesignError("gains must be finite")
        if self.delay and self.sample_rate is None:
            raise DesignError("a computation delay needs a sample rate (digital controller)")
        if self.sample_rate is not None and not self.sample_rate > 0:
            raise DesignError(f"sample_rate = {self.sample_rate!r}: must be > 0 Hz")
        if self.offset_limit is not None:
            if not self.zero_power:
                raise DesignError("offset_limit: only a zero-power law has an offset limit")
            if not self.offset_limit > 0:
                raise DesignError(f"offset_limit = {self.offset_limit!r}: must be > 0 m")

    @property
    def digital(self) -> bool:
        """Whether this is a sampled (zero-order-hold) controller."""
        return self.sample_rate is not None

    @property
    def sample_time(self) -> float | None:
        """T = 1/sample_rate [s], or ``None`` when continuous."""
        return None if self.sample_rate is None else 1.0 / self.sample_rate

    def output(self, z, q, qd, theta, u_prev=None) -> np.ndarray:
        """Global voltages Ũ [V] for the global states (each a length-6 array, SI; ``z`` is
        ∫q̃, or ∫Θ̃ for a zero-power law)."""
        x = np.stack([np.asarray(v, dtype=float) for v in (z, q, qd, theta)], axis=-1)
        u = -np.einsum("ij,ij->i", self.gains[:, :4], x)
        if self.delay:
            u = u - self.gains[:, 4] * np.asarray(u_prev, dtype=float)
        return u


# the controller in the engine's generic linear form


@dataclass(frozen=True)
class LinearController:
    """Generic linear controller from y = (s, ṡ, Θd) [m, m/s, A] to pair voltages U [V].

    Continuous when ``sample_time`` is None (``ẋc = Ac xc + Bc y + Bw (U_sat − U)``),
    otherwise the difference equation at the samples, output held (zero-order hold).
    ``state_limit`` (optional, one bound per state, ``inf`` for none) clamps
    ``|x_c,m| ≤ state_limit[m]``: digital after each update, continuous by stopping the
    integration outward at the bound and clipping after each step (the zero-power offset
    limit).
    Build from a :class:`~magguide.control.law.StateFeedback` with :meth:`from_feedback`.

    A digital controller may ask for *extended* measurements by giving ``accelerometers``:
    y then continues with (−s_neg [pairs], the accelerometers' readings [m/s²],
    ρ·s_mid [pairs], ``n_inputs`` per-sample input channels), see
    :mod:`magguide.sim._kernels` (``s_neg = δ_neg − δ0``, ``s_mid = (s + s_neg)/2``; ρ and
    the inputs are given per sample by the engine's ``sample_inputs``).

    Attributes
    ----------
    accelerometers : ndarray, shape (n_acc, 8), optional
        Packed accelerometer channels: point r [m], half (±1), horizontal axis e, g [m/s²].
    n_inputs : int
        Number of per-sample input channels (extended measurements only).
    """

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    Bw: np.ndarray
    sample_time: float | None = None
    state_labels: tuple[str, ...] = ()
    tracking_time: np.ndarray | None = None
    state_limit: np.ndarray | None = None
    accelerometers: np.ndarray | None = None
    n_inputs: int = 0

    @property
    def limited(self) -> bool:
        """Whether any state has a finite bound."""
        return self.state_limit is not None and bool(np.any(np.isfinite(self.state_limit)))

    @property
    def digital(self) -> bool:
        """Sampled (ZOH) controller."""
        return self.sample_time is not None

    @property
    def extended(self) -> bool:
        """Whether the controller takes the extended measurements (accelerometers etc.)."""
        return self.accelerometers is not None

    def n_measurements(self, n_pairs: int) -> int:
        """Length of the measurement vector y this controller takes, for ``n_pairs`` pairs."""
        if not self.extended:
            return 3 * n_pairs
        return 5 * n_pairs + int(self.accelerometers.shape[0]) + int(self.n_inputs)

    @property
    def n_states(self) -> int:
        """Number of controller states."""
        return int(self.Ac.shape[0])

    @cached_property
    def packed(self) -> np.ndarray:
        """``[[Ac, Bc, Bw], [Cc, Dc, 0]]``: rows act on the vector (x_c, y, U_sat − U).

        With state limits one more column holds them (rows of x_c; the kernels read it only
        when present).
        """
        nxc, npair = self.n_states, self.Cc.shape[0]
        top = np.hstack([self.Ac, self.Bc, self.Bw]).reshape(nxc, -1)
        bottom = np.hstack([self.Cc.reshape(npair, nxc), self.Dc, np.zeros((npair, npair))])
        out = np.vstack([top, bottom])
        if self.limited:
            lim = np.concatenate([np.asarray(self.state_limit, dtype=float), np.full(npair, 0.0)])
            out = np.hstack([out, lim[:, None]])
        return np.ascontiguousarray(out, dtype=float)

    @cached_property
    def row_ends(self) -> np.ndarray:
        """(rows of :attr:`packed`,) int64: one past each row's last nonzero column among
        (x_c, y) (0 for none); the digital kernel's product stops there.

        Examples
        --------
        >>> c = LinearController(np.zeros((1, 1)), np.array([[0.0, 2.0, 0.0]]),
        ...                      np.array([[1.0]]), np.zeros((1, 3)), np.zeros((1, 1)), 1e-4)
        >>> c.row_ends.tolist()
        [3, 1]
        """
        nz = self.packed[:, : self.n_states + self.Bc.shape[1]] != 0
        last = nz.shape[1] - nz[:, ::-1].argmax(axis=1)
        return np.where(nz.any(axis=1), last, 0).astype(np.int64)

    @classmethod
    def from_feedback(
        cls, feedback: StateFeedback, topology: Topology, anti_windup: bool = True
    ) -> LinearController:
        """The law of :mod:`magguide.control.law` as a linear system through the topology.

        Global values ``q̃ = J⁺ s``, ``q̃̇ = J⁺ ṡ``, ``Θ̃ = J⁺ Θd`` and pair voltages
        ``U = J Ũ``. Anti-windup by back-calculation of the integrators:
        ``ż_i = q̃_i − (Ũ_sat,i − Ũ_i)/(K_z,i·T_t,i)`` (digital: times T), with the tracking
        time ``T_t = √(T_i·T_d)``, ``T_i = K_q/K_z``, ``T_d = K_v/K_q`` (Åström–Hägglund's
        rule; ``T_t = T_i`` if ``T_d ≤ 0``).

        Examples
        --------
        >>> import numpy as np
        >>> from magguide.model.topology import default_topology
        >>> fb = StateFeedback(np.tile([1e5, 1e4, 300.0, 1e-3], (6, 1)))
        >>> ctrl = LinearController.from_feedback(fb, default_topology())
        >>> ctrl.Dc.shape, ctrl.digital
        ((6, 18), False)
        >>> LinearController.from_feedback(fb, default_topology()) is ctrl  # kept
        True
        """
        key = (id(feedback), topology, bool(anti_windup))
        kept = _CONTROLLERS.get(
            key, lambda: (feedback, cls._build(feedback, topology, anti_windup))
        )
        if kept[0] is not feedback:  # the id of a feedback no longer alive
            kept = (feedback, cls._build(feedback, topology, anti_windup))
            _CONTROLLERS.put(key, kept)
        return kept[1]

    @classmethod
    def _build(
        cls, feedback: StateFeedback, topology: Topology, anti_windup: bool
    ) -> LinearController:
        """The controller of :meth:`from_feedback` (uncached)."""
        ctrl = cls._from_feedback(feedback, topology, anti_windup)
        if not feedback.zero_power:
            return ctrl
        return offset_states(ctrl, feedback, topology)

    @classmethod
    def _from_feedback(
        cls, feedback: StateFeedback, topology: Topology, anti_windup: bool
    ) -> LinearController:
        J = topology.J
        P = topology.J_pinv
        npair = J.shape[0]
        K = feedback.gains
        kz, kq, kv, kth = K[:, 0], K[:, 1], K[:, 2], K[:, 3]
        tt = tracking_times(K, feedback.zero_power)
        with np.errstate(divide="ignore", invalid="ignore"):  # no integrator: kz·tt = 0·inf
            aw = np.where(np.isfinite(tt) & (kz != 0), 1.0 / (kz * tt), 0.0)
        aw = aw if anti_windup else 0 * kz
        Dc_glob = -np.hstack([kq[:, None] * P, kv[:, None] * P, kth[:, None] * P])
        ny = 3 * npair
        if feedback.zero_power:  # ∫Θ̃: the Θd columns of y
            Bc_z = np.hstack([np.zeros((6, 2 * npair)), P])
            labels_z = tuple(f"int_theta_{c}" for c in feedback.labels)
        else:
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


_CONTROLLERS: Memo[tuple[StateFeedback, LinearController]] = Memo(64)
"""Controllers made by :meth:`LinearController.from_feedback`, with their (live) feedback."""


def offset_states(
    ctrl: LinearController, feedback: StateFeedback, topology: Topology
) -> LinearController:
    """A zero-power controller with its six integrator states (its first six, ∫Θ̃ per
    coordinate) carried as the pair offsets ``w = J diag(−k_z/k_q) z`` [m] of the pose they
    hold without current, clamped at ``feedback.offset_limit`` (the same linear law).

    Raises
    ------
    DesignError
        A layout other than six pairs, or a zero integral or position gain.

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> from magguide.model.topology import default_topology
    >>> fb = design_controller(zero_power=True).feedback
    >>> c = LinearController.from_feedback(fb, default_topology())
    >>> c.state_labels[0], float(c.state_limit[0])
    ('offset_pair1', 0.0015)
    """
    J = topology.J
    K = feedback.gains
    if J.shape != (6, 6):
        raise DesignError(f"zero-power offset states need 6 gap-sensor pairs, got {J.shape[0]}")
    if np.any(K[:, 0] == 0) or np.any(K[:, 1] == 0):
        raise DesignError("zero-power offset states need nonzero integral and position gains")
    Tm = J * (-K[:, 0] / K[:, 1])[None, :]
    Tinv = (-K[:, 1] / K[:, 0])[:, None] * topology.J_pinv
    n = ctrl.n_states
    S = np.eye(n)
    S[:6, :6] = Tm
    Sinv = np.eye(n)
    Sinv[:6, :6] = Tinv
    Ac = S @ ctrl.Ac @ Sinv
    block = ctrl.Ac[:6, :6]
    if np.array_equal(block, block[0, 0] * np.eye(6)):  # an integrator stays exact
        Ac[:6, :6] = block
    lim = np.full(n, np.inf)
    if feedback.offset_limit is not None:
        lim[:6] = feedback.offset_limit
    labels = tuple(f"offset_pair{k + 1}" for k in range(6)) + tuple(ctrl.state_labels[6:])
    return LinearController(
        Ac=Ac,
        Bc=S @ ctrl.Bc,
        Cc=ctrl.Cc @ Sinv,
        Dc=ctrl.Dc,
        Bw=S @ ctrl.Bw,
        sample_time=ctrl.sample_time,
        state_labels=labels,
        tracking_time=ctrl.tracking_time,
        state_limit=lim,
    )


def tracking_times(gains: np.ndarray, zero_power: bool = False) -> np.ndarray:
    """Anti-windup tracking time T_t [s] per coordinate (inf where undefined).

    Zero-power laws integrate Θ̃: the rule's integral time is then ``|k_Θ/k_z|`` and
    ``T_t`` equals it.
    """
    K = np.asarray(gains, dtype=float)
    if zero_power:
        kz, kth = K[:, 0], K[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where((kz != 0) & (kth != 0), np.abs(kth / np.where(kz != 0, kz, 1)), np.inf)
    kz, kq, kv = K[:, 0], K[:, 1], K[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ti = np.where((kz > 0) & (kq > 0), kq / np.where(kz > 0, kz, 1.0), np.inf)
        td = np.where(kq > 0, kv / np.where(kq > 0, kq, 1.0), 0.0)
        tt = np.where(td > 0, np.sqrt(ti * np.where(td > 0, td, 1.0)), ti)
    return tt
