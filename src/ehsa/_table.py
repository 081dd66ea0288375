"""The base of every configuration table: strict, closed, immutable."""

from pydantic import BaseModel, ConfigDict


class Table(BaseModel):
    """A TOML table of a scenario: unknown keys, wrong types and non-finite numbers are
    errors (an integer is accepted where a float is expected)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)
