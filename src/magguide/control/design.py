"""Per-DOF state-feedback designs: the paper's pole placement, LQR and explicit poles.

Six controllers in parallel, one per coordinate of ``q = (x, y, α, β, γ, φ)``, each a state
feedback with integral action on ``(∫q̃, q̃, q̃̇, Θ̃)`` (docs/model.md §5, the paper's eq. 20, 21).
The gains implement exactly the law of :mod:`magguide.control.law`:

- continuous (``sample_rate=None``, the paper's): ``Ũ = −K·(∫q̃, q̃, q̃̇, Θ̃)``;
- digital (``sample_rate`` in Hz): the ZOH plant with the forward-Euler integrator
  ``z_{k+1} = z_k + T·q̃_k`` (see :func:`~magguide.model.linear.discrete_design_model`) and,
  with ``delay``, a fifth gain on ``Ũ_{k−1}``.

Methods
-------
``paper``
    Mirror the plant's unstable poles at the imaginary axis, keep the stable ones, put the
    integrator's pole at the mean (or geometric mean, or an explicit value) of the slowest
    and fastest real part. Digital: the same s-plane poles mapped by ``z = exp(s·T)``; with
    one sample of delay the extra pole stays at ``z = 0``, where the delay state's own
    open-loop pole is (the rule's "keep the stable poles"): the closed loop then has the
    characteristic polynomial ``z·p(z)`` of the delay-free digital design.
``lqr``
    Bryson's rule from ``controller.lqr_max_*`` (allowed gap deviation, gap integral,
    velocity, coil current, voltage), converted to each coordinate through J.
``poles``
    Explicit s-plane poles per coordinate from ``[controller.poles]`` or ``poles=``
    (digital: mapped by ``exp(s·T)``; with delay, a 4th-order list gets ``z = 0`` added).

Zero-power control (``zero_power=True``, ``[controller] zero_power``): the integrator
integrates the current linkage Θ̃ instead of the gap, ``(∫Θ̃, q̃, q̃̇, Θ̃)``; every method
applies its own rule to that design model, so in steady state the coil currents vanish and
the permanent magnets carry static loads (see :mod:`magguide.model.equilibrium`). The
design is then also checked with the integrator held (the offset limit of
:mod:`magguide.control.law` holds it): that loop must be stable too.

Numerics: in SI units the controllability matrices have condition numbers of 1e15–1e16, so
every design is computed in balanced units (time scaled by the fastest pole, states scaled
so that the controllability matrix has unit rows; digital designs in the delta operator
``(z − 1)/T``) and transformed back to SI gains; every design is then verified by the
eigenvalues of the SI closed loop (relative error ≤ 1e-6, else :class:`DesignError`).

Examples
--------
>>> import numpy as np
>>> from magguide.control.design import design_controller
>>> d = design_controller()
>>> np.sort(d["x"].closed_loop_poles.real).round(2).tolist()
[-79.83, -54.22, -44.57, -28.6]
>>> d.feedback.gains.shape
(6, 4)
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import control as ct
import numpy as np
from scipy.optimize import linear_sum_assignment

from .._cache import Memo
from ..errors import DesignError
from ..model.carbody import Load
from ..model.linear import augment_integrator, discrete_design_model, dof_plant
from ..model.topology import COORDINATES, Topology, default_topology
from ..params import MAX_SAMPLE_RATE, Params, as_params, frozen, section_key
from ..validation import check_type
from .law import StateFeedback
from .poles import Balancing, balancing, z_to_s  # noqa: F401  (z_to_s re-exported)

METHODS: tuple[str, ...] = ("paper", "lqr", "poles", "comfort")
"""Design methods (``comfort``: :mod:`magguide.control.comfort`)."""

ZERO_POWER_METHODS: tuple[str, ...] = ("paper", "lqr", "poles")
"""Methods that can design zero-power control: they work on whatever design model
:func:`design_model` gives them, here the one integrating Θ̃ (a new method joins this tuple
once it does the same; see docs/design.md, "Zero-power control")."""

POLE_RTOL = 1e-6
"""Relative tolerance of the achieved closed-loop poles against the requested ones."""


# -- pole placement, numerically robust ---------------------------------------------------------


def check_poles(poles: Sequence[complex], order: int, rank_b: int = 1, what: str = "poles"):
    """Validate a requested pole set; return it as a complex array.

    Raises
    ------
    DesignError
        Wrong count, non-finite values, not closed under complex conjugation, or a pole
        repeated more often than rank(B) allows.
    """
    p = np.asarray(poles, dtype=complex).ravel()
    if p.size != order:
        raise DesignError(f"{what}: {p.size} poles given, the design model needs {order}")
    if not np.all(np.isfinite(p)):
        raise DesignError(f"{what}: poles must be finite")
    scale = max(float(np.max(np.abs(p))), 1e-300)
    tol = 1e-9 * scale
    p = np.where(np.abs(p.imag) <= tol, p.real + 0j, p)
    used = np.zeros(p.size, dtype=bool)
    for i, pi in enumerate(p):
        if pi.imag == 0 or used[i]:
            continue
        partners = [
            j for j in range(p.size) if j != i and not used[j] and abs(p[j] - np.conj(pi)) <= tol
        ]
        if not partners:
            raise DesignError(
                f"{what}: {_fmt(pi)} has no complex-conjugate partner (poles must be closed "
                "under conjugation)"
            )
        used[i] = used[partners[0]] = True
        p[partners[0]] = np.conj(pi)
    for pi in p:
        count = int(np.sum(np.abs(p - pi) <= tol))
        if count > rank_b:
            raise DesignError(
                f"{what}: pole {_fmt(pi)} requested {count} times, but a single-input model "
                f"(rank B = {rank_b}) allows each pole at most {rank_b} time(s)"
            )
    return p


def poles_text(poles, number=None) -> str:
    """Poles as text, a conjugate pair once as ``a±bj``, a deadbeat pole as ``z=0``.

    ``number`` formats each real number (default: 4 significant digits).

    Examples
    --------
    >>> poles_text([-54.2156, -68.94 + 32.4j, -68.94 - 32.4j, complex(-np.inf, 0)])
    '-54.22, -68.94±32.4j, z=0'
    """
    number = number if number is not None else (lambda v: f"{v:.4g}")
    items = []
    for p in poles:
        p = complex(p)
        if not np.isfinite(p.real):
            items.append("z=0")
        elif p.imag > 0:
            items.append(f"{number(p.real)}±{number(p.imag)}j")
        elif p.imag == 0:
            items.append(number(p.real))
    return ", ".join(items)


def _fmt(p: complex) -> str:
    p = complex(p)
    if p.imag == 0:
        return f"{p.real:.6g}"
    return f"{p.real:.6g}{p.imag:+.6g}j"


def check_reachable(A: np.ndarray, B: np.ndarray, what: str = "model", rtol: float = 1e-9):
    """PBH test on a balanced model: every mode must be reachable from the input.

    Raises
    ------
    DesignError
        Naming the unreachable mode.
    """
    n = A.shape[0]
    scale = np.linalg.norm(np.hstack([A, B]), 2)
    for lam in np.linalg.eigvals(A):
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if sv[-1] <= rtol * scale:
            raise DesignError(
                f"{what}: the mode at {_fmt(lam)} is not reachable from the input, "
                "no feedback can move it"
            )


def place(A, B, poles, what: str = "model") -> np.ndarray:
    """Single-input pole placement robust to bad scaling: gains K with eig(A − B K) = poles.

    The model is balanced (:func:`balancing`: time scaled by the fastest pole, states
    scaled so that the controllability matrix has unit rows), checked for reachability,
    placed by Ackermann's formula in the balanced units (the controllability matrix is
    then well conditioned) and the gains transformed back; the result is verified by the
    eigenvalues of ``A − B K`` in the original units.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, 1)
    poles : sequence of complex
        n requested poles (closed under conjugation, none repeated).
    what : str
        Name used in error messages.

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    DesignError
        Invalid pole request, unreachable mode, or achieved poles off by more than 1e-6.

    Examples
    --------
    >>> import numpy as np
    >>> K = place([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [-1.0, -2.0])
    >>> K.round(6).tolist()
    [2.0, 3.0]
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    if B.shape[1] != 1:
        raise DesignError(f"{what}: place() handles single-input models, B has {B.shape[1]}")
    p = check_poles(poles, A.shape[0], 1, what)
    speed = max(float(np.max(np.abs(np.linalg.eigvals(A)))), float(np.max(np.abs(p))), 1e-12)
    bal = balancing(A, B, speed, what)
    As, Bs = bal.scaled(A, B)
    check_reachable(As, Bs, what)
    K = bal.gains_to_si(_ackermann(As, Bs, p * bal.tau, what))
    verify_poles(A - B @ K[None, :], p, what)
    return K


def _ackermann(A: np.ndarray, B: np.ndarray, poles: np.ndarray, what: str) -> np.ndarray:
    """K = e_nᵀ C⁻¹ p(A) with p(A) built from real first- and second-order factors."""
    n = A.shape[0]
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    if np.linalg.cond(ctrb) > 1e12:
        raise DesignError(f"{what}: the model is not reachable from the input (rank-deficient)")
    eye = np.eye(n)
    pA = eye.copy()
    for pole in poles:
        if pole.imag > 0:
            pA = pA @ (A @ A - 2.0 * pole.real * A + abs(pole) ** 2 * eye)
        elif pole.imag == 0:
            pA = pA @ (A - pole.real * eye)
    e_n = np.zeros(n)
    e_n[-1] = 1.0
    return np.linalg.solve(ctrb.T, e_n) @ pA


def match_poles(achieved, requested) -> np.ndarray:
    """The achieved poles reordered to pair with ``requested`` (minimum total distance)."""
    a = np.asarray(achieved, dtype=complex).ravel()
    r = np.asarray(requested, dtype=complex).ravel()
    if a.size != r.size:
        raise DesignError(f"{a.size} achieved poles cannot pair with {r.size} requested ones")
    rows, cols = linear_sum_assignment(np.abs(a[:, None] - r[None, :]))
    out = np.empty_like(r)
    out[cols] = a[rows]
    return out


def verify_poles(A_cl, requested, what: str = "model", floor: float = 0.0) -> np.ndarray:
    """Eigenvalues of ``A_cl`` equal ``requested`` to :data:`POLE_RTOL` relative.

    ``floor`` is an absolute scale below which the error is measured against it (for
    z-plane poles at the origin use 1, the unit circle).

    Returns
    -------
    ndarray
        The achieved poles, ordered like ``requested``.

    Raises
    ------
    DesignError
        If a pole is off.
    """
    want = np.asarray(requested, dtype=complex).ravel()
    got = match_poles(np.linalg.eigvals(np.asarray(A_cl)), want)
    with np.errstate(divide="ignore", invalid="ignore"):  # a pole at 0 with floor 0
        err = np.abs(got - want) / np.maximum(np.abs(want), floor)
    err = np.where(np.isfinite(err), err, np.where(got == want, 0.0, np.inf))
    if np.any(err > POLE_RTOL):
        worst = int(np.argmax(err))
        raise DesignError(
            f"{what}: achieved pole {_fmt(got[worst])} differs from requested "
            f"{_fmt(want[worst])} by {err[worst]:.1e} relative (allowed {POLE_RTOL:g})"
        )
    return got


# -- the paper's rule ---------------------------------------------------------------------------


def paper_poles(open_loop, integrator: str | float = "mean") -> np.ndarray:
    """The paper's rule: mirror unstable poles, keep stable ones, add the integrator pole.

    Parameters
    ----------
    open_loop : sequence of complex
        Poles of the 3-state plant [rad/s].
    integrator : {'mean', 'geometric'} or float
        Integrator pole: the mean or the geometric mean of the slowest and the fastest real
        part of the mirrored set (negative), or an explicit negative value [rad/s].

    Returns
    -------
    ndarray
        ``(integrator pole, *mirrored plant poles)`` [rad/s].

    Raises
    ------
    DesignError
        An explicit integrator pole that is not negative, or plant poles on the imaginary
        axis (the rule cannot mirror them into the left half plane).

    Examples
    --------
    >>> paper_poles([28.6, -44.6, -79.8]).real.round(2).tolist()
    [-54.2, -28.6, -44.6, -79.8]
    >>> paper_poles([28.6, -44.6, -79.8], "geometric").real.round(2)[0]
    np.float64(-47.77)
    """
    p = np.asarray(open_loop, dtype=complex).ravel()
    if np.any(np.abs(p.real) <= 1e-12 * max(np.max(np.abs(p)), 1e-300)):
        raise DesignError(
            "paper rule: an open-loop pole lies on the imaginary axis; mirroring cannot "
            "stabilise it (use method 'poles' or 'lqr')"
        )
    mirrored = np.where(p.real > 0, -p.real + 1j * p.imag, p)
    re = np.abs(mirrored.real)
    slow, fast = float(np.min(re)), float(np.max(re))
    if isinstance(integrator, str):
        if integrator == "mean":
            s_int = -(slow + fast) / 2.0
        elif integrator == "geometric":
            s_int = -float(np.sqrt(slow * fast))
        else:
            raise DesignError(
                f"controller.integrator_pole = {integrator!r}: must be 'mean', 'geometric' "
                "or a negative number [rad/s]"
            )
    else:
        s_int = float(integrator)
        if not (np.isfinite(s_int) and s_int < 0):
            raise DesignError(
                f"controller.integrator_pole = {integrator!r}: an explicit integrator pole "
                "must be a negative real number [rad/s]"
            )
    return np.concatenate([[s_int], mirrored])


# -- LQR weights ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class BrysonWeights:
    """Bryson's rule weights of one coordinate: Q = diag(1/x_max²), R = 1/u_max².

    Attributes
    ----------
    state_max : ndarray
        Allowed (∫q̃ [m·s|rad·s], q̃ [m|rad], q̃̇ [m/s|rad/s], Θ̃ [A]).
    input_max : float
        Allowed Ũ [V].
    """

    state_max: np.ndarray
    input_max: float

    @property
    def Q(self) -> np.ndarray:
        """State weight [6×… SI]."""
        return np.diag(1.0 / np.asarray(self.state_max) ** 2)

    @property
    def R(self) -> np.ndarray:
        """Input weight [1/V²]."""
        return np.array([[1.0 / self.input_max**2]])


def bryson_weights(
    params: Params, topology: Topology, coordinate: str, zero_power: bool = False
) -> BrysonWeights:
    """Allowed global values from the allowed local ones, through the pair Jacobian J.

    A pure motion of coordinate i moves pair k by ``J_ki·q̃_i`` (and likewise for Θ̃, Ũ
    since ``Θd = J Θ̃``, ``U = J Ũ``), so each allowed local value divided by
    ``max_k |J_ki|`` is the allowed global one. Current: Θd_max = N·i_max. With
    ``zero_power`` the integral state is ∫Θ̃, allowed N·``lqr_max_current_integral``.

    Examples
    --------
    >>> from magguide import default_params, default_topology
    >>> p = default_params()
    >>> w = bryson_weights(p, default_topology(p.geometry), "beta")
    >>> float(w.state_max[1].round(6))
    0.000357
    """
    c = params.controller
    i = COORDINATES.index(coordinate)
    lever = float(np.max(np.abs(topology.J[:, i])))
    integral = (
        params.coil.turns * c.lqr_max_current_integral if zero_power else c.lqr_max_gap_integral
    )
    local = np.array(
        [
            integral,
            c.lqr_max_gap_deviation,
            c.lqr_max_velocity,
            params.coil.turns * c.lqr_max_current,
        ]
    )
    return BrysonWeights(state_max=local / lever, input_max=c.lqr_max_voltage / lever)


def lqr_gains(model: ct.StateSpace, weights: BrysonWeights, what: str) -> np.ndarray:
    """Continuous (``control.lqr``) or discrete (``control.dlqr``) LQR in balanced units.

    Raises
    ------
    DesignError
        If the Riccati solver fails or the result does not match its own closed loop.
    """
    A, B = np.asarray(model.A), np.asarray(model.B)
    n = A.shape[0]
    Q = np.zeros((n, n))
    Q[:4, :4] = weights.Q  # the delay state u_prev carries no weight
    R = weights.R
    if model.isdtime(strict=True):
        bal = balancing(A - np.eye(n), B, 1.0, what)
        D = bal.D
        As = (1.0 / D)[:, None] * A * D[None, :]
        Bs = (1.0 / D)[:, None] * B
        solver = ct.dlqr
    else:
        speed = float(np.max(np.abs(np.linalg.eigvals(A))))
        bal = balancing(A, B, speed, what)
        D = bal.D
        As, Bs = bal.scaled(A, B)
        solver = ct.lqr
    try:
        Ks, _, E = solver(As, Bs, D[:, None] * Q * D[None, :], R)
    except Exception as exc:  # python-control raises several types from the solvers
        raise DesignError(f"{what}: LQR failed: {exc}") from None
    K = np.asarray(Ks).ravel() / D
    expected = np.asarray(E) if model.isdtime(strict=True) else np.asarray(E) / bal.tau
    floor = 1.0 if model.isdtime(strict=True) else 0.0
    verify_poles(A - B @ K[None, :], expected, what, floor=floor)
    return K


# -- the design ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class CoordinateDesign:
    """Design of one coordinate (SI units; rad/s in the s-plane).

    Attributes
    ----------
    coordinate : str
        Coordinate name.
    plant : control.StateSpace
        Continuous 3-state plant (``q, qdot, theta``; input ``u``).
    model : control.StateSpace
        Design model (``int_q, q, qdot, theta`` [+ ``u_prev``]); discrete (dt = T) when digital.
    gains : ndarray
        K in SI order (∫q̃, q̃, q̃̇, Θ̃[, Ũ_{k−1}]); zero-power: (∫Θ̃, q̃, q̃̇, Θ̃[, Ũ_{k−1}]).
    open_loop_poles : ndarray
        Poles of the continuous 3-state plant [rad/s].
    closed_loop_poles : ndarray
        Achieved closed-loop poles [rad/s]; digital: ``ln(z)/T`` of the z-plane poles.
    closed_loop_poles_z : ndarray or None
        Achieved z-plane poles (digital only).
    margins : Margins
        Loop broken at the plant input (see :mod:`magguide.control.analysis`); computed on
        first access (a frequency sweep: about 3 ms per coordinate, two thirds of a design).

    Examples
    --------
    >>> from magguide import design_controller
    >>> x = design_controller(method="paper")["x"]
    >>> x.coordinate, x.gains.shape
    ('x', (4,))
    """

    coordinate: str
    plant: ct.StateSpace
    model: ct.StateSpace
    gains: np.ndarray
    open_loop_poles: np.ndarray
    closed_loop_poles: np.ndarray
    closed_loop_poles_z: np.ndarray | None
    _margins: object = field(default=None, repr=False, compare=False)

    @property
    def margins(self):
        """Stability margins of the loop broken at the plant input (computed when asked)."""
        if self._margins is None:
            from .analysis import stability_margins_of

            object.__setattr__(self, "_margins", stability_margins_of(self.model, self.gains))
        return self._margins

    @property
    def digital(self) -> bool:
        """Whether this is a sampled design."""
        return self.model.isdtime(strict=True)

    @property
    def closed_loop(self) -> ct.StateSpace:
        """Closed-loop design model ``A − B K`` (input: an additive disturbance voltage)."""
        m = self.model
        A = np.asarray(m.A) - np.asarray(m.B) @ self.gains[None, :]
        return ct.ss(
            A,
            m.B,
            m.C,
            m.D,
            m.dt,
            states=m.state_labels,
            inputs=m.input_labels,
            outputs=m.output_labels,
            name=f"closed_{self.coordinate}",
        )

    @property
    def loop_transfer(self) -> ct.StateSpace:
        """Loop broken at the plant input: ``L = K (sI − A)⁻¹ B`` (or in z), negative feedback."""
        from .analysis import loop_transfer

        return loop_transfer(self.model, self.gains, name=f"loop_{self.coordinate}")

    def controller_ss(self) -> ct.StateSpace:
        """This coordinate's controller as a python-control ``StateSpace``.

        From ``(q̃, q̃̇, Θ̃)`` [m or rad, m/s or rad/s, A] to ``Ũ`` [V]: continuous
        ``ż = q̃, Ũ = −K·(z, q̃, q̃̇, Θ̃)``; digital (dt = T) the forward-Euler integrator
        and, with delay, the held previous output as a second state (the law of
        :mod:`magguide.control.law`). Closed with :attr:`plant` (ZOH-discretised when
        digital) it has the poles of :attr:`closed_loop`.

        Examples
        --------
        >>> import control as ct
        >>> cd = design_controller()["x"]
        >>> loop = ct.feedback(cd.plant, cd.controller_ss(), sign=+1)
        >>> bool(np.allclose(np.sort(loop.poles().real), np.sort(cd.closed_loop_poles.real)))
        True
        """
        k = self.gains
        T = self.model.dt if self.digital else 0
        y = [[k[1], k[2], k[3]]]
        if not self.digital:
            A, B, C, D = [[0.0]], [[1.0, 0.0, 0.0]], [[-k[0]]], -np.asarray(y)
            states = ["int_q"]
        elif len(k) == 4:
            A, B, C, D = [[1.0]], [[T, 0.0, 0.0]], [[-k[0]]], -np.asarray(y)
            states = ["int_q"]
        else:  # one sample of delay: the output is the previous sample's command
            A = [[1.0, 0.0], [-k[0], -k[4]]]
            B = np.vstack([[T, 0.0, 0.0], -np.asarray(y)])
            C, D = [[0.0, 1.0]], np.zeros((1, 3))
            states = ["int_q", "u_prev"]
        return ct.ss(A, B, C, D, T, inputs=["q", "qdot", "theta"], outputs=["u"],
                     states=states, name=f"controller_{self.coordinate}")  # fmt: skip

    def __repr__(self) -> str:
        kind = "digital" if self.digital else "continuous"
        return (
            f"CoordinateDesign({self.coordinate!r}, {kind}, closed-loop poles "
            f"{poles_text(self.closed_loop_poles)} rad/s, gains {np.array2string(self.gains, precision=4)})"
        )


@dataclass(frozen=True)
class Design:
    """Six per-DOF designs and the control law they define.

    Attributes
    ----------
    method : str
        ``paper``, ``lqr`` or ``poles``.
    sample_rate : float or None
        Controller sample rate [Hz], ``None`` for the continuous design.
    delay : bool
        One sample of computation delay in the digital design model.
    coordinates : tuple of CoordinateDesign
        One per coordinate, in the order of :data:`~magguide.model.topology.COORDINATES`.
    feedback : StateFeedback
        The law for the simulation (gains in SI).
    params : Params
        The parameters designed for.
    topology : Topology
        The layout designed for.
    loads : tuple of Load
        Loads whose mass matrix diagonal entered the design models.

    Examples
    --------
    >>> from magguide import design_controller
    >>> d = design_controller(method="paper")
    >>> d.method, d.sample_rate, d.feedback.gains.shape
    ('paper', None, (6, 4))
    """

    method: str
    sample_rate: float | None
    delay: bool
    coordinates: tuple[CoordinateDesign, ...]
    feedback: StateFeedback
    params: Params = field(repr=False)
    topology: Topology = field(repr=False)
    loads: tuple[Load, ...] = ()

    @property
    def zero_power(self) -> bool:
        """Whether the integrators integrate the current (zero-power control)."""
        return self.feedback.zero_power

    def __getitem__(self, coordinate: str) -> CoordinateDesign:
        for cd in self.coordinates:
            if cd.coordinate == coordinate:
                return cd
        raise KeyError(coordinate)

    @property
    def sample_time(self) -> float | None:
        """T = 1/sample_rate [s], or ``None``."""
        return None if self.sample_rate is None else 1.0 / self.sample_rate

    @property
    def gains(self) -> np.ndarray:
        """The 6 × 4 (or 6 × 5) gain matrix in SI units."""
        return self.feedback.gains

    def controller_ss(self) -> ct.StateSpace:
        """The whole controller as a python-control ``StateSpace``, as the simulation runs it.

        Inputs ``s1…s6`` [m], ``s1_dot…s6_dot`` [m/s] and ``theta_d1…theta_d6`` [A] (the pair
        gap displacements, their rates and the pairs' differential current linkages),
        outputs the pair voltages ``U1…U6`` [V]; continuous, or discrete with dt = T. It is
        :meth:`magguide.control.law.LinearController.from_feedback` without anti-windup
        (which only acts in saturation). Closed with the full car
        (:func:`magguide.model.linear.car_model`) it has the poles of
        :func:`magguide.control.analysis.mimo_closed_loop`.

        Examples
        --------
        >>> c = design_controller(sample_rate=10e3).controller_ss()
        >>> c.ninputs, c.noutputs, c.nstates, c.dt
        (18, 6, 6, 0.0001)
        """
        from .law import LinearController

        c = LinearController.from_feedback(self.feedback, self.topology, anti_windup=False)
        n = self.topology.n_pairs
        inputs = [f"s{k}" for k in range(1, n + 1)]
        inputs += [f"s{k}_dot" for k in range(1, n + 1)]
        inputs += [f"theta_d{k}" for k in range(1, n + 1)]
        return ct.ss(
            c.Ac, c.Bc, c.Cc, c.Dc, 0 if c.sample_time is None else c.sample_time,
            inputs=inputs, outputs=[f"U{k}" for k in range(1, n + 1)],
            states=list(c.state_labels), name=f"controller_{self.method}",
        )  # fmt: skip

    def __repr__(self) -> str:
        kind = (
            "continuous"
            if self.sample_rate is None
            else f"digital {self.sample_rate:g} Hz" + (", one sample delay" if self.delay else "")
        )
        slowest = max(
            (p for cd in self.coordinates for p in cd.closed_loop_poles if np.isfinite(p.real)),
            key=lambda p: p.real,
        )
        return (
            f"Design(method={self.method!r}, {kind}, coordinates "
            f"{', '.join(cd.coordinate for cd in self.coordinates)}, slowest closed-loop pole "
            f"{poles_text([slowest.real + 1j * abs(slowest.imag)])} rad/s)"
        )

    def _repr_html_(self) -> str:
        """Jupyter summary: poles, gains and margins per coordinate."""
        from ..report.design_sections import design_tables
        from ..report.html import esc

        return f"<div><p><b>{esc(repr(self))}</b></p>{design_tables(self)}</div>"


def design_controller(
    params: Params | None = None,
    *,
    method: str | None = None,
    sample_rate: float | None = None,
    delay: bool | None = None,
    poles: Mapping[str, Sequence[complex]] | None = None,
    topology: Topology | None = None,
    loads: Sequence[Load] = (),
    zero_power: bool | None = None,
    speed: float | None = None,
    weight: float | None = None,
) -> Design:
    """Design the six per-DOF state feedbacks (or, with method ``comfort``, the comfort
    controller of :func:`magguide.control.comfort.design_comfort`).

    Parameters
    ----------
    params : Params, optional
        Parameter set (defaults of docs/model.md §7).
    method : {'paper', 'lqr', 'poles'}, optional
        Default ``params.controller.method`` (``poles`` when ``poles`` is given).
    sample_rate : float, optional
        ``None`` (default): the continuous design of the paper. A number [Hz]: the ZOH
        digital design at that rate.
    delay : bool, optional
        One sample of computation delay (digital only); default
        ``params.controller.computation_delay`` when digital.
    poles : mapping, optional
        Explicit s-plane poles per coordinate [rad/s] for method ``poles`` (override
        ``[controller.poles]``).
    topology : Topology, optional
        Actuator layout; default the paper's.
    loads : sequence of Load
        Loads whose mass-matrix diagonal enters the design models (default: empty car).
    zero_power : bool, optional
        Zero-power control: integrate the current Θ̃ instead of the gap (default
        ``params.controller.zero_power``); the offset limit is
        ``gap.nominal − controller.zero_power_min_gap``. Without ``loads`` the design models
        carry ``controller.zero_power_design_load`` on the floor's centre
        (:func:`zero_power_design_loads`).
    speed, weight : float, optional
        Method ``comfort`` only: design travel speed [m/s] and comfort weight [-]
        (defaults ``[controller.comfort]``, ``travel.speed``).

    Returns
    -------
    Design
        Or a :class:`~magguide.control.comfort.ComfortDesign` for method ``comfort``: it is
        digital (``sample_rate`` defaults to ``controller.sample_rate``).

    Raises
    ------
    DesignError
        Unknown method, invalid or unreachable pole request, an unverified result, or
        zero-power control that this method, layout or set of poles cannot provide.

    Notes
    -----
    Designs are cached on what they depend on (the parameter sections magnet, coil, gap,
    car, geometry, torsion and controller, the method and its arguments, the topology and
    the loads): designing the same controller again returns the same :class:`Design` (a
    design takes ~9 ms; its margins, computed when asked, another ~18 ms).

    Examples
    --------
    >>> d = design_controller(sample_rate=10e3)
    >>> d.feedback.digital, d["phi"].model.dt
    (True, 0.0001)
    >>> design_controller(sample_rate=10e3).coordinates is d.coordinates  # cached
    True
    >>> z = design_controller(zero_power=True)
    >>> z.zero_power, z["x"].model.state_labels[0]
    (True, 'int_theta')
    """
    p = as_params(params)
    _check_arguments(method, sample_rate, delay, poles, topology, loads)
    topo = topology if topology is not None else default_topology(p.geometry)
    if method is None:
        method = "poles" if poles is not None else p.controller.method
    if method not in METHODS:
        raise DesignError(f"method = {method!r}: must be one of {', '.join(METHODS)}")
    if method != "comfort" and (speed is not None or weight is not None):
        raise DesignError("speed and weight: only the comfort design takes them")
    if method == "comfort":  # its design reads the rails, sensors and travel too
        from .comfort import design_comfort

        if p.controller.zero_power if zero_power is None else zero_power:
            _check_zero_power_request(method, topo)  # refused: not a zero-power method

        key = (section_key(p), method, sample_rate, speed, weight, topo, tuple(loads))
        return _DESIGNS.get(
            key,
            lambda: design_comfort(
                p, speed=speed, weight=weight, sample_rate=sample_rate, topology=topo, loads=loads
            ),  # fmt: skip
        )
    key = _design_key(p, method, sample_rate, delay, poles, topo, loads, zero_power)
    design = _DESIGNS.get(
        key,
        lambda: _new_design(p, method, sample_rate, delay, poles, topo, loads, zero_power),
    )
    if design.params is not p:
        # the same design, holding the caller's params (their other sections may differ)
        design = replace(design, params=p)
        _DESIGNS.put(key, design)
    return design


_DESIGNS: Memo = Memo(64)
"""Designs kept by :func:`design_controller` (least recently used dropped first)."""

DESIGN_SECTIONS = ("magnet", "coil", "gap", "car", "geometry", "torsion", "controller")
"""The parameter sections a design depends on (its cache key; method ``comfort``: all)."""


def _design_key(p: Params, method, sample_rate, delay, poles, topo, loads, zero_power) -> tuple:
    sections = section_key(p, DESIGN_SECTIONS)
    return (
        sections, method, sample_rate, delay, frozen(poles), topo, tuple(loads), zero_power,
    )  # fmt: skip


def _new_design(p, method, sample_rate, delay, poles, topo, loads, zero_power) -> Design:
    """The design of :func:`design_controller` (uncached; method and arguments checked)."""
    if sample_rate is not None and not (
        np.isfinite(sample_rate) and 0 < sample_rate <= MAX_SAMPLE_RATE
    ):
        raise DesignError(
            f"sample_rate = {sample_rate!r}: must be > 0 Hz and <= {MAX_SAMPLE_RATE:g} Hz "
            "(as controller.sample_rate; or None: continuous)"
        )
    if sample_rate is None:
        if delay:
            raise DesignError(
                "delay: a computation delay needs a digital design (give a sample rate)"
            )
        delay = False
    elif delay is None:
        delay = p.controller.computation_delay
    zp = p.controller.zero_power if zero_power is None else bool(zero_power)
    if zp:
        _check_zero_power_request(method, topo)
        loads = tuple(loads) or zero_power_design_loads(p)
    explicit = _explicit_poles(p, poles) if method == "poles" else {}
    if sample_rate is not None:
        check_sample_rate(p, topo, tuple(loads), method, float(sample_rate), explicit)
    designs = tuple(
        _design_coordinate(
            p, topo, tuple(loads), c, method, sample_rate, bool(delay), explicit, zp
        )
        for c in COORDINATES
    )
    gains = np.vstack([d.gains for d in designs])
    feedback = StateFeedback(
        gains,
        sample_rate=sample_rate,
        delay=bool(delay),
        zero_power=zp,
        offset_limit=p.gap.nominal - p.controller.zero_power_min_gap if zp else None,
    )
    return Design(
        method=method,
        sample_rate=None if sample_rate is None else float(sample_rate),
        delay=bool(delay),
        coordinates=designs,
        feedback=feedback,
        params=p,
        topology=topo,
        loads=tuple(loads),
    )


def _check_arguments(method, sample_rate, delay, poles, topology, loads) -> None:
    """Types of :func:`design_controller`'s arguments (one-line errors, no AttributeError)."""
    if method is not None:
        check_type(method, str, "method", f"one of {', '.join(METHODS)}")
    if sample_rate is not None:
        check_type(sample_rate, numbers.Real, "sample_rate", "a number [Hz] or None")
    if delay is not None:
        check_type(delay, (bool, np.bool_), "delay", "True, False or None")
    if poles is not None:
        check_type(poles, Mapping, "poles", "a mapping {coordinate: poles}")
    if topology is not None:
        check_type(topology, Topology, "topology", "a magguide Topology")
    check_type(loads, Sequence, "loads", "a sequence of magguide Load")
    for ld in loads:
        check_type(ld, Load, "loads", "a sequence of magguide Load")


NYQUIST_FACTOR = 2.0
"""The digital design needs ω_s = 2π·f_s ≥ 2·|s| for its fastest pole s."""


def check_sample_rate(p, topo, loads, method: str, sample_rate: float, explicit) -> None:
    """Refuse a digital design whose sample rate is too low for its poles, before designing.

    The fastest pole of the design (the paper's rule or explicit poles: the requested
    ones; LQR: the plant's) must be sampled at twice its natural frequency,
    ``2π·f_s ≥ 2·|s|``; below that the sampled poles ``e^{sT}`` crowd together at z = 0
    and the design cannot place them (on the defaults it fails below about 15 Hz).

    Raises
    ------
    DesignError
        ``"sample_rate = … Hz is too low for the … design: …, needs at least … Hz"``.
    """
    fastest, where = 0.0, ""
    for coord in COORDINATES:
        open_loop = np.linalg.eigvals(np.asarray(dof_plant(p, coord, topo, loads).A))
        if method == "paper":
            poles = paper_poles(open_loop, p.controller.integrator_pole)
        elif method == "poles":
            poles = explicit[coord]
        else:
            poles = open_loop
        k = int(np.argmax(np.abs(poles)))
        if abs(poles[k]) > fastest:
            fastest, where = float(abs(poles[k])), f"{_fmt(poles[k])} rad/s ({coord})"
    need = NYQUIST_FACTOR * fastest / (2.0 * np.pi)
    if sample_rate < need:
        raise DesignError(
            f"sample_rate = {sample_rate:g} Hz is too low for the {method} design: its fastest "
            f"pole, {where}, needs at least {need:.3g} Hz (sampling at twice the pole's "
            "natural frequency, 2π·f_s ≥ 2·|s|)"
        )


def _explicit_poles(p: Params, poles) -> dict[str, np.ndarray]:
    source = poles if poles is not None else p.controller.pole_table()
    unknown = [k for k in source if k not in COORDINATES]
    if unknown:
        raise DesignError(
            f"poles: unknown coordinate {unknown[0]!r} (allowed: {', '.join(COORDINATES)})"
        )
    missing = [c for c in COORDINATES if c not in source]
    if missing:
        raise DesignError(
            f"controller.poles.{missing[0]}: method 'poles' needs explicit poles for every "
            f"coordinate ({', '.join(COORDINATES)})"
        )
    return {k: np.asarray(v, dtype=complex) for k, v in source.items()}


def zero_power_design_loads(params: Params) -> tuple[Load, ...]:
    """The loads a zero-power design is made for when none are given:
    ``controller.zero_power_design_load`` [kg] at the floor's centre (none if 0).

    A zero-power loop gives way to static forces (its static compliance is the magnets'
    negative one), and it loses stability when the car is much heavier than its design
    model: designed for the empty car, the paper's rule goes unstable from about 450 kg
    of payload; designed for 1000 kg it stays stable from the empty car to 1300 kg
    anywhere inside the EN 81-20 eccentricity (measured on the full linearised car).

    Examples
    --------
    >>> from magguide import default_params
    >>> zero_power_design_loads(default_params())[0].mass
    1000.0
    """
    m = params.controller.zero_power_design_load
    if m <= 0:
        return ()
    return (Load(m, (0.0, 0.0, params.geometry.floor_height)),)


def _check_zero_power_request(method: str, topo: Topology) -> None:
    """Refuse zero-power control where the design cannot provide it (one line)."""
    if method not in ZERO_POWER_METHODS:
        raise DesignError(
            f"controller.zero_power: method {method!r} cannot provide zero-power control "
            f"(methods that can: {', '.join(ZERO_POWER_METHODS)})"
        )
    if topo.n_pairs != len(COORDINATES):
        raise DesignError(
            f"controller.zero_power: the offset limit needs one gap-sensor pair per "
            f"coordinate ({len(COORDINATES)}); this layout has {topo.n_pairs} pairs"
        )


def design_model(plant: ct.StateSpace, sample_rate, delay: bool, zero_power: bool = False):
    """The design model a method works on: the plant with its integrator (continuous, or the
    digital ZOH model at ``sample_rate`` [Hz]); the integrator integrates q̃, or Θ̃ with
    ``zero_power``.

    Examples
    --------
    >>> from magguide.model.linear import dof_plant
    >>> design_model(dof_plant(None, "y"), 10e3, False, zero_power=True).state_labels
    ['int_theta', 'q', 'qdot', 'theta']
    """
    integrate = "theta" if zero_power else "q"
    if sample_rate is None:
        return augment_integrator(plant, integrate)
    return discrete_design_model(plant, 1.0 / sample_rate, delay, integrate)


def _check_zero_power_plant(p: Params, topo, loads, coord: str, what: str) -> None:
    """The current integral is unreachable when the magnets' negative stiffness exactly
    cancels the structure's (then no current-free pose can be steered to)."""
    from ..model.linear import dof_coefficients

    co = dof_coefficients(p, coord, topo, loads)
    net = co.c * co.lin.negative_stiffness - co.stiffness
    if abs(net) <= 1e-9 * (co.c * co.lin.negative_stiffness + co.stiffness):
        raise DesignError(
            f"controller.zero_power: {what}: the magnets' negative stiffness cancels the "
            "structure's, so the current integral is not reachable (no zero-power design)"
        )


def held_integrator_poles(model: ct.StateSpace, gains) -> np.ndarray:
    """Poles of the loop with the integrator state held constant (its row and column of
    ``A − B K`` removed): the loop while the zero-power offset limit is active.

    Returns
    -------
    ndarray
        s-plane poles [rad/s] (continuous) or z-plane poles (digital).

    Examples
    --------
    >>> d = design_controller(zero_power=True)
    >>> bool(np.all(held_integrator_poles(d["x"].model, d["x"].gains).real < 0))
    True
    """
    K = np.asarray(gains, dtype=float).ravel()
    A_cl = np.asarray(model.A) - np.asarray(model.B) @ K[None, :]
    return np.linalg.eigvals(A_cl[1:, 1:])


def _check_held_loop(model, K, what: str) -> None:
    if K[0] == 0 or K[1] == 0:
        raise DesignError(
            f"controller.zero_power: {what}: the design has no "
            f"{'current-integral' if K[0] == 0 else 'position'} gain, so the zero-power "
            "offset cannot be limited"
        )
    held = held_integrator_poles(model, K)
    digital = model.isdtime(strict=True)
    unstable = np.abs(held) >= 1.0 if digital else held.real >= 0
    if np.any(unstable):
        worst = held[np.argmax(np.abs(held) if digital else held.real)]
        raise DesignError(
            f"controller.zero_power: {what}: with the offset limit active (integrator held) "
            f"the loop is unstable (pole {_fmt(worst)}{'' if digital else ' rad/s'}); "
            "choose faster poles or other LQR weights"
        )


def _design_coordinate(p, topo, loads, coord, method, sample_rate, delay, explicit, zp=False):
    what = f"{coord} ({method}{'' if sample_rate is None else f', {sample_rate:g} Hz'})"
    plant = dof_plant(p, coord, topo, loads)
    open_loop = np.linalg.eigvals(np.asarray(plant.A))
    if zp:
        _check_zero_power_plant(p, topo, loads, coord, what)
    model = design_model(plant, sample_rate, delay, zp)
    s_poles = None
    if method == "paper":
        s_poles = paper_poles(open_loop, p.controller.integrator_pole)
    elif method == "poles":
        field_name = f"controller.poles.{coord}"
        order = 5 if delay and explicit[coord].size == 5 else 4
        s_poles = check_poles(explicit[coord], order, 1, field_name)
        _check_stable_request(s_poles, field_name)
    if method == "lqr":
        K = lqr_gains(model, bryson_weights(p, topo, coord, zp), what)
    elif sample_rate is None:
        K = place(model.A, model.B, s_poles, what)
    else:
        K = _place_digital(model, s_poles, 1.0 / sample_rate, delay, what)
    A_cl = np.asarray(model.A) - np.asarray(model.B) @ K[None, :]
    cl = np.linalg.eigvals(A_cl)
    cl_z = None
    if sample_rate is not None:
        cl_z = cl
        if np.any(np.abs(cl_z) >= 1.0):
            raise DesignError(f"{what}: the closed loop is unstable (|z| >= 1)")
        cl = z_to_s(cl_z, 1.0 / sample_rate)
    elif np.any(cl.real >= 0):
        raise DesignError(f"{what}: the closed loop is unstable")
    if s_poles is not None:
        cl = _order_like(cl, s_poles)
    if zp:
        _check_held_loop(model, K, what)
    return CoordinateDesign(
        coordinate=coord,
        plant=plant,
        model=model,
        gains=K,
        open_loop_poles=open_loop,
        closed_loop_poles=cl,
        closed_loop_poles_z=cl_z,
    )


def _order_like(achieved: np.ndarray, requested: np.ndarray) -> np.ndarray:
    """Finite achieved poles in the order of ``requested``, deadbeat ones (−inf) last."""
    finite = achieved[np.isfinite(achieved)]
    req = np.asarray(requested, dtype=complex)
    if finite.size != req.size:
        return achieved
    return np.concatenate([match_poles(finite, req), achieved[~np.isfinite(achieved)]])


def _check_stable_request(s_poles, what: str) -> None:
    s = np.asarray(s_poles, dtype=complex)
    bad = s[s.real >= 0]
    if bad.size:
        raise DesignError(
            f"{what}: requested pole {_fmt(bad[0])} has a real part >= 0; all poles must lie "
            "in the open left half plane [rad/s]"
        )


def _place_digital(model: ct.StateSpace, s_poles, T: float, delay: bool, what: str) -> np.ndarray:
    """Map s-poles by z = exp(sT) (delay: extra pole at z = 0) and place in the delta operator."""
    s = np.asarray(s_poles, dtype=complex)
    n = model.nstates
    if delay and s.size == n - 1:
        z = np.concatenate([np.exp(s * T), [0.0]])
    else:
        z = np.exp(s * T) if s.size == n else None
        if z is None:
            raise DesignError(
                f"{what}: {s.size} poles given, the digital design model needs {n}"
                + (f" (or {n - 1}: the delay's pole stays at z = 0)" if delay else "")
            )
    Phi, Gam = np.asarray(model.A), np.asarray(model.B)
    # delta operator (z − 1)/T keeps the poles apart (all z cluster near 1 at high rates)
    K = place((Phi - np.eye(n)) / T, Gam / T, (z - 1.0) / T, what)
    verify_poles(Phi - Gam @ K[None, :], z, what, floor=1.0)
    return K
