"""Scenarios: the configuration contract (docs: guide/scenarios), its validation and its sources.

A scenario is a reference parameter set laid under a preset or a TOML file, then
dotted-key overrides. Two kinds exist, chosen by the top-level ``kind`` key: ``"ehsa"``
(the servomechanism, the default; reference set ``presets/reference.toml``) and
``"mechanism"`` (the friction test bench; ``presets/reference-mechanism.toml``). Every
key is checked: unknown keys, wrong types, values outside their range and a step above
the stability limit of the explicit stepping (docs: theory/stepping) are
:class:`~ehsa.errors.ScenarioError`.

``tables`` holds the keys, ``kinds`` the two scenario classes and their cross-key
checks, ``keys`` the dotted keys and their error messages, ``loading`` the sources,
``files`` the files that ship, ``describe`` the keys' descriptions. Each name is
imported on first use: listing the presets needs no validation.
"""

from importlib import import_module

#: Each public name and the submodule it lives in.
_LAZY = {
    "compressible_step_limit": "ehsa.stability",
    "explicit_step_limit": "ehsa.stability",
    "preset_description": "ehsa.scenario.files",
    "presets": "ehsa.scenario.files",
    "SHAPED_TABLES": "ehsa.scenario.keys",
    "check_key": "ehsa.scenario.keys",
    "check_overrides": "ehsa.scenario.keys",
    "SCENARIO_KINDS": "ehsa.scenario.kinds",
    "MechanismScenario": "ehsa.scenario.kinds",
    "Scenario": "ehsa.scenario.kinds",
    "_Scenario": "ehsa.scenario.kinds",
    "key_unit": "ehsa.scenario.loading",
    "load_scenario": "ehsa.scenario.loading",
    "parse_override": "ehsa.scenario.loading",
    "read_layer": "ehsa.scenario.loading",
    "scenario_from_layer": "ehsa.scenario.loading",
    "reference_scenario": "ehsa.scenario.loading",
}

__all__ = list(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ehsa.scenario' has no attribute {name!r}")
