"""The two scenario kinds: the servomechanism (``kind = "ehsa"``) and the friction
bench (``kind = "mechanism"``), with their cross-key checks and stability bounds."""

import math
from collections.abc import Mapping
from typing import Any, Literal

import tomli_w
from pydantic import Field, PrivateAttr, model_validator

from .._table import Table
from ..errors import ScenarioError
from ..blocks import FRICTION_LAWS
from ..signals import Signal
from .stability import compressible_step_limit, explicit_step_limit
from .tables import (
    Actuator,
    Controller,
    Degradation,
    Friction,
    Mechanism,
    Sensor,
    ServoSolver,
    Servovalve,
    Solver,
)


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
    def _cross_checks(self):
        self.check()
        return self

    def check(self) -> None:
        """The checks across keys and tables, in order; the first that fails raises
        ``ValueError`` naming the key, the value and what is allowed."""
        self._stable_step()

    def _stable_step(self) -> None:
        dt = self.solver.dt
        if self.solver.method == "event":
            law = FRICTION_LAWS[self.friction.model]
            if not law.has_event_solution:
                exact = ", ".join(n for n, l in FRICTION_LAWS.items() if l.has_event_solution)
                raise ValueError(
                    f"solver.method = 'event': needs friction.model in {exact}, "
                    f"not {self.friction.model!r}"
                )
            return
        acting = self.effective()
        if dt >= acting.dt_limit:
            raise ValueError(
                f"solver.dt = {dt!r}: must be below the stability limit "
                f"{acting._dt_limit_formula()} = {acting.dt_limit:.4g} s of this scenario"
            )

    def effective(self) -> "_Scenario":
        """The parameters the physics sees (degradations folded in); here, itself."""
        return self

    def updated(self, overrides: Mapping[str, Any]) -> "_Scenario":
        """A copy with dotted-key ``overrides`` applied, validated like a file: the
        tables they touch whole, then the cross-key checks (:meth:`check`); the other
        tables, valid already, are shared. Errors raise ``ScenarioError``."""
        from .loading import _set_dotted, validate_tables  # loading builds on the kinds

        model = type(self)
        touched = {key.partition(".")[0] for key in overrides}
        data = {name: getattr(self, name).model_dump() for name in touched if name in model.model_fields}
        for key, value in overrides.items():
            _set_dotted(data, key, value, model)
        copy = self.model_copy(update=validate_tables(model, data))
        try:
            copy.check()
        except ValueError as error:
            raise ScenarioError(str(error)) from None
        return copy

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
    degradation: Degradation

    def effective(self) -> "Scenario":
        """The scenario with its degradations folded into the parameters they act on
        (and the degradation table back at 0): ``FSJ, FDJ × (1 + growth)``,
        ``GM × (1 − loss)``; the supply ``PS × (1 − drop)`` with ``GQ`` and ``GP`` scaled
        by ``√(1 − drop)`` (orifice flow goes as √Δp); ``GQ`` (orifice: the rated flow)
        ``× (1 − flow loss)``; the flow–pressure coefficient at null ``Kc = GQ/GP`` (the
        laminar null leakage, which neither changes) grows by the spool–sleeve leakage
        ``CLs``, so ``GP = GQ'/(GQ/GP + CLs)`` (orifice: ``CN + CLs``)."""
        d = self.degradation
        if not any(d.model_dump().values()):
            return self
        v, f = self.servovalve, self.friction
        supply = 1 - d.supply_pressure_drop
        flow_gain = v.flow_gain * math.sqrt(supply) * (1 - d.flow_gain_loss)
        flow_pressure = v.flow_gain / v.pressure_gain + d.spool_leakage  # Kc at null
        return self.updated({
            "friction.static_force": f.static_force * (1 + d.friction_growth),
            "friction.dynamic_force": f.dynamic_force * (1 + d.friction_growth),
            "servovalve.torque_motor_gain": v.torque_motor_gain * (1 - d.torque_motor_loss),
            "servovalve.supply_pressure": v.supply_pressure * supply,
            "servovalve.flow_gain": flow_gain,
            "servovalve.pressure_gain": flow_gain / flow_pressure,
            "servovalve.rated_flow": v.rated_flow * (1 - d.flow_gain_loss),
            "servovalve.null_leakage": v.null_leakage + d.spool_leakage,
            **{f"degradation.{key}": 0.0 for key in Degradation.model_fields},
        })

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
        a, v = self.actuator, self.servovalve
        paper = explicit_step_limit(
            a.mass, a.piston_area**2 * v.pressure_gain / v.flow_gain + a.viscous_coefficient, 0.0)
        if math.isclose(self.dt_limit, paper, rel_tol=1e-12):  # only the paper's terms
            return "2·MJ/(AJ²·GP/GQ + CJ)"
        return ("dt²·k/MJ + 2·dt·c/MJ < 4 with c = AJ²·GP/(GQ + GP·CL) + CJ (+ σ1, + the "
                "stops' and the speed loop's damping) and k = KA (+ σ0, + the stops),")

    def check(self) -> None:
        super().check()
        self._spool_step()
        self._whole_steps()
        self._trim_or_given()
        self._event_structure()

    def _spool_step(self) -> None:
        dt, v = self.solver.dt, self.servovalve
        if self.solver.method != "fixed-step":
            return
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

    def _whole_steps(self) -> None:
        for key in ("controller.sample_time", "controller.delay", "sensor.delay"):
            table, name = key.split(".")
            value = getattr(getattr(self, table), name)
            k = round(value / self.solver.dt)
            if value and not math.isclose(k * self.solver.dt, value, rel_tol=1e-9):
                raise ValueError(f"{key} = {value!r}: must be a whole multiple of solver.dt = "
                                 f"{self.solver.dt!r}")

    def _trim_or_given(self) -> None:
        if self.solver.initial_state != "trim":
            return
        given = {"actuator.initial_position": self.actuator.initial_position,
                 "actuator.initial_velocity": self.actuator.initial_velocity,
                 "servovalve.initial_position": self.servovalve.initial_position}
        for key, value in given.items():
            if value != 0:
                raise ValueError(
                    f"{key} = {value!r}: must be 0 with solver.initial_state = 'trim', "
                    "which computes the initial state"
                )

    def _event_structure(self) -> None:
        if self.solver.method != "event":
            return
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
