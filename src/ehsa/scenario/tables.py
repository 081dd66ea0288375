"""The tables of a scenario file, each key with its symbol, unit and allowed range."""

import math
from dataclasses import dataclass
from typing import Literal

from pydantic import field_validator, model_validator

from .._table import Table, key
from ..blocks import CONTROLLERS, END_STOPS, FLUIDS, FRICTION_LAWS, SPOOL_DYNAMICS, VALVE_CHARACTERISTICS

FrictionModel = Literal[tuple(FRICTION_LAWS)]
SpoolDynamics = Literal[tuple(SPOOL_DYNAMICS)]
ControllerKind = Literal[tuple(CONTROLLERS)]
ValveCharacteristic = Literal[tuple(VALVE_CHARACTERISTICS)]
Fluid = Literal[tuple(FLUIDS)]
EndStopsKind = Literal[tuple(END_STOPS)]

#: The most steps a run may have: step indices stay exact in a float64 (2⁵³).
MAX_STEPS = 2.0**53


@dataclass(frozen=True)
class SolverMethod:
    """A solver method, one record each (``solver.method``; :data:`SOLVER_METHODS`):
    its ``name``, its ``meaning``, and what it supports. ``kernel``: the name of its id
    in :mod:`ehsa.core.stepping` where it steps the grid ``t[i] = i·dt`` in the
    compiled loop ("" for none); ``in_step_events``: the servo's coupled loop by a
    second-order scheme with the friction's rests and breakaways located inside the step
    (the friction laws' event forms, an ideal loop, a filtered derivative, the stability
    bound of its amplification matrix); ``exact``: the event-located solution of the
    blocks whose records are exact (an ideal loop, no step error); ``on_bench``: the
    friction bench (``kind = "mechanism"``) runs it too."""

    name: str
    meaning: str
    kernel: str = ""
    in_step_events: bool = False
    exact: bool = False
    on_bench: bool = True

    @property
    def stepped(self) -> bool:
        """Whether it steps the grid in the compiled loop: records, batches, the stepper,
        the FMU and the explorer run it."""
        return bool(self.kernel)


#: The solver methods, by name.
SOLVER_METHODS = {
    method.name: method
    for method in (
        SolverMethod("fixed-step", "the reference stepping", kernel="METHOD_REFERENCE"),
        SolverMethod(
            "trapezoidal",
            "a second-order stepping with the friction events located inside the step",
            kernel="METHOD_TRAPEZOIDAL",
            in_step_events=True,
            on_bench=False,
        ),
        SolverMethod("event", "the event-located exact solution", exact=True),
    )
}
#: The methods that step the grid in the compiled loop, by name.
STEPPED_METHODS = tuple(name for name, method in SOLVER_METHODS.items() if method.stepped)


def _choice(methods: list[SolverMethod]) -> str:
    """The methods' meanings as one description: "a, b, or c"."""
    *others, last = [m.meaning for m in methods]
    return f"{', '.join(others)}, or {last}" if others else last


_BENCH_METHODS = [m for m in SOLVER_METHODS.values() if m.on_bench]


class Solver(Table):
    """The grid ``t[i] = i·dt``, ``i = 0 … round(duration/dt)``, and the method."""

    dt: float = key("integration step", "dt", "s", gt=0, allowed="> 0 and below the stability limit")
    duration: float = key("simulated time", unit="s", gt=0)
    output_dt: float = key("trace sampling interval", unit="s", gt=0, allowed="a whole multiple of dt")
    method: Literal[tuple(m.name for m in _BENCH_METHODS)] = key(_choice(_BENCH_METHODS))

    @property
    def chosen(self) -> SolverMethod:
        """The record of :attr:`method`."""
        return SOLVER_METHODS[self.method]

    @property
    def steps(self) -> int:
        """``N = round(duration/dt)``."""
        return round(self.duration / self.dt)

    @property
    def output_every(self) -> int:
        """``k = output_dt/dt``: traces keep every k-th step (and always the last; a
        ``k`` beyond ``N`` keeps the first and the last, as ``N`` does)."""
        return min(round(self.output_dt / self.dt), self.steps)

    @model_validator(mode="after")
    def _grid(self):
        ratio = self.duration / self.dt
        if not ratio < MAX_STEPS:
            raise ValueError(
                f"solver.duration = {self.duration!r}: with solver.dt = {self.dt!r} it makes "
                f"{ratio:.4g} steps, more than the {MAX_STEPS:.4g} a run can count; lower "
                "solver.duration or raise solver.dt"
            )
        if self.steps < 1:
            raise ValueError(
                f"solver.duration = {self.duration!r}: must hold at least one step "
                f"(≥ solver.dt / 2 = {self.dt / 2:.4g} s)"
            )
        k = self.output_dt / self.dt
        if not (
            k < MAX_STEPS and round(k) >= 1 and math.isclose(round(k) * self.dt, self.output_dt, rel_tol=1e-9)
        ):
            raise ValueError(
                f"solver.output_dt = {self.output_dt!r}: must be a whole multiple of solver.dt = {self.dt!r}"
            )
        return self


class ServoSolver(Solver):
    """The servomechanism's solver table: the grid, the method and the initial state."""

    method: Literal[tuple(SOLVER_METHODS)] = key(_choice(list(SOLVER_METHODS.values())))

    initial_state: Literal["given", "trim"] = key(
        "start from the initial_* keys, or in equilibrium under the command and load at t = 0"
    )


class Controller(Table):
    """Position control (:data:`ehsa.blocks.CONTROLLERS`), saturated to ``±CorMax``."""

    kind: ControllerKind = key("control law")
    proportional_gain: float = key("proportional gain", "GAP", "A/m", ge=0)
    integral_gain: float = key("integral gain (pi, pid)", "GI", "A/(m·s)", ge=0)
    derivative_gain: float = key("derivative gain (pd, pid)", "GD", "A·s/m", ge=0)
    derivative_filter_time: float = key("derivative filter time constant (pd, pid)", "TF", "s", ge=0)
    speed_gain: float = key("speed-loop gain (p-speed)", "GDJ", "A·s/m", ge=0)
    current_limit: float = key("current saturation", "CorMax", "A", gt=0)
    sample_time: float = key(
        "sample period of a digital controller; 0: every step",
        unit="s",
        ge=0,
        allowed="≥ 0, a whole multiple of dt",
    )
    delay: float = key("computation delay", unit="s", ge=0, allowed="≥ 0, a whole multiple of dt")


class Sensor(Table):
    """The position sensor the controller reads: delay, noise (seeded), quantisation."""

    noise: float = key("standard deviation of white noise", unit="m", ge=0)
    seed: int = key("seed of the noise generator", unit="-", ge=0)
    quantum: float = key("resolution; 0: none", unit="m", ge=0)
    delay: float = key("delay of the reading", unit="s", ge=0, allowed="≥ 0, a whole multiple of dt")


class Degradation(Table):
    """Wear and faults for health monitoring, each acting on the parameters it degrades
    (all 0 for a healthy servo; see ``Scenario.effective``)."""

    friction_growth: float = key("FSJ and FDJ grow by this fraction (seal wear)", unit="-", gt=-1)
    static_friction_growth: float = key(
        "FSJ alone grows by this fraction (seal swell, stiction)", unit="-", gt=-1
    )
    dynamic_friction_growth: float = key("FDJ alone grows by this fraction (seal wear)", unit="-", gt=-1)
    viscous_growth: float = key("CJ grows by this fraction (oil, seals)", unit="-", gt=-1)
    piston_leakage: float = key(
        "leakage across the piston added (seal wear): CL grows by it", unit="m³/(s·Pa)", ge=0
    )
    torque_motor_loss: float = key("GM falls by this fraction (magnet or coil)", unit="-", ge=0, lt=1)
    spool_slowdown: float = key(
        "the spool's time constant TS grows by this fraction (ωS falls by it: silting, a tired pilot stage)",
        unit="-",
        ge=0,
    )
    dead_band: float = key("torque-motor dead band added: the threshold grows by it", unit="A", ge=0)
    spool_leakage: float = key(
        "spool–sleeve leakage added at null (wear): the pressure gain falls", unit="m³/(s·Pa)", ge=0
    )
    flow_gain_loss: float = key(
        "GQ (orifice: the rated flow) falls by this fraction (contamination)", unit="-", ge=0, lt=1
    )
    supply_pressure_drop: float = key(
        "PS falls by this fraction; the valve's gains follow √PS", unit="-", ge=0, lt=1
    )
    backlash: float = key("play added to the transducer's linkage (wear)", unit="m", ge=0)


class Servovalve(Table):
    """Two-stage flapper-nozzle servovalve: torque motor, spool and linearised flow."""

    dynamics: SpoolDynamics = key("spool dynamics")
    torque_motor_gain: float = key("torque-motor gain", "GM", "N/A", gt=0)
    feedback_spring: float = key("feedback spring stiffness", "KFS", "N/m", gt=0)
    time_constant: float = key(
        "spool time constant (first-order)", "TS", "s", gt=0, allowed="> 0; dt < 2·TS for a first-order spool"
    )
    natural_frequency: float = key("spool natural frequency (second-order)", "ωS", "rad/s", gt=0)
    damping_ratio: float = key("spool damping ratio (second-order)", "ζS", "-", ge=0)
    spool_limit: float = key("spool end stop", "XSM", "m", gt=0)
    pressure_gain: float = key("pressure gain (linear characteristic)", "GP", "Pa/m", gt=0)
    flow_gain: float = key("flow gain (linear characteristic)", "GQ", "m²/s", gt=0)
    supply_pressure: float = key("supply pressure", "PS", "Pa", gt=0)
    characteristic: ValveCharacteristic = key("pressure–flow characteristic")
    return_pressure: float = key(
        "return pressure (orifice, compressible)", "PR", "Pa", ge=0, allowed="≥ 0, below supply_pressure"
    )
    rated_flow: float = key("flow at full opening and the rated drop (orifice)", "Qr", "m³/s", gt=0)
    rated_pressure_drop: float = key(
        "pressure drop across the valve at the rated flow (orifice)", "Δpr", "Pa", gt=0
    )
    null_leakage: float = key("laminar leakage at null (orifice)", "CN", "m³/(s·Pa)", gt=0)
    threshold: float = key("torque-motor dead band", unit="A", ge=0)
    hysteresis: float = key("torque-motor hysteresis width", unit="A", ge=0)
    initial_position: float = key("spool position at t = 0", "XS", "m", allowed="within ±spool_limit")

    @model_validator(mode="after")
    def _spool_inside(self):
        if abs(self.initial_position) > self.spool_limit:
            raise ValueError(
                f"servovalve.initial_position = {self.initial_position!r}: must lie within "
                f"±servovalve.spool_limit = {self.spool_limit!r}"
            )
        return self

    @property
    def orifice_coefficient(self) -> float:
        """``KV = Qr/(XSM·√(Δpr/2))`` [m²/(s·√Pa)]: each edge drops half the rated drop."""
        return self.rated_flow / self.spool_limit / math.sqrt(self.rated_pressure_drop) * math.sqrt(2)

    @property
    def null_gains(self) -> tuple[float, float]:
        """``(GP, GQ)`` at null [Pa/m, m²/s] of its characteristic
        (:meth:`ehsa.blocks.Characteristic.null_gains`)."""
        return VALVE_CHARACTERISTICS[self.characteristic].null_gains(self)


class Actuator(Table):
    """Symmetric double-acting jack with inelastic end stops."""

    piston_area: float = key("piston area", "AJ", "m²", gt=0)
    mass: float = key("moving mass", "MJ", "kg", gt=0)
    viscous_coefficient: float = key("viscous coefficient", "CJ", "N·s/m", ge=0)
    leakage_coefficient: float = key("leakage across the piston", "CL", "m³/(s·Pa)", ge=0)
    aerodynamic_stiffness: float = key(
        "aerodynamic spring: the load grows by KA·XJ", "KA", "N/m", allowed="any"
    )
    stroke_limit: float = key("end-stop position", "XJM", "m", gt=0)
    end_stops: EndStopsKind = key("end-stop model")
    stop_stiffness: float = key("end-stop stiffness (elastic)", "KS", "N/m", gt=0)
    stop_damping: float = key("end-stop damping (elastic)", "CS", "N·s/m", ge=0)
    transducer_play: float = key(
        "play of the linkage from the jack to its position transducer (backlash)", "BL", "m", ge=0
    )
    fluid: Fluid = key("rigid fluid, or compressible chambers")
    bulk_modulus: float = key("bulk modulus (compressible)", "β", "Pa", gt=0)
    chamber_volume: float = key(
        "each chamber with its lines, jack centred (compressible)", "V0", "m³", gt=0, allowed="> AJ·XJM"
    )
    initial_position: float = key("jack position at t = 0", "XJ", "m", allowed="within ±stroke_limit")
    initial_velocity: float = key("jack velocity at t = 0", "DXJ", "m/s", allowed="any")

    @model_validator(mode="after")
    def _jack_inside(self):
        if abs(self.initial_position) > self.stroke_limit:
            raise ValueError(
                f"actuator.initial_position = {self.initial_position!r}: must lie within "
                f"±actuator.stroke_limit = {self.stroke_limit!r}"
            )
        return self

    def hydraulic_stiffness(self) -> float:
        """``Kh = β·AJ²·(1/V1 + 1/V2)`` [N/m] at the end of the stroke, where it peaks."""
        swept = self.piston_area * self.stroke_limit
        return (
            self.bulk_modulus
            * self.piston_area
            * self.piston_area
            * (1 / (self.chamber_volume - swept) + 1 / (self.chamber_volume + swept))
        )


class Mechanism(Table):
    """The friction test bench: a mass on a belt, a spring to an anchor, a damper."""

    mass: float = key("mass", "m", "kg", gt=0)
    stiffness: float = key("spring stiffness", "k", "N/m", ge=0)
    damping: float = key("damper to ground", "c", "N·s/m", ge=0)
    anchor_velocity: float = key("speed of the spring's far end", unit="m/s", allowed="any")
    belt_velocity: float = key("speed of the belt under the mass", unit="m/s", allowed="any")
    initial_position: float = key("position at t = 0", "x", "m", allowed="any")
    initial_velocity: float = key("velocity at t = 0", "v", "m/s", allowed="any")


class Friction(Table):
    """Dry friction; the laws are in :data:`ehsa.blocks.FRICTION_LAWS`."""

    model: FrictionModel = key("friction law")
    static_force: float = key("static friction force", "FSJ", "N", ge=0, allowed="≥ dynamic_force")
    dynamic_force: float = key("dynamic (sliding) friction force", "FDJ", "N", ge=0)
    viscous_gain: float = key("viscous gain (hyperviscous)", "CHV", "N·s/m", gt=0)
    opposing_efficiency: float = key(
        "efficiency where the load opposes the motion (load-sensitive)", "ηopp", "-", gt=0, le=1
    )
    aiding_efficiency: float = key(
        "efficiency where the load aids it (load-sensitive); ≤ 0: irreversible", "ηaid", "-", ge=-1, le=1
    )
    velocity_threshold: float | Literal["auto"] = key(
        "stick band (Karnopp); 'auto': dt·(FSJ + FDJ)/(2·MJ)", "DV", "m/s", allowed="> 0 or 'auto'"
    )
    stribeck_velocity: float = key("Stribeck velocity (Stribeck, LuGre)", "VS", "m/s", gt=0)
    sigma0: float = key("bristle stiffness (LuGre, Dahl)", "σ0", "N/m", gt=0)
    sigma1: float = key("bristle damping (LuGre)", "σ1", "N·s/m", ge=0)
    dahl_exponent: float = key("Dahl's exponent", "α", "-", gt=0)

    @field_validator("velocity_threshold", mode="before")
    @classmethod
    def _auto_or_positive(cls, value):
        if value == "auto":
            return value
        if isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < math.inf:
            return float(value)
        raise ValueError(
            f"friction.velocity_threshold = {value!r}: must be a finite number > 0 [m/s] or 'auto'"
        )

    @model_validator(mode="after")
    def _static_at_least_dynamic(self):
        reads = FRICTION_LAWS[self.model].keys
        if {"friction.static_force", "friction.dynamic_force"} <= set(
            reads
        ) and self.static_force < self.dynamic_force:
            raise ValueError(
                f"friction.static_force = {self.static_force!r}: must be ≥ "
                f"friction.dynamic_force = {self.dynamic_force!r}"
            )
        return self

    def velocity_band(self, dt: float, mass: float) -> float:
        """Karnopp's band ``DV`` [m/s]; ``'auto'`` is ``dt·(FSJ + FDJ)/(2·m)``: half the
        largest velocity change of one step at a stop, the least band a stopping mass
        cannot step over, which vanishes with ``dt``."""
        if self.velocity_threshold == "auto":
            return dt * (self.static_force + self.dynamic_force) / (2 * mass)
        return self.velocity_threshold
