"""Every scenario key described from its one declaration (:func:`ehsa._table.key`): its
symbol, unit, default (the reference set), allowed range and meaning, as rows, as the
documentation's tables, and as the comments of a resolved TOML."""

import re
import typing
from dataclasses import dataclass
from typing import Any

import tomli_w
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from ..errors import ScenarioError
from .keys import SHAPED_TABLES
from .kinds import SCENARIO_KINDS
from .loading import SIGNAL_UNITS, reference_scenario


@dataclass(frozen=True)
class KeyInfo:
    """One key of a scenario kind, as its field declares it."""

    key: str
    symbol: str
    unit: str
    default: Any
    allowed: str
    description: str
    choices: tuple[str, ...] = ()  # the words it allows, where it is a choice


def choices(field: FieldInfo, shaped: bool = False) -> tuple[str, ...]:
    """The words ``field`` allows where it is a choice (a signal's ``kind``: every
    shape when ``shaped``), else ``()``."""
    if shaped:
        return tuple(signal_shapes())
    if typing.get_origin(field.annotation) is typing.Literal:
        return tuple(a for a in typing.get_args(field.annotation) if isinstance(a, str))
    return ()


def allowed(field: FieldInfo, quote: str = "`") -> str:
    """The allowed values of ``field``: its declared ``allowed`` text, its choices (each
    between ``quote``), or its bounds (``> 0``, ``(0, 1]``…)."""
    extra = field.json_schema_extra or {}
    if extra.get("allowed"):
        return extra["allowed"]
    choices = [a for a in typing.get_args(field.annotation) if isinstance(a, str)]
    if typing.get_origin(field.annotation) is typing.Literal and choices:
        return ", ".join(f"{quote}{c}{quote}" for c in choices)
    bounds = {
        type(m).__name__: getattr(m, type(m).__name__.lower())
        for m in field.metadata
        if type(m).__name__ in ("Gt", "Ge", "Lt", "Le")
    }
    low = ("(", bounds["Gt"]) if "Gt" in bounds else ("[", bounds["Ge"]) if "Ge" in bounds else None
    high = (")", bounds["Lt"]) if "Lt" in bounds else ("]", bounds["Le"]) if "Le" in bounds else None
    number = lambda x: f"{x:g}".replace("-", "−")  # noqa: E731
    if low and high:
        return f"{low[0]}{number(low[1])}, {number(high[1])}{high[0]}"
    if low:
        return f"{'>' if low[0] == '(' else '≥'} {number(low[1])}"
    if high:
        return f"{'<' if high[0] == ')' else '≤'} {number(high[1])}"
    return "any"


def scenario_tables(kind: str, scenario: Any = None) -> dict[str, type[BaseModel]]:
    """The tables of a scenario kind, each as the model its reference set (or
    ``scenario``) uses: a signal table's model is that of its shape."""
    model = SCENARIO_KINDS[kind]
    scenario = reference_scenario(kind) if scenario is None else scenario
    return {name: type(getattr(scenario, name)) for name in model.model_fields if name != "kind"}


def key_infos(kind: str = "ehsa", table: str | None = None, scenario: Any = None) -> list[KeyInfo]:
    """Every key of a scenario ``kind`` (or of one ``table``), with the reference set's
    value as its default; a signal table's keys are those of its reference shape. Given
    a ``scenario`` of that kind, its own shapes and values instead."""
    scenario = reference_scenario(kind) if scenario is None else scenario
    values = scenario.to_dict()
    rows = []
    for name, model in scenario_tables(kind, scenario).items():
        if table is not None and name != table:
            continue
        rows += [_key_info(name, f, field, values[name].get(f)) for f, field in model.model_fields.items()]
    return rows


def _key_info(table: str, name: str, field: FieldInfo, value: Any) -> KeyInfo:
    """The :class:`KeyInfo` of the key ``table.name`` declared by ``field``, at ``value``
    (a signal's unit is its table's: m for the command, N for a load or force)."""
    extra = field.json_schema_extra or {}
    unit = extra.get("unit", "")
    unit = SIGNAL_UNITS.get(table, unit) if unit == "signal" else unit
    shaped = name == "kind" and table in SHAPED_TABLES
    return KeyInfo(
        f"{table}.{name}",
        extra.get("symbol") or "",
        unit,
        value,
        allowed(field),
        field.description or "",
        choices(field, shaped),
    )


#: A reference to the code or the design notes: a role (``:data:`ehsa.blocks.X```), a
#: "see ``Name``", a "SPEC §4".
_REFERENCE = re.compile(r":\w+:`[^`]*`|\bsee ``[^`]*``|\bSPEC §[\d.]+")
_ROLE = re.compile(r":\w+:`~?(?:([^`<]*?)\s*<[^`]*>|([^`]*))`")


def plain_text(markup: str) -> str:
    """A docstring's or a key's reST ``markup`` as plain words for a reader without the
    sources (the explorer's page): a remark that refers to the code or the design
    notes (a clause in parentheses, or after "; ") is left out, another role shows its
    title or the last part of its name, literals are bare, whitespace is one space."""

    def without_references(clauses: str) -> str:
        return "; ".join(c for c in clauses.split("; ") if not _REFERENCE.search(c))

    def parenthesis(match: re.Match) -> str:  # "(…; see ``X``)" → "(…)", "(:data:`X`)" → ""
        if not _REFERENCE.search(match[2]):
            return match[0]
        kept = without_references(match[2])
        return f"{match[1]}({kept})" if kept else ""

    def sentence(words: str) -> str:  # its remarks left out, unless it is one
        body, end = (words[:-1], ".") if words.endswith(".") else (words, "")
        return (without_references(body) or body) + end

    text = re.sub(r"( ?)\(([^()]*)\)", parenthesis, " ".join(markup.split()))
    text = " ".join(sentence(s) for s in re.split(r"(?<=\.) ", text))
    text = _ROLE.sub(lambda m: m[1] or m[2].rpartition(".")[2], text)
    return text.replace("``", "")


def _cell(text: str) -> str:
    """A markdown table cell: its pipes escaped."""
    return text.replace("|", "\\|")


def _shown(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, str):
        return f'`"{value}"`'
    return f"{value:g}" if isinstance(value, float) else str(value)


def markdown_table(kind: str, table: str) -> str:
    """The markdown table of one scenario table's keys (the documentation's)."""
    lines = ["| key | symbol | default | unit | allowed | meaning |", "|---|---|---|---|---|---|"]
    for info in key_infos(kind, table):
        cells = [
            f"`{info.key}`",
            info.symbol,
            _shown(info.default),
            info.unit,
            info.allowed,
            info.description,
        ]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


def shape_models() -> dict[str, type[BaseModel]]:
    """Each signal shape (``kind``) and the model of its table."""
    union = SCENARIO_KINDS["ehsa"].model_fields["command"].annotation
    shapes = (
        typing.get_args(typing.get_args(union)[0])
        if typing.get_origin(union) is typing.Annotated
        else typing.get_args(union)
    )
    return {typing.get_args(m.model_fields["kind"].annotation)[0]: m for m in shapes}


def signal_shapes() -> dict[str, list[str]]:
    """Each signal shape (``kind``) and its keys."""
    return {kind: [f for f in m.model_fields if f != "kind"] for kind, m in shape_models().items()}


def shape_keys(table: str, kind: str) -> list[KeyInfo]:
    """The keys of the signal ``table`` (``command``, ``load``, ``force``) in the shape
    ``kind``, without values (only the reference set's shape has defaults)."""
    models = shape_models()
    if kind not in models:
        raise ScenarioError(f"{table}.kind = {kind!r}: must be one of {', '.join(map(repr, models))}")
    fields = models[kind].model_fields.items()
    return [_key_info(table, name, field, kind if name == "kind" else None) for name, field in fields]


def commented_toml(scenario: Any) -> str:
    """The resolved ``scenario`` as TOML, each key with a comment: its symbol, unit,
    allowed range and meaning. It loads back as :meth:`to_toml` does."""
    data = scenario.to_dict()
    lines = [f"kind = {tomli_w.dumps({'kind': data['kind']}).split(' = ', 1)[1].strip()}"]
    for name, values in data.items():
        if not isinstance(values, dict):
            continue
        model = type(getattr(scenario, name))
        lines += ["", f"[{name}]"]
        for field_name, value in values.items():
            field = model.model_fields[field_name]
            extra = field.json_schema_extra or {}
            unit = extra.get("unit", "")
            unit = SIGNAL_UNITS.get(name, unit) if unit == "signal" and name in SHAPED_TABLES else unit
            what = " ".join(x for x in (extra.get("symbol") or "", f"[{unit}]" if unit else "") if x)
            shapes = field_name == "kind" and name in SHAPED_TABLES
            allowed_text = ", ".join(f"'{k}'" for k in signal_shapes()) if shapes else allowed(field, "'")
            comment = "; ".join(x for x in (what, allowed_text, field.description) if x)
            lines.append(f"{tomli_w.dumps({field_name: value}).strip()}  # {comment}")
    return "\n".join(lines) + "\n"


def metrics_table() -> str:
    """The markdown table of every metric (:data:`ehsa.metrics.METRICS`)."""
    from ..metrics import METRICS

    lines = ["| metric | unit | scenario kinds | definition |", "|---|---|---|---|"]
    for name, metric in METRICS.items():
        cells = [f"`{name}`", metric.unit, ", ".join(metric.kinds), metric.description]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


def shapes_table() -> str:
    """The markdown table of the signal shapes and their keys."""
    lines = ["| `kind` | keys |", "|---|---|"]
    for kind, names in signal_shapes().items():
        lines.append(f"| `{kind}` | {', '.join(f'`{n}`' for n in names)} |")
    return "\n".join(lines)


_BLOCK = re.compile(r"<!-- (keys (\w+) (\w+)|metrics|shapes) -->\n.*?<!-- /(keys|metrics|shapes) -->", re.S)


def fill_tables(markdown: str) -> str:
    """``markdown`` with every ``<!-- keys KIND TABLE -->…<!-- /keys -->``,
    ``<!-- metrics -->`` and ``<!-- shapes -->`` block made anew from the code."""

    def table(match: re.Match) -> str:
        what = match.group(1)
        body = (
            markdown_table(match.group(2), match.group(3))
            if what.startswith("keys")
            else metrics_table()
            if what == "metrics"
            else shapes_table()
        )
        closing = what.split()[0]
        return f"<!-- {what} -->\n{body}\n<!-- /{closing} -->"

    return _BLOCK.sub(table, markdown)


if __name__ == "__main__":  # python -m ehsa.scenario.describe PAGE.md...: remake their tables
    import sys
    from pathlib import Path

    for name in sys.argv[1:]:
        path = Path(name)
        path.write_text(fill_tables(path.read_text(encoding="utf-8")), encoding="utf-8")
