"""Every import comes from a declared dependency of what uses it (``pyproject.toml``).

- the package: a module-level import from the base dependencies; an import inside a
  function from the base, or from the extra that the function's refusal names
  (``pip install 'ehsa[frame]'``);
- the documentation build (``docs/conf.py``, its extensions and theme, ``docs/_ext``, the
  gallery and the pages' executed figures): from the base and the ``docs`` extra;
- the tests, and the code blocks of the pages that the tests run: from the base and the
  ``test`` extra; a block that needs an extra says which, before it.

A distribution is found from the import by what is installed here, or else by its name.
``.ci/run`` also installs each extra alone in a fresh virtual environment and exercises
it (``.ci/extras.py``).
"""

import ast
import importlib.metadata
import re
import sys
import tomllib
from functools import cache
from pathlib import Path

from tests.test_docs import PAGES, code_blocks

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def normalised(name: str) -> str:
    """A distribution's name as PyPI compares them (PEP 503)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def declared(requirements: list[str]) -> set[str]:
    return {normalised(re.split(r"[<>=!~;\[ ]", r, maxsplit=1)[0]) for r in requirements}


BASE = declared(PROJECT["dependencies"])
EXTRAS = {extra: declared(requirements) for extra, requirements in PROJECT["optional-dependencies"].items()}


@cache
def installed() -> dict[str, list[str]]:
    return importlib.metadata.packages_distributions()


def providers(module: str) -> set[str]:
    """The distributions that provide the top-level ``module``: those installed here,
    else the distribution of that name."""
    return {normalised(d) for d in installed().get(module, [])} or {normalised(module)}


#: The project's own modules: the package, the tests and the documentation's extensions.
OWN = {"ehsa", "tests", "__future__", *(path.stem for path in (ROOT / "docs" / "_ext").glob("*.py"))}


def third_party(module: str) -> bool:
    return module not in sys.stdlib_module_names and module not in OWN


def undeclared(module: str, allowed: set[str]) -> bool:
    return third_party(module) and not providers(module) & allowed


def imports(tree: ast.AST) -> list[tuple[str, int, ast.AST | None]]:
    """Each absolute import of a module: its top-level name, its line and the outermost
    function that holds it (None at module level)."""
    found = []

    def visit(node: ast.AST, function: ast.AST | None) -> None:
        for child in ast.iter_child_nodes(node):
            held = function or (child if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef) else None)
            if isinstance(child, ast.Import):
                found.extend((alias.name.split(".")[0], child.lineno, function) for alias in child.names)
            elif isinstance(child, ast.ImportFrom) and child.level == 0:
                found.append((child.module.split(".")[0], child.lineno, function))
            visit(child, held)

    visit(tree, None)
    return found


def test_the_package_imports_only_what_its_install_or_the_named_extra_declares():
    """A lazy import's module refuses without it, naming the extra that declares it (in
    a function that imports it; a helper called after that refusal may import it too)."""
    faults = []
    for path in sorted((ROOT / "src" / "ehsa").rglob("*.py")):
        where = path.relative_to(ROOT)
        source = path.read_text(encoding="utf-8")
        template = "fmu_template" in path.parts  # the FMU's slave runs in its host, with ehsa[fmu]
        found = imports(ast.parse(source))
        for module, line, function in found:
            if not undeclared(module, BASE | (EXTRAS["fmu"] if template else set())):
                continue
            if function is None:
                faults.append(f"{where}:{line}: {module} at module level is not a base dependency")
                continue
            importers = {ast.get_source_segment(source, f) for m, _, f in found if m == module and f}
            named = [x for body in importers for x in re.findall(r"ehsa\[(\w+)\]", body)]
            if not any(providers(module) & EXTRAS.get(x, set()) for x in named):
                faults.append(f"{where}:{line}: {module}: no refusal of the module names an extra with it")
    assert not faults, "\n".join(faults)


def docs_build_imports() -> list[tuple[str, str]]:
    """What the documentation build imports: the configuration's extensions and theme,
    the modules of the configuration, the extensions and the gallery, and the figures'
    code in the pages, each with where."""
    conf = ast.parse((ROOT / "docs" / "conf.py").read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(conf):
        if isinstance(node, ast.Assign) and node.targets[0].id in ("extensions", "html_theme"):
            names = [c.value for c in ast.walk(node.value) if isinstance(c, ast.Constant)]
            found += [(name.split(".")[0], f"docs/conf.py:{node.lineno}") for name in names]
    scripts = [ROOT / "docs" / "conf.py", *(ROOT / "docs" / "_ext").glob("*.py")]
    scripts += sorted((ROOT / "docs" / "examples").glob("*.py"))
    for path in scripts:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        found += [(module, f"{path.relative_to(ROOT)}:{line}") for module, line, _ in imports(tree)]
    for page in PAGES:
        for info, body, line in code_blocks(page.read_text(encoding="utf-8")):
            if info == "{eval-rst}":
                found += [(m, f"{page.relative_to(ROOT)}:{line}") for m in block_imports(body)]
    return found


def block_imports(body: str) -> list[str]:
    """The top-level modules a code block's ``import`` and ``from`` lines name."""
    modules = []
    for names in re.findall(r"^\s*(?:>>> |\.\.\. )?import ([\w., ]+)", body, re.M):
        modules += [name.split(" as ")[0].strip().split(".")[0] for name in names.split(",")]
    modules += [
        name.split(".")[0] for name in re.findall(r"^\s*(?:>>> |\.\.\. )?from ([\w.]+) import", body, re.M)
    ]
    return modules


def test_the_documentation_build_imports_only_the_base_and_the_docs_extra():
    allowed = BASE | EXTRAS["docs"]
    faults = [f"{where}: {module}" for module, where in docs_build_imports() if undeclared(module, allowed)]
    assert not faults, "not in the base or the docs extra:\n" + "\n".join(faults)


def test_the_tests_import_only_the_base_and_the_test_extra():
    allowed = BASE | EXTRAS["test"]
    faults = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        for module, line, _ in imports(ast.parse(path.read_text(encoding="utf-8"))):
            if undeclared(module, allowed):
                faults.append(f"{path.relative_to(ROOT)}:{line}: {module}")
    assert not faults, "not in the base or the test extra:\n" + "\n".join(faults)


def test_a_page_names_the_extra_a_code_block_needs_before_it():
    """A reader who runs a page's block on the base install is told first what else it
    needs: the extra (``ehsa[frame]``), or for a tool of the reader's own (fmpy), its name."""
    faults = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        before = 0
        for info, body, line in code_blocks(text):
            start = text.index(body, before)
            said = text[:start]
            for module in block_imports(body) if info in ("python", "pycon") else []:
                if not undeclared(module, BASE):
                    continue
                extras = [
                    x for x, deps in EXTRAS.items() if x not in ("docs", "test") and providers(module) & deps
                ]
                names = [f"ehsa[{x}]" for x in extras] or [module]
                if not any(name in said for name in names):
                    faults.append(
                        f"{page.relative_to(ROOT)}:{line}: {module} needs {' or '.join(names)}, unsaid"
                    )
            before = start + len(body)
    assert not faults, "\n".join(faults)
