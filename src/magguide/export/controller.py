"""The complete digital controller the simulation applies, as one object.

Per sample ``k`` (period ``T = 1/controller.sample_rate``) the engine's digital controller
(:mod:`magguide.sim.engine`) does, and :class:`DigitalController` describes:

1. **Measurement transforms** (:class:`MeasurementMap`): the bench's channels ``y`` (the
   12 magnets' gaps [m] and coil currents [A]; with ideal sensing also the gap rates
   [m/s]) become the controller's inputs ``y_c = (s, ṡ, Θd)`` of the generic
   :class:`~magguide.control.law.LinearController`: ``s_k = δ0 − δ_pos,k`` (pair k's
   displacement, read from its positive magnet's gap, one gap sensor per pair),
   ``ṡ_k = −δ̇_pos,k``, ``Θd_k = N·(i_pos,k − i_neg,k)``. An affine map
   ``y_c = offset + P·y``.
2. **Linear controller**: ``U = Cc x + Dc y_c`` and ``x⁺ = Ac x + Bc y_c`` — the per-DOF
   feedbacks through ``J⁺``/``J`` with their integrators (ideal sensing) or the observer-based
   compensators (realistic sensing, :mod:`magguide.control.observer`).
3. **Differential drive**: magnet j's command is ``±U`` of its pair (``u = D·U``, ``D = Sᵀ``).
4. **Amplifier limits and anti-windup**: the amplifier model (voltage limit ±U_max and the
   current-limit foldback of :data:`~magguide.sim.layout.CURRENT_LIMIT_BAND`, at the
   measured currents) gives the voltage the pair delivers, ``U_sat,k = (u_pos − u_neg)/2``
   after the limits; ``x⁺ += Bw·(U_sat − U)`` for each pair whose amplifiers limit.
5. **Output**: the 12 commands limited to ±U_max (the amplifier's own current limit acts on
   them exactly as the simulation's does: limiting a command at ±U_max first does not change
   what the amplifier model delivers).

New sensors (for example accelerometers) extend the bench channels and the rows of ``P``
that feed the controller's inputs; nothing else changes (see ``docs/bench.md``).

Examples
--------
>>> from magguide.export.controller import digital_controller
>>> ctrl = digital_controller(sensing="realistic")
>>> ctrl.n_inputs, ctrl.n_outputs, ctrl.n_states
(24, 12, 30)
>>> ctrl.measurements.channels[12].name
'current P1+x'
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..control.law import LinearController
from ..errors import DesignError
from ..model.topology import COORDINATE_UNITS, COORDINATES, Topology, default_topology
from ..params import Params, default_params
from ..sim.layout import CURRENT_LIMIT_BAND

if TYPE_CHECKING:
    import control as ct

    from ..control.design import Design

SENSING: tuple[str, ...] = ("ideal", "realistic")
"""Measurement sets: ``ideal`` (gaps, currents and gap rates: the full-state law) and
``realistic`` (gaps and currents only: observers)."""


# -- channels and the measurement map ----------------------------------------------------------


@dataclass(frozen=True)
class Channel:
    """One measured signal of the bench.

    Attributes
    ----------
    name : str
        ``"<kind> <magnet>"``, as the column of :meth:`magguide.sim.results.Results.columns`
        (``gap P1+x``, ``current P1+x``; ``gap_rate P1+x`` has no Results column).
    kind : str
        ``gap``, ``current`` or ``gap_rate``.
    unit : str
        SI unit.
    nominal : float
        Value at the working point (δ0 for gaps, 0 otherwise) [unit].
    """

    name: str
    kind: str
    unit: str
    nominal: float

    @property
    def label(self) -> str:
        """The name as a signal label without spaces (``gap_P1+x``)."""
        return self.name.replace(" ", "_")


CHANNEL_KINDS = {
    "gap": ("m", "air gap"),
    "current": ("A", "coil current"),
    "gap_rate": ("m/s", "rate of change of the air gap"),
}
"""Channel kinds: (unit, meaning)."""


@dataclass(frozen=True)
class MeasurementMap:
    """Affine map ``y_c = offset + P·y`` from the bench channels to the controller's inputs.

    Attributes
    ----------
    channels : tuple of Channel
        The bench's measurement vector ``y``, in order.
    matrix : ndarray, shape (n_controller_inputs, n_channels)
        P [controller unit / channel unit].
    offset : ndarray, shape (n_controller_inputs,)
        [controller input units].
    input_labels, input_units : tuple of str
        The controller's inputs (``s_1`` [m] …, ``sdot_1`` [m/s] …, ``thetad_1`` [A] …).
    current_channels : ndarray of int, shape (n_magnets,)
        Index in ``y`` of each magnet's coil current (the amplifier model's input).
    """

    channels: tuple[Channel, ...]
    matrix: np.ndarray
    offset: np.ndarray
    input_labels: tuple[str, ...]
    input_units: tuple[str, ...]
    current_channels: np.ndarray

    def apply(self, y: np.ndarray) -> np.ndarray:
        """The controller's inputs for bench measurements ``y`` (SI)."""
        return self.offset + self.matrix @ y

    @property
    def nominal(self) -> np.ndarray:
        """The channels at the working point [SI]."""
        return np.array([c.nominal for c in self.channels])


def pair_members(topology: Topology) -> tuple[np.ndarray, np.ndarray]:
    """(positive, negative) magnet index of every pair, from the pair matrix S."""
    S = topology.pair_matrix
    return np.argmax(S > 0, axis=1), np.argmax(S < 0, axis=1)


def measurement_map(
    topology: Topology, params: Params, sensing: str, gap_rates: bool | None = None
) -> MeasurementMap:
    """The bench channels of ``sensing`` and their map to ``y_c = (s, ṡ, Θd)``.

    Channels: gaps of all magnets, then their currents (the order of Results' columns),
    then (ideal sensing, or ``gap_rates=True``) the gap rates.

    Examples
    --------
    >>> from magguide import default_params, default_topology
    >>> p = default_params()
    >>> m = measurement_map(default_topology(p.geometry), p, "ideal")
    >>> len(m.channels), m.matrix.shape
    (36, (18, 36))
    """
    if sensing not in SENSING:
        raise DesignError(f"sensing = {sensing!r}: must be one of {', '.join(SENSING)}")
    rates = sensing == "ideal" if gap_rates is None else gap_rates
    names = [a.name for a in topology.actuators]
    nm, npair = len(names), topology.n_pairs
    d0, turns = params.gap.nominal, float(params.coil.turns)
    kinds = ("gap", "current") + (("gap_rate",) if rates else ())
    channels = tuple(
        Channel(f"{k} {n}", k, CHANNEL_KINDS[k][0], d0 if k == "gap" else 0.0)
        for k in kinds
        for n in names
    )
    pos, neg = pair_members(topology)
    P = np.zeros((3 * npair, len(channels)))
    offset = np.zeros(3 * npair)
    for k in range(npair):
        P[k, pos[k]] = -1.0
        offset[k] = d0
        if rates:
            P[npair + k, 2 * nm + pos[k]] = -1.0
        P[2 * npair + k, nm + pos[k]] = turns
        P[2 * npair + k, nm + neg[k]] = -turns
    labels = tuple(f"{q}_{k + 1}" for q in ("s", "sdot", "thetad") for k in range(npair))
    units = ("m",) * npair + ("m/s",) * npair + ("A",) * npair
    return MeasurementMap(channels, P, offset, labels, units, nm + np.arange(nm))


# -- the amplifier ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Amplifier:
    """The simulation's amplifier model (:mod:`magguide.sim.engine`), SI units.

    Attributes
    ----------
    voltage_limit : float
        ±U_max [V].
    current_limit : float
        i_max [A].
    slope : float
        Foldback gain U_max/(band·i_max) [V/A].
    resistance : float
        Coil resistance R [Ω].
    """

    voltage_limit: float
    current_limit: float
    slope: float
    resistance: float

    @classmethod
    def from_params(cls, params: Params) -> Amplifier:
        """From ``amplifier`` and ``coil.resistance``."""
        a = params.amplifier
        slope = a.voltage_limit / (CURRENT_LIMIT_BAND * a.current_limit)
        return cls(a.voltage_limit, a.current_limit, slope, params.coil.resistance)

    def deliver(self, u: np.ndarray, i: np.ndarray) -> np.ndarray:
        """Voltage [V] delivered for commands u [V] at currents i [A] (the engine's order)."""
        r, s, imax, umax = self.resistance, self.slope, self.current_limit, self.voltage_limit
        hi = r * i + s * (imax - i)
        lo = r * i - s * (imax + i)
        u = np.where(u > hi, hi, u)
        u = np.where(u < lo, lo, u)
        u = np.where(u > umax, umax, u)
        return np.where(u < -umax, -umax, u)

    def clip(self, u: np.ndarray) -> np.ndarray:
        """Commands limited to ±U_max [V]."""
        umax = self.voltage_limit
        u = np.where(u > umax, umax, u)
        return np.where(u < -umax, -umax, u)


# -- the controller -----------------------------------------------------------------------------


@dataclass(frozen=True)
class DigitalController:
    """Measurement transforms, linear controller, differential drive and amplifier limits.

    Build with :func:`digital_controller`; step it with
    :class:`~magguide.export.stepper.ControllerStepper`, export it with
    :func:`magguide.export.ccode.write_c`.

    Attributes
    ----------
    law : LinearController
        The digital linear controller on ``y_c = (s, ṡ, Θd)`` (the engine's form).
    measurements : MeasurementMap
    magnet_names : tuple of str
    drive : ndarray, shape (n_magnets, n_pairs)
        Sᵀ: magnet commands = drive · U [-].
    amplifier : Amplifier
    sensing : str
        ``ideal`` or ``realistic``.
    description : str
        What was designed (method, rate, delay, observers).
    """

    law: LinearController
    measurements: MeasurementMap
    magnet_names: tuple[str, ...]
    drive: np.ndarray
    amplifier: Amplifier
    sensing: str
    description: str

    def __post_init__(self) -> None:
        if not self.law.digital:
            raise DesignError(
                "a continuous controller cannot be exported: design it digital "
                "(controller.sample_rate, design_controller(sample_rate=...))"
            )
        m = self.measurements
        if m.matrix.shape[0] != self.law.Bc.shape[1]:
            raise DesignError(
                f"the measurement map gives {m.matrix.shape[0]} controller inputs, the law "
                f"expects {self.law.Bc.shape[1]}"
            )
        used = np.any(self.law.Bc != 0, axis=0) | np.any(self.law.Dc != 0, axis=0)
        missing = used & ~np.any(m.matrix != 0, axis=1)
        if np.any(missing):
            name = m.input_labels[int(np.argmax(missing))]
            raise DesignError(
                f"the controller uses input {name}, which no bench channel measures "
                "(the full-state law needs the gap rates: sensing 'ideal')"
            )

    @property
    def sample_time(self) -> float:
        """T [s]."""
        return float(self.law.sample_time)

    @property
    def n_inputs(self) -> int:
        """Bench channels (``MAGGUIDE_NY``)."""
        return len(self.measurements.channels)

    @property
    def n_outputs(self) -> int:
        """Magnet voltages (``MAGGUIDE_NU``)."""
        return int(self.drive.shape[0])

    @property
    def n_states(self) -> int:
        """Controller states."""
        return self.law.n_states

    @property
    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """(positive, negative) magnet of every pair."""
        return np.argmax(self.drive.T > 0, axis=1), np.argmax(self.drive.T < 0, axis=1)

    @property
    def state_units(self) -> tuple[str, ...]:
        """SI unit of every controller state, from its label (``?`` if unknown)."""
        return tuple(state_unit(s) for s in self.law.state_labels)

    def state_space(self, anti_windup: bool = False) -> ct.StateSpace:
        """The linear part as a discrete python-control ``StateSpace`` (dt = T).

        Inputs: the bench channels as deviations from the working point (``gap_P1+x`` =
        δ − δ0 [m], ``current_P1+x`` [A], ``gap_rate_P1+x`` [m/s]); with ``anti_windup``
        also ``aw_1`` … ``aw_6``, the pair voltage the amplifiers did not deliver,
        ``U_sat − U`` [V] (zero while nothing limits). Outputs: ``voltage_<magnet>`` [V],
        the commands before the ±U_max limit. States: the law's ``state_labels``.

        Examples
        --------
        >>> from magguide.export.controller import digital_controller
        >>> ss = digital_controller().state_space()
        >>> ss.dt, ss.ninputs, ss.noutputs, ss.input_labels[0]
        (0.0001, 36, 12, 'gap_P1+x')
        """
        import control as ct

        law, m = self.law, self.measurements
        B = law.Bc @ m.matrix
        D = self.drive @ law.Dc @ m.matrix
        inputs = [c.label for c in m.channels]
        if anti_windup:
            B = np.hstack([B, law.Bw])
            D = np.hstack([D, np.zeros((self.n_outputs, law.Bw.shape[1]))])
            inputs += [f"aw_{k + 1}" for k in range(law.Bw.shape[1])]
        return ct.ss(
            law.Ac,
            B,
            self.drive @ law.Cc,
            D,
            self.sample_time,
            inputs=inputs,
            outputs=[f"voltage_{n}" for n in self.magnet_names],
            states=list(law.state_labels),
            name="magguide_ctrl",
        )


def state_unit(label: str) -> str:
    """SI unit of a controller state from its label (``int_x`` → ``m·s``; ``?`` if unknown).

    Examples
    --------
    >>> [state_unit(s) for s in ("int_beta", "qdot_pred_x", "theta_pred_y", "u_prev_phi")]
    ['rad·s', 'm/s', 'A', 'V']
    """
    kind, _, coord = label.rpartition("_")
    if coord not in COORDINATES:
        return "?"
    base = COORDINATE_UNITS[COORDINATES.index(coord)]
    table = {"int": f"{base}·s", "q_pred": base, "qdot_pred": f"{base}/s"}
    table |= {"theta_pred": "A", "u_prev": "V"}
    return table.get(kind, "?")


def digital_controller(
    source: Params | Design | None = None,
    *,
    sensing: str = "ideal",
    method: str | None = None,
    observer: str | None = None,
    topology: Topology | None = None,
    anti_windup: bool = True,
) -> DigitalController:
    """The digital controller the simulation applies for a parameter set or a design.

    Parameters
    ----------
    source : Params or Design, optional
        Parameters (default: the defaults), designed here at ``controller.sample_rate``
        with ``method``, or a digital :class:`~magguide.control.design.Design`.
    sensing : {'ideal', 'realistic'}
        ``ideal``: the full-state law (:meth:`LinearController.from_feedback`), with the
        delay of ``controller.computation_delay``, as :func:`magguide.simulate` runs it.
        ``realistic``: one sample of computation delay and the per-DOF observers of
        ``observer.kind`` (:func:`~magguide.control.observer.observer_compensator`), as
        ``magguide simulate travel --sensing realistic`` runs it. A given design keeps its
        delay.
    method : {'paper', 'lqr', 'poles'}, optional
        Design method for parameters (default ``controller.method``).
    observer : {'kalman', 'luenberger'}, optional
        Overrides ``observer.kind``.
    topology : Topology, optional
        Default the design's or the parameters' layout.
    anti_windup : bool
        Back-calculation of the integrators (the simulation's default).

    Returns
    -------
    DigitalController

    Raises
    ------
    DesignError
        A continuous design, the method ``comfort``, unknown sensing or a failed design.
    """
    from ..control.design import Design, design_controller

    if sensing not in SENSING:
        raise DesignError(f"sensing = {sensing!r}: must be one of {', '.join(SENSING)}")
    if isinstance(source, Design):
        design, p = source, source.params
        topo = topology if topology is not None else source.topology
        if not design.feedback.digital:
            raise DesignError(
                "a continuous design cannot be exported: design it digital "
                "(design_controller(sample_rate=...), magguide export c --sample-rate)"
            )
    else:
        p = source if source is not None else default_params()
        if (method or p.controller.method) == "comfort":
            raise DesignError(
                "method 'comfort': the export covers the methods paper, lqr and poles (the "
                "comfort controller also reads accelerometers and the motor position, which "
                "the exported interface of gaps and currents does not carry)"
            )
        topo = topology if topology is not None else default_topology(p.geometry)
        delay = True if sensing == "realistic" else None
        design = design_controller(
            p, method=method, sample_rate=p.controller.sample_rate, delay=delay, topology=topo
        )
    if sensing == "ideal":
        law = LinearController.from_feedback(design.feedback, topo, anti_windup=anti_windup)
        what = "full-state feedback"
    else:
        from ..control.observer import design_observers, observer_compensator

        obs = design_observers(design, p, kind=observer)
        law = observer_compensator(design, obs, topo, anti_windup).linear_controller()
        what = f"{obs.kind} observers"
    description = (
        f"method {design.method}, {design.sample_rate:g} Hz, "
        f"{'1 sample' if design.delay else 'no'} computation delay, {sensing} sensing ({what})"
    )
    return DigitalController(
        law=law,
        measurements=measurement_map(topo, p, sensing),
        magnet_names=tuple(a.name for a in topo.actuators),
        drive=topo.pair_matrix.T.copy(),
        amplifier=Amplifier.from_params(p),
        sensing=sensing,
        description=description,
    )


__all__ = [
    "CHANNEL_KINDS",
    "SENSING",
    "Amplifier",
    "Channel",
    "DigitalController",
    "MeasurementMap",
    "digital_controller",
    "measurement_map",
    "pair_members",
    "state_unit",
]
