"""The README's and the documentation's code blocks are run, and what they show is checked.

Per page, in the page's order and in one namespace, from a scratch folder holding a copy
of the repository's ``examples/``:

- ```` ```python ```` blocks are executed;
- ```` ```pycon ```` blocks are doctests: each ``>>>`` line runs and its output must be
  the one shown (``...`` stands for any text, whitespace runs are equal);
- ```` ```console ```` blocks are shell sessions: each ``$ ehsa …`` line runs the command
  line and its output must be the one shown, under the same rules (an output that starts
  ``ehsa: error:`` is a refusal: the command must exit non-zero and print it on stderr);
- ```` ```toml ```` blocks must parse, and those that are a whole scenario, sweep or fit
  file (a first comment line naming the file, ``# NAME.toml: …``) must load as one.

```` ```sh ```` blocks are synopses and install commands (``.ci/run`` runs the README's);
``{eval-rst}`` blocks (matplotlib's ``.. plot::`` figures) and the gallery are executed by
the documentation build itself, which also fails on a ``{literalinclude}`` of a missing
file.
"""

import doctest
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GENERATED = {"reference/keys.md", "reference/fit-file.md", "reference/cli.md"}
PAGES = [
    ROOT / "README.md",
    *sorted(
        p
        for p in (ROOT / "docs").rglob("*.md")
        if not {"_build", "gallery"} & set(p.relative_to(ROOT / "docs").parts)
        and p.relative_to(ROOT / "docs").as_posix() not in GENERATED
    ),
]
FENCE = re.compile(
    r"^(?P<indent> *)```(?P<info>[\w{}-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)```\s*$", re.S | re.M
)
EHSA = str(Path(sys.executable).with_name("ehsa"))
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def code_blocks(text: str) -> list[tuple[str, str, int]]:
    """Each fenced block of a markdown ``text``: (language, body, line number)."""
    return [
        (m.group("info"), m.group("body"), text.count("\n", 0, m.start()) + 1) for m in FENCE.finditer(text)
    ]


def _shown(want: str, got: str) -> bool:
    return doctest.OutputChecker().check_output(want, got, FLAGS)


def run_console(body: str, where: str, cwd: Path) -> None:
    """Run each ``$ ehsa …`` line of a console block and compare its output."""
    sessions = re.split(r"^\$ ", body, flags=re.M)[1:]
    assert sessions, f"{where}: a console block without a '$ ' command"
    for session in sessions:
        command, _, want = session.partition("\n")
        argv = shlex.split(command)
        assert argv[0] == "ehsa", f"{where}: only ehsa commands run in console blocks, not {argv[0]!r}"
        done = subprocess.run([EHSA, *argv[1:]], cwd=cwd, capture_output=True, text=True, timeout=600)
        refused = want.startswith("ehsa: error:")  # a block may show a refusal: exit 1, one line
        assert (done.returncode != 0) == refused, (
            f"{where}: {command} exited {done.returncode}: {done.stderr}"
        )
        got = done.stderr if refused else done.stdout
        assert _shown(want, got), f"{where}: {command} printed\n{got}\ninstead of\n{want}"


def check_toml(body: str, where: str, cwd: Path) -> None:
    """A TOML block parses; a whole file (``# NAME.toml: …`` first) loads as its kind."""
    import ehsa

    data = tomllib.loads(body)
    named = re.match(r"# ([\w./-]+\.toml)\b", body)
    if not named:
        return
    path = cwd / named.group(1)
    path.write_text(body, encoding="utf-8")
    if "measurement" in data:
        ehsa.load_fit(path)
    elif "parameters" in data and "scenario" in data:
        ehsa.load_sweep(path)
    else:
        ehsa.load_scenario(str(path))


@pytest.fixture()
def scratch(tmp_path, monkeypatch):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    return tmp_path


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_code_blocks_run_and_show_what_they_print(page, scratch):
    text = page.read_text(encoding="utf-8")
    namespace: dict = {"__name__": "__docs__"}
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    for info, body, line in code_blocks(text):
        where = f"{page.relative_to(ROOT)}:{line}"
        if info == "python":
            exec(compile(body, where, "exec"), namespace)
        elif info == "pycon":
            test = doctest.DocTestParser().get_doctest(body, namespace, where, where, line)
            runner.run(test, clear_globs=False)
            namespace.update(test.globs)  # a doctest runs in a copy of its globals
            assert not runner.failures, f"{where}: a shown output differs (see the report above)"
        elif info == "console":
            run_console(body, where, scratch)
        elif info == "toml":
            check_toml(body, where, scratch)


def test_every_page_with_code_has_a_block_that_runs():
    """The runner above recognises the blocks: each page's languages are ones it knows."""
    known = {
        "python",
        "pycon",
        "console",
        "toml",
        "sh",
        "text",
        "",
        "{toctree}",
        "{math}",
        "{eval-rst}",
        "{literalinclude}",
    }
    for page in PAGES:
        for info, _, line in code_blocks(page.read_text(encoding="utf-8")):
            assert info in known, f"{page.relative_to(ROOT)}:{line}: a ```{info} block the test does not run"


def test_every_public_name_is_in_the_api_reference():
    import ehsa

    api = (ROOT / "docs" / "reference" / "api.rst").read_text(encoding="utf-8")
    documented = set(re.findall(r"^\.\. auto(?:function|class|data|exception):: (\w+)", api, re.M))
    assert documented == set(ehsa.__all__) - {"__version__"}


def test_the_pages_stand_on_their_own():
    """No page cites a document outside the documentation ("SPEC §4"): each cites the
    page that holds the definition. The tables made from the code's declarations
    (``<!-- keys -->`` … in the guide's pages) carry the code's own words."""
    texts = {page: page.read_text(encoding="utf-8") for page in PAGES}
    texts |= {
        p: p.read_text(encoding="utf-8") for p in (ROOT / "docs").glob("**/*.rst") if "_build" not in p.parts
    }
    texts |= {p: p.read_text(encoding="utf-8") for p in (ROOT / "docs" / "examples").glob("*.py")}
    for path, text in texts.items():
        written = re.sub(r"<!-- (\w+)[^>]*-->.*?<!-- /\1 -->", "", text, flags=re.S)
        assert not re.search(r"\bSPEC\b", written), f"{path.relative_to(ROOT)} cites SPEC"


def ci_extras():
    """``.ci/extras.py``, the CI's checks of the base install and of each extra."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("ci_extras", ROOT / ".ci" / "extras.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ci_runs_the_readmes_commands_each_in_its_own_fresh_venv(tmp_path):
    """The quick start's two commands and the documentation build, as written: each sets
    up the venv it uses (with or without an activated one), and CI runs each of them
    alone, with a fresh venv of its own for ``.venv``."""
    extras = ci_extras()
    commands = extras.readme_commands()
    assert commands == {
        "base": "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/ehsa reproduce",
        "docs": 'python3 -m venv .venv && .venv/bin/pip install -e ".[docs]" && '
        ".venv/bin/python -m sphinx -W -b html docs docs/_build/html",
        "test": 'python3 -m venv .venv && .venv/bin/pip install -e ".[test]" && .venv/bin/python -m pytest',
    }
    assert extras.in_venv(commands["docs"], tmp_path / "docs") == (
        f'python3 -m venv {tmp_path}/docs && {tmp_path}/docs/bin/pip install -e ".[docs]" && '
        f"{tmp_path}/docs/bin/python -m sphinx -W -b html docs docs/_build/html"
    )
    assert "python3 .ci/extras.py" in (ROOT / ".ci" / "run").read_text(encoding="utf-8")


def test_ci_checks_every_extra():
    """Each extra of pyproject.toml has its check: an exercise, or a README command."""
    extras = ci_extras()
    declared = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
            "optional-dependencies"
        ]
    )
    assert set(extras.EXERCISES) | set(extras.readme_commands()) == declared | {"base"}


def docs_extension():
    """``docs/_ext/ehsa_docs.py``, the extension that writes the generated pages."""
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        import ehsa_docs
    finally:
        sys.path.remove(str(ROOT / "docs" / "_ext"))
    return ehsa_docs


def test_the_generated_pages_are_markdown_without_raw_restructuredtext():
    """The docstrings' roles (``:data:`…```) and literals become code spans."""
    extension = docs_extension()
    for name, page in extension.GENERATED_PAGES.items():
        text = page()
        assert not re.search(r"(?<![}\w]):\w+:`", text), f"{name}: raw reStructuredText roles"
        assert "``" not in text.replace("```", ""), f"{name}: reStructuredText literals"
    keys = extension.keys_page()
    assert "Position control (`ehsa.blocks.CONTROLLERS`)" in keys
    assert "saturated to `±CorMax`" in keys


def test_the_fit_file_reference_lists_every_key_of_the_fit_file_models():
    """Every field of the fit file and of its tables is a row, under its dotted path,
    with its type, default and allowed values; a new key appears by itself."""
    from ehsa.health.fitfile import FitFile, Inputs, Optimizer, ParameterBounds, Threshold, Validation

    page = docs_extension().fit_file_page()
    rows = {line.split(" | ")[0].strip("| `"): line for line in page.splitlines() if line.startswith("| `")}
    tables = {"": FitFile, "inputs.": Inputs, "parameters.NAME.": ParameterBounds, "optimizer.": Optimizer}
    tables["thresholds.NAME."] = Threshold
    tables["validation."] = Validation
    expected = {
        prefix + name: f for prefix, model in tables.items() for name, f in model.model_fields.items()
    }
    assert set(expected) <= set(rows)
    assert "| required |" in rows["scenario"] and "| `false` |" in rows["drop_nan"]
    assert '| `"global"` | `global`, `local` |' in rows["optimizer.method"]
    assert "| at least 1 entry |" in rows["parameters"] and "table of `NAME = number`" in rows["outputs"]
    for key, field in expected.items():
        assert (field.description or "") in rows[key]


def test_the_fit_file_reference_lists_the_keys_a_diagnosis_file_adds():
    """The diagnosis file's own tables ([faults] entries and [diagnosis]) are rows under
    their dotted paths, after the fit file's, with their declared descriptions."""
    from ehsa.health.diagnosis import DiagnosisFile, DiagnosisOptions, Fault

    page = docs_extension().fit_file_page()
    diagnosis = page[page.index("## A diagnosis file") :]
    rows = {
        line.split(" | ")[0].strip("| `"): line for line in diagnosis.splitlines() if line.startswith("| `")
    }
    expected = {
        "faults": DiagnosisFile.model_fields["faults"],
        "diagnosis": DiagnosisFile.model_fields["diagnosis"],
    }
    expected |= {f"faults.NAME.{name}": f for name, f in Fault.model_fields.items()}
    expected |= {f"diagnosis.{name}": f for name, f in DiagnosisOptions.model_fields.items()}
    assert set(rows) == set(expected)
    for key, field in expected.items():
        assert (field.description or "") in rows[key]
    assert "| `12` | [3, 200] |" in rows["diagnosis.grid"]


def test_a_fit_file_key_is_described_as_its_field_declares_it():
    from pydantic import Field

    from ehsa._table import Table

    class Bench(Table):
        """A bench: its `gain`, as :class:`ehsa.Scenario` says."""

        gain: float = Field(default=2.5, gt=0, description="the amplifier's gain, ``G`` [-]")

    table = docs_extension().fit_table(Bench, "bench.")
    assert table.splitlines()[2] == "| `bench.gain` | number | `2.5` | > 0 | the amplifier's gain, `G` [-] |"


SITE = ROOT / "docs" / "_build" / "html"


def site_is_current() -> bool:
    """The built site is newer than every hand-written source of the documentation."""
    built = [p.stat().st_mtime for p in SITE.rglob("*.html")]
    sources = [
        p.stat().st_mtime
        for p in (ROOT / "docs").rglob("*")
        if p.suffix in (".md", ".rst", ".py", ".css")
        and not {"_build", "gallery"} & set(p.relative_to(ROOT / "docs").parts)
        and p.relative_to(ROOT / "docs").as_posix() not in GENERATED
    ]
    return bool(built) and max(built) >= max(sources)


def test_no_table_of_the_built_site_is_cut_off():
    """A reader's browser (headless Chromium, a 1400 px window, once MathJax has typeset
    the page) shows every table of the built site whole: none is wider than its column of
    the page, so no column hides behind a scroll bar. It reads the site that the README's
    docs command builds (``.ci/run`` builds it before the suite)."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    chromedriver = shutil.which("chromedriver")
    if not (chromium and chromedriver):
        pytest.skip("no Chromium with its chromedriver here (.ci/run installs them with apt-get)")
    if not (SITE / "index.html").exists() or not site_is_current():
        pytest.skip("no current build of the site in docs/_build/html (the README's docs command makes it)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    pages = [
        p
        for p in sorted(SITE.rglob("*.html"))
        if p.relative_to(SITE).parts[0] not in ("_modules", "_sources", "_static")
        and '<table class="docutils' in p.read_text(encoding="utf-8")
    ]
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,900"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(chromedriver), options=options)
    driver.set_script_timeout(60)
    cut = []
    try:
        for page in pages:
            driver.get(page.as_uri())
            driver.execute_async_script(
                "const done = arguments[arguments.length - 1];"
                "(window.MathJax?.startup?.promise ?? Promise.resolve()).then(() => done(true));"
            )
            wider = driver.execute_script(
                "return [...document.querySelectorAll('article table.docutils')]"
                ".filter(t => t.scrollWidth > t.parentElement.clientWidth + 1)"
                ".map(t => t.querySelector('tr').innerText.replace(/\\s+/g, ' ').trim());"
            )
            cut += [f"{page.relative_to(SITE)}: the table of columns {header!r}" for header in wider]
    finally:
        driver.quit()
    assert pages and not cut, "\n".join(cut)
