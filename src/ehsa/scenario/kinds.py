"""The two scenario kinds: the servomechanism (``kind = "ehsa"``) and the friction
bench (``kind = "mechanism"``), with their cross-key checks and stability bounds."""

import math
from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import tomli_w
from pydantic import Field, PrivateAttr, model_validator

from .._table import Table
from ..errors import ScenarioError
from ..blocks import FRICTION_LAWS
from ..signals import Signal
from .stability import compressible_step_limit, explicit_step_limit
from .tables import (
    MAX_STEPS,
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

    def damping_terms(self) -> dict[str, float]:
        """What damps the velocity update within a step [N·s/m], by what sets it (a
        key, or a formula of keys); the friction law's bristles included."""
        key = FRICTION_LAWS[self.friction.model].damping_key
        return {f"friction.{key}": getattr(self.friction, key)} if key else {}

    def stiffness_terms(self) -> dict[str, float]:
        """The stiffness acting on the mass within a step [N/m], by what sets it."""
        key = FRICTION_LAWS[self.friction.model].stiffness_key
        return {f"friction.{key}": getattr(self.friction, key)} if key else {}

    @property
    def hydraulic_damping(self) -> float:
        """Damping of the velocity update without friction [N·s/m]."""
        return sum(v for k, v in self.damping_terms().items() if not k.startswith("friction."))

    @property
    def stiffness(self) -> float:
        """Stiffness acting on the mass within a step, without friction [N/m]."""
        return sum(v for k, v in self.stiffness_terms().items() if not k.startswith("friction."))

    @property
    def dt_limit(self) -> float:
        """Largest stable step of the velocity update [s], with what the law adds."""
        return explicit_step_limit(self.moving_mass, sum(self.damping_terms().values()),
                                   sum(self.stiffness_terms().values()))

    @property
    def hyperviscous_dt_limit(self) -> float:
        """Step above which the hyperviscous law chatters [s]: ``CHV`` joins the damping."""
        return explicit_step_limit(
            self.moving_mass,
            self.hydraulic_damping + self.friction.viscous_gain,
            self.stiffness,
        )

    #: The moving mass's symbol and key.
    moving_mass_key: ClassVar[tuple[str, str]]

    def _dt_limit_formula(self) -> str:
        """What sets :attr:`dt_limit`: the bound and each term it holds, by key."""
        return f"dt²·k/{self.moving_mass_key[0]} + 2·dt·c/{self.moving_mass_key[0]} < 4 with {self._limit_terms()}"

    def _limit_terms(self) -> str:
        """The mass, damping and stiffness of the bound, each term by its key."""
        damping, stiffness = self.damping_terms(), self.stiffness_terms()
        terms = [f"{self.moving_mass_key[0]} = {self.moving_mass_key[1]} = {self.moving_mass:.4g} kg"]
        for name, unit, parts in (("c", "N·s/m", damping), ("k", "N/m", stiffness)):
            used = {label: value for label, value in parts.items() if value}
            if used:
                listed = " + ".join(f"{label} {value:.4g}" for label, value in used.items())
                terms.append(f"{name} = {sum(used.values()):.4g} {unit} ({listed})")
        return ", ".join(terms)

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
        limit = acting.dt_limit
        if not dt < limit:
            raise ValueError(
                f"solver.dt = {dt!r}: must be below the stability limit {limit:.4g} s of "
                f"this scenario ({acting._dt_limit_formula()})"
            )

    def effective(self) -> "_Scenario":
        """The parameters the physics sees (degradations folded in); here, itself."""
        return self

    def updated(self, overrides: Mapping[str, Any]) -> "_Scenario":
        """A copy with dotted-key ``overrides`` applied, validated like a file: the
        tables they touch whole, then the cross-key checks (:meth:`check`); the other
        tables, valid already, are shared. Errors raise ``ScenarioError``."""
        from .loading import _set_dotted, check_overrides, validate_tables  # loading builds on the kinds

        model = type(self)
        overrides = check_overrides(overrides)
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
        """The resolved scenario as nested tables of plain values (a table signal's
        unused source, ``None``, left out)."""
        return self.model_dump(exclude_none=True)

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

    moving_mass_key: ClassVar[tuple[str, str]] = ("MJ", "actuator.mass")

    def damping_terms(self) -> dict[str, float]:
        """``c = AJ²·GP/(GQ + GP·CL) + CJ`` [N·s/m], the damping the velocity update
        carries (``AJ²·GP/GQ + CJ`` without leakage; GP, GQ at null, where the orifice
        characteristic is stiffest; a compressible fluid carries the valve's share in
        its pressures instead), the elastic stops' damping, with an instantaneous spool
        the speed loop's ``AJ·GP·GM/KFS·GDJ/(1 + GP·CL/GQ)``, and the law's bristles."""
        a, v, c = self.actuator, self.servovalve, self.controller
        terms = {}
        if a.fluid == "incompressible":
            gp, gq = v.null_gains
            valve = gp / (gq + gp * a.leakage_coefficient)
            terms["AJ²·GP/(GQ + GP·CL)" if a.leakage_coefficient else "AJ²·GP/GQ"] = a.piston_area**2 * valve
            if v.dynamics == "instantaneous" and c.kind == "p-speed":
                terms["AJ·GP·GM/KFS·GDJ (the speed loop)"] = (
                    a.piston_area * valve * gq * v.torque_motor_gain / v.feedback_spring * c.speed_gain)
        terms["actuator.viscous_coefficient"] = a.viscous_coefficient
        if a.end_stops == "elastic":
            terms["actuator.stop_damping"] = a.stop_damping
        return {**terms, **super().damping_terms()}

    def stiffness_terms(self) -> dict[str, float]:
        """The aerodynamic spring ``KA`` where it pulls the jack back, the elastic stops'
        stiffness, the compressible chambers' ``Kh`` and the law's bristles [N/m]."""
        a = self.actuator
        terms = {}
        if a.fluid == "compressible":
            terms["β·AJ²·(1/V1 + 1/V2)"] = a.hydraulic_stiffness()
        terms["actuator.aerodynamic_stiffness"] = max(a.aerodynamic_stiffness, 0.0)
        if a.end_stops == "elastic":
            terms["actuator.stop_stiffness"] = a.stop_stiffness
        return {**terms, **super().stiffness_terms()}

    @property
    def stop_damping(self) -> float:
        """The elastic stops' damping [N·s/m] (0 for inelastic stops)."""
        a = self.actuator
        return a.stop_damping if a.end_stops == "elastic" else 0.0

    @property
    def pressure_decay(self) -> float:
        """``λ = β·(Kc + CL)·(1/V1 + 1/V2)`` [1/s]: how fast the compressible chambers'
        pressure relaxes through the valve's flow–pressure coefficient ``Kc`` (at its
        largest: the orifice widest open, half the supply across each edge) and the
        piston leakage, at the stroke end."""
        a, v = self.actuator, self.servovalve
        if v.characteristic == "linear":
            flow_pressure = v.flow_gain / v.pressure_gain
        else:
            flow_pressure = v.orifice_coefficient * v.spool_limit / (
                4 * math.sqrt((v.supply_pressure - v.return_pressure) / 2)) + v.null_leakage
        swept = a.piston_area * a.stroke_limit
        return a.bulk_modulus * (flow_pressure + a.leakage_coefficient) * (
            1 / (a.chamber_volume - swept) + 1 / (a.chamber_volume + swept))

    @property
    def dt_limit(self) -> float:
        """Largest stable step [s]: incompressible, SPEC §4's bound with what the laws
        add; compressible, the velocity coupled to the chamber pressures
        (:func:`compressible_step_limit`) at the stroke end."""
        if self.actuator.fluid == "incompressible":
            return super().dt_limit
        return compressible_step_limit(self.moving_mass, sum(self.damping_terms().values()),
                                       sum(self.stiffness_terms().values()), self.pressure_decay)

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
        damping, stiffness = self.damping_terms(), self.stiffness_terms()
        if self.actuator.fluid == "compressible":
            return (f"4 − 2a − 2l − e + a·l > 0 with a = dt·c/MJ, l = dt·λ, e = dt²·k/MJ, "
                    f"λ = β·(Kc + CL)·(1/V1 + 1/V2) = {self.pressure_decay:.4g} 1/s, "
                    + self._limit_terms())
        used = {label for label, value in {**damping, **stiffness}.items() if value}
        if used <= {"AJ²·GP/GQ", "actuator.viscous_coefficient"}:  # the paper's terms only
            return (f"2·MJ/(AJ²·GP/GQ + CJ), set by the valve's AJ²·GP/GQ = "
                    f"{damping['AJ²·GP/GQ']:.4g} N·s/m and actuator.viscous_coefficient CJ")
        return super()._dt_limit_formula()

    def check(self) -> None:
        self._valve_pressures()
        self._chambers()
        super().check()
        self._spool_step()
        self._whole_steps()
        self._trim_or_given()
        self._event_structure()

    def _valve_pressures(self) -> None:
        v, a = self.servovalve, self.actuator
        if v.characteristic == "orifice" or a.fluid == "compressible":
            if v.return_pressure >= v.supply_pressure:
                raise ValueError(
                    f"servovalve.return_pressure = {v.return_pressure!r}: must be below "
                    f"servovalve.supply_pressure = {v.supply_pressure!r}"
                )
        gains = dict(zip(("pressure gain GP", "flow gain GQ"), v.null_gains))
        for name, value in gains.items():
            if not 0 < value < math.inf:
                keys = ("servovalve.rated_flow, servovalve.rated_pressure_drop, "
                        "servovalve.null_leakage" if v.characteristic == "orifice"
                        else "servovalve.pressure_gain, servovalve.flow_gain")
                raise ValueError(f"the valve's {name} at null comes out as {value:.4g}: "
                                 f"{keys} are beyond what a run can compute with")

    def _chambers(self) -> None:
        a = self.actuator
        if a.fluid == "compressible" and a.chamber_volume <= a.piston_area * a.stroke_limit:
            raise ValueError(
                f"actuator.chamber_volume = {a.chamber_volume!r}: must exceed the swept "
                f"volume AJ·XJM = {a.piston_area * a.stroke_limit:.4g} m³, so that no "
                "chamber empties at an end stop"
            )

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
            if key.endswith("delay") and value > self.solver.duration:
                raise ValueError(f"{key} = {value!r}: must not exceed solver.duration = "
                                 f"{self.solver.duration!r} (a longer delay never reaches the run)")
            ratio = value / self.solver.dt
            if value and not (ratio < MAX_STEPS and math.isclose(round(ratio) * self.solver.dt, value, rel_tol=1e-9)):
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

    moving_mass_key: ClassVar[tuple[str, str]] = ("m", "mechanism.mass")

    def damping_terms(self) -> dict[str, float]:
        return {"mechanism.damping": self.mechanism.damping, **super().damping_terms()}

    def stiffness_terms(self) -> dict[str, float]:
        return {"mechanism.stiffness": self.mechanism.stiffness, **super().stiffness_terms()}


SCENARIO_KINDS: dict[str, type[_Scenario]] = {"ehsa": Scenario, "mechanism": MechanismScenario}
