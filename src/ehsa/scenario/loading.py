"""Where scenarios come from: presets, TOML files and dotted-key overrides, merged over
the reference set and validated into one-line error messages."""

import tomllib
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..errors import ScenarioError
from .files import REFERENCE_FILES, preset_text, presets
from .keys import SHAPED_TABLES, check_overrides, describe, lay_over, set_dotted
from .kinds import SCENARIO_KINDS, MechanismScenario, Scenario, _Scenario


def load_scenario(
    source: str | Path, overrides: Mapping[str, Any] | None = None
) -> Scenario | MechanismScenario:
    """Load a scenario from a preset name or a TOML file, then apply ``overrides``.

    Every key a file leaves out takes the reference set's value (``presets/reference.toml``,
    ``presets/reference.toml``; the bench's for ``kind = "mechanism"``).

    Parameters
    ----------
    source : str or pathlib.Path
        A preset name (:func:`presets`) or the path of a TOML scenario file.
    overrides : mapping of str to value, optional
        Dotted keys and their values, applied last, e.g.
        ``{"friction.model": "hyperviscous", "solver.dt": 5e-7}``.

    Returns
    -------
    Scenario or MechanismScenario
        The validated scenario (immutable; :meth:`~Scenario.updated` makes changed copies).

    Raises
    ------
    ScenarioError
        One line naming every bad key, its value and what is allowed.
    TypeError
        For a ``source`` or ``overrides`` of the wrong type.
    """
    if not isinstance(source, (str, Path)):
        raise TypeError(
            f"load_scenario(source): expected a preset name or a TOML path, got "
            f"{type(source).__name__} (overrides go in the second argument)"
        )
    layer = _read_source(source)
    return _resolve(layer.get("kind", "ehsa"), layer, overrides, str(source))


def reference_scenario(
    kind: str = "ehsa", overrides: Mapping[str, Any] | None = None
) -> Scenario | MechanismScenario:
    """The reference parameter set of a scenario ``kind`` itself, with ``overrides``.

    Parameters
    ----------
    kind : {"ehsa", "mechanism"}
        The servomechanism's set or the friction bench's.
    overrides : mapping of str to value, optional
        Dotted keys and their values, as for :func:`load_scenario`.

    Returns
    -------
    Scenario or MechanismScenario
    """
    return _resolve(kind, {}, overrides, f"reference ({kind})")


def _resolve(kind, layer, overrides, source) -> Scenario | MechanismScenario:
    overrides = check_overrides(overrides)
    if not isinstance(kind, str) or kind not in SCENARIO_KINDS:
        raise ScenarioError(f"kind = {kind!r}: must be one of {', '.join(map(repr, SCENARIO_KINDS))}")
    data = tomllib.loads(preset_text(REFERENCE_FILES[kind].removesuffix(".toml")))
    lay_over(data, layer)
    for key, value in overrides.items():
        set_dotted(data, key, value, SCENARIO_KINDS[kind])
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
    except (RecursionError, ValueError) as error:  # nested too deeply; an integer of thousands of digits
        why = "nested too deeply" if isinstance(error, RecursionError) else error
        raise ScenarioError(
            f"{key.strip()} = {_shortened(text.strip())}: not a value ehsa can read ({why})"
        ) from None
    return key.strip(), value


def _shortened(text: str, most: int = 40) -> str:
    return repr(text) if len(text) <= most else f"{text[:most]!r}… ({len(text)} characters)"


def _validate(data: Mapping[str, Any], source: str) -> _Scenario:
    model = SCENARIO_KINDS[data.get("kind", "ehsa")]
    try:
        scenario = model.model_validate(data)
    except ValidationError as error:
        raise ScenarioError("; ".join(describe(e, model) for e in error.errors())) from None
    scenario._source = source
    return scenario


def _read_source(source: str | Path) -> dict[str, Any]:
    if isinstance(source, str) and source in presets():
        return read_layer(preset_text(source), source)
    path = Path(source)
    if not path.is_file():
        raise ScenarioError(
            f"scenario {str(source)!r}: neither a preset ({', '.join(presets())}) nor an existing TOML file"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(f"scenario {str(source)!r}: not UTF-8 text ({error})") from None
    layer = read_layer(text, str(source))
    _anchor_files(layer, path.resolve().parent)
    return layer


def read_layer(text: str, name: str) -> dict[str, Any]:
    """The tables of a scenario file's ``text`` (named ``name`` in messages), unvalidated:
    what :func:`scenario_from_layer` completes with the reference set."""
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as error:
        why = error if isinstance(error, tomllib.TOMLDecodeError) else "nested too deeply"
        raise ScenarioError(f"scenario {name!r}: not valid TOML ({why})") from None


def scenario_from_layer(
    layer: Mapping[str, Any], overrides: Mapping[str, Any] | None = None, source: str = "scenario"
) -> Scenario | MechanismScenario:
    """The scenario of a file's tables ``layer`` (:func:`read_layer`; a tabulated signal's
    ``file`` as it stands, so absolute or relative to the working folder), with
    ``overrides``, as :func:`load_scenario` makes it."""
    if not isinstance(layer, Mapping):
        raise TypeError(f"scenario_from_layer(layer): expected a mapping, got {type(layer).__name__}")
    return _resolve(layer.get("kind", "ehsa"), dict(layer), overrides, source)


def _anchor_files(layer: dict[str, Any], folder: Path) -> None:
    """Take a tabulated signal's relative ``file`` from the scenario file's folder."""
    for name in SHAPED_TABLES:
        table = layer.get(name)
        if isinstance(table, dict) and isinstance(table.get("file"), str):
            path = Path(table["file"])
            table["file"] = str(path if path.is_absolute() else folder / path)


def key_unit(kind: str, key: str) -> str:
    """The SI unit of the dotted scenario ``key`` of a scenario ``kind`` (``"N"``,
    ``"m²/s"``; ``"-"`` for a ratio; ``""`` where it has none), from its field (a
    signal's values in the unit of what it drives, :data:`SIGNAL_UNITS`)."""
    table, _, name = key.partition(".")
    field = SCENARIO_KINDS[kind].model_fields.get(table)
    if field is None:
        return ""
    members = typing.get_args(field.annotation) or (field.annotation,)
    for member in members:
        described = getattr(member, "model_fields", {}).get(name)
        if described is not None:
            unit = (described.json_schema_extra or {}).get("unit", "")
            return SIGNAL_UNITS.get(table, unit) if unit == "signal" else unit
    return ""


#: The unit of each signal table's values.
SIGNAL_UNITS = {"command": "m", "load": "N", "force": "N"}
