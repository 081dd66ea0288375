"""Dotted scenario keys (``friction.static_force``): where they lead in a scenario's
tables, how overrides are laid over them, and how validation errors become one-line
messages that name the key, the value and what is allowed."""

import functools
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Annotated, Any

from pydantic import BaseModel, TypeAdapter, ValidationError

from ..errors import ScenarioError


def check_overrides(overrides: Any) -> Mapping[str, Any]:
    """``overrides`` if it maps dotted keys (strings) to values, else ``TypeError``;
    numpy scalars and arrays, and tuples, become plain values and lists."""
    if overrides is None:
        return {}
    if isinstance(overrides, Mapping) and all(isinstance(k, str) for k in overrides):
        return {key: _plain(value) for key, value in overrides.items()}
    raise TypeError(
        "overrides: expected a mapping of dotted keys to values, e.g. "
        f"{{'solver.dt': 5e-7}}, got {type(overrides).__name__} {overrides!r:.60}"
    )


def dotted_tables(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Overrides with their ``[overrides.solver]`` tables (``solver = {dt = …}``)
    spelled as dotted keys (``"solver.dt"``), as sweep and fit files may write them."""
    flat: dict[str, Any] = {}
    for key, value in overrides.items():
        if isinstance(value, dict) and "." not in key:
            flat.update({f"{key}.{name}": inner for name, inner in value.items()})
        else:
            flat[key] = value
    return flat


def _plain(value: Any) -> Any:
    """A value as TOML would give it: numpy scalars and arrays (anything with
    ``tolist``) and tuples as Python numbers and lists."""
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return value.tolist()
    return value


def validate_tables(model: type[BaseModel], tables: Mapping[str, Any]) -> dict[str, Any]:
    """Validate some of ``model``'s tables on their own (``{name: plain values}``);
    errors name the dotted key as a whole scenario's would."""
    validated, errors = {}, []
    for name, table in tables.items():
        try:
            validated[name] = _table_adapter(model, name).validate_python(table)
        except ValidationError as error:
            errors += [{**e, "loc": (name, *e["loc"])} for e in error.errors()]
    if errors:
        raise ScenarioError("; ".join(describe(e, model) for e in errors))
    return validated


@functools.cache
def _table_adapter(model: type[BaseModel], name: str) -> TypeAdapter:
    field = model.model_fields[name]
    return TypeAdapter(Annotated[field.annotation, field])


#: Tables whose ``kind`` selects their keys (the signals' shapes).
SHAPED_TABLES = {"command", "load", "force"}


def lay_over(base: dict[str, Any], layer: Mapping[str, Any]) -> None:
    """Lay the tables of ``layer`` over ``base``, key by key; a signal table that
    changes its ``kind`` (its shape) replaces the base's table whole."""
    for name, table in layer.items():
        under = base.get(name)
        reshaped = (
            name in SHAPED_TABLES
            and isinstance(table, Mapping)
            and isinstance(under, dict)
            and table.get("kind", under.get("kind")) != under.get("kind")
        )
        if isinstance(table, Mapping) and isinstance(under, dict) and not reshaped:
            under.update(table)
        else:
            base[name] = dict(table) if isinstance(table, Mapping) else table


def set_dotted(data: dict[str, Any], key: str, value: Any, model: type[BaseModel]) -> None:
    table, sep, name = key.partition(".")
    if not sep or "." in name or not name:
        raise ScenarioError(f"override {key!r}: expected TABLE.KEY, e.g. solver.dt")
    tables = [t for t in model.model_fields if t != "kind"]
    if table not in tables:
        raise ScenarioError(f"override {key!r}: unknown table {table!r} (allowed: {', '.join(tables)})")
    lay_over(data, {table: {name: value}})


def check_key(scenario: BaseModel, key: str, where: str, shapes: Sequence[str] = ()) -> None:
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
        by_kind = {
            typing.get_args(m.model_fields["kind"].annotation)[0]: m
            for m in typing.get_args(model.model_fields[table].annotation)
        }
        allowed = {
            field
            for kind in {current.kind, *shapes}
            if kind in by_kind
            for field in by_kind[kind].model_fields
        }
    else:
        allowed = set(type(current).model_fields)
    if name not in allowed:
        hint = f"; {_KEY_HINTS[key]}" if key in _KEY_HINTS else ""
        listed = [f for f in type(current).model_fields if f in allowed] + sorted(
            allowed - set(type(current).model_fields)
        )
        raise ScenarioError(
            f"{where}: unknown key {name!r} of [{table}] (allowed: {', '.join(listed)}){hint}"
        )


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


def describe(error: Mapping[str, Any], model: type[BaseModel]) -> str:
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
    if error["type"] in ("model_type", "model_attributes_type", "dict_type"):
        return f"{key} = {error['input']!r}: Input should be a valid dictionary (a TOML table of keys)"
    if error["type"] == "union_tag_invalid":
        given = error["input"].get("kind") if isinstance(error["input"], Mapping) else error["ctx"]["tag"]
        return f"{key}.kind = {given!r}: Input should be {error['ctx']['expected_tags']}"
    return f"{key} = {error['input']!r}: {error['msg']}"
