"""Scenarios: the configuration contract of SPEC §8, its validation and its sources.

A scenario is a reference parameter set laid under a preset or a TOML file, then
dotted-key overrides. Two kinds exist, chosen by the top-level ``kind`` key: ``"ehsa"``
(the servomechanism, the default; reference set ``presets/reference.toml``, SPEC §7) and
``"mechanism"`` (the friction test bench; ``presets/reference-mechanism.toml``). Every
key is checked: unknown keys, wrong types, values outside their range and a step above
the stability limit of the explicit stepping (SPEC §4) are
:class:`~ehsa.errors.ScenarioError`.
"""

import math
import tomllib
import types
import typing
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import tomli_w
from pydantic import BaseModel, Field, PrivateAttr, ValidationError, field_validator, model_validator

from ._table import Table
from .blocks import CONTROLLERS, FLUIDS, FRICTION_LAWS, SPOOL_DYNAMICS, VALVE_CHARACTERISTICS
from .errors import ScenarioError
from .signals import Signal

FrictionModel = Literal[tuple(FRICTION_LAWS)]
SpoolDynamics = Literal[tuple(SPOOL_DYNAMICS)]
ControllerKind = Literal[tuple(CONTROLLERS)]
ValveCharacteristic = Literal[tuple(VALVE_CHARACTERISTICS)]
Fluid = Literal[tuple(FLUIDS)]
REFERENCE_FILES = {"ehsa": "reference.toml", "mechanism": "reference-mechanism.toml"}


def compressible_step_limit(mass: float, damping: float, stiffness: float, decay: float) -> float:
    """Largest stable step [s] of the velocity update coupled to a pressure state: with
    ``a = dt·c/m``, ``l = dt·λ`` (the pressure's own decay rate [1/s]) and
    ``e = dt²·k/m`` (``k`` the hydraulic and other stiffness [N/m]), Jury's test on the
    two-step recurrence asks ``4 − 2a − 2l − e + a·l > 0`` and ``|(1 − a)(1 − l)| < 1``."""
    def stable(dt):
        a, l, e = dt * damping / mass, dt * decay, dt * dt * stiffness / mass
        return 4 - 2 * a - 2 * l - e + a * l > 0 and abs((1 - a) * (1 - l)) < 1

    low, high = 0.0, 1.0
    while stable(high):
        high *= 2
    for _ in range(200):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if stable(middle) else (low, middle)
    return low


def explicit_step_limit(mass: float, damping: float, stiffness: float) -> float:
    """Largest stable step [s] of the velocity-then-position update of a mass [kg] with
    a damping [N·s/m] and a stiffness [N/m]: ``dt²·k/m + 2·dt·c/m < 4`` (Jury's test on
    its two-step recurrence); ``2·m/c`` without stiffness, ``2·√(m/k)`` without damping."""
    if stiffness == 0.0:
        return 2 * mass / damping if damping > 0 else math.inf
    return (math.sqrt(damping**2 + 4 * stiffness * mass) - damping) / stiffness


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
        """``k = output_dt/dt``: traces keep every k-th step."""
        return round(self.output_dt / self.dt)

    @model_validator(mode="after")
    def _grid(self):
        if self.steps < 1:
            raise ValueError(
                f"solver.duration = {self.duration!r}: must hold at least one step "
                f"(≥ solver.dt / 2 = {self.dt / 2:.4g} s)"
            )
        k = self.output_every
        if k < 1 or not math.isclose(k * self.dt, self.output_dt, rel_tol=1e-9):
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
    def _consistent(self):
        if abs(self.initial_position) > self.spool_limit:
            raise ValueError(
                f"servovalve.initial_position = {self.initial_position!r}: must lie within "
                f"±servovalve.spool_limit = {self.spool_limit!r}"
            )
        if self.return_pressure >= self.supply_pressure:
            raise ValueError(
                f"servovalve.return_pressure = {self.return_pressure!r}: must be below "
                f"servovalve.supply_pressure = {self.supply_pressure!r}"
            )
        return self

    @property
    def orifice_coefficient(self) -> float:
        """``KV = Qr/(XSM·√(Δpr/2))`` [m²/(s·√Pa)]: each edge drops half the rated drop."""
        return self.rated_flow / (self.spool_limit * math.sqrt(self.rated_pressure_drop / 2))

    @property
    def null_gains(self) -> tuple[float, float]:
        """``(GP, GQ)`` at null [Pa/m, m²/s]: the linear gains, or those the orifice
        characteristic implies: ``GQ = KV·√((PS − PR)/2)``, ``GP = GQ/CN``."""
        if self.characteristic == "linear":
            return self.pressure_gain, self.flow_gain
        flow = self.orifice_coefficient * math.sqrt((self.supply_pressure - self.return_pressure) / 2)
        return flow / self.null_leakage, flow


class Actuator(Table):
    """Symmetric double-acting jack with inelastic end stops."""

    piston_area: float = Field(gt=0, description="AJ [m²]")
    mass: float = Field(gt=0, description="MJ [kg]")
    viscous_coefficient: float = Field(ge=0, description="CJ [N·s/m]")
    leakage_coefficient: float = Field(ge=0, description="CL [m³/(s·Pa)], across the piston")
    aerodynamic_stiffness: float = Field(description="KA [N/m]: the load grows by KA·XJ")
    stroke_limit: float = Field(gt=0, description="XJM [m]")
    end_stops: Literal["inelastic", "elastic"] = Field(description="end-stop model")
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
        if self.chamber_volume <= self.piston_area * self.stroke_limit:
            raise ValueError(
                f"actuator.chamber_volume = {self.chamber_volume!r}: must exceed the swept "
                f"volume AJ·XJM = {self.piston_area * self.stroke_limit:.4g} m³, so that no "
                "chamber empties at an end stop"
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
    velocity_threshold: float | str = Field(description="DV [m/s] or 'auto', Karnopp")
    stribeck_velocity: float = Field(gt=0, description="VS [m/s], Stribeck and LuGre")
    sigma0: float = Field(gt=0, description="σ0 [N/m], LuGre and Dahl stiffness")
    sigma1: float = Field(ge=0, description="σ1 [N·s/m], LuGre bristle damping")
    dahl_exponent: float = Field(gt=0, description="α [-], Dahl")

    @field_validator("velocity_threshold")
    @classmethod
    def _auto_or_positive(cls, value):
        if value == "auto" or (isinstance(value, float) and value > 0):
            return value
        raise ValueError(
            f"friction.velocity_threshold = {value!r}: must be > 0 [m/s] or 'auto'"
        )

    @model_validator(mode="after")
    def _static_at_least_dynamic(self):
        if self.static_force < self.dynamic_force:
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

    def added_stiffness(self) -> float:
        """Stiffness the law adds at rest [N/m] (bristles), for the stability bound."""
        key = FRICTION_LAWS[self.model].stiffness_key
        return getattr(self, key) if key else 0.0

    def added_damping(self) -> float:
        """Damping the law adds [N·s/m] (bristles), for the stability bound."""
        key = FRICTION_LAWS[self.model].damping_key
        return getattr(self, key) if key else 0.0


class _Scenario(Table):
    """What both scenario kinds share (each declares ``solver`` and ``friction``):
    provenance, the stability bound and the views."""

    _source: str = PrivateAttr(default="")

    @property
    def source(self) -> str:
        """The preset name or file the scenario was loaded from."""
        return self._source

    @property
    def moving_mass(self) -> float:
        """The mass the friction acts on [kg]."""
        raise NotImplementedError

    @property
    def hydraulic_damping(self) -> float:
        """Damping of the velocity update without friction [N·s/m]."""
        raise NotImplementedError

    @property
    def stiffness(self) -> float:
        """Stiffness acting on the mass within a step, without friction [N/m]."""
        return 0.0

    @property
    def dt_limit(self) -> float:
        """Largest stable step of the velocity update [s], with what the law adds."""
        f = self.friction
        return explicit_step_limit(
            self.moving_mass,
            self.hydraulic_damping + f.added_damping(),
            self.stiffness + f.added_stiffness(),
        )

    @property
    def hyperviscous_dt_limit(self) -> float:
        """Step above which the hyperviscous law chatters [s]: ``CHV`` joins the damping."""
        return explicit_step_limit(
            self.moving_mass,
            self.hydraulic_damping + self.friction.viscous_gain,
            self.stiffness,
        )

    def _dt_limit_formula(self) -> str:
        return "the stepping's bound dt²·k/m + 2·dt·c/m < 4"

    @model_validator(mode="after")
    def _stable_step(self):
        dt = self.solver.dt
        if self.solver.method == "event":
            law = FRICTION_LAWS[self.friction.model]
            if not law.has_event_solution:
                exact = ", ".join(n for n, l in FRICTION_LAWS.items() if l.has_event_solution)
                raise ValueError(
                    f"solver.method = 'event': needs friction.model in {exact}, "
                    f"not {self.friction.model!r}"
                )
            return self
        if dt >= self.dt_limit:
            raise ValueError(
                f"solver.dt = {dt!r}: must be below the stability limit "
                f"{self._dt_limit_formula()} = {self.dt_limit:.4g} s of this scenario"
            )
        return self

    def updated(self, overrides: Mapping[str, Any]) -> "_Scenario":
        """A copy with dotted-key ``overrides`` applied, validated like a file."""
        data = self.to_dict()
        for key, value in overrides.items():
            _set_dotted(data, key, value, type(self))
        return _validate(data, self.source)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as nested tables of plain values."""
        return self.model_dump()

    def to_toml(self) -> str:
        """The resolved scenario as a TOML document that loads back to itself."""
        return tomli_w.dumps(self.to_dict())


class Scenario(_Scenario):
    """A complete, validated servomechanism scenario (SPEC §8)."""

    kind: Literal["ehsa"] = Field(description="scenario kind")
    solver: ServoSolver
    command: Signal = Field(description="commanded position Com [m]")
    load: Signal = Field(description="external load FR [N]")
    controller: Controller
    sensor: Sensor
    servovalve: Servovalve
    actuator: Actuator
    friction: Friction

    @property
    def moving_mass(self) -> float:
        return self.actuator.mass

    def steps_of(self, key: str) -> int:
        """A duration key as a whole number of steps (validated)."""
        table, name = key.split(".")
        return round(getattr(getattr(self, table), name) / self.solver.dt)

    @property
    def hydraulic_damping(self) -> float:
        """``c = AJ²·GP/(GQ + GP·CL) + CJ`` [N·s/m], the damping the velocity update
        carries (``AJ²·GP/GQ + CJ`` without leakage; GP, GQ at null, where the orifice
        characteristic is stiffest); with an instantaneous spool the speed loop adds
        ``AJ·GP·GM/KFS·GDJ/(1 + GP·CL/GQ)``."""
        a, v, c = self.actuator, self.servovalve, self.controller
        gp, gq = v.null_gains
        valve = gp / (gq + gp * a.leakage_coefficient)
        damping = a.piston_area**2 * valve + a.viscous_coefficient + self.stop_damping
        if v.dynamics == "instantaneous" and c.kind == "p-speed":
            damping += (a.piston_area * valve * gq * v.torque_motor_gain
                        / v.feedback_spring * c.speed_gain)
        return damping

    @property
    def stiffness(self) -> float:
        """The aerodynamic spring ``KA`` where it pulls the jack back, and the elastic
        stops' stiffness [N/m]."""
        a = self.actuator
        stops = a.stop_stiffness if a.end_stops == "elastic" else 0.0
        return max(a.aerodynamic_stiffness, 0.0) + stops

    @property
    def stop_damping(self) -> float:
        """The elastic stops' damping [N·s/m] (0 for inelastic stops)."""
        a = self.actuator
        return a.stop_damping if a.end_stops == "elastic" else 0.0

    @property
    def dt_limit(self) -> float:
        """Largest stable step [s]: incompressible, SPEC §4's bound with what the laws
        add; compressible, the velocity coupled to the chamber pressures
        (:func:`compressible_step_limit`), at the stroke end and the valve's largest
        flow–pressure coefficient."""
        a = self.actuator
        if a.fluid == "incompressible":
            return super().dt_limit
        v, f = self.servovalve, self.friction
        if v.characteristic == "linear":
            flow_pressure = v.flow_gain / v.pressure_gain
        else:  # widest open, half the supply across each edge
            flow_pressure = v.orifice_coefficient * v.spool_limit / (
                4 * math.sqrt((v.supply_pressure - v.return_pressure) / 2)) + v.null_leakage
        swept = a.piston_area * a.stroke_limit
        decay = a.bulk_modulus * (flow_pressure + a.leakage_coefficient) * (
            1 / (a.chamber_volume - swept) + 1 / (a.chamber_volume + swept))
        return compressible_step_limit(
            a.mass, a.viscous_coefficient + self.stop_damping + f.added_damping(),
            a.hydraulic_stiffness() + self.stiffness + f.added_stiffness(), decay)

    @property
    def position_stiffness(self) -> float:
        """``K = AJ·GP·GM·GAP/KFS`` [N/m]: the force on a jack at rest per metre of
        position error once the spool has settled (valve and current unsaturated)."""
        v = self.servovalve
        return (
            self.actuator.piston_area * v.pressure_gain * v.torque_motor_gain
            * self.controller.proportional_gain / v.feedback_spring
        )

    def _dt_limit_formula(self) -> str:
        if self.actuator.fluid == "compressible":
            return ("4 − 2a − 2l − e + a·l > 0 (a = dt·(CJ + σ1)/MJ, l = dt·λ the chambers' "
                    "pressure decay, e = dt²·(Kh + KA + σ0)/MJ, Kh = β·AJ²·(1/V1 + 1/V2))")
        plain = (not self.friction.added_stiffness() and not self.friction.added_damping()
                 and not self.stiffness and self.actuator.leakage_coefficient == 0
                 and self.hydraulic_damping == self.actuator.piston_area**2
                 * self.servovalve.pressure_gain / self.servovalve.flow_gain
                 + self.actuator.viscous_coefficient)
        if plain:
            return "2·MJ/(AJ²·GP/GQ + CJ)"
        return ("dt²·k/MJ + 2·dt·c/MJ < 4 with c = AJ²·GP/(GQ + GP·CL) + CJ (+ σ1, + the "
                "speed loop through an instantaneous spool) and k = KA (+ σ0),")

    @model_validator(mode="after")
    def _spool_step(self):
        dt, v = self.solver.dt, self.servovalve
        if self.solver.method != "fixed-step":
            return self
        if v.dynamics == "first-order" and dt >= 2 * v.time_constant:
            raise ValueError(
                f"solver.dt = {dt!r}: must be below 2·servovalve.time_constant = "
                f"{2 * v.time_constant:.4g} s for first-order spool dynamics"
            )
        limit = 2 * (math.sqrt(1 + v.damping_ratio**2) - v.damping_ratio) / v.natural_frequency
        if v.dynamics == "second-order" and dt >= limit:
            raise ValueError(
                f"solver.dt = {dt!r}: must be below 2·(√(1 + ζS²) − ζS)/ωS = {limit:.4g} s "
                "for second-order spool dynamics"
            )
        return self

    @model_validator(mode="after")
    def _whole_steps(self):
        for key in ("controller.sample_time", "controller.delay", "sensor.delay"):
            table, name = key.split(".")
            value = getattr(getattr(self, table), name)
            k = round(value / self.solver.dt)
            if value and not math.isclose(k * self.solver.dt, value, rel_tol=1e-9):
                raise ValueError(f"{key} = {value!r}: must be a whole multiple of solver.dt = "
                                 f"{self.solver.dt!r}")
        return self

    @model_validator(mode="after")
    def _trim_or_given(self):
        if self.solver.initial_state != "trim":
            return self
        given = {"actuator.initial_position": self.actuator.initial_position,
                 "actuator.initial_velocity": self.actuator.initial_velocity,
                 "servovalve.initial_position": self.servovalve.initial_position}
        for key, value in given.items():
            if value != 0:
                raise ValueError(
                    f"{key} = {value!r}: must be 0 with solver.initial_state = 'trim', "
                    "which computes the initial state"
                )
        return self

    @model_validator(mode="after")
    def _event_structure(self):
        if self.solver.method != "event":
            return self
        if self.controller.kind not in ("p", "p-speed"):
            raise ValueError(
                f"controller.kind = {self.controller.kind!r}: solver.method = 'event' "
                "solves the 'p' and 'p-speed' controllers"
            )
        if self.servovalve.dynamics == "second-order":
            raise ValueError(
                "servovalve.dynamics = 'second-order': solver.method = 'event' solves "
                "'instantaneous' and 'first-order' spools"
            )
        imperfect = {
            "servovalve.threshold": self.servovalve.threshold,
            "servovalve.hysteresis": self.servovalve.hysteresis,
            "controller.sample_time": self.controller.sample_time,
            "controller.delay": self.controller.delay,
            "sensor.noise": self.sensor.noise,
            "sensor.quantum": self.sensor.quantum,
            "sensor.delay": self.sensor.delay,
        }
        for key, value in imperfect.items():
            if value:
                raise ValueError(f"{key} = {value!r}: solver.method = 'event' needs it 0 "
                                 "(a continuous, ideal loop)")
        if self.actuator.end_stops != "inelastic":
            raise ValueError("actuator.end_stops = 'elastic': solver.method = 'event' "
                             "solves the 'inelastic' stops")
        if self.actuator.fluid != "incompressible":
            raise ValueError(
                f"actuator.fluid = {self.actuator.fluid!r}: solver.method = 'event' solves "
                "the 'incompressible' fluid"
            )
        if self.servovalve.characteristic != "linear":
            raise ValueError(
                f"servovalve.characteristic = {self.servovalve.characteristic!r}: "
                "solver.method = 'event' solves the 'linear' characteristic"
            )
        return self


class MechanismScenario(_Scenario):
    """A friction test bench scenario (``kind = "mechanism"``)."""

    kind: Literal["mechanism"] = Field(description="scenario kind")
    solver: Solver
    mechanism: Mechanism
    force: Signal = Field(description="external force on the mass [N], towards +x")
    friction: Friction

    @property
    def moving_mass(self) -> float:
        return self.mechanism.mass

    @property
    def hydraulic_damping(self) -> float:
        return self.mechanism.damping

    @property
    def stiffness(self) -> float:
        return self.mechanism.stiffness

    def _dt_limit_formula(self) -> str:
        return "dt²·(k + σ0)/m + 2·dt·(c + σ1)/m < 4 (σ: the law's bristles, if any)"


SCENARIO_KINDS: dict[str, type[_Scenario]] = {"ehsa": Scenario, "mechanism": MechanismScenario}


# ------------------------------------------------------------------------- sources
def presets() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(
        f.name.removesuffix(".toml")
        for f in (resources.files("ehsa") / "presets").iterdir()
        if f.name.endswith(".toml") and f.name not in REFERENCE_FILES.values()
    )


def preset_description(name: str) -> str:
    """The first comment line of a preset file: what the preset is."""
    return _preset_text(name).splitlines()[0].lstrip("# ").strip()


def load_scenario(
    source: str | Path, overrides: Mapping[str, Any] | None = None
) -> Scenario | MechanismScenario:
    """Load a scenario from a preset name or a TOML file, then apply ``overrides``.

    ``overrides`` maps dotted keys to values, e.g.
    ``{"friction.model": "hyperviscous", "solver.dt": 5e-7}``.
    Raises :class:`~ehsa.errors.ScenarioError` naming every bad key.
    """
    layer = _read_source(source)
    return _resolve(layer.get("kind", "ehsa"), layer, overrides, str(source))


def reference_scenario(
    kind: str = "ehsa", overrides: Mapping[str, Any] | None = None
) -> Scenario | MechanismScenario:
    """The reference parameter set of a scenario ``kind`` itself, with ``overrides``."""
    return _resolve(kind, {}, overrides, f"reference ({kind})")


def _resolve(kind, layer, overrides, source) -> Scenario | MechanismScenario:
    if kind not in SCENARIO_KINDS:
        raise ScenarioError(f"kind = {kind!r}: must be one of {', '.join(map(repr, SCENARIO_KINDS))}")
    data = tomllib.loads(_preset_text(REFERENCE_FILES[kind].removesuffix(".toml")))
    _lay_over(data, layer)
    for key, value in (overrides or {}).items():
        _set_dotted(data, key, value, SCENARIO_KINDS[kind])
    return _validate(data, source)


def parse_override(assignment: str) -> tuple[str, Any]:
    """Split a ``KEY=VALUE`` override; ``VALUE`` is read as a TOML value (``5e-7``,
    ``true``, ``"text"``), or taken as a bare string (``hyperviscous``)."""
    key, sep, text = assignment.partition("=")
    if not sep or not key.strip():
        raise ScenarioError(f"override {assignment!r}: expected KEY=VALUE, e.g. solver.dt=5e-7")
    try:
        value = tomllib.loads(f"value = {text.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        value = text.strip()
    return key.strip(), value


def _preset_text(name: str) -> str:
    return (resources.files("ehsa") / "presets" / f"{name}.toml").read_text(encoding="utf-8")


def _validate(data: Mapping[str, Any], source: str) -> _Scenario:
    model = SCENARIO_KINDS[data.get("kind", "ehsa")]
    try:
        scenario = model.model_validate(data)
    except ValidationError as error:
        raise ScenarioError("; ".join(_describe(e, model) for e in error.errors())) from None
    scenario._source = source
    return scenario


def _read_source(source: str | Path) -> dict[str, Any]:
    if isinstance(source, str) and source in presets():
        text, name = _preset_text(source), source
    else:
        path = Path(source)
        if not path.is_file():
            raise ScenarioError(
                f"scenario {str(source)!r}: neither a preset ({', '.join(presets())}) "
                "nor an existing TOML file"
            )
        try:
            text, name = path.read_text(encoding="utf-8"), str(source)
        except UnicodeDecodeError as error:
            raise ScenarioError(f"scenario {str(source)!r}: not UTF-8 text ({error})") from None
    try:
        layer = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"scenario {name!r}: not valid TOML ({error})") from None
    if not (isinstance(source, str) and source in presets()):
        _anchor_files(layer, Path(source).resolve().parent)
    return layer


def _anchor_files(layer: dict[str, Any], folder: Path) -> None:
    """Take a tabulated signal's relative ``file`` from the scenario file's folder."""
    for name in SHAPED_TABLES:
        table = layer.get(name)
        if isinstance(table, dict) and isinstance(table.get("file"), str):
            path = Path(table["file"])
            table["file"] = str(path if path.is_absolute() else folder / path)


#: Tables whose ``kind`` selects their keys (the signals' shapes).
SHAPED_TABLES = {"command", "load", "force"}


def _lay_over(base: dict[str, Any], layer: Mapping[str, Any]) -> None:
    """Lay the tables of ``layer`` over ``base``, key by key; a signal table that
    changes its ``kind`` (its shape) replaces the base's table whole."""
    for name, table in layer.items():
        under = base.get(name)
        reshaped = name in SHAPED_TABLES and isinstance(table, Mapping) and isinstance(
            under, dict) and table.get("kind", under.get("kind")) != under.get("kind")
        if isinstance(table, Mapping) and isinstance(under, dict) and not reshaped:
            under.update(table)
        else:
            base[name] = dict(table) if isinstance(table, Mapping) else table


def _set_dotted(data: dict[str, Any], key: str, value: Any, model: type[_Scenario]) -> None:
    table, sep, name = key.partition(".")
    if not sep or "." in name or not name:
        raise ScenarioError(f"override {key!r}: expected TABLE.KEY, e.g. solver.dt")
    tables = [t for t in model.model_fields if t != "kind"]
    if table not in tables:
        raise ScenarioError(
            f"override {key!r}: unknown table {table!r} (allowed: {', '.join(tables)})"
        )
    _lay_over(data, {table: {name: value}})


#: Unknown keys that users reach for, and where the concept lives instead.
_KEY_HINTS = {
    "friction.sigma2": "LuGre's viscous term σ2 is actuator.viscous_coefficient "
    "(mechanism.damping on the bench): one key per concept",
}


def _locate(model: type[BaseModel], loc: tuple) -> tuple[str, type[BaseModel]]:
    """The dotted key of a pydantic error location, and the table that holds it
    (a signal's shape tag, which pydantic adds to the location, is dropped)."""
    parts, table, key = list(loc), model, []
    while parts:
        part = parts.pop(0)
        key.append(str(part))
        field = table.model_fields.get(part) if isinstance(part, str) else None
        if field is None or not parts:
            break
        annotation = field.annotation
        if typing.get_origin(annotation) in (typing.Union, types.UnionType):
            shapes = {typing.get_args(m.model_fields["kind"].annotation)[0]: m
                      for m in typing.get_args(annotation)}
            table = shapes.get(parts[0], table)
            if parts[0] in shapes:
                parts.pop(0)
        elif isinstance(annotation, type) and issubclass(annotation, BaseModel):
            table = annotation
    return ".".join(key + [str(p) for p in parts]), table


def _describe(error: Mapping[str, Any], model: type[_Scenario]) -> str:
    """One clause per pydantic error: the dotted key, the value, what is allowed."""
    key, table = _locate(model, error["loc"])
    if error["type"] == "extra_forbidden":
        if key in _KEY_HINTS:
            return f"{key}: unknown key; {_KEY_HINTS[key]}"
        allowed = ", ".join(table.model_fields)
        what = "top-level key" if table is model else "key"
        return f"{key}: unknown {what} (allowed: {allowed})"
    if error["type"] == "value_error":
        message = str(error["ctx"]["error"])
        return message if not key or message.startswith(key.split(".")[0]) else f"{key}: {message}"
    if error["type"] == "missing":
        return f"{key}: missing (a required key here)"
    if error["type"] == "union_tag_invalid":
        return f"{key}.kind = {error['ctx']['tag']!r}: Input should be {error['ctx']['expected_tags']}"
    return f"{key} = {error['input']!r}: {error['msg']}"
