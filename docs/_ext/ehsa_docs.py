"""Sphinx extension: the reference pages made from the code at each build.

Every key is declared once (``ehsa._table.key``); ``reference/keys.md`` is written from
those declarations by ``ehsa.scenario.describe``, ``reference/fit-file.md`` from the fit
file's models (``ehsa.health.fitfile.FitFile``, the diagnosis file's
``ehsa.health.diagnosis.DiagnosisFile`` and their tables), and ``reference/cli.md``
from the command line's own help, before the sources are read, so none of them can
disagree with the code. It imports only ehsa and what ehsa itself depends on.
"""

import re
import types
import typing
from pathlib import Path
from typing import Any

import typer
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from ehsa.cli import app as cli_app
from ehsa.health.diagnosis import DiagnosisFile
from ehsa.health.fitfile import FitFile
from ehsa.scenario.describe import allowed, markdown_table, metrics_table, scenario_tables, shapes_table

#: A cross-reference of reStructuredText in a docstring (``:data:`ehsa.METRICS```).
RST_ROLE = re.compile(r":(?P<role>func|meth|class|data|attr|mod|exc|obj):`(?P<target>[^`]+)`")


def markdown(text: str) -> str:
    """A docstring's reStructuredText inline markup as markdown: its cross-references
    and literals as code spans (a reference written for autodoc, relative to its module
    or to an object the reference leaves out, would not resolve on a page of its own;
    ``~`` keeps the last name)."""

    def code(reference: re.Match) -> str:
        target = reference["target"]
        return f"`{target.rpartition('.')[2] if target.startswith('~') else target}`"

    return RST_ROLE.sub(code, text).replace("``", "`")


def summary(model: type) -> str:
    """The first paragraph of a model's docstring, on one line, in markdown."""
    return markdown(" ".join((model.__doc__ or "").strip().split("\n\n")[0].split()))


KIND_TITLES = {
    "ehsa": 'The servomechanism (`kind = "ehsa"`, the default)',
    "mechanism": 'The friction bench (`kind = "mechanism"`)',
}

INTRO = """\
# Scenario keys

Every key of a scenario file, by table: its symbol in the equations of the
[theory](../theory/index.md), its default (the reference parameter set), its unit, the
values it allows and its meaning. This page is written from the scenario's field
declarations each time the documentation is built; `ehsa keys [TABLE]` prints the same.
`[command]`, `[load]` and `[force]` are signals: their keys are those of their shape
(the default shape's are listed), see [signals](../guide/signals.md).
"""


def keys_page() -> str:
    """The markdown of the key reference: each kind, each table, then the signal shapes
    and the metrics."""
    parts = [INTRO]
    for kind, title in KIND_TITLES.items():
        parts.append(f"## {title}\n")
        for table, model in scenario_tables(kind).items():
            rows = markdown(markdown_table(kind, table))
            parts.append(f"### `[{table}]` ({kind})\n\n{summary(model)}\n\n{rows}\n")
    parts.append(f"## Signal shapes\n\n{shapes_table()}\n")
    parts.append("## Metrics\n\nEvery metric is computed on every step inside the loop.\n")
    parts.append(f"{metrics_table()}\n")
    return "\n".join(parts)


FIT_INTRO = """\
# Fit-file keys

Every key of a fit file, the TOML file that `ehsa identify FIT.toml` and
{func}`ehsa.identify` read: its type, its default, the values it allows and its meaning.
This page is written from the fit file's declaration in the code each time the
documentation is built, so every key ehsa accepts is listed. Relative paths start at the
fit file's folder; names of scenario keys are dotted keys as in `--set` and are written in
quotes (`"friction.dynamic_force" = …`). [Identification](../guide/identification.md)
shows a whole fit file at work; the keys a diagnosis file adds close the page.
"""

DIAGNOSIS_INTRO = """\
## A diagnosis file

A diagnosis file, the TOML file that `ehsa diagnose FILE` and {func}`ehsa.diagnose` read,
is a fit file with the keys below as well. Its `[parameters]` are optional there (the
healthy unknowns and nuisances every candidate model fits too), and it gives its limits in
`[faults]`, not in `[thresholds]`.
"""


def _arguments(annotation: Any) -> tuple:
    """The members of a union (``X | None``, ``float | Threshold``), or the annotation
    alone."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return typing.get_args(annotation)
    return (annotation,)


def _is_table(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _type(annotation: Any) -> str:
    """A field's type in a fit file's words: text, number, table…"""
    words = []
    for member in _arguments(annotation):
        if member is type(None):
            continue
        if typing.get_origin(member) is dict:
            words.append(f"table of `NAME = {_type(typing.get_args(member)[1])}`")
        elif typing.get_origin(member) is list:
            words.append(f"list of {_type(typing.get_args(member)[0])}")
        elif _is_table(member):
            words.append("table (keys below)")
        elif typing.get_origin(member) is typing.Literal or member is str:
            words.append("text")
        else:
            words.append({bool: "true or false", int: "integer", float: "number"}.get(member, "any value"))
    return " or ".join(words)


def _default(field: FieldInfo) -> str:
    if field.is_required():
        return "required"
    value = field.get_default(call_default_factory=True)
    if value is None:
        return "–"
    if isinstance(value, BaseModel):
        return "its keys' defaults"
    if isinstance(value, dict):
        return "empty" if not value else f"`{value}`"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        return f'`"{value}"`'
    return f"`{value:g}`" if isinstance(value, float) else f"`{value}`"


def _allowed(field: FieldInfo) -> str:
    entries = [m.min_length for m in field.metadata if type(m).__name__ == "MinLen"]
    if entries:
        return f"at least {entries[0]} {'entry' if entries[0] == 1 else 'entries'}"
    return allowed(field)


def fit_table(model: type[BaseModel], prefix: str, names: list[str] | None = None) -> str:
    """The markdown table of a fit-file model's keys (those ``names``, default all),
    each named ``prefix`` + its name."""
    lines = ["| key | type | default | allowed | meaning |", "|---|---|---|---|---|"]
    for name, field in model.model_fields.items():
        if names is not None and name not in names:
            continue
        cells = [f"`{prefix}{name}`", _type(field.annotation), _default(field), _allowed(field)]
        cells.append(markdown(field.description or ""))
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(lines)


def _tables(model: type[BaseModel], names: list[str], level: str = "##") -> list[str]:
    """A section per table among the fields ``names`` of ``model``: a ``[table]`` or
    the entries of a ``[table]`` of names, each with its summary and keys."""
    parts = []
    for name in names:
        for member in _arguments(model.model_fields[name].annotation):
            if _is_table(member):
                parts.append(f"{level} `[{name}]`\n\n{summary(member)}\n\n{fit_table(member, f'{name}.')}\n")
            elif typing.get_origin(member) is dict:
                for entry in _arguments(typing.get_args(member)[1]):
                    if _is_table(entry):
                        heading = f'{level} `[{name}]` entries: `"NAME" = {{ … }}`'
                        rows = fit_table(entry, f"{name}.NAME.")
                        parts.append(f"{heading}\n\n{summary(entry)}\n\n{rows}\n")
    return parts


def fit_file_page() -> str:
    """The markdown of the fit-file reference: the top-level keys, then each table of
    the fit file, then the keys a diagnosis file adds and their tables."""
    fit_keys = list(FitFile.model_fields)
    added = [name for name in DiagnosisFile.model_fields if name not in FitFile.model_fields]
    return "\n".join(
        [
            FIT_INTRO,
            f"## Top level\n\n{fit_table(FitFile, '')}\n",
            *_tables(FitFile, fit_keys),
            DIAGNOSIS_INTRO + "\n" + fit_table(DiagnosisFile, "", added) + "\n",
            *_tables(DiagnosisFile, added, "###"),
        ]
    )


CLI_INTRO = """\
# Command line

Every command of `ehsa`, as its `--help` prints it (this page is made from the command
line's own definitions at each build). On bad input every command exits non-zero with one
line on stderr (`ehsa: error: …`), never a traceback; `--set KEY=VALUE` values are read as
TOML values (`solver.dt=5e-7`, `friction.model=none`). The [user guide](../guide/cli.md)
shows them at work.
"""


def cli_page() -> str:
    """The markdown of the command-line reference: each command's help text, through the
    commands' own context class (typer's, whichever click it carries)."""
    group = typer.main.get_command(cli_app)
    root = group.context_class(group, info_name="ehsa", terminal_width=88, max_content_width=88)
    parts = [CLI_INTRO, f"```text\n{group.get_help(root)}\n```\n"]
    for name, command in group.commands.items():
        context = command.context_class(command, info_name=name, parent=root)
        parts.append(f"## `ehsa {name}`\n\n```text\n{command.get_help(context)}\n```\n")
    return "\n".join(parts)


#: The pages this extension writes, under ``reference/``, and what writes each.
GENERATED_PAGES = {"keys.md": keys_page, "fit-file.md": fit_file_page, "cli.md": cli_page}


def write_generated_pages(app) -> None:
    """Write each of :data:`GENERATED_PAGES` where its content changed (so the build
    stays incremental)."""
    for name, page in GENERATED_PAGES.items():
        text = page()
        path = Path(app.srcdir) / "reference" / name
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")


def setup(app):
    app.connect("builder-inited", write_generated_pages)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
