"""The tables of a scenario file, each key with its symbol, unit and allowed range."""

import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from .._table import Table
from ..blocks import CONTROLLERS, END_STOPS, FLUIDS, FRICTION_LAWS, SPOOL_DYNAMICS, VALVE_CHARACTERISTICS

FrictionModel = Literal[tuple(FRICTION_LAWS)]
SpoolDynamics = Literal[tuple(SPOOL_DYNAMICS)]
ControllerKind = Literal[tuple(CONTROLLERS)]
ValveCharacteristic = Literal[tuple(VALVE_CHARACTERISTICS)]
Fluid = Literal[tuple(FLUIDS)]
EndStopsKind = Literal[tuple(END_STOPS)]

#: The most steps a run may have: step indices stay exact in a float64 (2⁵³).
MAX_STEPS = 2.0**53


class Solver(Table):
    """The grid ``t[i] = i·dt``, ``i = 0 … round(duration/dt)``, and the method."""

    dt: float = Field(gt=0, description="integration step [s]")
    duration: float = Field(gt=0, description="simulated time [s]")
    output_dt: float = Field(gt=0, description="trace sampling interval [s], k·dt")
    method: Literal["fixed-step", "event"] = Field(
        description="the reference stepping, or the event-located exact solution"
    )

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
        if not (k < MAX_STEPS and round(k) >= 1
                and math.isclose(round(k) * self.dt, self.output_dt, rel_tol=1e-9)):
            raise ValueError(
                f"solver.output_dt = {self.output_dt!r}: must be a whole multiple of "
                f"solver.dt = {self.dt!r}"
            )
        return self


class ServoSolver(Solver):
    """The servomechanism's solver table: the grid, the method and the initial state."""

    initial_state: Literal["given", "trim"] = Field(
        description="start from the initial_* keys, or in equilibrium under the initial "
        "command and load"
    )


class Controller(Table):
    """Position control (:data:`ehsa.blocks.CONTROLLERS`), saturated to ``±CorMax``."""

    kind: ControllerKind = Field(description="control law")
    proportional_gain: float = Field(ge=0, description="GAP [A/m]")
    integral_gain: float = Field(ge=0, description="GI [A/(m·s)], pi and pid")
    derivative_gain: float = Field(ge=0, description="GD [A·s/m], pd and pid")
    derivative_filter_time: float = Field(ge=0, description="TF [s], pd and pid")
    speed_gain: float = Field(ge=0, description="GDJ [A·s/m], p-speed")
    current_limit: float = Field(gt=0, description="CorMax [A]")
    sample_time: float = Field(ge=0, description="[s], k·dt; 0: the controller runs every step")
    delay: float = Field(ge=0, description="computation delay [s], k·dt")


class Sensor(Table):
    """The position sensor the controller reads: delay, noise (seeded), quantisation."""

    noise: float = Field(ge=0, description="standard deviation of white noise [m]")
    seed: int = Field(ge=0, description="seed of the noise generator")
    quantum: float = Field(ge=0, description="resolution [m]; 0: none")
    delay: float = Field(ge=0, description="[s], k·dt")


class Degradation(Table):
    """Wear and faults for health monitoring, each acting on the parameters it degrades
    (all 0 for a healthy servo; see ``Scenario.effective``)."""

    friction_growth: float = Field(gt=-1, description="FSJ and FDJ grow by this fraction [-] (seal wear)")
    torque_motor_loss: float = Field(ge=0, lt=1, description="GM falls by this fraction [-] (magnet or coil)")
    spool_leakage: float = Field(ge=0, description="spool–sleeve leakage [m³/(s·Pa)] added at null (wear): the pressure gain falls")
    flow_gain_loss: float = Field(ge=0, lt=1, description="GQ (orifice: rated flow) falls by this fraction [-] (contamination)")
    supply_pressure_drop: float = Field(ge=0, lt=1, description="PS falls by this fraction [-]; the valve gains follow √PS")


class Servovalve(Table):
    """Two-stage flapper-nozzle servovalve: torque motor, spool and linearised flow."""

    dynamics: SpoolDynamics = Field(description="spool dynamics")
    torque_motor_gain: float = Field(gt=0, description="GM [N/A]")
    feedback_spring: float = Field(gt=0, description="KFS [N/m]")
    time_constant: float = Field(gt=0, description="TS [s], first-order dynamics")
    natural_frequency: float = Field(gt=0, description="ωS [rad/s], second-order dynamics")
    damping_ratio: float = Field(ge=0, description="ζS [-], second-order dynamics")
    spool_limit: float = Field(gt=0, description="XSM [m]")
    pressure_gain: float = Field(gt=0, description="GP [Pa/m]")
    flow_gain: float = Field(gt=0, description="GQ [m²/s]")
    supply_pressure: float = Field(gt=0, description="PS [Pa]")
    characteristic: ValveCharacteristic = Field(description="pressure–flow characteristic")
    return_pressure: float = Field(ge=0, description="PR [Pa], orifice")
    rated_flow: float = Field(gt=0, description="Qr [m³/s] at full opening and the rated drop, orifice")
    rated_pressure_drop: float = Field(gt=0, description="Δpr [Pa] across the valve, orifice")
    null_leakage: float = Field(gt=0, description="CN [m³/(s·Pa)], laminar, orifice")
    threshold: float = Field(ge=0, description="torque-motor dead band [A]")
    hysteresis: float = Field(ge=0, description="torque-motor hysteresis width [A]")
    initial_position: float = Field(description="XS at t = 0 [m]")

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

    piston_area: float = Field(gt=0, description="AJ [m²]")
    mass: float = Field(gt=0, description="MJ [kg]")
    viscous_coefficient: float = Field(ge=0, description="CJ [N·s/m]")
    leakage_coefficient: float = Field(ge=0, description="CL [m³/(s·Pa)], across the piston")
    aerodynamic_stiffness: float = Field(description="KA [N/m]: the load grows by KA·XJ")
    stroke_limit: float = Field(gt=0, description="XJM [m]")
    end_stops: EndStopsKind = Field(description="end-stop model")
    stop_stiffness: float = Field(gt=0, description="KS [N/m], elastic stops")
    stop_damping: float = Field(ge=0, description="CS [N·s/m], elastic stops")
    fluid: Fluid = Field(description="incompressible, or compressible chambers")
    bulk_modulus: float = Field(gt=0, description="β [Pa], compressible")
    chamber_volume: float = Field(gt=0, description="V0 [m³], each chamber with its lines, jack centred")
    initial_position: float = Field(description="XJ at t = 0 [m]")
    initial_velocity: float = Field(description="DXJ at t = 0 [m/s]")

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
        return self.bulk_modulus * self.piston_area**2 * (
            1 / (self.chamber_volume - swept) + 1 / (self.chamber_volume + swept))


class Mechanism(Table):
    """The friction test bench: a mass on a belt, a spring to an anchor, a damper."""

    mass: float = Field(gt=0, description="m [kg]")
    stiffness: float = Field(ge=0, description="k [N/m]")
    damping: float = Field(ge=0, description="c [N·s/m], to ground")
    anchor_velocity: float = Field(description="speed of the spring's far end [m/s]")
    belt_velocity: float = Field(description="speed of the belt under the mass [m/s]")
    initial_position: float = Field(description="x at t = 0 [m]")
    initial_velocity: float = Field(description="v at t = 0 [m/s]")


class Friction(Table):
    """Dry friction; the laws are in :data:`ehsa.blocks.FRICTION_LAWS`."""

    model: FrictionModel = Field(description="friction law")
    static_force: float = Field(ge=0, description="FSJ [N]")
    dynamic_force: float = Field(ge=0, description="FDJ [N]")
    viscous_gain: float = Field(gt=0, description="CHV [N·s/m], hyperviscous")
    opposing_efficiency: float = Field(gt=0, le=1, description="ηopp [-], load-sensitive")
    aiding_efficiency: float = Field(ge=-1, le=1, description="ηaid [-], load-sensitive")
    velocity_threshold: float | Literal["auto"] = Field(description="DV [m/s] or 'auto', Karnopp")
    stribeck_velocity: float = Field(gt=0, description="VS [m/s], Stribeck and LuGre")
    sigma0: float = Field(gt=0, description="σ0 [N/m], LuGre and Dahl stiffness")
    sigma1: float = Field(ge=0, description="σ1 [N·s/m], LuGre bristle damping")
    dahl_exponent: float = Field(gt=0, description="α [-], Dahl")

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
        if {"friction.static_force", "friction.dynamic_force"} <= set(reads) and self.static_force < self.dynamic_force:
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

