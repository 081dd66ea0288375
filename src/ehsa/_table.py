"""The base of every configuration table (strict, closed, immutable) and the one place
a key is described: :func:`key`."""

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class Table(BaseModel):
    """A TOML table of a scenario: unknown keys, wrong types and non-finite numbers are
    errors (an integer is accepted where a float is expected)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


def key(
    description: str,
    symbol: str | None = None,
    unit: str = "",
    allowed: str | None = None,
    **constraints: Any,
) -> Any:
    """A scenario key, described once: what it is, its ``symbol`` (the paper's, where it
    has one), its SI ``unit`` (``"-"`` for a ratio, ``"signal"`` for a signal's values,
    in the unit of what the signal drives) and pydantic's ``constraints`` (``gt``,
    ``ge``…), with ``allowed`` where a cross-key check says more than they do. The
    README's key tables, ``ehsa keys`` and ``ehsa show``'s comments are made from it."""
    extra = {"symbol": symbol, "unit": unit, "allowed": allowed}
    return Field(description=description, json_schema_extra=extra, **constraints)


def clause(key: str, error: Any) -> str:
    """One pydantic error about ``key`` in a file's words."""
    if error["type"] == "extra_forbidden":
        return f"{key}: unknown key"
    if error["type"] == "missing":
        return f"{key}: missing (a required key here)"
    if error["type"] in ("model_type", "model_attributes_type", "dict_type"):  # not the schema's class
        return f"{key} = {error['input']!r}: Input should be a valid dictionary (a TOML table of keys)"
    return f"{key} = {error['input']!r}: {error['msg']}"
