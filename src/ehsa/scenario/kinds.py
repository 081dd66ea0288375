"""The two scenario kinds: the servomechanism (``kind = "ehsa"``) and the friction
bench (``kind = "mechanism"``), with their cross-key checks and stability bounds, which
they ask of the records of their blocks (:mod:`ehsa.blocks`)."""

import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Literal, NamedTuple

import tomli_w
from pydantic import Field, PrivateAttr, model_validator

from .._table import Table
from ..blocks import (
    CONTROLLERS,
    END_STOPS,
    FAMILIES,
    FLUIDS,
    FRICTION_LAWS,
    SPOOL_DYNAMICS,
    VALVE_CHARACTERISTICS,
    Characteristic,
    ControlLaw,
    EndStops,
    Fluid,
    FrictionLaw,
    SpoolDynamics,
)
from ..blocks.base import scaled, summed
from ..errors import ScenarioError
from ..signals import Signal
from ..stability import explicit_step_limit, heun_step_limit, imex_step_limit
from .keys import check_overrides, set_dotted, validate_tables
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

#: The second-order method's bound on the coupled loop, as messages name it.
LOOP_BOUND = (
    "the second-order step's amplification on the linearised loop (spool, controller, jack "
    "and fluid coupled) within the unit circle"
)
#: The bound while friction or a stop holds the jack.
HELD_BOUND = (
    "the second-order step's amplification on the held jack's spool, controller and fluid "
    "within the unit circle"
)


class ServoBlocks(NamedTuple):
    """The records of a servomechanism's chosen blocks, in signal-flow order."""

    controller: ControlLaw
    spool: SpoolDynamics
    characteristic: Characteristic
    fluid: Fluid
    stops: EndStops
    friction: FrictionLaw


class BenchBlocks(NamedTuple):
    """The record of the friction bench's law."""

    friction: FrictionLaw


class _Scenario(Table):
    """What both scenario kinds share (each declares ``solver`` and ``friction``):
    provenance, the stability bound and the views."""

    _source: str = PrivateAttr(default="")
    #: What a scenario derives once and keeps, being frozen: its degradations folded in
    #: (:meth:`effective`) and the second-order method's bounds (each an eigenvalue
    #: scan); :meth:`updated`'s copy starts without them.
    _derived: dict[str, Any] = PrivateAttr(default_factory=dict)

    #: The moving mass's symbol and key.
    moving_mass_key: ClassVar[tuple[str, str]]
    #: What the kind is (``SCENARIO_KINDS`` maps each name to its class): the
    #: servomechanism (a controller, a servovalve and a jack: trim, linearisation, the
    #: stepper, the FMU and the friction studies run it), or not.
    servo: ClassVar[bool]
    #: The channel of the moving body's position [m].
    position_channel: ClassVar[str]

    def _once(self, name: str, make: Callable[[], Any]) -> Any:
        """What ``make()`` derives, made on the first call and kept as ``name``."""
        if name not in self._derived:
            self._derived[name] = make()
        return self._derived[name]

    @property
    def source(self) -> str:
        """The preset name or file the scenario was loaded from."""
        return self._source

    @property
    def blocks(self) -> ServoBlocks | BenchBlocks:
        """The records of the blocks the scenario chose."""
        raise NotImplementedError

    @property
    def moving_mass(self) -> float:
        """The mass the friction acts on [kg]."""
        raise NotImplementedError

    def keys_in_use(self) -> set[str]:
        """The dotted keys its blocks read beyond their families' common ones."""
        return {key for block in self.blocks for key in block.keys}

    def _base_damping(self) -> dict[str, float]:
        """Damping that no block choice brings [N·s/m]."""
        return {}

    def _base_stiffness(self) -> dict[str, float]:
        """Stiffness that no block choice brings [N/m]."""
        return {}

    def damping_terms(self) -> dict[str, float]:
        """What damps the velocity update within a step [N·s/m], each term by the key
        (or the formula of keys) that sets it: the mechanism's own, then each block's."""
        terms = self._base_damping()
        for block in self.blocks:
            terms.update(block.damping_terms(self))
        return terms

    def stiffness_terms(self) -> dict[str, float]:
        """The stiffness acting on the mass within a step [N/m], term by term."""
        terms = self._base_stiffness()
        for block in self.blocks:
            terms.update(block.stiffness_terms(self))
        return terms

    @property
    def hydraulic_damping(self) -> float:
        """Damping of the velocity update without friction [N·s/m]."""
        friction = self.blocks.friction.damping_terms(self)
        return sum(v for k, v in self.damping_terms().items() if k not in friction)

    @property
    def stiffness(self) -> float:
        """Stiffness acting on the mass within a step, without friction [N/m]."""
        friction = self.blocks.friction.stiffness_terms(self)
        return sum(v for k, v in self.stiffness_terms().items() if k not in friction)

    @property
    def dt_limit(self) -> float:
        """Largest stable step of the velocity update [s], with what the law adds."""
        return explicit_step_limit(
            self.moving_mass, sum(self.damping_terms().values()), sum(self.stiffness_terms().values())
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
        """What sets :attr:`dt_limit`: the bound and each term it holds, by key."""
        symbol = self.moving_mass_key[0]
        return f"dt²·k/{symbol} + 2·dt·c/{symbol} < 4 with {self._limit_terms()}"

    def _limit_terms(self) -> str:
        """The mass, damping and stiffness of the bound, each term by its key."""
        damping, stiffness = self.damping_terms(), self.stiffness_terms()
        symbol, key = self.moving_mass_key
        terms = [f"{symbol} = {key} = {self.moving_mass:.4g} kg"]
        for name, unit, parts in (("c", "N·s/m", damping), ("k", "N/m", stiffness)):
            used = {label: value for label, value in parts.items() if value}
            if used:
                listed = " + ".join(f"{label} {value:.4g}" for label, value in used.items())
                terms.append(f"{name} = {sum(used.values()):.4g} {unit} ({listed})")
        return ", ".join(terms)

    @model_validator(mode="after")
    def _cross_checks(self):
        try:
            self.check()
        except ArithmeticError as error:  # a derived quantity beyond the floats
            raise ValueError(
                f"the parameters are beyond what a run can compute with ({type(error).__name__}: {error})"
            ) from None
        return self

    def check(self) -> None:
        """The checks across keys and tables, in order; the first that fails raises
        ``ValueError`` naming the key, the value and what is allowed."""
        self._stable_step()

    def _stable_step(self) -> None:
        dt = self.solver.dt
        if self.solver.chosen.exact:
            if not self.blocks.friction.exact:
                exact = ", ".join(name for name, law in FRICTION_LAWS.items() if law.exact)
                raise ValueError(
                    f"solver.method = {self.solver.method!r}: needs friction.model in {exact}, "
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
        model = type(self)
        overrides = check_overrides(overrides)
        touched = {key.partition(".")[0] for key in overrides}
        tables = [name for name in model.model_fields if name != "kind"]
        data = {name: getattr(self, name).model_dump() for name in touched if name in tables}
        for key, value in overrides.items():
            set_dotted(data, key, value, model)
        copy = self.model_copy(update=validate_tables(model, data))
        copy._derived = {}
        try:
            copy._cross_checks()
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
    """A complete, validated servomechanism scenario (docs: guide/scenarios)."""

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

    moving_mass_key: ClassVar[tuple[str, str]] = ("MJ", "actuator.mass")
    servo: ClassVar[bool] = True
    position_channel: ClassVar[str] = "xj"

    @property
    def blocks(self) -> ServoBlocks:
        return ServoBlocks(
            controller=CONTROLLERS[self.controller.kind],
            spool=SPOOL_DYNAMICS[self.servovalve.dynamics],
            characteristic=VALVE_CHARACTERISTICS[self.servovalve.characteristic],
            fluid=FLUIDS[self.actuator.fluid],
            stops=END_STOPS[self.actuator.end_stops],
            friction=FRICTION_LAWS[self.friction.model],
        )

    def effective(self) -> "Scenario":
        """The scenario with its degradations folded into the parameters they act on
        (and the degradation table back at 0): ``FSJ × (1 + growth)(1 + static
        growth)``, ``FDJ × (1 + growth)(1 + dynamic growth)``, ``CJ × (1 + viscous
        growth)``, ``CL`` + the piston leakage, ``GM × (1 − loss)``, the supply ``PS × (1
        − drop)``, the torque motor's threshold + the dead band, the transducer's play
        ``BL`` + backlash, the spool slowed as its dynamics say
        (:meth:`~ehsa.blocks.SpoolDynamics.slowed`), and what the flow loss, the supply
        drop and the spool–sleeve leakage do to the valve, which its characteristic says
        (:meth:`~ehsa.blocks.Characteristic.degraded`)."""
        d = self.degradation
        if not any(d.model_dump().values()):
            return self
        return self._once("effective", self._folded)

    def _folded(self) -> "Scenario":
        """:meth:`effective`, made."""
        d, v, a = self.degradation, self.servovalve, self.actuator
        static, dynamic = self._grown_friction()
        return self.updated(
            {
                "friction.static_force": static,
                "friction.dynamic_force": dynamic,
                "actuator.viscous_coefficient": a.viscous_coefficient * (1 + d.viscous_growth),
                "actuator.leakage_coefficient": a.leakage_coefficient + d.piston_leakage,
                "servovalve.torque_motor_gain": v.torque_motor_gain * (1 - d.torque_motor_loss),
                "servovalve.supply_pressure": v.supply_pressure * (1 - d.supply_pressure_drop),
                "servovalve.threshold": v.threshold + d.dead_band,
                "actuator.transducer_play": a.transducer_play + d.backlash,
                **self.blocks.spool.slowed(v, d.spool_slowdown),
                **self.blocks.characteristic.degraded(v, d),
                **{f"degradation.{key}": 0.0 for key in Degradation.model_fields},
            }
        )

    def _grown_friction(self) -> tuple[float, float]:
        """``FSJ`` and ``FDJ`` [N] with their growths."""
        d, f = self.degradation, self.friction
        return (
            f.static_force * (1 + d.friction_growth) * (1 + d.static_friction_growth),
            f.dynamic_force * (1 + d.friction_growth) * (1 + d.dynamic_friction_growth),
        )

    def _degradations(self) -> None:
        """Degradations that the blocks in use can take: the grown dynamic friction not
        above the grown static one, a spool with a time constant to slow."""
        d = self.degradation
        static, dynamic = self._grown_friction()
        if dynamic > static and "friction.static_force" in self.keys_in_use():
            raise ValueError(
                f"degradation.dynamic_friction_growth = {d.dynamic_friction_growth!r}: the grown FDJ = "
                f"{dynamic:.6g} N passes the grown FSJ = {static:.6g} N (degradation.static_friction_growth "
                f"= {d.static_friction_growth!r}); the dynamic force cannot exceed the static one"
            )
        if d.spool_slowdown and not self.blocks.spool.slowed(self.servovalve, d.spool_slowdown):
            raise ValueError(
                f"degradation.spool_slowdown = {d.spool_slowdown!r}: the {self.servovalve.dynamics} spool "
                "has no time constant to slow (servovalve.dynamics = 'first-order' or 'second-order')"
            )

    @property
    def moving_mass(self) -> float:
        return self.actuator.mass

    def steps_of(self, key: str) -> int:
        """A duration key as a whole number of steps (validated)."""
        table, name = key.split(".")
        return round(getattr(getattr(self, table), name) / self.solver.dt)

    def _base_damping(self) -> dict[str, float]:
        """The jack's viscous coefficient ``CJ`` (the valve's share and the speed loop
        come with their blocks)."""
        return {"actuator.viscous_coefficient": self.actuator.viscous_coefficient}

    def _base_stiffness(self) -> dict[str, float]:
        """The aerodynamic spring ``KA`` where it pulls the jack back."""
        return {"actuator.aerodynamic_stiffness": max(self.actuator.aerodynamic_stiffness, 0.0)}

    def damping_terms(self) -> dict[str, float]:
        """``c = AJ²·GP/(GQ + GP·CL) + CJ`` [N·s/m] (incompressible), the stops', the
        speed loop's and the law's: see the records' ``damping_terms``."""
        blocks = self.blocks
        terms = blocks.fluid.damping_terms(self)
        terms.update(blocks.controller.damping_terms(self))
        terms.update(self._base_damping())
        for block in (blocks.stops, blocks.friction):
            terms.update(block.damping_terms(self))
        return terms

    def stiffness_terms(self) -> dict[str, float]:
        """The chambers' ``Kh`` (compressible), the position loop's (instantaneous spool),
        ``KA``, the stops' and the law's [N/m]."""
        blocks = self.blocks
        terms = blocks.fluid.stiffness_terms(self)
        terms.update(blocks.controller.stiffness_terms(self))
        terms.update(self._base_stiffness())
        for block in (blocks.stops, blocks.friction):
            terms.update(block.stiffness_terms(self))
        return terms

    @property
    def dt_limit(self) -> float:
        """Largest stable step [s]: the fluid's bound (the reference stepping's for the incompressible
        fluid; compressible, the velocity coupled to the chamber pressures) with every
        term the blocks add; for ``solver.method = "trapezoidal"`` with an incompressible
        fluid, :attr:`trapezoidal_limits`."""
        if self.solver.chosen.in_step_events:
            return min(self.trapezoidal_limits.values())
        return self.blocks.fluid.step_limit(
            self, sum(self.damping_terms().values()), sum(self.stiffness_terms().values())
        )

    @property
    def trapezoidal_limits(self) -> dict[str, float]:
        """The bounds [s] of the second-order method's step.

        Its step (ARS(2,2,2)) takes the valve's pressure on the sliding jack and the
        position's rate implicitly (L-stable) and the rest explicitly, so the bound is
        where the step's amplification matrix on the linearised loop — spool,
        controller, jack and fluid coupled, with the end stops' and the law's stiffness
        and damping (:meth:`linear_loop`; :func:`ehsa.stability.imex_step_limit`) —
        first has an eigenvalue beyond the unit circle. A compressible fluid is
        explicit throughout, and its jack–chamber mode is stiffest at the stroke end:
        there Heun's ``|R(dt·μ)| ≤ 1`` holds for its eigenvalues ``μ``
        (:func:`ehsa.stability.heun_step_limit`). A held jack leaves the spool, the
        controller's states and the chamber pressures to the explicit part alone: the
        same bound on their own loop."""
        return dict(self._once("trapezoidal_limits", self._trapezoidal_limits))

    def _trapezoidal_limits(self) -> dict[str, float]:
        """:attr:`trapezoidal_limits`, computed."""
        explicit, implicit, moving = self._imex_parts()
        held = [i for i, state in enumerate(moving) if state not in ("xj", "v")]
        limits = {
            LOOP_BOUND: imex_step_limit(explicit, implicit),
            HELD_BOUND: imex_step_limit(explicit[held][:, held], implicit[held][:, held] * 0.0),
        }
        fluid = self.blocks.fluid
        if fluid.compressible:
            damping, stiffness = sum(self.damping_terms().values()), sum(self.stiffness_terms().values())
            limits["Heun's |R(dt·μ)| ≤ 1 on the jack–chamber mode at the stroke end"] = heun_step_limit(
                self.moving_mass, damping, stiffness, fluid.pressure_decay(self)
            )
        return limits

    def _imex_parts(self):
        """The linearised loop's matrix split as the second-order method steps it: the
        explicit part ``E`` [1/s], the stops' and the law's stiffness and damping added
        to it, the implicit part ``I`` (through an incompressible fluid the load
        pressure's push on the jack, evaluated at each stage, and ``dXJ/dt = V``), and
        the names of their states."""
        import numpy as np

        derivatives, pressure = self.linear_loop()
        states = list(derivatives)
        explicit = np.zeros((len(states), len(states)))
        for row, state in enumerate(states):
            for name, value in derivatives[state].items():
                if name in states:
                    explicit[row, states.index(name)] += value
        blocks, a = self.blocks, self.actuator
        xj, v = states.index("xj"), states.index("v")
        for block in (blocks.stops, blocks.friction):
            explicit[v, v] -= sum(block.damping_terms(self).values()) / a.mass
            explicit[v, xj] -= sum(block.stiffness_terms(self).values()) / a.mass
        implicit = np.zeros_like(explicit)
        if not blocks.fluid.compressible:
            for name, value in pressure.items():
                if name in states:
                    implicit[v, states.index(name)] = a.piston_area * value / a.mass
            implicit[xj, v] = 1.0
        return explicit - implicit, implicit, states

    def linear_loop(self) -> tuple[dict[str, dict[str, float]], dict[str, float]]:
        """The frictionless, unsaturated loop linearised (the valve's gains at null):
        each state's derivative as a linear expression (name → coefficient) of the
        states and the inputs ``com`` [m] and ``fr`` [N], each block's record giving its
        part (the controller's current, the spool's position, the fluid's pressure,
        with their states) and the jack closing the loop; and the load pressure
        ``P12``'s expression. The parameters are the scenario's own: fold the
        degradations in first (:meth:`effective`)."""
        blocks, v, a = self.blocks, self.servovalve, self.actuator
        derivatives: dict[str, dict[str, float]] = {}
        error = {"com": 1.0, "xj": -1.0}
        current = blocks.controller.current(self, error, derivatives)
        target = scaled(current, v.torque_motor_gain / v.feedback_spring)
        spool = blocks.spool.spool(v, target, derivatives)
        pressure = blocks.fluid.pressure(self, spool, derivatives)
        derivatives["xj"] = {"v": 1.0}
        derivatives["v"] = scaled(
            summed(
                scaled(pressure, a.piston_area),
                {"v": -a.viscous_coefficient, "fr": -1.0, "xj": -a.aerodynamic_stiffness},
            ),
            1 / a.mass,
        )
        return derivatives, pressure

    @property
    def position_stiffness(self) -> float:
        """``K = AJ·GP·GM·GAP/KFS`` [N/m]: the force on a jack at rest per metre of
        position error once the spool has settled (valve and current unsaturated; GP
        at null)."""
        v = self.servovalve
        gp, _ = self.blocks.characteristic.null_gains(v)
        return (
            self.actuator.piston_area
            * gp
            * v.torque_motor_gain
            * self.controller.proportional_gain
            / v.feedback_spring
        )

    def _dt_limit_formula(self) -> str:
        fluid = self.blocks.fluid
        if self.solver.chosen.in_step_events:
            formula = min(self.trapezoidal_limits.items(), key=lambda item: item[1])[0]
            if formula in (LOOP_BOUND, HELD_BOUND):
                how = (
                    "every stage explicit"
                    if fluid.compressible
                    else "the valve's pressure on the jack implicit"
                )
                return f"{formula}, {how}: set by {self._loop_terms()}"
            return f"{formula}, with {self._limit_terms()}"
        damping = self.damping_terms()
        used = {label for label, value in {**damping, **self.stiffness_terms()}.items() if value}
        if not fluid.compressible and used <= {"AJ²·GP/GQ", "actuator.viscous_coefficient"}:
            return (
                f"2·MJ/(AJ²·GP/GQ + CJ), set by the valve's AJ²·GP/GQ = "
                f"{damping['AJ²·GP/GQ']:.4g} N·s/m and actuator.viscous_coefficient CJ"
            )
        return f"{fluid.limit_formula(self)} with {self._limit_terms()}"

    def _loop_terms(self) -> str:
        """What the loop's bound depends on: the position loop's stiffness and the
        keys of the spool, controller and fluid in use, by key."""
        terms = [f"K = AJ·GP·GM·GAP/KFS = {self.position_stiffness:.4g} N/m"]
        blocks = self.blocks
        for block in (blocks.spool, blocks.controller, blocks.fluid):
            for key in block.keys:
                table, name = key.split(".")
                terms.append(f"{key} = {getattr(getattr(self, table), name):.4g}")
        return ", ".join(terms)

    def check(self) -> None:
        self._valve_pressures()
        self._chambers()
        self._degradations()
        self._trapezoidal_structure()  # before the bound, which steps the degradations' own scenario
        super().check()
        self._spool_step()
        self._whole_steps()
        self._trim_or_given()
        self._event_structure()

    def _valve_pressures(self) -> None:
        v = self.servovalve
        if "servovalve.return_pressure" in self.keys_in_use() and v.return_pressure >= v.supply_pressure:
            raise ValueError(
                f"servovalve.return_pressure = {v.return_pressure!r}: must be below "
                f"servovalve.supply_pressure = {v.supply_pressure!r}"
            )
        characteristic = self.blocks.characteristic
        gains = dict(zip(("pressure gain GP", "flow gain GQ"), characteristic.null_gains(v)))
        for name, value in gains.items():
            if not 0 < value < math.inf:
                raise ValueError(
                    f"the valve's {name} at null comes out as {value:.4g}: "
                    f"{', '.join(characteristic.keys)} are beyond what a run can "
                    "compute with"
                )

    def _chambers(self) -> None:
        a = self.actuator
        if (
            "actuator.chamber_volume" in self.keys_in_use()
            and a.chamber_volume <= a.piston_area * a.stroke_limit
        ):
            raise ValueError(
                f"actuator.chamber_volume = {a.chamber_volume!r}: must exceed the swept "
                f"volume AJ·XJM = {a.piston_area * a.stroke_limit:.4g} m³, so that no "
                "chamber empties at an end stop"
            )

    def _spool_step(self) -> None:
        dt, spool = self.solver.dt, self.blocks.spool
        limit = spool.step_limit(self.servovalve)
        if not self.solver.chosen.stepped:
            return  # no step: the event-located solution solves the exact spools only
        if self.solver.chosen.in_step_events or limit is None:
            return  # a second-order method's own bounds hold the spool's
        bound, formula = limit
        if dt >= bound:
            raise ValueError(
                f"solver.dt = {dt!r}: must be below {formula} = {bound:.4g} s for {spool.name} spool dynamics"
            )

    def _whole_steps(self) -> None:
        for key in ("controller.sample_time", "controller.delay", "sensor.delay"):
            table, name = key.split(".")
            value = getattr(getattr(self, table), name)
            if key.endswith("delay") and value > self.solver.duration:
                raise ValueError(
                    f"{key} = {value!r}: must not exceed solver.duration = "
                    f"{self.solver.duration!r} (a longer delay never reaches the run)"
                )
            ratio = value / self.solver.dt
            if value and not (
                ratio < MAX_STEPS and math.isclose(round(ratio) * self.solver.dt, value, rel_tol=1e-9)
            ):
                raise ValueError(
                    f"{key} = {value!r}: must be a whole multiple of solver.dt = {self.solver.dt!r}"
                )

    def _trim_or_given(self) -> None:
        if self.solver.initial_state != "trim":
            return
        given = {
            "actuator.initial_position": self.actuator.initial_position,
            "actuator.initial_velocity": self.actuator.initial_velocity,
            "servovalve.initial_position": self.servovalve.initial_position,
        }
        for key, value in given.items():
            if value != 0:
                raise ValueError(
                    f"{key} = {value!r}: must be 0 with solver.initial_state = 'trim', "
                    "which computes the initial state"
                )

    def _event_structure(self) -> None:
        """``solver.method = "event"`` solves the blocks whose records are ``exact`` and
        a continuous, ideal loop."""
        if not self.solver.chosen.exact:
            return
        blocks = self.blocks
        for family in ("controller", "spool"):
            self._exact(family, getattr(blocks, family))
        self._ideal_loop()
        for family in ("stops", "fluid", "characteristic"):
            self._exact(family, getattr(blocks, family))

    def _ideal_loop(self) -> None:
        """The continuous, ideal loop the event-located and the trapezoidal methods
        solve: no sampling, delays, sensor noise or rounding, torque-motor dead band
        or hysteresis, or play in the transducer's linkage."""
        imperfect = {
            "servovalve.threshold": self.servovalve.threshold,
            "servovalve.hysteresis": self.servovalve.hysteresis,
            "controller.sample_time": self.controller.sample_time,
            "controller.delay": self.controller.delay,
            "sensor.noise": self.sensor.noise,
            "sensor.quantum": self.sensor.quantum,
            "sensor.delay": self.sensor.delay,
            "actuator.transducer_play": self.actuator.transducer_play,
            "degradation.backlash": self.degradation.backlash,
            "degradation.dead_band": self.degradation.dead_band,
        }
        method = self.solver.method
        for key, value in imperfect.items():
            if value:
                raise ValueError(
                    f"{key} = {value!r}: solver.method = {method!r} needs it 0 (a continuous, ideal loop)"
                )

    def _trapezoidal_structure(self) -> None:
        """``solver.method = "trapezoidal"`` steps the friction laws' event forms (those
        of the exact reference) in an ideal loop, every other block as it is; its
        derivative filter is a state, so it needs a time constant."""
        if not self.solver.chosen.in_step_events:
            return
        if not self.blocks.friction.exact:
            exact = ", ".join(name for name, law in FRICTION_LAWS.items() if law.exact)
            raise ValueError(
                f"friction.model = {self.friction.model!r}: solver.method = {self.solver.method!r} steps "
                f"the laws with an event form: {exact}"
            )
        self._ideal_loop()
        c = self.controller
        if self.blocks.controller.derivative and c.derivative_filter_time == 0:
            raise ValueError(
                f"controller.derivative_filter_time = 0: solver.method = {self.solver.method!r} needs it "
                "> 0 (it integrates the derivative's filter as a state)"
            )

    @staticmethod
    def _exact(family: str, block) -> None:
        key, registry = FAMILIES[family]
        if not block.exact:
            solved = " and ".join(repr(name) for name, b in registry.items() if b.exact)
            raise ValueError(
                f"{key} = {block.name!r}: solver.method = 'event' solves the {solved} {_EXACT_NOUNS[family]}"
            )


#: How the event-located reference's messages call each family's choices.
_EXACT_NOUNS = {
    "controller": "controllers",
    "spool": "spools",
    "characteristic": "characteristic",
    "fluid": "fluid",
    "stops": "stops",
}


class MechanismScenario(_Scenario):
    """A friction test bench scenario (``kind = "mechanism"``)."""

    kind: Literal["mechanism"] = Field(description="scenario kind")
    solver: Solver
    mechanism: Mechanism
    force: Signal = Field(description="external force on the mass [N], towards +x")
    friction: Friction

    moving_mass_key: ClassVar[tuple[str, str]] = ("m", "mechanism.mass")
    servo: ClassVar[bool] = False
    position_channel: ClassVar[str] = "x"

    @property
    def blocks(self) -> BenchBlocks:
        return BenchBlocks(friction=FRICTION_LAWS[self.friction.model])

    @property
    def moving_mass(self) -> float:
        return self.mechanism.mass

    def _base_damping(self) -> dict[str, float]:
        return {"mechanism.damping": self.mechanism.damping}

    def _base_stiffness(self) -> dict[str, float]:
        return {"mechanism.stiffness": self.mechanism.stiffness}


SCENARIO_KINDS: dict[str, type[_Scenario]] = {"ehsa": Scenario, "mechanism": MechanismScenario}
