"""Linear models: the per-DOF design models and the full linearised car.

Per DOF i of ``q = (x, y, α, β, γ, φ)`` (docs/model.md §5), with the global variables
``q̃ = J⁺ s``, ``Θ̃ = J⁺ Θd`` and the input ``Ũ`` (pair voltages ``U = J Ũ``)::

    M_i·q̃̈ = (c_i·k_n − k_s,i − k_T,i)·q̃ − c_s,i·q̃̇ + c_i·F_Θ·Θ̃    k_n = −2·F_δ
    dΘ̃/dt  = (2·Ũ − (R/N)·Θ̃ + 2·N·Φ_δ·q̃̇) / (N·Φ_Θ)

``c = diag(JᵀJ)``, ``M_i`` the diagonal of the mass matrix, ``k_s``/``c_s`` the torsion's
stiffness and damping (φ only), ``k_T`` the diagonal of the bias forces' geometric
("tension") stiffness :func:`tension_stiffness` (docs/model.md, "Tension stiffness"). The 3-state plant has the states ``(q, qdot, theta)``; the
design model adds the integrator state ``int_q`` in front. The digital design model is the
zero-order-hold discretisation of the 3-state plant augmented with the controller's
forward-Euler integrator ``z_{k+1} = z_k + T·q̃_k`` (and, with one sample of computation
delay, the previous output ``u_prev``), exactly the law of :mod:`magguide.control.law`.

The full model of the car (:func:`car_model`) is built independently, magnet by magnet,
from the gap Jacobian G (δ = δ0 − G q), the magnet linearisation and the (full) mass matrix:
states q (6), q̇ (6) and the current linkage deviation ΔΘ_j of each of the 12 coils,
inputs the 12 coil voltages::

    M q̈ = Gᵀ(F_Θ·ΔΘ + F_δ·Δδ) − (K_s + K_T) q − C_s q̇,        Δδ = −G q
    dΔΘ_j/dt = (U_j − (R/N)·ΔΘ_j − N·Φ_δ·dδ_j/dt) / (N·Φ_Θ)

(the F0 terms of Gᵀ F cancel within each opposed pair; what F0 leaves is the tension
stiffness K_T of the pose-dependent lines of action). SI units throughout.

Examples
--------
>>> import numpy as np
>>> from magguide import default_params
>>> from magguide.model.linear import dof_plant
>>> plant = dof_plant(default_params(), "x")
>>> np.sort(np.linalg.eigvals(plant.A).real).round(2).tolist()
[-79.83, -44.57, 28.6]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import control as ct
import numpy as np
import scipy.linalg

from ..errors import DesignError
from ..params import Params, as_params
from .carbody import (
    Load,
    force_stiffness,
    mass_matrix,
    structural_damping,
    structural_stiffness,
)
from .magnet import Linearization, linearize
from .topology import COORDINATES, Topology, default_topology

PLANT_STATES: tuple[str, ...] = ("q", "qdot", "theta")
"""State names of the 3-state per-DOF plant (q̃ [m|rad], q̃̇ [m/s|rad/s], Θ̃ [A])."""

DESIGN_STATES: tuple[str, ...] = ("int_q", "q", "qdot", "theta")
"""State names of the per-DOF design model (∫q̃ [m·s|rad·s] in front of the plant's)."""

DELAY_STATE = "u_prev"
"""Extra state of the digital design model with one sample of delay: Ũ_{k−1} [V]."""

ZERO_POWER_STATES: tuple[str, ...] = ("int_theta", "q", "qdot", "theta")
"""State names of the zero-power design model: ∫Θ̃ [A·s] in front of the plant's states."""

INTEGRATED = {"q": 0, "theta": 2}
"""Plant state the design model's integrator integrates: the gap (the paper's integral
action) or the current linkage (zero-power control), by name → index in PLANT_STATES."""


def _integrated(integrate: str) -> tuple[int, tuple[str, ...]]:
    if integrate not in INTEGRATED:
        raise DesignError(f"integrate = {integrate!r}: must be one of {', '.join(INTEGRATED)}")
    return INTEGRATED[integrate], DESIGN_STATES if integrate == "q" else ZERO_POWER_STATES


@dataclass(frozen=True)
class DofCoefficients:
    """Physical coefficients of one DOF's linear model (docs/model.md §5), SI units.

    Attributes
    ----------
    coordinate : str
        Name of the coordinate (one of :data:`~magguide.model.topology.COORDINATES`).
    mass : float
        M_i, diagonal entry of the mass matrix [kg or kg·m²].
    c : float
        c_i = (JᵀJ)_ii, force gain factor [-, m or m²].
    stiffness : float
        Structural stiffness k_s,i [N/m or N·m/rad] (torsion only).
    damping : float
        Structural damping c_s,i [N·s/m or N·m·s/rad] (torsion only).
    lin : Linearization
        The magnet's working-point linearisation.
    turns : int
        Coil turns N [-].
    resistance : float
        Coil resistance R [Ω].
    tension : float
        k_T,i, diagonal entry of the bias forces' tension stiffness
        (:func:`tension_stiffness`) [N/m or N·m/rad].
    """

    coordinate: str
    mass: float
    c: float
    stiffness: float
    damping: float
    lin: Linearization
    turns: int
    resistance: float
    tension: float = 0.0

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the 3-state plant (q̃, q̃̇, Θ̃) with input Ũ [V]."""
        lin, n = self.lin, self.turns
        kn = lin.negative_stiffness
        n_phi = n * lin.Phi_theta
        A = np.array(
            [
                [0.0, 1.0, 0.0],
                [
                    (self.c * kn - self.stiffness - self.tension) / self.mass,
                    -self.damping / self.mass,
                    self.c * lin.F_theta / self.mass,
                ],
                [0.0, 2.0 * n * lin.Phi_delta / n_phi, -(self.resistance / n) / n_phi],
            ]
        )
        B = np.array([[0.0], [0.0], [2.0 / n_phi]])
        return A, B


def dof_coefficients(
    params: Params | None = None,
    coordinate: str = "x",
    topology: Topology | None = None,
    loads: Sequence[Load] = (),
) -> DofCoefficients:
    """Coefficients of DOF ``coordinate`` from parameters, topology and loads.

    Parameters
    ----------
    params : Params, optional
        Parameter set (defaults of docs/model.md §7).
    coordinate : str
        One of ``x, y, alpha, beta, gamma, phi``.
    topology : Topology, optional
        Actuator layout; default :func:`~magguide.model.topology.default_topology`.
    loads : sequence of Load
        Loads taken into the mass matrix; only its diagonal enters the DOF model.

    Returns
    -------
    DofCoefficients
    """
    p = as_params(params)
    topo = topology if topology is not None else default_topology(p.geometry)
    i = coordinate_index(coordinate)
    M = mass_matrix(p, loads)
    return DofCoefficients(
        coordinate=coordinate,
        mass=float(M[i, i]),
        c=float(topo.c[i]),
        stiffness=float(structural_stiffness(p)[i, i]),
        damping=float(structural_damping(p)[i, i]),
        lin=linearize(p),
        turns=p.coil.turns,
        resistance=p.coil.resistance,
        tension=float(tension_stiffness(p, topo)[i, i]),
    )


def tension_stiffness(
    params: Params | None = None, topology: Topology | None = None
) -> np.ndarray:
    """Geometric ("tension") stiffness K_T [6×6] of the magnets' bias forces at q = 0.

    Every magnet pulls with F0 along its fixed direction n_j at its point r_j. With the
    exact kinematics the engine uses, the lines of action turn with the car, so the
    generalised force ``Σ_j F0·(∂u(r_j)/∂q)ᵀ n_j`` changes with the pose at constant F0:
    ``K_T = Σ_j K(F0·n_j, r_j)`` (:func:`~magguide.model.carbody.force_stiffness`).
    Opposed magnets at one point cancel; magnets pulling the car apart towards two rails
    restore it. For the paper's layout K_T is diagonal with 4·F0·b on α and γ and F0·b on φ
    (docs/model.md, "Tension stiffness").

    Parameters
    ----------
    params : Params, optional
        Parameter set (F0 from the magnet linearisation).
    topology : Topology, optional
        Actuator layout; default :func:`~magguide.model.topology.default_topology`.

    Returns
    -------
    ndarray, shape (6, 6)
        Symmetric [N/m, N, N·m/rad]; ``M q̈ = … − K_T q``.

    Examples
    --------
    >>> from magguide import default_params
    >>> K = tension_stiffness(default_params())
    >>> np.diag(K).round(1).tolist()
    [0.0, 0.0, 1168.8, 0.0, 1168.8, 292.2]
    """
    p = as_params(params)
    topo = topology if topology is not None else default_topology(p.geometry)
    try:
        unit = _unit_tension(topo)
    except TypeError:  # a topology that cannot be hashed (array-valued actuators)
        unit = _unit_tension.__wrapped__(topo)
    return linearize(p).F0 * unit


@lru_cache(maxsize=64)
def _unit_tension(topology: Topology) -> np.ndarray:
    """K_T per newton of bias force (geometry only; kept per topology: the Hessians cost
    ~1.5 ms per magnet in numpy, 18 ms per sweep case before)."""
    K = np.zeros((6, 6))
    for a in topology.actuators:
        K += force_stiffness(np.asarray(a.direction, dtype=float), a.position, a.half)
    K.setflags(write=False)
    return K


def coordinate_index(coordinate: str) -> int:
    """Index of ``coordinate`` in :data:`~magguide.model.topology.COORDINATES`."""
    if coordinate not in COORDINATES:
        raise DesignError(f"coordinate = {coordinate!r}: must be one of {', '.join(COORDINATES)}")
    return COORDINATES.index(coordinate)


def dof_plant(
    params: Params | None = None,
    coordinate: str = "x",
    topology: Topology | None = None,
    loads: Sequence[Load] = (),
) -> ct.StateSpace:
    """The 3-state plant of one DOF: states ``q, qdot, theta``, input ``u``, outputs = states.

    Units: q̃ [m or rad], q̃̇ [m/s or rad/s], Θ̃ [A], Ũ [V].

    Examples
    --------
    >>> from magguide import default_params
    >>> dof_plant(default_params(), "phi").state_labels
    ['q', 'qdot', 'theta']
    """
    A, B = dof_coefficients(params, coordinate, topology, loads).matrices
    return _statespace(A, B, PLANT_STATES, name=f"plant_{coordinate}")


def augment_integrator(plant: ct.StateSpace, integrate: str = "q") -> ct.StateSpace:
    """Continuous design model: ``d/dt int_q = q`` in front of the 3-state plant.

    With ``integrate="theta"`` (zero-power control) the integrator integrates the current
    linkage instead, ``d/dt int_theta = Θ̃``: a constant load then settles with zero current
    at the pose where the permanent magnets carry it.

    Examples
    --------
    >>> from magguide import default_params
    >>> augment_integrator(dof_plant(default_params(), "x")).state_labels
    ['int_q', 'q', 'qdot', 'theta']
    >>> augment_integrator(dof_plant(default_params(), "x"), "theta").state_labels
    ['int_theta', 'q', 'qdot', 'theta']
    """
    col, states = _integrated(integrate)
    A3, B3 = np.asarray(plant.A), np.asarray(plant.B)
    A = np.zeros((4, 4))
    A[0, 1 + col] = 1.0
    A[1:, 1:] = A3
    B = np.vstack([[0.0], B3])
    return _statespace(A, B, states, name=f"design_{_suffix(plant)}")


def discretize_plant(plant: ct.StateSpace, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (Φ, Γ) of a continuous (A, B) at T [s]."""
    A, B = np.asarray(plant.A), np.asarray(plant.B)
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A * sample_time
    block[:n, n:] = B * sample_time
    e = scipy.linalg.expm(block)
    return e[:n, :n], e[:n, n:]


def discrete_design_model(
    plant: ct.StateSpace, sample_time: float, delay: bool = False, integrate: str = "q"
) -> ct.StateSpace:
    """Digital design model at T [s] matching :class:`~magguide.control.law.StateFeedback`.

    States ``int_q, q, qdot, theta`` (+ ``u_prev`` with ``delay``): the ZOH plant, the
    forward-Euler integrator ``z_{k+1} = z_k + T·q̃_k`` and, with one sample of delay,
    ``x_{k+1} = Φ x_k + Γ u_{k−1}``, ``u_prev_{k+1} = u_k``. ``integrate="theta"``: the
    zero-power integrator ``z_{k+1} = z_k + T·Θ̃_k`` (state ``int_theta``).

    Examples
    --------
    >>> from magguide import default_params
    >>> m = discrete_design_model(dof_plant(default_params(), "x"), 1e-4, delay=True)
    >>> m.dt, m.state_labels
    (0.0001, ['int_q', 'q', 'qdot', 'theta', 'u_prev'])
    """
    if not sample_time > 0:
        raise DesignError(f"sample time = {sample_time!r}: must be > 0 s")
    col, states = _integrated(integrate)
    Phi3, Gam3 = discretize_plant(plant, sample_time)
    Phi = np.eye(4)
    Phi[0, 1 + col] = sample_time
    Phi[1:, 1:] = Phi3
    Gam = np.vstack([[0.0], Gam3])
    if delay:
        Phi = np.block([[Phi, Gam], [np.zeros((1, 5))]])
        Gam = np.vstack([np.zeros((4, 1)), [[1.0]]])
        states = (*states, DELAY_STATE)
    return _statespace(Phi, Gam, states, dt=sample_time, name=f"design_{_suffix(plant)}")


def _suffix(plant: ct.StateSpace) -> str:
    return plant.name.removeprefix("plant_")


def _statespace(A, B, states, dt=0, name=None) -> ct.StateSpace:
    n = A.shape[0]
    return ct.ss(
        A,
        B,
        np.eye(n),
        np.zeros((n, B.shape[1])),
        dt,
        states=list(states),
        inputs=["u"] if B.shape[1] == 1 else None,
        outputs=list(states),
        name=name,
    )


# -- the full linearised car ------------------------------------------------------------------


@dataclass(frozen=True)
class CarModel:
    """Full linearised car: the StateSpace and the matrices it was built from (SI units).

    Attributes
    ----------
    system : control.StateSpace
        States ``q_<coord>`` (6), ``qdot_<coord>`` (6), ``theta_<magnet>`` (12); inputs
        ``U_<magnet>`` (12) [V]; outputs = states.
    G : ndarray, shape (12, 6)
        Gap Jacobian, δ = δ0 − G q.
    M : ndarray, shape (6, 6)
        Mass matrix (with the loads).
    """

    system: ct.StateSpace
    G: np.ndarray
    M: np.ndarray

    @property
    def n_magnets(self) -> int:
        """Number of magnets (coils)."""
        return self.G.shape[0]


def car_state_matrices(lin, G, Minv, Ks, Cs, K_T, n_turns: float, R: float):
    """(A, B) of the linearised car (states q, q̇, ΔΘ; inputs the coil voltages) from the
    magnets' linearisation ``lin``, the gap Jacobian G, M⁻¹, K_s, C_s, the tension stiffness
    K_T, the turns N and the resistance R [Ω]: what :func:`car_model` wraps in a
    ``control.StateSpace`` and :func:`magguide.control.analysis.car_matrices` uses bare.
    """
    nm = G.shape[0]
    n_phi = n_turns * lin.Phi_theta
    # force of magnet j: F_Θ ΔΘ_j + F_δ Δδ_j with Δδ = −G q; generalised force Gᵀ F, plus
    # the bias forces' turning lines of action (tension stiffness)
    A = np.zeros((12 + nm, 12 + nm))
    A[:6, 6:12] = np.eye(6)
    A[6:12, :6] = Minv @ (-lin.F_delta * G.T @ G - Ks - K_T)
    A[6:12, 6:12] = -Minv @ Cs
    A[6:12, 12:] = Minv @ (lin.F_theta * G.T)
    # dδ/dt = −G q̇  →  −N Φ_δ dδ/dt = +N Φ_δ G q̇
    A[12:, 6:12] = n_turns * lin.Phi_delta * G / n_phi
    A[12:, 12:] = -(R / n_turns) / n_phi * np.eye(nm)
    B = np.zeros((12 + nm, nm))
    B[12:, :] = np.eye(nm) / n_phi
    return A, B


def car_model(
    params: Params | None = None,
    topology: Topology | None = None,
    loads: Sequence[Load] = (),
) -> CarModel:
    """Linearise the whole car at the working point, magnet by magnet (not by stacking DOFs).

    Parameters
    ----------
    params : Params, optional
        Parameter set.
    topology : Topology, optional
        Actuator layout.
    loads : sequence of Load
        Loads aboard; an offset load makes M full and couples the coordinates.

    Returns
    -------
    CarModel

    Examples
    --------
    >>> from magguide import default_params
    >>> car = car_model(default_params())
    >>> car.system.nstates, car.system.ninputs
    (24, 12)
    """
    p = as_params(params)
    topo = topology if topology is not None else default_topology(p.geometry)
    lin = linearize(p)
    n_turns, R = p.coil.turns, p.coil.resistance
    G = topo.gap_jacobian
    M = mass_matrix(p, loads)
    Minv = np.linalg.inv(M)
    Ks, Cs = structural_stiffness(p), structural_damping(p)
    A, B = car_state_matrices(lin, G, Minv, Ks, Cs, tension_stiffness(p, topo), n_turns, R)
    names = [a.name for a in topo.actuators]
    states = (
        [f"q_{c}" for c in COORDINATES]
        + [f"qdot_{c}" for c in COORDINATES]
        + [f"theta_{n}" for n in names]
    )
    system = ct.ss(
        A,
        B,
        np.eye(A.shape[0]),
        np.zeros((A.shape[0], B.shape[1])),
        states=states,
        inputs=[f"U_{n}" for n in names],
        outputs=states,
        name="car",
    )
    return CarModel(system=system, G=G, M=M)


def common_mode_pole(params: Params | None = None) -> float:
    """Pole of a pair's common-mode current linkage, −R/L [rad/s] (not controllable).

    Examples
    --------
    >>> round(common_mode_pole(), 2)
    -95.8
    """
    p = as_params(params)
    return -p.coil.resistance / linearize(p).L
