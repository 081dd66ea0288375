"""The layout holds: the import contracts (the command line on top, the numeric core at
the bottom, no numba below the simulation), no import cycles, ruff clean, and the
commands that only read scenarios never load the compiled core."""

import itertools
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def test_the_import_contracts_are_kept():
    out = subprocess.run([str(BIN / "lint-imports")], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:]
    assert "0 broken" in out.stdout


def test_no_module_imports_itself_through_others():
    import grimp

    graph = grimp.build_graph("ehsa")
    modules = sorted(m for m in graph.modules if m.startswith("ehsa"))
    cycles = [
        (a, b)
        for a, b in itertools.combinations(modules, 2)
        if graph.chain_exists(a, b) and graph.chain_exists(b, a)
    ]
    assert cycles == []


def test_ruff_lint_and_format_are_clean():
    for command in (
        ["check", "src", "tests", "benchmarks"],
        ["format", "--check", "src", "tests", "benchmarks"],
    ):
        out = subprocess.run(
            [str(BIN / "ruff"), *command], capture_output=True, text=True, cwd=ROOT, timeout=600
        )
        assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]


def test_reading_scenarios_never_loads_the_compiled_core():
    """``ehsa presets``, ``ehsa show`` and ``ehsa keys`` import neither numba nor scipy
    nor matplotlib (which is what makes them start fast)."""
    probe = (
        "import sys\n"
        "from ehsa.cli import app\n"
        "for args in (['presets'], ['show', 'pcomg2'], ['keys', 'friction']):\n"
        "    try:\n"
        "        app(args)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(sorted(m for m in ('numba', 'scipy', 'matplotlib', 'pyarrow') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


PUBLIC_FUNCTIONS = [
    "presets",
    "load_scenario",
    "reference_scenario",
    "simulate",
    "simulate_many",
    "linear_system",
    "bode",
    "compare",
    "convergence",
    "friction_map",
    "valve_curves",
    "load_sweep",
    "run_sweep",
    "read_traces",
]


def _classes(hint):
    import typing

    if isinstance(hint, type):
        yield hint
    for argument in typing.get_args(hint):
        yield from _classes(argument)


def test_every_type_a_public_function_returns_is_public():
    import typing

    import ehsa

    for name in PUBLIC_FUNCTIONS:
        returned = typing.get_type_hints(getattr(ehsa, name)).get("return")
        for cls in _classes(returned):
            if cls.__module__.startswith("ehsa"):
                assert getattr(ehsa, cls.__name__, None) is cls, (name, cls)


def test_the_public_functions_say_what_they_take_and_give():
    import inspect

    import ehsa

    for name in PUBLIC_FUNCTIONS:
        function = getattr(ehsa, name)
        doc = inspect.getdoc(function)
        assert "Returns\n-------" in doc, name
        if inspect.signature(function).parameters:
            assert "Parameters\n----------" in doc, name
    assert "doi:10.1088/1742-6596/2716/1/012052" in inspect.getdoc(ehsa.simulate)


def _choice_comparisons(source: str) -> list[tuple[int, str]]:
    """The comparisons in ``source`` of a choice (an attribute or variable named for a
    scenario's kind, solver method or block family) with one of its registered names."""
    import ast

    from ehsa.blocks import FAMILIES
    from ehsa.scenario.kinds import SCENARIO_KINDS
    from ehsa.scenario.tables import SOLVER_METHODS

    names = {"method": set(SOLVER_METHODS), "kind": set(SCENARIO_KINDS)}
    for key, registry in FAMILIES.values():
        names.setdefault(key.split(".")[1], set()).update(registry)

    def chooses(node) -> set[str]:
        name = node.attr if isinstance(node, ast.Attribute) else getattr(node, "id", None)
        return names.get(name, set())

    def strings(node) -> set[str]:
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            return {node.value}
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            return set().union(*(strings(e) for e in node.elts)) if node.elts else set()
        return set()

    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            for a, b in itertools.permutations(sides, 2):
                if strings(b) & chooses(a):
                    found.append((node.lineno, ast.unparse(node)))
    return found


def test_no_choice_is_compared_by_name_outside_its_registry():
    """A scenario's kind, its solver method and its blocks are records that declare what
    they support (``scenario.servo``, ``solver.chosen.exact``, ``blocks.fluid.compressible``);
    no module compares their names (``kind == "ehsa"``, ``method == "event"``), which a new
    kind, method or block would silently fall through."""
    assert _choice_comparisons('if scenario.solver.method == "event" or c.kind in ("pd", "pid"): pass')
    assert not _choice_comparisons('if signal.kind == "table" or options.method == "linear": pass')
    found = {
        f"{path.relative_to(ROOT)}:{line}: {text}"
        for path in sorted((ROOT / "src" / "ehsa").rglob("*.py"))
        for line, text in _choice_comparisons(path.read_text())
    }
    assert not found, sorted(found)


def _numbered_state(source: str) -> list[tuple[int, str]]:
    """The subscripts in ``source`` of the loops' memory, summary or traces by a number."""
    import ast

    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Subscript) and getattr(node.value, "id", None) in (
            "memory",
            "summary",
            "traces",
        ):
            parts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
            if any(isinstance(p, ast.Constant) and isinstance(p.value, int) for p in parts):
                found.append((node.lineno, ast.unparse(node)))
    return found


def test_the_core_names_every_slot_of_its_memory_summary_and_traces():
    """The loops' memory, summary and trace columns are indexed by their declared names
    (``memory[Memory.XJ]``, ``traces[row, Trace.P12]``), never by a number that one edit
    of the declarations would silently shift."""
    assert _numbered_state("memory[27] = i; summary[0] = e; traces[row, 3] = x")
    assert not _numbered_state("memory[Memory.DIVERGED] = i; traces[row, Trace.XJ] = x; y[2]")
    found = [
        f"{path.relative_to(ROOT)}:{line}: {text}"
        for path in sorted((ROOT / "src" / "ehsa").rglob("*.py"))
        for line, text in _numbered_state(path.read_text())
    ]
    assert not found, found


def test_every_stepped_methods_kernel_id_is_the_cores():
    """Each solver method that steps the grid names a method id of the compiled core,
    and no two share one."""
    from ehsa.core import stepping as kernel
    from ehsa.scenario.tables import SOLVER_METHODS

    ids = [getattr(kernel, m.kernel) for m in SOLVER_METHODS.values() if m.stepped]
    assert all(isinstance(i, int) for i in ids) and len(set(ids)) == len(ids)
