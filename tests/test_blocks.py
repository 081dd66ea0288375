"""The block registries are complete: every record's kernel id exists and has its branch
in every kernel function that dispatches on its family, an unknown id is refused there
(never a frictionless or default run), and each family's coefficients fill the kernel's
coefficient tuple field by field from keys that exist. Tests the kernels on purpose."""

import ast
import inspect

import pytest

import ehsa
from ehsa.blocks import FAMILIES, actuator, control, friction, servovalve
from ehsa.coefficients import (
    actuator_coefficients,
    controller_coefficients,
    friction_arguments,
    kernel_id,
    servovalve_coefficients,
)
from ehsa.core import stepping as kernel
from ehsa.scenario import check_key

REFERENCE = ehsa.load_scenario("pcomg2")
CTRL = controller_coefficients(REFERENCE.controller)
VALVE = servovalve_coefficients(REFERENCE.servovalve)
JACK = actuator_coefficients(REFERENCE.actuator)
_, _, FRIC = friction_arguments(REFERENCE)
LINEAR, INCOMPRESSIBLE = kernel.VALVE_LINEAR, kernel.FLUID_INCOMPRESSIBLE

#: Each family's dispatching kernel functions, called with a family id.
DISPATCHERS = {
    "controller": {
        "controller_current": lambda k: kernel.controller_current(k, 1e-5, 0.0, 0.0, 0.0, 0.0, 1e-6, CTRL),
        "controller_law": lambda k: kernel.controller_law(k, 1e-5, 0.0, 0.0, 0.0, CTRL),
    },
    "spool": {
        "spool_position": lambda k: kernel.spool_position(k, 0.0, 0.0, 1e-3, 1e-6, VALVE),
        "spool_rates": lambda k: kernel.spool_rates(k, 0.0, 0.0, 1e-3, VALVE),
    },
    "characteristic": {
        "differential_pressure": lambda k: kernel.differential_pressure(k, 1e-5, 0.0, 1e-3, 0.0, VALVE),
        "chamber_flows": lambda k: kernel.chamber_flows(k, 1e-5, 1.1e7, 1e7, VALVE),
        "valve_damping_rate": lambda k: kernel.valve_damping_rate(INCOMPRESSIBLE, k, 1e-5, 1e6, VALVE, JACK),
    },
    "fluid": {
        "load_pressure": lambda k: kernel.load_pressure(k, LINEAR, 1e-5, 0.0, 1.1e7, 1e7, 1e-3, 0.0, VALVE),
        "valve_damping_rate": lambda k: kernel.valve_damping_rate(k, LINEAR, 1e-5, 1e6, VALVE, JACK),
        "chamber_pressures": lambda k: kernel.chamber_pressures(
            k, 1.1e7, 1e7, 1e-6, 1e-6, 1e6, 0.0, 0.0, 1e-6, JACK, VALVE
        ),
        "chamber_rates": lambda k: kernel.chamber_rates(k, 1e-6, 1e-6, 1e6, 0.0, 0.0, JACK),
        "algebraic_pressure": kernel.algebraic_pressure,
    },
    "stops": {
        "stop_contact": lambda k: kernel.stop_contact(k, 0.0, 0.0, 10.0, JACK),
        "stop_motion": lambda k: kernel.stop_motion(k, 0.0, 0.0, 0.05),
    },
    "friction": {
        "friction_force": lambda k: kernel.friction_force(k, 1e-3, 10.0, 0.0, 0.0, FRIC),
        "friction_state": lambda k: kernel.friction_state(k, 0.0, 1e-3, 1e-6, FRIC),
    },
}
#: The prefix of each family's ids in the kernel.
PREFIXES = {
    "controller": "CONTROLLER_",
    "spool": "SPOOL_",
    "characteristic": "VALVE_",
    "fluid": "FLUID_",
    "stops": "STOPS_",
    "friction": "FRICTION_",
}


def test_the_dispatchers_listed_are_every_kernel_function_that_dispatches():
    """Read from the kernel's source: a function that compares anything with a
    family's id constant dispatches on that family."""
    tree = ast.parse(inspect.getsource(kernel))
    found = {family: set() for family in PREFIXES}
    for function in (n for n in tree.body if isinstance(n, ast.FunctionDef)):
        for node in ast.walk(function):
            if isinstance(node, ast.Compare):
                for name in (n.id for n in ast.walk(node) if isinstance(n, ast.Name)):
                    for family, prefix in PREFIXES.items():
                        if name.startswith(prefix):
                            found[family].add(function.name)
    assert found == {family: set(dispatchers) for family, dispatchers in DISPATCHERS.items()}


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_record_has_its_branch_in_every_dispatcher(family):
    _, registry = FAMILIES[family]
    ids = {name: kernel_id(block) for name, block in registry.items()}
    assert len(set(ids.values())) == len(ids)  # one id per choice
    constants = {name for name in dir(kernel) if name.startswith(PREFIXES[family])}
    assert {block.kernel for block in registry.values()} == constants  # no id without a record
    for name, call in DISPATCHERS[family].items():
        for block_id in ids.values():
            call(block_id)  # a branch exists: no error
        unknown = max(ids.values()) + 1
        with pytest.raises(ValueError, match=f"{name}: unknown"):
            call(unknown)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_record_names_itself_and_reads_keys_that_exist(family):
    key, registry = FAMILIES[family]
    for name, block in registry.items():
        assert block.name == name and block.law and block.behaviour
        for read in block.keys:
            check_key(REFERENCE, read, f"{family} {name}")
        check_key(REFERENCE, key, family)


@pytest.mark.parametrize(
    "coefficients, kind, table",
    [
        (control.coefficients, kernel.ControllerCoeffs, REFERENCE.controller),
        (servovalve.coefficients, kernel.ServovalveCoeffs, REFERENCE.servovalve),
        (actuator.coefficients, kernel.ActuatorCoeffs, REFERENCE.actuator),
        (friction.coefficients, kernel.FrictionCoeffs, REFERENCE),
    ],
)
def test_each_family_fills_its_coefficient_tuple_field_by_field(coefficients, kind, table):
    assert tuple(coefficients(table)) == kind._fields


def test_the_named_kernel_arguments_are_the_kernels_parameters():
    from ehsa.simulation import BATCH_NAMES, PER_RUN_BLOCKS, SHARED_BLOCKS, BlockArguments, servo_arguments

    steps = list(inspect.signature(kernel.run_steps.py_func).parameters)
    assert list(servo_arguments(REFERENCE)) == steps
    assert steps[-len(BlockArguments._fields) :] == list(BlockArguments._fields)
    assert set(SHARED_BLOCKS) | set(PER_RUN_BLOCKS) | {"noise"} == set(BlockArguments._fields)
    batch = list(inspect.signature(kernel.run_batch.py_func).parameters)
    leading = len(steps) - len(BlockArguments._fields)  # the signals, the grid, the sampling
    assert batch == [*steps[:leading], "channels", *(BATCH_NAMES.get(n, n) for n in BlockArguments._fields)]


@pytest.mark.parametrize(
    "family, kind, table",
    [
        (control, kernel.ControllerCoeffs, "controller"),
        (servovalve, kernel.ServovalveCoeffs, "servovalve"),
        (actuator, kernel.ActuatorCoeffs, "actuator"),
        (friction, kernel.FrictionCoeffs, "friction"),
    ],
)
def test_the_kernels_coefficient_docstrings_agree_with_the_keys(family, kind, table):
    """Each coefficient is described once, by its key: the kernel's docstring gives the
    key's unit right after the coefficient's name."""
    import re

    from ehsa.scenario import key_unit

    text = " ".join(kind.__doc__.split())
    for field, key in family.COEFFICIENT_KEYS.items():
        unit = key_unit("ehsa", f"{table}.{key}")
        if not unit:  # derived (KV), not a key's own value
            continue
        stated = re.search(rf"``{field}``[^\[]*\[([^\]]*)\]", text)
        assert stated and stated.group(1) == unit, (field, key, unit, stated and stated.group(1))


#: The pages whose key and metric tables are made from the code (``<!-- keys … -->``).
TABLE_PAGES = ("docs/getting-started.md", "docs/guide/models.md", "docs/guide/scenarios.md")


def test_the_docs_key_and_metric_tables_are_the_codes():
    from pathlib import Path

    from ehsa.scenario.describe import fill_tables

    root = Path(__file__).resolve().parents[1]
    pages = {name: (root / name).read_text(encoding="utf-8") for name in TABLE_PAGES}
    assert "<!-- keys ehsa friction -->" in pages["docs/guide/models.md"]
    assert "<!-- metrics -->" in pages["docs/getting-started.md"]
    assert "<!-- keys ehsa degradation -->" in pages["docs/guide/scenarios.md"]
    for name, text in pages.items():
        assert fill_tables(text) == text, f"{name} is stale: run python -m ehsa.scenario.describe {name}"
