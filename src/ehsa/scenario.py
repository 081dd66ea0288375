"""Scenarios: the configuration contract of SPEC §8, its validation and its sources.

A scenario is the reference parameter set (``presets/reference.toml``, SPEC §7) with a
preset or a TOML file laid over it, then dotted-key overrides. Every key is checked:
unknown keys, wrong types, values outside their range and a step above the stability
limit of the reference stepping (SPEC §4) are :class:`~ehsa.errors.ScenarioError`.
"""

import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import tomli_w
from pydantic import Field, PrivateAttr, ValidationError, model_validator

from ._table import Table
from .blocks import FRICTION_LAWS, SPOOL_DYNAMICS
from .errors import ScenarioError
from .signals import StepSignal

FrictionModel = Literal[tuple(FRICTION_LAWS)]
SpoolDynamics = Literal[tuple(SPOOL_DYNAMICS)]


class Solver(Table):
    """The fixed-step grid ``t[i] = i·dt``, ``i = 0 … round(duration/dt)``."""

    dt: float = Field(gt=0, description="integration step [s]")
    duration: float = Field(gt=0, description="simulated time [s]")
    output_dt: float = Field(gt=0, description="trace sampling interval [s], k·dt")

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


class Controller(Table):
    """Proportional position control, ``Cor = GAP·Err`` saturated to ``±CorMax``."""

    proportional_gain: float = Field(ge=0, description="GAP [A/m]")
    current_limit: float = Field(gt=0, description="CorMax [A]")


class Servovalve(Table):
    """Two-stage flapper-nozzle servovalve: torque motor, spool and linearised flow."""

    dynamics: SpoolDynamics = Field(description="spool dynamics")
    torque_motor_gain: float = Field(gt=0, description="GM [N/A]")
    feedback_spring: float = Field(gt=0, description="KFS [N/m]")
    time_constant: float = Field(gt=0, description="TS [s], first-order dynamics")
    spool_limit: float = Field(gt=0, description="XSM [m]")
    pressure_gain: float = Field(gt=0, description="GP [Pa/m]")
    flow_gain: float = Field(gt=0, description="GQ [m²/s]")
    supply_pressure: float = Field(gt=0, description="PS [Pa]")


class Actuator(Table):
    """Symmetric double-acting jack with inelastic end stops."""

    piston_area: float = Field(gt=0, description="AJ [m²]")
    mass: float = Field(gt=0, description="MJ [kg]")
    viscous_coefficient: float = Field(ge=0, description="CJ [N·s/m]")
    stroke_limit: float = Field(gt=0, description="XJM [m]")


class Friction(Table):
    """Dry friction on the rod; the laws are in :data:`ehsa.blocks.FRICTION_LAWS`."""

    model: FrictionModel = Field(description="friction law")
    static_force: float = Field(ge=0, description="FSJ [N]")
    dynamic_force: float = Field(ge=0, description="FDJ [N]")
    viscous_gain: float = Field(gt=0, description="CHV [N·s/m], hyperviscous")
    opposing_efficiency: float = Field(gt=0, le=1, description="ηopp [-], load-sensitive")
    aiding_efficiency: float = Field(ge=-1, le=1, description="ηaid [-], load-sensitive")

    @model_validator(mode="after")
    def _static_at_least_dynamic(self):
        if self.static_force < self.dynamic_force:
            raise ValueError(
                f"friction.static_force = {self.static_force!r}: must be ≥ "
                f"friction.dynamic_force = {self.dynamic_force!r}"
            )
        return self


class Scenario(Table):
    """A complete, validated scenario (SPEC §8)."""

    solver: Solver
    command: StepSignal = Field(description="commanded position Com [m]")
    load: StepSignal = Field(description="external load FR [N]")
    controller: Controller
    servovalve: Servovalve
    actuator: Actuator
    friction: Friction

    _source: str = PrivateAttr(default="")

    @property
    def source(self) -> str:
        """The preset name or file the scenario was loaded from."""
        return self._source

    @property
    def hydraulic_damping(self) -> float:
        """``c = AJ²·GP/GQ + CJ`` [N·s/m], the damping the velocity update carries."""
        a, v = self.actuator, self.servovalve
        return a.piston_area**2 * v.pressure_gain / v.flow_gain + a.viscous_coefficient

    @property
    def dt_limit(self) -> float:
        """Largest stable step of the velocity update, ``2·MJ/c`` [s]."""
        return 2 * self.actuator.mass / self.hydraulic_damping

    @property
    def hyperviscous_dt_limit(self) -> float:
        """Step above which the hyperviscous law chatters, ``2·MJ/(c + CHV)`` [s]."""
        return 2 * self.actuator.mass / (self.hydraulic_damping + self.friction.viscous_gain)

    @property
    def position_stiffness(self) -> float:
        """``K = AJ·GP·GM·GAP/KFS`` [N/m]: the force on a jack at rest per metre of
        position error once the spool has settled (valve and current unsaturated)."""
        v = self.servovalve
        return (
            self.actuator.piston_area * v.pressure_gain * v.torque_motor_gain
            * self.controller.proportional_gain / v.feedback_spring
        )

    @model_validator(mode="after")
    def _stable_step(self):
        dt = self.solver.dt
        if dt >= self.dt_limit:
            raise ValueError(
                f"solver.dt = {dt!r}: must be below the stability limit "
                f"2·MJ/(AJ²·GP/GQ + CJ) = {self.dt_limit:.4g} s of this scenario"
            )
        if self.servovalve.dynamics == "first-order" and dt >= 2 * self.servovalve.time_constant:
            raise ValueError(
                f"solver.dt = {dt!r}: must be below 2·servovalve.time_constant = "
                f"{2 * self.servovalve.time_constant:.4g} s for first-order spool dynamics"
            )
        return self

    def updated(self, overrides: Mapping[str, Any]) -> "Scenario":
        """A copy with dotted-key ``overrides`` applied, validated like a file."""
        data = self.to_dict()
        for key, value in overrides.items():
            _set_dotted(data, key, value)
        return _validate(data, self.source)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as nested tables of plain values."""
        return self.model_dump()

    def to_toml(self) -> str:
        """The resolved scenario as a TOML document that loads back to itself."""
        return tomli_w.dumps(self.to_dict())


# ------------------------------------------------------------------------- sources
def presets() -> list[str]:
    """Names of the built-in scenarios."""
    files = resources.files("ehsa") / "presets"
    return sorted(
        f.name.removesuffix(".toml")
        for f in files.iterdir()
        if f.name.endswith(".toml") and f.name != "reference.toml"
    )


def preset_description(name: str) -> str:
    """The first comment line of a preset file: what the preset is."""
    text = (resources.files("ehsa") / "presets" / f"{name}.toml").read_text(encoding="utf-8")
    return text.splitlines()[0].lstrip("# ").strip()


def load_scenario(source: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load a scenario from a preset name or a TOML file, then apply ``overrides``.

    ``overrides`` maps dotted keys to values, e.g.
    ``{"friction.model": "hyperviscous", "solver.dt": 5e-7}``.
    Raises :class:`~ehsa.errors.ScenarioError` naming every bad key.
    """
    data = _reference()
    _lay_over(data, _read_source(source))
    for key, value in (overrides or {}).items():
        _set_dotted(data, key, value)
    return _validate(data, str(source))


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


def _validate(data: Mapping[str, Any], source: str) -> Scenario:
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as error:
        raise ScenarioError("; ".join(_describe(e) for e in error.errors())) from None
    scenario._source = source
    return scenario


def _reference() -> dict[str, Any]:
    text = (resources.files("ehsa") / "presets" / "reference.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def _read_source(source: str | Path) -> dict[str, Any]:
    if isinstance(source, str) and source in presets():
        path = resources.files("ehsa") / "presets" / f"{source}.toml"
    else:
        path = Path(source)
        if not path.is_file():
            raise ScenarioError(
                f"scenario {str(source)!r}: neither a preset ({', '.join(presets())}) "
                "nor an existing TOML file"
            )
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ScenarioError(f"scenario {str(source)!r}: not valid TOML ({error})") from None


def _lay_over(base: dict[str, Any], layer: Mapping[str, Any]) -> None:
    """Lay the tables of ``layer`` over ``base``, key by key."""
    for name, table in layer.items():
        if isinstance(table, Mapping) and isinstance(base.get(name), dict):
            base[name].update(table)
        else:
            base[name] = table


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    table, sep, name = key.partition(".")
    if not sep or "." in name or not name:
        raise ScenarioError(f"override {key!r}: expected TABLE.KEY, e.g. solver.dt")
    if table not in Scenario.model_fields:
        raise ScenarioError(
            f"override {key!r}: unknown table {table!r} "
            f"(allowed: {', '.join(Scenario.model_fields)})"
        )
    data.setdefault(table, {})[name] = value


def _describe(error: Mapping[str, Any]) -> str:
    """One clause per pydantic error: the dotted key, the value, what is allowed."""
    key = ".".join(str(part) for part in error["loc"])
    if error["type"] == "extra_forbidden":
        table = Scenario
        for part in error["loc"][:-1]:
            table = table.model_fields[part].annotation
        kind = "table" if table is Scenario else "key"
        return f"{key}: unknown {kind} (allowed: {', '.join(table.model_fields)})"
    if error["type"] == "value_error":
        return str(error["ctx"]["error"])
    return f"{key} = {error['input']!r}: {error['msg']}"
