"""Where scenarios come from: presets, TOML files and dotted-key overrides, merged over
the reference set and validated into one-line error messages."""

import functools
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, TypeAdapter, ValidationError

from ..errors import ScenarioError
from .kinds import SCENARIO_KINDS, MechanismScenario, Scenario, _Scenario

REFERENCE_FILES = {"ehsa": "reference.toml", "mechanism": "reference-mechanism.toml"}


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
    Raises :class:`~ehsa.errors.ScenarioError` naming every bad key, ``TypeError``
    for a ``source`` or ``overrides`` of the wrong type.
    """
    if not isinstance(source, (str, Path)):
        raise TypeError(f"load_scenario(source): expected a preset name or a TOML path, got "
                        f"{type(source).__name__} (overrides go in the second argument)")
    layer = _read_source(source)
    return _resolve(layer.get("kind", "ehsa"), layer, overrides, str(source))


def reference_scenario(
    kind: str = "ehsa", overrides: Mapping[str, Any] | None = None
) -> Scenario | MechanismScenario:
    """The reference parameter set of a scenario ``kind`` itself, with ``overrides``."""
    return _resolve(kind, {}, overrides, f"reference ({kind})")


def check_overrides(overrides: Any) -> Mapping[str, Any]:
    """``overrides`` if it maps dotted keys (strings) to values, else ``TypeError``."""
    if overrides is None:
        return {}
    if not isinstance(overrides, Mapping) or not all(isinstance(k, str) for k in overrides):
        raise TypeError("overrides: expected a mapping of dotted keys to values, e.g. "
                        f"{{'solver.dt': 5e-7}}, got {type(overrides).__name__} {overrides!r:.60}")
    return overrides


def _resolve(kind, layer, overrides, source) -> Scenario | MechanismScenario:
    overrides = check_overrides(overrides)
    if not isinstance(kind, str) or kind not in SCENARIO_KINDS:
        raise ScenarioError(f"kind = {kind!r}: must be one of {', '.join(map(repr, SCENARIO_KINDS))}")
    data = tomllib.loads(_preset_text(REFERENCE_FILES[kind].removesuffix(".toml")))
    _lay_over(data, layer)
    for key, value in overrides.items():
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


def validate_tables(model: type[_Scenario], tables: Mapping[str, Any]) -> dict[str, Any]:
    """Validate some of ``model``'s tables on their own (``{name: plain values}``);
    errors name the dotted key as a whole scenario's would."""
    validated, errors = {}, []
    for name, table in tables.items():
        try:
            validated[name] = _table_adapter(model, name).validate_python(table)
        except ValidationError as error:
            errors += [{**e, "loc": (name, *e["loc"])} for e in error.errors()]
    if errors:
        raise ScenarioError("; ".join(_describe(e, model) for e in errors))
    return validated


@functools.cache
def _table_adapter(model: type[_Scenario], name: str) -> TypeAdapter:
    field = model.model_fields[name]
    return TypeAdapter(Annotated[field.annotation, field])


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


def check_key(scenario: _Scenario, key: str, where: str, shapes: Sequence[str] = ()) -> None:
    """Refuse a dotted ``key`` that ``scenario`` has no place for, naming it as
    ``where`` (``parameters.friction.statc_force``); a signal table's keys are those of
    its shape, or of any of ``shapes`` (the kinds it is given elsewhere)."""
    model = type(scenario)
    table, sep, name = key.partition(".")
    if not sep or "." in name or not name:
        raise ScenarioError(f"{where}: expected TABLE.KEY, e.g. solver.dt")
    tables = [t for t in model.model_fields if t != "kind"]
    if table not in tables:
        raise ScenarioError(f"{where}: unknown table {table!r} (allowed: {', '.join(tables)})")
    current = getattr(scenario, table)
    if table in SHAPED_TABLES:
        by_kind = {typing.get_args(m.model_fields["kind"].annotation)[0]: m
                   for m in typing.get_args(model.model_fields[table].annotation)}
        allowed = {field for kind in {current.kind, *shapes} if kind in by_kind
                   for field in by_kind[kind].model_fields}
    else:
        allowed = set(type(current).model_fields)
    if name not in allowed:
        hint = f"; {_KEY_HINTS[key]}" if key in _KEY_HINTS else ""
        listed = [f for f in type(current).model_fields if f in allowed] + sorted(allowed - set(type(current).model_fields))
        raise ScenarioError(f"{where}: unknown key {name!r} of [{table}] (allowed: {', '.join(listed)}){hint}")


def key_unit(kind: str, key: str) -> str:
    """The SI unit of the dotted scenario ``key`` of a scenario ``kind`` (``"N"``,
    ``"m²/s"``; ``"-"`` for a ratio; ``""`` where none is stated), from its field's
    description (a signal's values in the unit of what it drives, :data:`SIGNAL_UNITS`)."""
    table, _, name = key.partition(".")
    field = SCENARIO_KINDS[kind].model_fields.get(table)
    if field is None:
        return ""
    members = typing.get_args(field.annotation) or (field.annotation,)
    for member in members:
        described = getattr(member, "model_fields", {}).get(name)
        if described is not None and described.description and "[" in described.description:
            unit = described.description.split("[", 1)[1].split("]", 1)[0]
            return SIGNAL_UNITS.get(table, unit) if unit == "signal" else unit
    return ""


#: The unit of each signal table's values.
SIGNAL_UNITS = {"command": "m", "load": "N", "force": "N"}


#: Unknown keys that users reach for, and where the concept lives instead.
_KEY_HINTS = {
    "friction.sigma2": "LuGre's viscous term σ2 is actuator.viscous_coefficient "
    "(mechanism.damping on the bench): one key per concept",
}


def _locate(model: type[BaseModel], loc: tuple) -> tuple[str, type[BaseModel]]:
    """The dotted key of a pydantic error location, and the table that holds it
    (a signal's shape tag, which pydantic adds to the location, is dropped, as are the
    names of the alternatives of a scalar union)."""
    parts, table, key = list(loc), model, []
    while parts:
        part = parts.pop(0)
        key.append(str(part))
        field = table.model_fields.get(part) if isinstance(part, str) else None
        if field is None or not parts:
            break
        annotation = field.annotation
        union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
        members = typing.get_args(annotation) if union else (annotation,)
        tables = [m for m in members if isinstance(m, type) and issubclass(m, BaseModel)]
        if len(tables) > 1:  # a signal: its shapes, by their kind
            shapes = {typing.get_args(m.model_fields["kind"].annotation)[0]: m for m in tables}
            table = shapes.get(parts[0], table)
            if parts[0] in shapes:
                parts.pop(0)
        elif tables:
            table = tables[0]
        else:  # a scalar or a list: what pydantic adds names the alternative tried
            parts = [p for p in parts if isinstance(p, int)]
            break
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
        given = error["input"].get("kind") if isinstance(error["input"], Mapping) else error["ctx"]["tag"]
        return f"{key}.kind = {given!r}: Input should be {error['ctx']['expected_tags']}"
    return f"{key} = {error['input']!r}: {error['msg']}"
