"""The control law that the design produces and the simulation applies.

This is the contract between :mod:`magguide.control.design` (which computes gains) and the
simulation engine (which applies them). It is the paper's DOF control (MODEL.md §5):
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
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from .._cache import Memo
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
    """

    gains: np.ndarray
    sample_rate: float | None = None
    delay: bool = False
    labels: tuple[str, ...] = field(default=("x", "y", "alpha", "beta", "gamma", "phi"))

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

    @property
    def digital(self) -> bool:
        """Whether this is a sampled (zero-order-hold) controller."""
        return self.sample_rate is not None

    @property
    def sample_time(self) -> float | None:
        """T = 1/sample_rate [s], or ``None`` when continuous."""
        return None if self.sample_rate is None else 1.0 / self.sample_rate

    def output(self, z, q, qd, theta, u_prev=None) -> np.ndarray:
        """Global voltages Ũ [V] for the global states (each a length-6 array, SI)."""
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
    Build from a :class:`~magguide.control.law.StateFeedback` with :meth:`from_feedback`.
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
        J = topology.J
        P = topology.J_pinv
        npair = J.shape[0]
        K = feedback.gains
        kz, kq, kv, kth = K[:, 0], K[:, 1], K[:, 2], K[:, 3]
        tt = tracking_times(K)
        with np.errstate(divide="ignore", invalid="ignore"):  # no integrator: kz·tt = 0·inf
            aw = np.where(np.isfinite(tt) & (kz != 0), 1.0 / (kz * tt), 0.0)
        aw = aw if anti_windup else 0 * kz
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


_CONTROLLERS: Memo[tuple[StateFeedback, LinearController]] = Memo(64)
"""Controllers made by :meth:`LinearController.from_feedback`, with their (live) feedback."""


def tracking_times(gains: np.ndarray) -> np.ndarray:
    """Anti-windup tracking time T_t [s] per coordinate (inf where undefined)."""
    K = np.asarray(gains, dtype=float)
    kz, kq, kv = K[:, 0], K[:, 1], K[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ti = np.where((kz > 0) & (kq > 0), kq / np.where(kz > 0, kz, 1.0), np.inf)
        td = np.where(kq > 0, kv / np.where(kq > 0, kq, 1.0), 0.0)
        tt = np.where(td > 0, np.sqrt(ti * np.where(td > 0, td, 1.0)), ti)
    return tt
