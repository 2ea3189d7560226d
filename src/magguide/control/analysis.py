"""Analysis of a design: stability margins per coordinate and the full MIMO closed loop.

Margins: the loop of each coordinate is broken at the plant input, ``L = K (sI − A)⁻¹ B``
of the design model including the integrator state (digital: ``K (zI − Φ)⁻¹ Γ``), with
negative feedback ``u = −L u``. The plants are open-loop unstable, so the closed loop is
stable for loop gains inside ``(gain_margin_lower, gain_margin_upper)``; ``gain_margin``
is the one python-control reports as the smaller margin.

MIMO check: the full linearised car (:func:`magguide.model.linear.car_model`) closed with the
six per-DOF laws through the transformations of the topology (s = J q, Θd = S Θ,
q̃ = J⁺ s, Θ̃ = J⁺ Θd, U_pairs = J Ũ, U_magnets = Sᵀ U_pairs); zero-power laws integrate
Θ̃ instead of q̃. :func:`controller_closed_loop` closes the same car with the engine's
controller itself (any :class:`~magguide.control.law.LinearController`, optionally with
states held at their limits), and :func:`mimo_margins` gives the margins of that loop
broken at all six pair-voltage inputs at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import control as ct
import numpy as np

from .._cache import Memo
from .poles import balancing, z_to_s

if TYPE_CHECKING:  # pragma: no cover
    from ..model.carbody import Load
    from .design import Design


@dataclass(frozen=True)
class Margins:
    """Stability margins of one loop (broken at the plant input).

    Attributes
    ----------
    gain_margin : float
        Gain margin [-] (python-control's minimum margin; < 1 is a lower margin: the loop
        goes unstable when its gain is reduced below this factor). ``inf`` if none.
    phase_margin_deg : float
        Phase margin [deg] at the gain crossover, 180° + ∠L wrapped to (−180°, 180°];
        of several crossovers the one of smallest magnitude. Negative with a stable loop
        (several crossovers) means that much phase lead there would destabilise it.
    gain_crossover : float
        Gain crossover frequency |L| = 1 [rad/s].
    phase_crossover : float
        Phase crossover frequency (phase −180°) of ``gain_margin`` [rad/s].
    gain_margin_lower : float
        Largest gain margin below 1 (0 if none): stable for loop gains above it [-].
    gain_margin_upper : float
        Smallest gain margin above 1 (``inf`` if none) [-].
    stability_margin : float
        Minimum distance of the Nyquist curve from −1 [-].
    """

    gain_margin: float
    phase_margin_deg: float
    gain_crossover: float
    phase_crossover: float
    gain_margin_lower: float
    gain_margin_upper: float
    stability_margin: float

    def to_dict(self) -> dict[str, float]:
        """The margins with the CLI's JSON keys."""
        return asdict(self)  # the fields, in their order


def loop_transfer(model: ct.StateSpace, gains, name: str | None = None) -> ct.StateSpace:
    """Loop transfer ``K (sI − A)⁻¹ B`` of a design model broken at its input (SISO).

    Parameters
    ----------
    model : control.StateSpace
        Design model (continuous or discrete), single input.
    gains : array_like
        State-feedback gains K (SI).
    name : str, optional
        System name.

    Returns
    -------
    control.StateSpace
        Input ``u`` [V], output ``Ku`` [V]; the realisation is balanced (diagonal state
        scaling), the transfer function is unchanged.

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> d = design_controller()
    >>> L = loop_transfer(d["x"].model, d["x"].gains)
    >>> L.nstates, L.dt
    (4, 0)
    """
    A, B = np.asarray(model.A), np.asarray(model.B)
    K = np.asarray(gains, dtype=float).reshape(1, -1)
    D = _state_scaling(A, B, discrete=model.isdtime(strict=True))
    As = (1.0 / D)[:, None] * A * D[None, :]
    Bs = (1.0 / D)[:, None] * B
    Ks = K * D[None, :]
    return ct.ss(As, Bs, Ks, [[0.0]], model.dt, inputs=["u"], outputs=["Ku"], name=name)


def _state_scaling(A, B, discrete: bool) -> np.ndarray:

    if discrete:
        return balancing(A - np.eye(A.shape[0]), B, 1.0).D
    speed = max(float(np.max(np.abs(np.linalg.eigvals(A)))), 1e-12)
    return balancing(A, B, speed).D


def frequency_response(loop: ct.StateSpace, omega) -> np.ndarray:
    """Complex L(jω) (continuous) or L(e^{jωT}) (discrete) of a SISO state-space loop.

    Parameters
    ----------
    loop : control.StateSpace
        SISO system.
    omega : array_like
        Frequencies [rad/s].

    Returns
    -------
    ndarray of complex
    """
    A, B, C, D = (np.asarray(m, dtype=float) for m in (loop.A, loop.B, loop.C, loop.D))
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    var = np.exp(1j * w * loop.dt) if loop.isdtime(strict=True) else 1j * w
    n = A.shape[0]
    M = var[:, None, None] * np.eye(n)[None] - A[None]
    x = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (w.size, n, 1)))
    return (C @ x)[:, 0, 0] + D[0, 0]


def stability_margins_of(model: ct.StateSpace, gains, n_grid: int = 4000) -> Margins:
    """Margins of the loop ``K (sI − A)⁻¹ B`` broken at the plant input.

    Crossovers are bracketed on a logarithmic frequency grid (continuous: three decades
    around the model's poles; digital: up to the Nyquist frequency π/T, included) and refined
    with Brent's method: gain crossovers where |L| = 1, phase crossovers where the Nyquist
    curve crosses the negative real axis (gain margin −1/L there). ``gain_margin`` and
    ``phase_margin_deg`` are the ones closest to instability (smallest |log gm|, |pm|).

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> d = design_controller(method="lqr")
    >>> m = stability_margins_of(d["y"].model, d["y"].gains)
    >>> m.phase_margin_deg >= 60.0  # LQR guarantee
    True
    """
    L = loop_transfer(model, gains)
    K = np.asarray(gains, dtype=float).reshape(1, -1)
    closed = np.asarray(model.A) - np.asarray(model.B) @ K
    open_eig = np.asarray(model.A) if L.isdtime(strict=True) else np.asarray(L.A)
    return loop_margins(L, open_eig, closed, n_grid)


def loop_margins(L: ct.StateSpace, open_loop, closed_loop, n_grid: int = 4000) -> Margins:
    """Margins of a SISO loop L (negative feedback) broken at the plant input.

    ``open_loop`` and ``closed_loop`` are matrices whose eigenvalues set the frequency grid
    (the loop's own and the closed loop's dynamics; z-plane for a digital loop); see
    :func:`stability_margins_of` for the method.

    Examples
    --------
    >>> import control as ct
    >>> L = ct.ss([[-1.0]], [[1.0]], [[10.0]], [[0.0]])  # 10/(s + 1)
    >>> m = loop_margins(L, L.A, L.A - 10.0)
    >>> round(m.gain_crossover, 4), m.gain_margin
    (9.9499, inf)
    """
    from scipy.optimize import brentq

    A = np.asarray(L.A)
    discrete = L.isdtime(strict=True)
    if discrete:
        T = float(L.dt)
        eig = np.concatenate([np.linalg.eigvals(np.asarray(open_loop)),
                              np.linalg.eigvals(np.asarray(closed_loop))])  # fmt: skip
        s = np.log(eig[np.abs(eig) > 1e-9].astype(complex)) / T
        w_hi = np.pi / T
    else:
        s = np.concatenate([np.linalg.eigvals(A), np.linalg.eigvals(np.asarray(closed_loop))])
        w_hi = None
    mags = np.abs(s[np.abs(s) > 1e-9])
    w_lo = 1e-3 * float(np.min(mags))
    if w_hi is None:
        w_hi = 1e3 * float(np.max(mags))
    w = np.geomspace(w_lo, w_hi, n_grid)
    resp = frequency_response(L, w)

    def log_gain(x):
        return float(np.log(np.abs(frequency_response(L, x)[0])))

    def imag(x):
        return float(frequency_response(L, x)[0].imag)

    gain_x = _refine(w, np.log(np.abs(resp)), log_gain, brentq)
    phase_x = [x for x in _refine(w, resp.imag, imag, brentq)]
    if discrete and resp[-1].real < 0 and abs(resp[-1].imag) <= 1e-9 * abs(resp[-1]):
        phase_x.append(w_hi)  # L(e^{jπ}) is real: a crossing at the Nyquist frequency
    phase_x = [x for x in phase_x if frequency_response(L, x)[0].real < 0]
    gms = [float(-1.0 / frequency_response(L, x)[0].real) for x in phase_x]
    pms = [
        float(np.degrees(np.angle(-frequency_response(L, x)[0]))) for x in gain_x
    ]  # angle of L measured from −180°
    if gms:
        i = int(np.argmin(np.abs(np.log(gms))))
        gm, wpc = gms[i], phase_x[i]
    else:
        gm, wpc = math.inf, math.nan
    if pms:
        i = int(np.argmin(np.abs(pms)))
        pm, wgc = pms[i], gain_x[i]
    else:
        pm, wgc = math.inf, math.nan
    lower = [g for g in gms if g < 1.0]
    upper = [g for g in gms if g > 1.0]
    return Margins(
        gain_margin=gm,
        phase_margin_deg=pm,
        gain_crossover=float(wgc),
        phase_crossover=float(wpc),
        gain_margin_lower=max(lower) if lower else 0.0,
        gain_margin_upper=min(upper) if upper else math.inf,
        stability_margin=float(np.min(np.abs(1.0 + resp))),
    )


def _refine(w, values, func, brentq) -> list[float]:
    """Roots of ``func`` bracketed by sign changes of ``values`` on grid ``w``."""
    sign = np.sign(values)
    idx = np.nonzero(sign[:-1] * sign[1:] < 0)[0]
    return [float(brentq(func, w[i], w[i + 1], xtol=1e-12 * w[i], rtol=1e-12)) for i in idx]


# -- the Nyquist criterion ----------------------------------------------------------------------


@dataclass(frozen=True)
class NyquistCheck:
    """The Nyquist criterion of one loop: ``Z = N + P``.

    Attributes
    ----------
    unstable_open_loop : int
        P: poles of the loop L inside the Nyquist contour (right half plane; digital:
        outside the unit circle). The integrator's pole on the contour is indented around
        and not counted.
    encirclements : int
        N: clockwise encirclements of −1 by L along the contour (python-control's count;
        negative: counter-clockwise).
    """

    unstable_open_loop: int
    encirclements: int

    @property
    def unstable_closed_loop(self) -> int:
        """Z = N + P: closed-loop poles inside the contour."""
        return self.encirclements + self.unstable_open_loop

    @property
    def stable(self) -> bool:
        """Z = 0."""
        return self.unstable_closed_loop == 0


def nyquist_check(model: ct.StateSpace, gains, gain: float = 1.0) -> NyquistCheck:
    """The Nyquist criterion for the loop ``gain·K (sI − A)⁻¹ B`` broken at the plant input.

    The plants are open-loop unstable, so a stable closed loop needs N = −P
    counter-clockwise encirclements of −1; the count comes from python-control's
    :func:`control.nyquist_response` on the full contour (with the indentation around the
    integrator's pole), independently of the closed loop's eigenvalues.

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> d = design_controller()
    >>> c = nyquist_check(d["x"].model, d["x"].gains)
    >>> c.unstable_open_loop, c.encirclements, c.stable
    (1, -1, True)
    >>> nyquist_check(d["x"].model, d["x"].gains, gain=0.2).unstable_closed_loop  # below GM
    2
    """
    import warnings

    L = loop_transfer(model, np.asarray(gains, dtype=float) * gain)
    poles = np.linalg.eigvals(np.asarray(model.A))
    if model.isdtime(strict=True):
        inside = np.abs(poles) > 1.0 + 1e-9
    else:
        inside = poles.real > 1e-9 * max(1.0, float(np.max(np.abs(poles))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control notes the indented integrator pole
        count = int(ct.nyquist_response(L).count)
    return NyquistCheck(int(np.sum(inside)), count)


# -- the MIMO closed loop -----------------------------------------------------------------------


@dataclass(frozen=True)
class MimoResult:
    """Eigenvalues of the full linearised car closed with the six per-DOF laws.

    Attributes
    ----------
    poles : ndarray
        Closed-loop poles [rad/s]; digital: ``ln(z)/T`` of ``poles_z``.
    poles_z : ndarray or None
        z-plane poles (digital only).
    stable : bool
        All poles in the open left half plane (digital: inside the unit circle).
    slowest_pole : complex
        The pole with the largest real part [rad/s].
    system : control.StateSpace
        The closed loop (input: the 12 coil voltages as disturbances).
    """

    poles: np.ndarray
    poles_z: np.ndarray | None
    stable: bool
    slowest_pole: complex
    system: ct.StateSpace


def mimo_closed_loop(
    design: Design,
    loads: Sequence[Load] | None = None,
    plant: tuple[np.ndarray, np.ndarray] | None = None,
) -> MimoResult:
    """Close the full car model with ``design``'s laws; continuous or discrete (ZOH at T).

    Parameters
    ----------
    design : Design
        The six per-DOF designs.
    loads : sequence of Load, optional
        Loads aboard the plant (default: those the design was made for). An offset load
        couples the coordinates the per-DOF designs treat as independent.
    plant : (A, B), optional
        Another linear plant in the states and inputs of
        :func:`magguide.model.linear.car_model` (q, q̇, ΔΘ per magnet; magnet voltages),
        for example a numerical linearisation of the simulation engine; default
        ``car_model(design.params, design.topology, loads)``.

    Returns
    -------
    MimoResult

    Examples
    --------
    >>> from magguide.control.design import design_controller
    >>> r = mimo_closed_loop(design_controller())
    >>> r.stable, r.poles.size
    (True, 30)
    """
    from ..model.linear import car_model

    if plant is None:
        car = car_model(
            design.params, design.topology, design.loads if loads is None else tuple(loads)
        )
        plant = (car.system.A, car.system.B)
    A, B = np.asarray(plant[0], dtype=float), np.asarray(plant[1], dtype=float)
    loop = _closed_loop(
        A, B, design.topology, design.gains, design.feedback.zero_power, design.sample_rate,
        design.delay,
    )  # fmt: skip
    Acl, Bu, dt = loop.matrix, loop.input, loop.dt
    nm = B.shape[1]
    Bcl = np.vstack([Bu, np.zeros((Acl.shape[0] - A.shape[0], nm))])
    system = ct.ss(
        Acl, Bcl, np.eye(Acl.shape[0]), np.zeros((Acl.shape[0], nm)), dt, name="mimo_closed_loop"
    )
    return MimoResult(
        poles=loop.poles,
        poles_z=loop.poles_z,
        stable=loop.stable,
        slowest_pole=loop.slowest_pole,
        system=system,
    )


@dataclass(frozen=True)
class _Loop:
    """The MIMO closed loop as plain arrays (what :class:`MimoResult` is built from)."""

    matrix: np.ndarray  # A_cl (continuous) or Φ_cl (digital)
    input: np.ndarray  # B (continuous) or Γ (digital) of the plant, per magnet voltage
    dt: float  # 0 (continuous) or T [s]
    poles: np.ndarray
    poles_z: np.ndarray | None
    stable: bool
    slowest_pole: complex


@dataclass(frozen=True)
class _Plain:
    """(A, B) where :func:`magguide.model.linear.discretize_plant` wants a StateSpace: it
    reads ``.A`` and ``.B`` only (a ``control.ss`` costs ~0.2 ms to build)."""

    A: np.ndarray
    B: np.ndarray


def _closed_loop(
    A: np.ndarray,
    B: np.ndarray,
    topo,
    K: np.ndarray,
    zero_power: bool,
    sample_rate: float | None,
    delay: bool,
) -> _Loop:
    """The closed loop of :func:`mimo_closed_loop` in numpy only (no ``control`` objects):
    the plant (A, B) in the states and inputs of :func:`magguide.model.linear.car_model`,
    the gains ``K`` (6 × 4, or 6 × 5 with ``delay``) through the topology ``topo``."""
    from ..model.linear import discretize_plant

    nm = B.shape[1]
    K = np.asarray(K, dtype=float)
    key = (topo, K.shape, K.tobytes(), bool(zero_power), nm)
    try:
        law = _LAWS.get(key, lambda: _law_matrices(topo, K, zero_power, nm))
    except TypeError:  # a topology that cannot be hashed
        law = _law_matrices(topo, K, zero_power, nm)
    Kx, Kz, integrated, to_magnets = law
    nx = A.shape[0]
    if sample_rate is None:
        Acl = np.block(
            [
                [A - B @ to_magnets @ Kx, -B @ to_magnets @ Kz],
                [integrated, np.zeros((6, 6))],
            ]
        )
        poles = np.linalg.eigvals(Acl)
        poles_z = None
        stable = bool(np.all(poles.real < 0))
        dt, Bu = 0, B
    else:
        T = 1.0 / sample_rate
        Phi, Gam = discretize_plant(_Plain(A, B), T)
        GU = Gam @ to_magnets
        if delay:
            K5 = np.diag(K[:, 4])
            Acl = np.block(
                [
                    [Phi, np.zeros((nx, 6)), GU],
                    [T * integrated, np.eye(6), np.zeros((6, 6))],
                    [-Kx, -Kz, -K5],
                ]
            )
        else:
            Acl = np.block(
                [
                    [Phi - GU @ Kx, -GU @ Kz],
                    [T * integrated, np.eye(6)],
                ]
            )
        poles_z = np.linalg.eigvals(Acl)
        stable = bool(np.all(np.abs(poles_z) < 1.0))
        poles = z_to_s(poles_z, T)
        dt, Bu = T, Gam
    finite = poles[np.isfinite(poles.real)]
    slowest = complex(finite[np.argmax(finite.real)]) if finite.size else complex(-math.inf)
    return _Loop(Acl, Bu, dt, poles, poles_z, stable, slowest)


def _law_matrices(topo, K: np.ndarray, zero_power: bool, nm: int) -> tuple[np.ndarray, ...]:
    """(Kx, Kz, integrated, to_magnets) of :func:`_closed_loop`: the law through the
    topology, the same for every case of a sweep with one design (kept in :data:`_LAWS`)."""
    # measurement and transformation: q̃ = J⁺ J q, q̃̇ = J⁺ J q̇, Θ̃ = J⁺ S ΔΘ
    Jp, J, S = topo.J_pinv, topo.J, topo.pair_matrix
    meas_q = np.zeros((6, 12 + nm))
    meas_q[:, :6] = Jp @ J
    meas_qd = np.zeros((6, 12 + nm))
    meas_qd[:, 6:12] = Jp @ J
    meas_th = np.zeros((6, 12 + nm))
    meas_th[:, 12:] = Jp @ S
    to_magnets = S.T @ J  # Ũ (6) → U_magnets (12)
    # Ũ = −K1 z − (K2 q̃ + K3 q̃̇ + K4 Θ̃)  [− K5 Ũ_prev]
    Kx = np.diag(K[:, 1]) @ meas_q + np.diag(K[:, 2]) @ meas_qd + np.diag(K[:, 3]) @ meas_th
    Kz = np.diag(K[:, 0])
    integrated = meas_th if zero_power else meas_q  # ż = Θ̃ or q̃
    out = (Kx, Kz, integrated, to_magnets)
    for a in out:
        a.setflags(write=False)
    return out


_LAWS: Memo[tuple[np.ndarray, ...]] = Memo(32)


def _car_constants(params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The empty car's mass matrix, K_s and C_s (read-only; they depend on the car and
    torsion sections only)."""
    from ..model.carbody import empty_car_mass_matrix, structural_damping, structural_stiffness

    out = (empty_car_mass_matrix(params), structural_stiffness(params), structural_damping(params))
    for a in out:
        a.setflags(write=False)
    return out


_CARS: Memo[tuple[np.ndarray, np.ndarray, np.ndarray]] = Memo(64)


def mimo_stability(feedback, params, topology, loads: Sequence[Load] = ()) -> tuple[bool, complex]:
    """``(stable, slowest_pole)`` of :func:`mimo_closed_loop` for the law ``feedback`` (a
    :class:`~magguide.control.law.StateFeedback`) on the car with ``params``, ``topology``
    and ``loads``, without building python-control objects: the same closed-loop matrix,
    the same eigenvalues (a sweep's per-case check; measured: 1.2 → 0.7 ms per case).

    Examples
    --------
    >>> from magguide import default_params
    >>> from magguide.control.design import design_controller
    >>> from magguide.model.topology import default_topology
    >>> d = design_controller(sample_rate=10e3)
    >>> stable, pole = mimo_stability(d.feedback, default_params(), default_topology())
    >>> stable, pole == mimo_closed_loop(d).slowest_pole
    (True, True)
    """
    A, B = car_matrices(params, topology, loads)
    loop = _closed_loop(
        A, B, topology, np.asarray(feedback.gains), feedback.zero_power, feedback.sample_rate,
        feedback.delay,
    )  # fmt: skip
    return loop.stable, loop.slowest_pole


def car_matrices(params, topology, loads: Sequence[Load] = ()) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of :func:`magguide.model.linear.car_model` ``(params, topology, loads).system``,
    the same arrays, without its ``control.StateSpace`` (~0.25 ms to build).

    ``tests/test_analysis.py`` checks them against ``car_model`` element by element.
    """
    from ..model.carbody import Load, load_mass_matrix
    from ..model.linear import _unit_tension, car_state_matrices
    from ..model.magnet import linearize
    from ..params import section_key
    from ..validation import check_type

    p, topo = params, topology
    lin = linearize(p)
    n_turns, R = p.coil.turns, p.coil.resistance
    G = topo.gap_jacobian
    # mass_matrix(p, loads), with the empty car's matrix and K_s, C_s kept per car section
    # (measured with the kept tension unit below: car_matrices 0.28 → 0.2 ms per case)
    M, Ks, Cs = _CARS.get(section_key(p, ("car", "torsion")), lambda: _car_constants(p))
    for load in check_type(loads, Sequence, "loads", "a sequence of Load"):
        check_type(load, Load, "loads", "a sequence of Load")
        M = M + load_mass_matrix(load)
    Minv = np.linalg.inv(M)
    try:  # tension_stiffness(p, topo), with the linearisation made above
        K_T = lin.F0 * _unit_tension(topo)
    except TypeError:  # a topology that cannot be hashed
        K_T = lin.F0 * _unit_tension.__wrapped__(topo)
    return car_state_matrices(lin, G, Minv, Ks, Cs, K_T, n_turns, R)  # as car_model does


# -- the full car under the engine's controller ------------------------------------------------


def _plant_and_measurements(params, topology, loads, sample_time):
    """(A or Φ, B or Γ per pair voltage, Cy) of the full linearised car: inputs the pair
    voltages (positive magnet +U_k, negative −U_k), outputs y = (J q, J q̇, S ΔΘ)."""
    from ..model.linear import car_model, discretize_plant

    car = car_model(params, topology, tuple(loads))
    J, S = topology.J, topology.pair_matrix
    nx = car.system.nstates
    npair = J.shape[0]
    Cy = np.zeros((3 * npair, nx))
    Cy[:npair, :6] = J
    Cy[npair : 2 * npair, 6:12] = J
    Cy[2 * npair :, 12:] = S
    if sample_time is None:
        A, B = np.asarray(car.system.A), np.asarray(car.system.B)
    else:
        A, B = discretize_plant(car.system, sample_time)
    return A, B @ S.T, Cy


def controller_closed_loop(
    params, controller, loads: Sequence[Load] = (), topology=None, held: Sequence[int] = ()
) -> np.ndarray:
    """Poles of the full linearised car closed with an engine controller (rad/s).

    The controller (:class:`~magguide.control.law.LinearController`) acts on the ideal
    measurements ``y = (J q, J q̇, S ΔΘ)`` (anti-windup inactive); ``held`` lists controller
    states kept constant (their limits active): their rows and columns are removed.
    Digital controllers close the ZOH car at their sample time; poles ``ln(z)/T``.

    Examples
    --------
    >>> from magguide import default_params
    >>> from magguide.control.design import design_controller
    >>> from magguide.control.law import LinearController
    >>> from magguide.model.topology import default_topology
    >>> d = design_controller()
    >>> c = LinearController.from_feedback(d.feedback, default_topology())
    >>> p = controller_closed_loop(default_params(), c)
    >>> bool(np.all(p.real < 0)), p.size
    (True, 30)
    """
    from ..model.topology import default_topology

    topo = topology if topology is not None else default_topology(params.geometry)
    T = controller.sample_time
    A, Bu, Cy = _plant_and_measurements(params, topo, loads, T)
    keep = [m for m in range(controller.n_states) if m not in set(held)]
    Ac = controller.Ac[np.ix_(keep, keep)]
    Bc, Cc = controller.Bc[keep], controller.Cc[:, keep]
    Acl = np.block([[A + Bu @ controller.Dc @ Cy, Bu @ Cc], [Bc @ Cy, Ac]])
    ev = np.linalg.eigvals(Acl)
    return ev if T is None else z_to_s(ev, T)


@dataclass(frozen=True)
class MimoMargins:
    """Margins of the full car's loop broken at the six pair-voltage inputs (all at once).

    Attributes
    ----------
    gain_lower, gain_upper : float
        The closed loop is stable when all six controller outputs are scaled together by a
        factor in (gain_lower, gain_upper) [-] (exact, from the closed-loop eigenvalues).
    return_difference : float
        α = min over ω of σ_min(I + L(jω)), L the loop at the plant input [-]: the MIMO
        counterpart of the SISO stability margin.
    frequency : float
        Where the minimum lies [rad/s].
    guaranteed_gain : tuple of float
        Per-channel gain changes the loop tolerates simultaneously, (1/(1+α), 1/(1−α)) [-].
    guaranteed_phase_deg : float
        Per-channel phase changes it tolerates simultaneously, ±2·asin(α/2) [deg].
    """

    gain_lower: float
    gain_upper: float
    return_difference: float
    frequency: float

    @property
    def guaranteed_gain(self) -> tuple[float, float]:
        """(1/(1+α), 1/(1−α)) [-]."""
        a = self.return_difference
        return 1.0 / (1.0 + a), (math.inf if a >= 1 else 1.0 / (1.0 - a))

    @property
    def guaranteed_phase_deg(self) -> float:
        """2·asin(α/2) [deg]."""
        return float(np.degrees(2 * np.arcsin(min(self.return_difference, 2.0) / 2)))

    def to_dict(self) -> dict[str, float]:
        """Plain dict for JSON."""
        return {
            **asdict(self),  # the fields, in their order
            "guaranteed_gain_lower": self.guaranteed_gain[0],
            "guaranteed_gain_upper": self.guaranteed_gain[1],
            "guaranteed_phase_deg": self.guaranteed_phase_deg,
        }


def mimo_margins(
    params, controller, loads: Sequence[Load] = (), topology=None, n_grid: int = 600
) -> MimoMargins:
    """Margins of the full linearised car under ``controller`` (see :class:`MimoMargins`).

    The simultaneous gain range is bracketed by bisection on the closed-loop eigenvalues
    (to 1e-4 relative); the return difference is evaluated on a logarithmic grid from
    0.1 rad/s to 1e4 rad/s (digital: to the Nyquist frequency) and refined around its
    minimum.

    Raises
    ------
    DesignError
        If the nominal closed loop is unstable (margins are then meaningless).

    Examples
    --------
    >>> from magguide import default_params
    >>> from magguide.control.design import design_controller
    >>> from magguide.control.law import LinearController
    >>> d = design_controller(zero_power=True)
    >>> m = mimo_margins(default_params(), LinearController.from_feedback(d.feedback, d.topology))
    >>> round(m.gain_lower, 2), m.gain_upper, round(m.return_difference, 2)
    (0.29, inf, 0.66)
    """
    from scipy.optimize import minimize_scalar

    from ..errors import DesignError
    from ..model.topology import default_topology

    topo = topology if topology is not None else default_topology(params.geometry)
    T = controller.sample_time
    A, Bu, Cy = _plant_and_measurements(params, topo, loads, T)
    Ac, Bc, Cc, Dc = controller.Ac, controller.Bc, controller.Cc, controller.Dc

    def stable(k: float) -> bool:
        Acl = np.block([[A + k * Bu @ Dc @ Cy, k * Bu @ Cc], [Bc @ Cy, Ac]])
        ev = np.linalg.eigvals(Acl)
        return bool(np.all(np.abs(ev) < 1.0) if T is not None else np.all(ev.real < 0))

    if not stable(1.0):
        raise DesignError("MIMO margins: the nominal closed loop is unstable")

    def edge(lo: float, hi: float) -> float:  # stable at lo, unstable at hi
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if stable(mid):
                lo = mid
            else:
                hi = mid
            if abs(math.log(hi / lo)) < 1e-4:
                break
        return lo

    lower = 0.0 if stable(1e-6) else edge(1.0, 1e-6)
    upper = math.inf if stable(1e6) else edge(1.0, 1e6)
    nx, nc = A.shape[0], Ac.shape[0]

    def sigma(w: float) -> float:
        s = np.exp(1j * w * T) if T is not None else 1j * w
        P = Cy @ np.linalg.solve(s * np.eye(nx) - A, Bu)
        K = Cc @ np.linalg.solve(s * np.eye(nc) - Ac, Bc) + Dc if nc else Dc
        return float(np.linalg.svd(np.eye(P.shape[1]) - K @ P, compute_uv=False)[-1])

    w_hi = math.pi / T if T is not None else 1e4
    grid = np.geomspace(0.1, w_hi * (1 - 1e-9), n_grid)
    values = np.array([sigma(w) for w in grid])
    k = int(np.argmin(values))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    best = minimize_scalar(
        lambda lw: sigma(math.exp(lw)), bounds=(math.log(lo), math.log(hi)), method="bounded"
    )
    w_min, a = (math.exp(best.x), best.fun) if best.fun < values[k] else (grid[k], values[k])
    return MimoMargins(float(lower), float(upper), float(a), float(w_min))
