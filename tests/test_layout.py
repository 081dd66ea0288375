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
