"""Compiled simulation engine: the nonlinear guided car under a linear controller.

The state of the continuous part is ``X = (q [6], q̇ [6], Φ [n_magnets], x_c [continuous
controller], E [7 energy accumulators])``. One right-hand side (docs/model.md §3–4):

- Kinematics, exact for planar rail faces: a car half rotates by
  ``R = Rz(ψ)·Ry(β)·Rx(α)`` (ψ = γ ± φ/2, see :func:`magguide.model.carbody.rotation_matrix`),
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
  :func:`magguide.model.carbody.gyroscopic_force` (Newton–Euler per car half). M and the first
  moments in g are those of the reference orientation: their change with the pose is
  of relative order 1e-4 at these angles and is neglected, like the small-angle Jacobian
  ``(∂u/∂q)ᵀ F`` used for the external forces and the loads' weights (precomputed inputs
  Q_ext(t)); the difference to the exact Jacobian is second order.

The controller is a generic linear system from the measurements
``y = (s [pairs], ṡ [pairs], Θd [pairs])`` (``s_k = δ0 − δ_pos,k``, ``Θd = Θ_pos − Θ_neg``)
— extended, for a controller that asks for it, by the negative magnets' gaps, the
accelerometers, the scheduled gaps and per-sample inputs (see
:class:`~magguide.control.law.LinearController`) — to the pair voltages U (positive magnet
``+U_k``, negative ``−U_k``)::

    continuous:  ẋc = Ac xc + Bc y + Bw (U_sat − U),   U = Cc xc + Dc y
    digital:     xc⁺ = Ac xc + Bc y + Bw (U_sat − U),   U = Cc xc + Dc y   (at samples, ZOH)

with ``U_sat`` the pair voltage the amplifiers actually deliver (the mean of the positive
coil's delivered voltage and the negated negative coil's). The digital path adds seeded (or
precomputed) measurement noise, an optional first-order sensor filter and quantisation
(:class:`SensorChain`).

Fixed-step third-order Runge–Kutta (Kutta's: stages at a step's start, midpoint and end)
with step ``h = T/n_sub`` (T the sample period), inputs evaluated at each step's start
(right limit), midpoint and end (left limit), so force and load edges on step boundaries
are exact. At h = 100 µs it agrees with a tight ``solve_ivp`` of the same equations to
4e-11 m in the gaps on the wall impact (1e-11 m with the classical RK4, which needs a
quarter more right-hand sides) and to 0.5 µm through saturation and touchdown. With
``simulation.integrator = "heun"`` (:attr:`~magguide.sim.layout.StepGrid.stages` 2) it takes
Heun's second-order step instead, stages at the start and the end: a quarter less time a
step, 1.2e-8 m in the gaps on the wall impact. Outputs are decimated; events (touchdown,
saturation) and extremes are tracked at every step. Divergence (a gap ≤ 0 or a non-finite
state) stops the run with a status instead of writing NaN.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..control.law import LinearController, tracking_times
from ..errors import SimulationError
from ..model.sensors import SensorChain
from ..validation import available_cores, check_run_memory, warn_long_run
from ._kernels import (
    measure_once,
    noise_rows,
    rhs_once,
    run_chunk_continuous,
    run_chunk_digital,
)
from .equilibrium import Equilibrium
from .layout import (
    _C_STEP,
    _I_DROPPED,
    _I_NEV,
    _I_STATUS,
    ACCUMULATORS,
    CURRENT_LIMIT_BAND,
    EVENT_CAPACITY,
    EVENT_KINDS,
    N_ACC,
    STATUS_GAP,
    STATUS_OK,
    ChunkInputs,
    KernelModel,
    KernelState,
    KernelWork,
    OutputLayout,
    RawRun,
    StepGrid,
    stage_times,
)
from .plant import MassSegments, PlantModel, mass_segments, plant_model


class InputSchedule(Protocol):
    """External inputs, evaluated vectorised on the step grid.

    An input schedule may also offer ``force_pieces() -> (pieces, pointers, units)``, its
    Q_ext as piecewise-linear columns (see
    :meth:`magguide.sim.scenarios.ResolvedScenario.force_pieces`); the kernel then
    evaluates Q_ext itself and :meth:`generalized_force` is not called.
    """

    def generalized_force(self, t: np.ndarray) -> np.ndarray:
        """Q_ext [N, N·m], shape ``t.shape + (6,)``, at times t [s] (see :func:`stage_times`)."""

    def rail_offsets(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(d, ḋ) per magnet [m, m/s], shape ``t.shape + (n_magnets,)``, or None if zero."""


SampleInputs = Callable[[np.ndarray], np.ndarray]
"""Per-sample controller inputs: sample times t [s] (n,) → array (n, 1 + n_inputs) of the
schedule ρ [-] and the input channels (extended controllers only)."""


def standstill_inputs(n_inputs: int) -> SampleInputs:
    """Sample inputs of a car at standstill: ρ = 1 (the stiff law), inputs 0.

    Examples
    --------
    >>> standstill_inputs(2)(np.zeros(3)).tolist()
    [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    """

    def inputs(t: np.ndarray) -> np.ndarray:
        out = np.zeros((np.size(t), 1 + n_inputs))
        out[:, 0] = 1.0
        return out

    return inputs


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
    sample_inputs : callable, optional
        Per-sample inputs of an extended controller (see :data:`SampleInputs`); default
        :func:`standstill_inputs`.
    start : Equilibrium, optional
        State to start from (:func:`magguide.sim.equilibrium.static_equilibrium`); default
        the working point at rest, :meth:`initial_state`.
    """

    plant: PlantModel
    controller: LinearController
    segments: MassSegments
    inputs: InputSchedule
    sensors: SensorChain | None = None
    sample_inputs: SampleInputs | None = None
    start: Equilibrium | None = None

    def __post_init__(self) -> None:
        c = self.controller
        ny = c.n_measurements(self.plant.n_pairs)
        if self.sensors is None:
            self.sensors = SensorChain.ideal(ny)
        if c.Bc.shape[1] != ny or c.Dc.shape != (self.plant.n_pairs, ny):
            raise SimulationError(
                f"controller expects {c.Bc.shape[1]} measurements, the topology gives {ny}"
            )
        if self.sensors.n_channels != ny:
            raise SimulationError(
                f"sensor chain has {self.sensors.n_channels} channels, the controller takes {ny}"
            )
        if c.extended and not c.digital:
            raise SimulationError("extended measurements need a digital controller")
        if c.extended and self.sample_inputs is None:
            self.sample_inputs = standstill_inputs(c.n_inputs)

    @property
    def n_measurements(self) -> int:
        """Length of the measurement vector y."""
        return self.controller.n_measurements(self.plant.n_pairs)

    def _acc(self) -> np.ndarray:
        acc = self.controller.accelerometers
        return np.zeros((0, 8)) if acc is None else np.ascontiguousarray(acc, dtype=float)

    def _sample_inputs(self, t: np.ndarray) -> np.ndarray:
        """(n, 1 + n_inputs) per-sample inputs at sample times t (a dummy row if unused)."""
        if not self.controller.extended:
            return np.zeros((1, 1))
        si = np.ascontiguousarray(self.sample_inputs(np.asarray(t, float)), dtype=float)
        want = (np.size(t), 1 + self.controller.n_inputs)
        if si.shape != want:
            raise SimulationError(f"sample inputs have shape {si.shape}, expected {want}")
        return si

    def measurement(self, X: np.ndarray, t: float = 0.0) -> np.ndarray:
        """The true (noise-free) measurement vector y the digital controller samples at
        state X and time t [s] (for checks)."""
        inputs = self._stage_inputs(
            np.full((1, 3), float(t)), np.zeros(11, dtype=np.int64),
            np.zeros((1, self.n_measurements)), False, self._sample_inputs(np.array([float(t)])),
        )  # fmt: skip
        return measure_once(
            self.kernel_model(), np.ascontiguousarray(X, dtype=float), inputs, 0, float(t)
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
        p = self.plant
        ts = np.full((1, 3), float(t))
        U = np.zeros(p.n_pairs) if pair_voltages is None else np.asarray(pair_voltages, float)
        dX, _, _ = rhs_once(
            self.continuous, self.kernel_model(), np.ascontiguousarray(X, dtype=float),
            self._stage_inputs(ts, np.zeros(11, dtype=np.int64),
                               np.zeros((1, self.n_measurements)), False, np.zeros((1, 1))),
            U, segment, float(t),
        )  # fmt: skip
        return dX

    def initial_state(self) -> np.ndarray:
        """Car at rest at the working point: q = 0, Φ = Φ0 (Θ = 0), controller at 0."""
        nm = self.plant.n_magnets
        nxc = self.controller.n_states if self.continuous else 0
        X = np.zeros(12 + nm + nxc + N_ACC)
        X[12 : 12 + nm] = self.plant.flux0
        return X

    def kernel_model(
        self, step: float | None = None, controller: LinearController | None = None
    ) -> KernelModel:
        """The static arrays the kernels read (:class:`~magguide.sim.layout.KernelModel`).

        ``step``: the RK step h [s] stored in the constants (default: the plant's, unset);
        ``controller``: the one the kernel applies (default the engine's).
        """
        ctrl = self.controller if controller is None else controller
        p, sens = self.plant, self.sensors
        assert sens is not None
        _, mag, pairs, snz = p.packed
        consts = p.consts.copy()
        if step is not None:
            consts[_C_STEP] = step
        processing = float(np.any(sens.filter_coefficient > 0) or np.any(sens.quantization > 0))
        sens_arr = np.ascontiguousarray(
            np.stack(
                [
                    sens.filter_coefficient,
                    sens.quantization,
                    np.full(self.n_measurements, processing),
                ]
            ),
            dtype=float,
        )
        pieces = getattr(self.inputs, "force_pieces", None)
        if pieces is None:  # inputs given on the stage times only
            fp, fptr, funits = np.zeros((1, 3)), np.zeros(1, dtype=np.int64), np.zeros((1, 6))
        else:
            fp, fptr, funits = (np.ascontiguousarray(a) for a in pieces())
        return KernelModel(
            p.columns, mag, pairs, consts, snz, self.segments.start, self.segments.packed,
            ctrl.packed, sens_arr, fp, fptr, funits, self._acc(),
            ctrl.row_ends,
        )  # fmt: skip

    def _kernel_state(self, ctrl: LinearController) -> KernelState:
        """Initial state, controller (``ctrl``'s) and event buffers of a run."""
        nm, ny = self.plant.n_magnets, self.n_measurements
        extremes = np.zeros((3, nm))
        extremes[0] = np.inf
        start = self.start
        if start is None or ctrl is not self.controller:  # an external controller: x_c = U
            X = self.initial_state() if start is None else start.state(self.continuous)
            xc, Upair = np.zeros(ctrl.n_states), None
        else:
            X, xc, Upair = (
                start.state(self.continuous),
                start.controller_state,
                start.pair_voltages,
            )
        return KernelState(
            X=np.array(X, dtype=float),
            xc=np.array(xc, dtype=float) if not self.continuous else np.zeros(0),
            Upair=np.zeros(self.plant.n_pairs) if Upair is None else np.array(Upair, dtype=float),
            yf=np.zeros(ny),
            istate=np.zeros(5, dtype=np.int64),
            flags=np.zeros(nm, dtype=np.int64),
            extremes=extremes,
            events=np.zeros((EVENT_CAPACITY, 4), dtype=np.int64),
        )

    def _kernel_work(self, nx: int, ctrl: LinearController) -> KernelWork:
        """Scratch arrays of a run under ``ctrl`` (the kernels allocate nothing)."""
        nm, npair, ny = self.plant.n_magnets, self.plant.n_pairs, self.n_measurements
        return KernelWork(
            wm=np.zeros((8, nm)),
            Q=np.zeros(8),
            y=np.zeros(ny),
            v=np.zeros(ctrl.n_states + ny + npair),
            K=np.zeros((3, nx)),
            Xs=np.zeros(nx),
            qd=np.zeros(6),
        )

    def _chunk_inputs(
        self, grid: StepGrid, k0: int, n: int, final: bool, stream, external: bool, slot: int = 0
    ) -> ChunkInputs:
        """Stage inputs, noise rows, sample inputs and the grid vector of the steps
        k0 .. k0+n−1 (``stream``: the sensor chain's :meth:`~SensorChain.stream`; ``slot``
        0 or 1: the noise stream's work array, so that the inputs of the next chunk can be
        made while the kernel reads this chunk's)."""
        ny = self.n_measurements
        npair = self.plant.n_pairs
        ctrl = self.controller
        sens = self.sensors
        assert sens is not None
        ts = stage_times(k0, max(n, 1), grid.step)
        # samples taken in this chunk: steps k0 .. k0+n−1 (and k0+n when final); chunks
        # start on samples, so each sample draws its noise row exactly once
        sample0 = -(-k0 // grid.substeps)
        last = (k0 + n if final else k0 + n - 1) // grid.substeps
        n_samples = max(1, last - sample0 + 1)
        sin = self._sample_inputs((sample0 + np.arange(n_samples)) * grid.sample_time)
        noisy = bool(sens.noisy and ctrl.digital and not external)
        if noisy:
            noise = _noise_rows(stream, sample0, n_samples, slot)
            if ctrl.extended:  # ρ·s_mid carries the gap sensors' mean noise, times ρ
                o = 4 * npair + self._acc().shape[0]
                rs = noise[:, o : o + npair]
                np.add(noise[:, :npair], noise[:, 3 * npair : 4 * npair], out=rs)
                rs *= 0.5 * sin[:, :1]
            noise = np.ascontiguousarray(noise)
        else:
            noise = np.zeros((1, ny))
        nxc = ctrl.n_states if self.continuous else 0
        ixc = 12 + self.plant.n_magnets
        gridv = np.array(
            [k0, n, int(final), grid.substeps, grid.output_every, int(self.continuous), ixc,
             nxc, ixc + nxc, sample0, grid.stages],
            dtype=np.int64,
        )  # fmt: skip
        return self._stage_inputs(ts, gridv, noise, noisy, sin)

    def _stage_inputs(
        self, ts: np.ndarray, gridv: np.ndarray, noise: np.ndarray, noisy: bool, sin: np.ndarray
    ) -> ChunkInputs:
        """The inputs at the stage times ``ts`` (n, 3): Q_ext unless the inputs give it as
        force pieces (:meth:`kernel_model`), the rail offsets if any."""
        nm = self.plant.n_magnets
        if hasattr(self.inputs, "force_pieces"):  # evaluated by the kernel
            qext = np.zeros((0, 3, 6))
        else:
            qext = np.ascontiguousarray(self.inputs.generalized_force(ts), dtype=float)
        rail = self.inputs.rail_offsets(ts)
        if rail is None:
            d_in = dd_in = np.zeros((0, 3, max(1, nm)))
        else:
            d_in = np.ascontiguousarray(rail[0], dtype=float)
            dd_in = np.ascontiguousarray(rail[1], dtype=float)
        return ChunkInputs(gridv, qext, d_in, dd_in, noise, noisy, sin)

    def _heavy_inputs(self) -> bool:
        """Whether a chunk's inputs take time to make (rails or motor forces on the stage
        times, sensor noise, per-sample inputs) and a second core can make them meanwhile."""
        assert self.sensors is not None
        heavy = (
            not hasattr(self.inputs, "force_pieces")
            or (self.sensors.noisy and self.controller.digital)
            or self.controller.extended
        )
        return heavy and available_cores() > 1

    def _check_grid(self, grid: StepGrid) -> None:
        ctrl = self.controller
        if ctrl.digital and not math.isclose(ctrl.sample_time, grid.sample_time, rel_tol=1e-9):
            raise SimulationError(
                f"controller sample time {ctrl.sample_time:g} s differs from the grid's "
                f"{grid.sample_time:g} s"
            )

    @staticmethod
    def _chunk_steps(grid: StepGrid, chunk_steps: int | None) -> int:
        """Steps per kernel call: whole output rows and whole controller samples."""
        if chunk_steps is None:
            chunk_steps = max(grid.output_every, int(round(0.05 / grid.step)))
        chunk = max(grid.output_every, (chunk_steps // grid.output_every) * grid.output_every)
        # digital sample count must align: a chunk starting at k0 samples at k0 % n_sub == 0
        chunk = max(chunk, grid.substeps)
        if chunk % grid.substeps:
            chunk += grid.substeps - chunk % grid.substeps
        return chunk

    def run(
        self,
        grid: StepGrid,
        chunk_steps: int | None = None,
        progress: Callable[[float], None] | None = None,
        external: Callable[[int, np.ndarray], np.ndarray] | None = None,
        overlap: bool | None = None,
    ) -> RawRun:
        """Integrate over the grid; ``progress`` is called with the simulated time [s].

        ``overlap``: make each chunk's inputs on a second thread while the kernel integrates
        the chunk before (:class:`_Prefetch`; the same numbers); by default where they take
        time to make (rails, sensor noise, per-sample inputs) and a second core is there.

        ``external`` (co-simulation, digital controllers only): at every sample k it is
        called as ``external(k, X)`` with the state X at t_k (before a load joining at k)
        and returns the pair voltages [V] held until the next sample; the engine's own
        controller and sensor chain are then bypassed, one sample per kernel call. The last
        output row keeps the command of the sample before it.
        """
        self._check_grid(grid)
        assert self.sensors is not None
        ctrl = self.controller
        if external is not None:
            if not ctrl.digital:
                raise SimulationError("an external controller needs a digital engine controller")
            ctrl = _hold(self.plant.n_pairs, ny=self.n_measurements, sample_time=ctrl.sample_time)
        layout = OutputLayout(self.plant.n_magnets, self.plant.n_pairs)
        check_run_memory(grid.n_rows, layout.width, f"simulating {grid.duration:.4g} s")
        warn_long_run(grid.n_steps, f"simulating {grid.duration:.4g} s")
        chunk = grid.substeps if external is not None else self._chunk_steps(grid, chunk_steps)
        model = self.kernel_model(grid.step, ctrl)
        state = self._kernel_state(ctrl)
        work = self._kernel_work(state.X.shape[0], ctrl)
        istate = state.istate
        out = np.empty((grid.n_rows, layout.width))  # every row is written (np.zeros: +0.2 ms)
        events: list[tuple[int, int, int, int]] = []
        stream = self.sensors.stream(grid.sample_time)
        kernel = run_chunk_continuous if self.continuous else run_chunk_digital
        chunks = _chunk_plan(grid.n_steps, chunk)

        def inputs_of(i: int) -> ChunkInputs:
            k0, n, final = chunks[i]
            return self._chunk_inputs(grid, k0, n, final, stream, external is not None, i % 2)

        if overlap is None:
            overlap = self._heavy_inputs()
        overlap = bool(overlap) and external is None and len(chunks) > 1
        t_start = time.perf_counter()
        stop_step = None
        with _Prefetch(inputs_of, len(chunks), overlap) as prefetch:
            for i, (k0, n, _) in enumerate(chunks):
                istate[_I_NEV] = 0
                if external is not None:
                    state.xc[:] = external(k0, state.X)
                taken = kernel(model, state, work, prefetch.get(i), out)
                events.extend(tuple(int(v) for v in e) for e in state.events[: istate[_I_NEV]])
                if istate[_I_STATUS] != STATUS_OK:
                    stop_step = k0 + taken
                    break
                if progress is not None:
                    progress((k0 + n) * grid.step)
        wall = time.perf_counter() - t_start
        n_rows = grid.n_rows
        if stop_step is not None:
            # rows written so far: those at k <= stop_step (state at stop_step is the last
            # finite one only if the gap check stopped it before stepping)
            last = stop_step if istate[_I_STATUS] == STATUS_GAP else stop_step - 1
            n_rows = max(1, last // grid.output_every + 1)
        X = state.X
        nxc = ctrl.n_states if self.continuous else 0
        ixc = 12 + self.plant.n_magnets
        return RawRun(
            time=np.arange(n_rows) * grid.output_every * grid.step,
            rows=out if n_rows == out.shape[0] else out[:n_rows].copy(),
            layout=layout,
            events=events,
            dropped_events=int(istate[_I_DROPPED]),
            extremes=state.extremes,
            status=int(istate[_I_STATUS]),
            stop_time=None if stop_step is None else stop_step * grid.step,
            grid=grid,
            wall_time=wall,
            final_state=X.copy(),
            final_controller_state=(X[ixc : ixc + nxc] if self.continuous else state.xc).copy(),
        )


def _noise_rows(stream, first: int, n: int, slot: int = 0) -> np.ndarray:
    """``stream.rows(first, n)``, composed by the compiled :func:`noise_rows` where the
    chain has bias or drift (the same numbers; measured on the comfort controller's 44
    channels at 10 kHz: 240 → ~40 ns per sample); ``slot``: see :meth:`NoiseStream.draw`."""
    args = stream.draw(first, n, slot)
    if args is None:
        return stream.rows(first, n)
    noise_rows(*args)
    return args[-1]


def _chunk_plan(n_steps: int, chunk: int) -> list[tuple[int, int, bool]]:
    """(first step, steps, final) of each kernel call of a run of ``n_steps`` steps."""
    plan = []
    k0 = 0
    while True:
        n = min(chunk, n_steps - k0)
        final = k0 + n >= n_steps
        plan.append((k0, n, final))
        if final:
            return plan
        k0 += n


class _Prefetch:
    """The chunk inputs ``make(i)`` of a run, made one chunk ahead on a second thread when
    ``overlap`` (the step kernels release the GIL): while the kernel integrates chunk i,
    the thread makes the inputs of chunk i + 1 (rails, motor forces, sensor noise, sample
    inputs), in order, so the numbers are those made one after the other. Measured on the
    comfort run (realistic sensing, noise, feedforward; 2 cores): the inputs took about
    half of the engine's time.
    """

    def __init__(self, make: Callable[[int], ChunkInputs], n: int, overlap: bool) -> None:
        self.make, self.n = make, n
        self.pool = (
            ThreadPoolExecutor(1, thread_name_prefix="magguide-inputs") if overlap else None
        )
        self.next: Future | None = None

    def __enter__(self) -> _Prefetch:
        if self.pool is not None:
            self.next = self.pool.submit(self.make, 0)
        return self

    def get(self, i: int) -> ChunkInputs:
        """The inputs of chunk i (call with i = 0, 1, … in order); starts those of i + 1."""
        if self.pool is None:
            return self.make(i)
        assert self.next is not None
        inputs = self.next.result()
        self.next = self.pool.submit(self.make, i + 1) if i + 1 < self.n else None
        return inputs

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


def _hold(n_pairs: int, ny: int, sample_time: float) -> LinearController:
    """A digital controller whose state is its output (U = x_c, x_c⁺ = x_c): set from outside."""
    z = np.zeros
    return LinearController(
        np.eye(n_pairs), z((n_pairs, ny)), np.eye(n_pairs), z((n_pairs, ny)),
        z((n_pairs, n_pairs)), sample_time,
    )  # fmt: skip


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
    "SampleInputs",
    "SensorChain",
    "StepGrid",
    "mass_segments",
    "plant_model",
    "stage_times",
    "standstill_inputs",
    "tracking_times",
]
