"""Scenarios: the configuration contract of SPEC §8, its validation and its sources.

A scenario is a reference parameter set laid under a preset or a TOML file, then
dotted-key overrides. Two kinds exist, chosen by the top-level ``kind`` key: ``"ehsa"``
(the servomechanism, the default; reference set ``presets/reference.toml``, SPEC §7) and
``"mechanism"`` (the friction test bench; ``presets/reference-mechanism.toml``). Every
key is checked: unknown keys, wrong types, values outside their range and a step above
the stability limit of the explicit stepping (SPEC §4) are
:class:`~ehsa.errors.ScenarioError`.

``tables`` holds the keys, ``kinds`` the two scenario classes and their cross-key
checks, ``keys`` the dotted keys and their error messages, ``loading`` the sources.
"""

from ..stability import compressible_step_limit, explicit_step_limit
from .keys import SHAPED_TABLES, check_key, check_overrides
from .kinds import SCENARIO_KINDS, MechanismScenario, Scenario, _Scenario
from .loading import (
    key_unit,
    load_scenario,
    parse_override,
    preset_description,
    presets,
    reference_scenario,
)

__all__ = [
    "SCENARIO_KINDS",
    "SHAPED_TABLES",
    "MechanismScenario",
    "Scenario",
    "_Scenario",
    "check_key",
    "check_overrides",
    "compressible_step_limit",
    "explicit_step_limit",
    "key_unit",
    "load_scenario",
    "parse_override",
    "preset_description",
    "presets",
    "reference_scenario",
]
