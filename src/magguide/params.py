"""Typed, validated parameter set of the guided car.

The built-in defaults are the parameter set of ``docs/model.md`` §7 (a plausible test
bench; the paper publishes none). Every section is a frozen pydantic model that rejects
unknown keys; every field states its SI unit in its description. A TOML file overrides any
subset of the defaults (see :func:`load_params`).

Examples
--------
>>> import magguide
>>> p = magguide.default_params()
>>> p.magnet.pole_area
0.001
>>> p.gap.nominal
0.003
>>> q = p.with_overrides({"car": {"mass": 1000.0}})
>>> q.car.mass
1000.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import (
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from .conventions import COORDINATES, OBSERVER_KINDS
from .errors import ArgumentTypeError, ConfigError
from .validation import (
    FrozenModel,
    check_car_point,
    check_path,
    check_type,
    echo,
    one_line,
    read_toml,
)

MU0 = 4e-7 * math.pi
"""Permeability of vacuum [H/m] (the classical value; the 2019 SI value differs by 1e-10)."""

GRAVITY = 9.80665
"""Standard gravity [m/s²]."""


class _Section(FrozenModel):
    """A section: frozen, no unknown keys, finite floats, no bools for numbers
    (:class:`~magguide.validation.FrozenModel`)."""


class MagnetParams(_Section):
    """Hybrid U-core magnet: two poles, two permanent magnets, one series coil."""

    pole_area: float = Field(
        1.0e-3, gt=0, le=1.0, description="pole face area A, per pole [m²], in (0, 1]"
    )
    remanence: float = Field(
        1.25, gt=0, le=2.0, description="remanence B_R at the reference temperature [T]"
    )
    coercivity: float = Field(900e3, gt=0, le=3e6, description="coercivity H_c [A/m]")
    height: float = Field(
        5e-3, gt=0, le=0.1, description="height h_PM of each of the two magnets [m]"
    )
    temperature: float = Field(20.0, ge=-60, le=200, description="magnet temperature [°C]")
    reference_temperature: float = Field(
        20.0, ge=-60, le=200, description="temperature at which B_R is given [°C]"
    )
    remanence_temperature_coefficient: float = Field(
        -1.2e-3,
        ge=-0.01,
        le=0.01,
        description="relative change of B_R per kelvin [1/K] (NdFeB: −0.12 %/K)",
    )

    @property
    def effective_remanence(self) -> float:
        """B_R at :attr:`temperature` [T]."""
        dT = self.temperature - self.reference_temperature
        return self.remanence * (1.0 + self.remanence_temperature_coefficient * dT)

    @model_validator(mode="after")
    def _positive_remanence_at_temperature(self) -> MagnetParams:
        if self.effective_remanence <= 0:
            raise ValueError("magnet.temperature: remanence at this temperature is not positive")
        return self


class CoilParams(_Section):
    """Excitation winding, wound in series over both shanks."""

    turns: int = Field(200, gt=0, le=100_000, description="number of turns N [-]")
    resistance: float = Field(0.32, gt=0, le=1e3, description="coil resistance R [Ω]")


class AmplifierParams(_Section):
    """Power amplifier feeding one coil."""

    voltage_limit: float = Field(48.0, gt=0, le=1e4, description="output voltage limit ±U_max [V]")
    current_limit: float = Field(25.0, gt=0, le=1e4, description="output current limit ±i_max [A]")


class GapParams(_Section):
    """Air gaps between pole faces and rail."""

    nominal: float = Field(
        3e-3, gt=0, lt=50e-3, description="working air gap δ0 [m], in (0, 50 mm)"
    )
    backup: float = Field(
        0.5e-3, gt=0, description="gap at which the backup guides touch [m], in (0, δ0)"
    )
    backup_stiffness: float = Field(
        5e7, gt=0, le=1e12, description="contact stiffness of one backup guide [N/m], ≤ 1e12"
    )
    backup_damping: float = Field(
        2e4, ge=0, le=1e9, description="contact damping of one backup guide [N·s/m], ≤ 1e9"
    )


class CarParams(_Section):
    """Empty car body."""

    mass: float = Field(900.0, gt=0, le=1e6, description="empty car mass [kg]")
    inertia: tuple[float, float, float] | tuple[tuple[float, float, float], ...] = Field(
        (696.0, 735.0, 255.0),
        description="inertia about O [kg·m²]: (Ixx, Iyy, Izz) or a full symmetric 3×3 tensor, "
        "moments up to 1e7",
    )
    center_of_gravity: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0),
        description="empty car's centre of gravity relative to O [m], inside the car "
        "(see geometry)",
    )

    @field_validator("inertia")
    @classmethod
    def _inertia_positive_definite(cls, v: Any) -> Any:
        tensor = _as_tensor(v)
        if tensor.shape != (3, 3):
            raise ValueError("must be three principal moments or a 3×3 tensor [kg·m²]")
        if not np.allclose(tensor, tensor.T):
            raise ValueError("inertia tensor must be symmetric")
        if np.min(np.linalg.eigvalsh(tensor)) <= 0:
            raise ValueError("inertia tensor must be positive definite (all moments > 0 kg·m²)")
        if np.max(np.abs(tensor)) > 1e7:
            raise ValueError("inertia entries must be at most 1e7 kg·m²")
        return v

    @property
    def inertia_tensor(self) -> np.ndarray:
        """Inertia about O as a 3×3 array [kg·m²]."""
        return _as_tensor(self.inertia)


def _as_tensor(v: Any) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape == (3,):
        return np.diag(a)
    return a


class GeometryParams(_Section):
    """Positions of rails, guide packages and floor relative to the car reference point O."""

    rail_half_span: float = Field(0.65, gt=0, le=10, description="rails at y = ±b [m]")
    package_half_height: float = Field(
        1.4, gt=0, le=20, description="guide packages at z = ±h [m]"
    )
    floor_height: float = Field(-1.3, ge=-20, le=20, description="car floor at z [m]")
    car_width: float = Field(1.4, gt=0, le=10, description="inside car width, along x [m]")
    car_depth: float = Field(1.2, gt=0, le=10, description="inside car depth, along y [m]")


class TorsionParams(_Section):
    """Structural torsion φ of the car (top half yaws by γ + φ/2, bottom by γ − φ/2)."""

    stiffness: float = Field(
        1.0e6, gt=0, le=1e10, description="torsion stiffness k_φ [N·m/rad], in (0, 1e10]"
    )
    damping_ratio: float = Field(0.02, ge=0, le=10, description="torsion damping ratio ζ_φ [-]")


"""Coordinate names (as :data:`magguide.model.topology.COORDINATES`, which imports this module)."""


class ComfortControllerParams(_Section):
    """The comfort-first guiding controller (method ``comfort``, see docs/design.md).

    The controller blends a stiff standstill law into a soft travel law as the car's speed
    rises from 0 to ``schedule_speed``; the travel law is designed for the rails and the
    motor ripple at the design ``speed``.
    """

    weight: float = Field(
        10.0,
        gt=0,
        le=1e3,
        description="comfort weight w of the design cost w·J_comfort + J_gap + J_power: larger "
        "trades gap use and coil power for a smoother ride, in (0, 1000]; 10 is the knee of "
        "the trade-off (magguide comfort --tradeoff) [-]",
    )
    speed: float | None = Field(
        None,
        gt=0,
        le=10.0,
        description="design travel speed, in (0, 10]; None: travel.speed [m/s]",
    )
    schedule_speed: float = Field(
        1.0,
        gt=0,
        le=10.0,
        description="speed from which the soft travel law acts alone; below it the stiff "
        "standstill law blends in smoothly, in (0, 10] [m/s]",
    )
    feedforward: bool = Field(
        True, description="feed the motor's normal-force ripple forward from its position [bool]"
    )
    feedforward_amplitude_error: float = Field(
        0.2,
        ge=-1.0,
        le=1.0,
        description="relative amplitude error of the feedforward's ripple model: it predicts "
        "(1 + e)·F_amp, in [-1, 1] [-]",
    )
    feedforward_phase_error: float = Field(
        math.radians(15.0),
        ge=-math.pi,
        le=math.pi,
        description="phase error of the feedforward's ripple model (15° = 0.262) [rad]",
    )
    current_bandwidth: float = Field(
        300.0,
        gt=0,
        le=2000.0,
        description="bandwidth of the inner current loops, in (0, 2000] [Hz]",
    )
    crossover: float = Field(
        0.2,
        gt=0,
        le=5.0,
        description="crossover of the inertial velocity estimate: below it the gaps, above it "
        "the accelerometers, in (0, 5] [Hz]",
    )
    stiffness_error: float = Field(
        0.1,
        ge=0,
        lt=0.5,
        description="relative error of the magnets' negative stiffness the design must "
        "tolerate (the gap loop stays stiffer than the residual), in [0, 0.5) [-]",
    )


MAX_SAMPLE_RATE = 1e7
"""Highest controller sample rate [Hz] (faster, the discrete poles crowd at z = 1 and the
pole placement fails without naming the rate); also the sweeps' and designs' bound."""


class ControllerParams(_Section):
    """Per-DOF state controller and its digital implementation."""

    sample_rate: float = Field(
        10e3, gt=0, le=MAX_SAMPLE_RATE, description="controller sample rate [Hz]"
    )
    method: Literal["paper", "lqr", "poles", "comfort"] = Field(
        "paper", description="design method: paper, lqr, poles or comfort [-]"
    )
    integrator_pole: Literal["mean", "geometric"] | float = Field(
        "mean",
        description="integrator pole of the paper's rule: 'mean' or 'geometric' of the slowest and "
        "fastest stable real part, or an explicit negative real value [rad/s]",
    )
    computation_delay: bool = Field(
        False, description="design with one sample of computation delay [bool]"
    )
    lqr_max_gap_deviation: float = Field(
        0.5e-3, ge=1e-9, le=0.05, description="Bryson: allowed gap deviation [m], in [1e-9, 0.05]"
    )
    lqr_max_gap_integral: float = Field(
        0.5e-4, ge=1e-12, le=1.0, description="Bryson: allowed gap integral [m·s], in [1e-12, 1]"
    )
    lqr_max_velocity: float = Field(
        0.05, ge=1e-9, le=10.0, description="Bryson: allowed velocity [m/s], in [1e-9, 10]"
    )
    lqr_max_current: float = Field(
        10.0, ge=1e-6, le=1e4, description="Bryson: allowed coil current [A], in [1e-6, 1e4]"
    )
    lqr_max_voltage: float = Field(
        24.0, ge=1e-6, le=1e5, description="Bryson: allowed coil voltage [V], in [1e-6, 1e5]"
    )
    lqr_max_current_integral: float = Field(
        1.0,
        gt=0,
        description="Bryson, zero-power design: allowed integral of the coil current [A·s]",
    )
    zero_power: bool = Field(
        False,
        description="zero-power control: integrate the coil current Θ̃ instead of the gap "
        "error, so that the permanent magnets carry static loads and the coil currents go "
        "to zero in steady state [bool]",
    )
    zero_power_design_load: float = Field(
        1000.0,
        ge=0,
        le=1e5,
        description="payload, centred on the floor, that the zero-power design models carry "
        "when no loads are given: a zero-power loop tolerates a lighter car than designed "
        "for, not a heavier one (0: the empty car) [kg], in [0, 1e5]",
    )
    zero_power_min_gap: float = Field(
        1.5e-3,
        gt=0,
        description="zero-power offset limit: the smallest gap a static load may push the car "
        "to without current; beyond it the offset is held and the rest of the load carried "
        "with current [m], in (gap.backup, gap.nominal)",
    )
    comfort: ComfortControllerParams = Field(
        default_factory=ComfortControllerParams,
        description="the comfort controller, table [controller.comfort] [-]",
    )
    poles: dict[str, tuple[float | tuple[float, float], ...]] = Field(
        default_factory=dict,
        description="explicit s-plane poles per coordinate for method 'poles' [rad/s]: "
        "x = [-30, -45, -55, -80], complex as [re, im] pairs (both conjugates)",
    )

    @field_validator("poles")
    @classmethod
    def _pole_table_valid(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key, entries in v.items():
            if key not in COORDINATES:
                raise ValueError(f"unknown coordinate '{key}' (allowed: {', '.join(COORDINATES)})")
            if len(entries) not in (4, 5):
                raise ValueError(
                    f"{key}: {len(entries)} poles given, need 4 (or 5 with a computation delay)"
                )
            for e in entries:
                vals = e if isinstance(e, tuple) else (e,)
                if not all(math.isfinite(x) and abs(x) <= 1e6 for x in vals):
                    raise ValueError(f"{key}: poles must be finite, |s| ≤ 1e6 rad/s")
        return v

    def pole_table(self) -> dict[str, np.ndarray]:
        """``poles`` as complex arrays per coordinate [rad/s]."""
        return {
            k: np.array([complex(*e) if isinstance(e, tuple) else complex(e) for e in v])
            for k, v in self.poles.items()
        }


class PowerParams(_Section):
    """Guide power: what the coils may draw (a ropeless car carries or receives it)."""

    budget: float | None = Field(
        None,
        gt=0,
        description="copper-loss budget Σ R·i² of all coils; a run whose copper power "
        "exceeds it is flagged with a power_budget event; None for no budget [W], > 0",
    )
    holding_window: float = Field(
        0.2,
        gt=0,
        le=60.0,
        description="holding power: mean copper power over this last part of a run [s]",
    )


MILLI_G = GRAVITY * 1e-3
"""One milli-g [m/s²]."""

MICRO_G = GRAVITY * 1e-6
"""One micro-g [m/s²]."""


class AccelerometerParams(_Section):
    """MEMS accelerometers on the car (the comfort controller's inertial sensors).

    Defaults: a low-noise MEMS class of the Analog Devices ADXL354/ADXL355 data sheet
    (noise density 22.5 µg/√Hz typical in x and y, rounded up to 25 µg/√Hz; 20-bit output,
    3.9 µg per LSB at ±2.048 g; output data rate up to 4 kHz with its low-pass corner at a
    quarter of it, 1 kHz). Bias and drift are what remains after the offset is calibrated
    at every stop (engineering assumptions, see docs/model.md). One channel per entry of
    ``points``/``axes``; by default a two-axis (x, y) sensor at each of the four guide
    packages, eight channels.
    """

    noise_density: float = Field(
        25.0 * MICRO_G,
        ge=0,
        le=1.0,
        description="white-noise amplitude density, one-sided (25 µg/√Hz = 2.45e-4) [m/s²/√Hz]",
    )
    bandwidth: float = Field(
        1000.0, gt=0, le=1e5, description="first-order bandwidth of the sensor output [Hz]"
    )
    resolution: float = Field(
        3.9 * MICRO_G, ge=0, le=1.0, description="quantisation step (one LSB) [m/s²]"
    )
    bias: float = Field(
        0.1 * MILLI_G,
        ge=0,
        le=1.0,
        description="rms of each channel's constant residual bias after calibration [m/s²]",
    )
    bias_drift: float = Field(
        5.0 * MICRO_G,
        ge=0,
        le=1.0,
        description="bias drift: random walk, rms change after 1 s (5 µg/√s) [m/s²/√s]",
    )
    points: tuple[tuple[float, float, float], ...] | None = Field(
        None,
        description="mounting point of each channel relative to O; None: the four guide "
        "packages (0, ±b, ±h), each with an x and a y channel [m]",
    )
    axes: tuple[tuple[float, float, float], ...] | None = Field(
        None,
        description="horizontal unit sensing axis of each channel (in the car's frame); "
        "None: x and y at every default point [-]",
    )

    @field_validator("axes")
    @classmethod
    def _horizontal_unit_axes(cls, v: Any) -> Any:
        if v is None:
            return v
        for i, a in enumerate(v):
            if abs(a[2]) > 1e-9 or not math.isclose(math.hypot(a[0], a[1]), 1.0, abs_tol=1e-6):
                raise ValueError(
                    f"axes[{i}] = {tuple(a)}: must be a horizontal unit vector (z = 0, length 1)"
                )
        return v

    @model_validator(mode="after")
    def _points_match_axes(self) -> AccelerometerParams:
        if (self.points is None) != (self.axes is None):
            raise ValueError("points and axes: give both (one axis per point) or neither")
        if self.points is not None and len(self.points) != len(self.axes or ()):
            raise ValueError(
                f"points and axes: {len(self.points)} points but {len(self.axes or ())} axes "
                "(one axis per channel)"
            )
        if self.points is not None and len(self.points) == 0:
            raise ValueError("points: give at least one channel [m]")
        return self


class SensorParams(_Section):
    """Gap and current sensors (used by the realistic-sensing controller) and the
    accelerometers (``[sensors.accelerometers]``, used by the comfort controller)."""

    gap_noise_rms: float = Field(
        2e-6, ge=0, le=1e-3, description="gap sensor noise, rms [m], in [0, 1e-3]"
    )
    gap_bandwidth: float = Field(
        5e3, gt=0, le=1e7, description="gap sensor bandwidth (first order) [Hz], in (0, 1e7]"
    )
    gap_resolution: float = Field(
        0.1e-6, ge=0, le=1e-3, description="gap sensor quantisation step [m], in [0, 1e-3]"
    )
    current_noise_rms: float = Field(
        0.01, ge=0, le=100.0, description="current sensor noise, rms [A], in [0, 100]"
    )
    current_resolution: float = Field(
        1e-3, ge=0, le=100.0, description="current sensor quantisation step [A], in [0, 100]"
    )
    accelerometers: AccelerometerParams = Field(
        default_factory=AccelerometerParams,
        description="MEMS accelerometers, table [sensors.accelerometers] [-]",
    )


class ObserverParams(_Section):
    """Per-DOF state observers of the realistic-sensing controller (see :mod:`magguide.control.observer`)."""

    kind: Literal[OBSERVER_KINDS] = Field(
        "kalman", description="observer: steady-state Kalman filter or Luenberger [-]"
    )
    pole_factor: float = Field(
        3.0,
        gt=1.0,
        le=100.0,
        description="Luenberger: observer poles = factor × the controller's three fastest "
        "s-plane poles, in (1, 100] [-]",
    )
    force_noise_density: float = Field(
        10.0,
        gt=0,
        le=1e5,
        description="Kalman process noise: white force on each pair's line of action, "
        "one-sided amplitude spectral density [N/√Hz]",
    )
    voltage_noise_density: float = Field(
        0.1,
        ge=0,
        le=1e3,
        description="Kalman process noise: white voltage error of each coil's amplifier, "
        "one-sided amplitude spectral density [V/√Hz]",
    )


class SimulationParams(_Section):
    """Numerical settings of the simulation engine."""

    step: float = Field(
        1e-4,
        ge=1e-7,
        le=1e-3,
        description="largest fixed integration step; the engine uses T/n_sub <= step, T the "
        "controller sample period [s], in [1e-7, 1e-3]",
    )
    seed: int = Field(0, ge=0, description="seed of all random processes [-]")
    output_rate: float = Field(
        2000.0,
        ge=1e-3,
        le=1e6,
        description="rate of the simulation's output samples [Hz], in [1e-3, 1e6]",
    )
    integrator: Literal["rk3", "heun"] = Field(
        "rk3",
        description="fixed-step method: 'rk3' (Kutta's third order, three right-hand sides a "
        "step; gaps within 1e-9 m of a tight solve_ivp on the paper's load cases) or 'heun' "
        "(second order, two: about 25 % faster, within 2e-8 m) [-]",
    )


class TravelParams(_Section):
    """Jerk-limited run of the car along the shaft (see :mod:`magguide.ride.travel`)."""

    speed: float = Field(4.0, gt=0, le=10.0, description="rated speed v_max, in (0, 10] [m/s]")
    acceleration: float = Field(
        1.0, gt=0, le=5.0, description="rated acceleration a_max, in (0, 5] [m/s²]"
    )
    jerk: float = Field(1.5, gt=0, le=50.0, description="rated jerk j_max, in (0, 50] [m/s³]")
    height: float = Field(60.0, gt=0, le=500.0, description="travel height, in (0, 500] [m]")
    start: float = Field(
        0.0, ge=-1000.0, le=1000.0, description="shaft height z of O at the start [m]"
    )
    direction: Literal[1, -1] = Field(1, description="+1 travels up (+z), -1 down [-]")
    dwell: float = Field(
        0.5, ge=0, le=60.0, description="standstill before the start and after the stop [s]"
    )


class RailParams(_Section):
    """Guide-rail irregularities (see :mod:`magguide.ride.rails`)."""

    straightness_amplitude: float = Field(
        0.3e-3, ge=0, le=5e-3, description="peak random straightness of each blade [m]"
    )
    wavelength_min: float = Field(
        1.0, gt=0, le=100.0, description="shortest straightness wavelength [m]"
    )
    wavelength_max: float = Field(
        10.0, gt=0, le=1000.0, description="longest straightness wavelength [m]"
    )
    psd_exponent: float = Field(
        0.0,
        ge=0,
        le=4.0,
        description="straightness PSD ∝ (1/wavelength)^-p inside the band; 0 is flat [-]",
    )
    thickness_amplitude: float = Field(
        0.02e-3, ge=0, le=1e-3, description="peak blade-thickness variation (x faces) [m]"
    )
    joint_spacing: float = Field(5.0, gt=0, le=100.0, description="rail length between joints [m]")
    joint_offset: float = Field(
        0.0, ge=-1e4, le=1e4, description="shaft height z of one rail joint [m], in ±1e4"
    )
    joint_step: float = Field(
        0.1e-3, ge=0, le=10e-3, description="size of the step at each rail joint [m]"
    )
    joint_transition: float = Field(
        0.04, gt=0, le=1.0, description="length over which a joint step is passed [m]"
    )
    gauge_amplitude: float = Field(
        0.5e-3, ge=0, le=5e-3, description="peak variation of the rail gauge (tip to tip) [m]"
    )
    gauge_wavelength_min: float = Field(
        20.0, gt=0, le=1000.0, description="shortest gauge-variation wavelength [m]"
    )
    gauge_wavelength_max: float = Field(
        100.0, gt=0, le=5000.0, description="longest gauge-variation wavelength [m]"
    )
    tolerance: float = Field(
        0.6e-3, gt=0, le=10e-3, description="installation tolerance: peak-to-peak per length [m]"
    )
    tolerance_length: float = Field(
        5.0, gt=0, le=100.0, description="length over which the tolerance applies [m]"
    )
    enforce_tolerance: bool = Field(
        True, description="scale random straightness down until every face is in tolerance [bool]"
    )
    grid_step: float = Field(
        0.02, gt=0, le=0.5, description="sample spacing of the generated profiles [m]"
    )
    csv: str | None = Field(
        None, description="CSV file of measured face profiles; replaces the random rails [path]"
    )
    seed: int | None = Field(
        None, ge=0, description="seed of the random rails; None uses simulation.seed [-]"
    )

    @model_validator(mode="after")
    def _bands_ordered(self) -> RailParams:
        if not self.wavelength_min < self.wavelength_max:
            raise ValueError("wavelength_min must be below wavelength_max [m]")
        if not self.gauge_wavelength_min < self.gauge_wavelength_max:
            raise ValueError("gauge_wavelength_min must be below gauge_wavelength_max [m]")
        if self.grid_step > self.wavelength_min / 10:
            raise ValueError("grid_step must be at most wavelength_min/10 [m]")
        return self


class MotorParams(_Section):
    """Normal force of the linear motors (see :mod:`magguide.ride.motor`)."""

    normal_force_amplitude: float = Field(
        100.0, ge=0, le=1e4, description="amplitude of each motor's normal-force ripple [N]"
    )
    normal_force_mean: float = Field(
        0.0, ge=-1e4, le=1e4, description="mean normal force of each motor, + towards its wall [N]"
    )
    pole_pitch: float = Field(
        0.1, gt=0, le=2.0, description="pole pitch τ = wavelength of the ripple [m]"
    )
    mounting_points: tuple[tuple[float, float, float], ...] | None = Field(
        None,
        description="force points on the car relative to O, inside the car; "
        "None: (±car_width/2, 0, 0) [m]",
    )
    phases: tuple[float, ...] | None = Field(
        None, description="ripple phase of each motor, |phase| ≤ 1e3; None: (0, π/2) [rad]"
    )

    @model_validator(mode="after")
    def _points_and_phases(self) -> MotorParams:
        if self.mounting_points is not None:
            if len(self.mounting_points) == 0:
                raise ValueError("mounting_points: give at least one point [m]")
            if any(p[0] == 0.0 for p in self.mounting_points):
                raise ValueError("mounting_points: x must be nonzero (wall side) [m]")
        if self.phases is not None and self.mounting_points is not None:
            if len(self.phases) != len(self.mounting_points):
                raise ValueError("phases: one phase per mounting point [rad]")
        if self.phases is not None and any(abs(v) > 1e3 for v in self.phases):
            raise ValueError("phases: each phase must lie within ±1e3 rad")
        return self


class RollerGuideParams(_Section):
    """Conventional roller-guide shoes of the baseline (see :mod:`magguide.ride.rollerguide`)."""

    side_stiffness: float = Field(
        1.0e5, gt=0, le=1e8, description="stiffness of one side roller (x, per blade face) [N/m]"
    )
    side_damping: float = Field(
        1.0e3, ge=0, le=1e6, description="damping of one side roller [N·s/m]"
    )
    tip_stiffness: float = Field(
        1.0e5, gt=0, le=1e8, description="stiffness of one tip roller (y) [N/m]"
    )
    tip_damping: float = Field(
        1.0e3, ge=0, le=1e6, description="damping of one tip roller [N·s/m]"
    )
    preload: float = Field(
        300.0, ge=0, le=1e5, description="preload of each roller against its face [N]"
    )
    sample_rate: float = Field(
        2000.0, ge=500.0, le=1e5, description="output sample rate of the simulation [Hz]"
    )


class ComfortParams(_Section):
    """Ride-comfort evaluation (see :mod:`magguide.ride.comfort`)."""

    passenger_point: tuple[float, float, float] | None = Field(
        None,
        description="where accelerations are taken, inside the car; None: floor centre "
        "(0, 0, floor) [m]",
    )
    jerk_lowpass: float = Field(
        10.0, gt=0, le=200.0, description="low-pass before differentiating for jerk [Hz]"
    )


class Params(_Section):
    """The complete parameter set. Sections: magnet, coil, amplifier, gap, car, geometry,
    torsion, controller, power, sensors, observer, simulation, travel, rails, motor,
    roller_guides, comfort.

    Parameters
    ----------
    magnet, coil, amplifier, gap, car, geometry, torsion, controller, power, sensors, observer, simulation, travel, rails, motor, roller_guides, comfort : section models
        Each a frozen pydantic model whose fields carry their units and allowed ranges
        (``magguide params`` prints them).

    Examples
    --------
    >>> from magguide import default_params
    >>> p = default_params()
    >>> p.car.mass, p.gap.nominal
    (900.0, 0.003)
    >>> p.with_overrides({"car": {"mass": 1000.0}}).car.mass
    1000.0
    """

    magnet: MagnetParams = MagnetParams()
    coil: CoilParams = CoilParams()
    amplifier: AmplifierParams = AmplifierParams()
    gap: GapParams = GapParams()
    car: CarParams = CarParams()
    geometry: GeometryParams = GeometryParams()
    torsion: TorsionParams = TorsionParams()
    controller: ControllerParams = ControllerParams()
    power: PowerParams = PowerParams()
    sensors: SensorParams = SensorParams()
    observer: ObserverParams = ObserverParams()
    simulation: SimulationParams = SimulationParams()
    travel: TravelParams = TravelParams()
    rails: RailParams = RailParams()
    motor: MotorParams = MotorParams()
    roller_guides: RollerGuideParams = RollerGuideParams()
    comfort: ComfortParams = ComfortParams()

    @model_validator(mode="after")
    def _backup_below_nominal(self) -> Params:
        if not self.gap.backup < self.gap.nominal:
            raise ValueError(
                f"gap.backup = {self.gap.backup:g} m must be below gap.nominal = {self.gap.nominal:g} m"
            )
        lo, hi = self.gap.backup, self.gap.nominal
        if not lo < self.controller.zero_power_min_gap < hi:
            raise ValueError(
                f"controller.zero_power_min_gap = {self.controller.zero_power_min_gap:g} m must "
                f"lie between gap.backup = {lo:g} m and gap.nominal = {hi:g} m"
            )
        return self

    @model_validator(mode="after")
    def _points_on_the_car(self) -> Params:
        g = self.geometry
        check_car_point(self.car.center_of_gravity, g, "car.center_of_gravity")
        if self.comfort.passenger_point is not None:
            check_car_point(self.comfort.passenger_point, g, "comfort.passenger_point")
        for i, point in enumerate(self.motor.mounting_points or ()):
            check_car_point(point, g, f"motor.mounting_points[{i}]")
        return self

    @model_validator(mode="after")
    def _accelerometers_on_the_car(self) -> Params:
        points = self.sensors.accelerometers.points
        g = self.geometry
        box = (g.car_width / 2, g.rail_half_span, g.package_half_height)
        for i, r in enumerate(points or ()):
            if any(abs(r[k]) > box[k] * (1 + 1e-9) for k in range(3)):
                raise ValueError(
                    f"sensors.accelerometers.points[{i}] = {tuple(r)}: off the car; mounting "
                    f"points lie within |x| <= {box[0]:g}, |y| <= {box[1]:g}, "
                    f"|z| <= {box[2]:g} m (car width, rails, guide packages)"
                )
        return self

    def with_overrides(self, overrides: dict[str, Any]) -> Params:
        """Return a copy with the nested ``{section: {key: value}}`` overrides applied.

        Raises
        ------
        ConfigError
            If a key is unknown or a value is invalid.
        """
        check_type(overrides, dict, "overrides", "a dict of sections {section: {key: value}}")
        fast = self._with_section_values(overrides)
        if fast is not None:
            return fast
        merged = _deep_merge(self.model_dump(), overrides)
        return params_from_dict(merged)

    def _with_section_values(self, overrides: dict[str, Any]) -> Params | None:
        """:meth:`with_overrides` validating only the sections it changes, or ``None``.

        Each overridden section is validated from its values with the new ones (as the full
        path does), the others are kept as they are (they were validated), and the whole
        set's own checks run on the result: the same frozen Params, without dumping and
        validating all sixteen sections again (measured: 0.54 → 0.12 ms per sweep case
        varying one magnet value). ``None`` for anything but flat ``{section: {key:
        value}}`` of known sections, and when any check fails: the full path then raises
        with its message.
        """
        fields = type(self).model_fields
        sections: dict[str, Any] = dict(self.__dict__)
        try:
            for name, values in overrides.items():
                if name not in fields or not isinstance(values, dict):
                    return None
                if any(isinstance(v, dict) for v in values.values()):
                    return None  # a nested table: deep-merged by the full path
                section = getattr(self, name)
                sections[name] = type(section).model_validate({**section.model_dump(), **values})
            return type(self).model_validate(sections)
        except (ValidationError, ValueError, TypeError):
            return None

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict of all values (SI units), suitable for JSON or TOML."""
        return self.model_dump(mode="json")


def _deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def frozen(value: Any) -> Any:
    """A hashable stand-in for a value with nested dicts, lists or arrays (cache keys).

    Examples
    --------
    >>> frozen({"b": [1, 2], "a": 0})
    (('a', 0), ('b', (1, 2)))
    """
    if isinstance(value, Mapping):
        return tuple(sorted((str(k), frozen(v)) for k, v in value.items()))
    if isinstance(value, list | tuple | np.ndarray):
        return tuple(frozen(v) for v in value)
    return value


def section_key(params: Params, sections: Sequence[str] | None = None) -> tuple:
    """A hashable key of the named parameter sections (all of them by default), for caches
    of what depends on them.

    Examples
    --------
    >>> section_key(default_params(), ("coil",)) == section_key(Params(), ("coil",))
    True
    """
    key = []
    for name in Params.model_fields if sections is None else sections:
        section = getattr(params, name)
        try:
            hash(section)
        except TypeError:  # a section holding a dict (controller.poles)
            section = (name, frozen(section.model_dump()))
        key.append(section)
    return tuple(key)


def default_params() -> Params:
    """The built-in default parameter set of docs/model.md §7.

    Returns
    -------
    Params
        The frozen, validated defaults: the same (immutable) object every time (a tree
        takes ~0.2 ms to build, and caches of what depends on it see it at once).

    Examples
    --------
    >>> default_params().coil.turns
    200
    >>> default_params() is default_params()
    True
    """
    return _default_params_once()


@lru_cache(maxsize=1)
def _default_params_once() -> Params:
    return Params()


def as_params(value: Any, name: str = "params") -> Params:
    """``value`` if it is a :class:`Params`, the defaults for ``None``.

    Raises
    ------
    ArgumentTypeError
        For anything else (one line; a dict is pointed to :func:`params_from_dict`).

    Examples
    --------
    >>> as_params("x")
    Traceback (most recent call last):
    ...
    magguide.errors.ArgumentTypeError: params = 'x': must be a magguide Params (load_params, default_params), got str
    """
    if value is None:
        return default_params()
    if isinstance(value, Params):
        return value
    hint = "; for a dict use magguide.params.params_from_dict" if isinstance(value, dict) else ""
    raise ArgumentTypeError(
        f"{name} = {echo(value)}: must be a magguide Params (load_params, default_params), "
        f"got {type(value).__name__}{hint}"
    )


def params_from_dict(data: dict[str, Any]) -> Params:
    """Validate a nested dict into :class:`Params`, defaults filling what is missing.

    Raises
    ------
    ConfigError
        One line naming the first offending field and what is allowed.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"parameters must be a table of sections, got {type(data).__name__}")
    try:
        return Params.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_one_line(exc)) from None


def load_params(path: str | Path | None = None) -> Params:
    """Load a TOML configuration over the defaults; ``None`` returns the defaults.

    Only the parameter sections are read; a TOML file may also carry other top-level
    tables (for example a ``[scenario]``) which this function ignores.

    Parameters
    ----------
    path : str or Path, optional
        TOML file overriding any subset of the defaults.

    Returns
    -------
    Params
        The validated, frozen parameter set.

    Raises
    ------
    ConfigError
        If the file is missing, is not valid TOML, or holds an unknown key or invalid value.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> cfg = pathlib.Path(tempfile.mkdtemp()) / "heavy.toml"
    >>> _ = cfg.write_text("[car]\\nmass = 1000.0\\n")
    >>> load_params(cfg).car.mass
    1000.0
    """
    if path is None:
        return default_params()
    path = check_path(path, "load_params(path)")
    data = read_toml(path)
    sections = {k: v for k, v in data.items() if k in Params.model_fields}
    unknown = [k for k in data if k not in Params.model_fields and k not in _FOREIGN_TABLES]
    if unknown:
        allowed = ", ".join(Params.model_fields)
        raise ConfigError(f"{path}: unknown section '{unknown[0]}' (allowed: {allowed})")
    return params_from_dict(sections)


_FOREIGN_TABLES = {"scenario", "sweep", "report"}
"""Top-level tables that other parts of MagGuide read from the same file."""


def _one_line(exc: ValidationError) -> str:
    return one_line(exc, Params)
