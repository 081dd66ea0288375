"""The ``ehsa`` command line, run as a user runs it (a subprocess)."""

import subprocess
import sys
import tomllib

import pytest

import ehsa

PAPER_PRESETS = ["pcarg2", "pcarg2-ls", "pcarg2-md", "pcarg2-mv", "pcomg2", "pcomg2-md", "pcomg2-mv"]


def ehsa_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "ehsa", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_help_lists_the_commands():
    out = ehsa_cli("--help")
    assert out.returncode == 0
    for command in ("presets", "show", "run", "reproduce"):
        assert command in out.stdout


def test_presets_command():
    out = ehsa_cli("presets")
    assert out.returncode == 0
    assert [line.split()[0] for line in out.stdout.splitlines()] == ehsa.presets()


def test_show_prints_the_resolved_scenario():
    out = ehsa_cli("show", "pcarg2", "--set", "friction.model=none", "--set", "solver.dt=5e-7")
    assert out.returncode == 0
    shown = tomllib.loads(out.stdout)
    expected = ehsa.load_scenario("pcarg2", {"friction.model": "none", "solver.dt": 5e-7})
    assert shown == expected.to_dict()


def test_run_prints_metrics_and_writes_traces_and_figure(tmp_path):
    out = ehsa_cli("run", "pcomg2", "--out", str(tmp_path / "out"))
    assert out.returncode == 0, out.stderr
    metrics = ehsa.simulate("pcomg2").metrics
    table = {line.split()[0]: line.split()[1] for line in out.stdout.splitlines()[1:-1]}
    assert list(table) == list(metrics)
    assert float(table["rest_time"]) == pytest.approx(metrics["rest_time"], rel=1e-5)
    assert float(table["final_error"]) == pytest.approx(metrics["final_error"], rel=1e-5)
    assert (tmp_path / "out" / "pcomg2.csv").stat().st_size > 0
    assert (tmp_path / "out" / "pcomg2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_a_scenario_file(tmp_path):
    path = tmp_path / "light.toml"
    path.write_text("[command]\namplitude = 1e-4\n[solver]\nduration = 0.01\n")
    out = ehsa_cli("run", str(path), "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "light.csv").exists() and (tmp_path / "light.png").exists()


def test_chattering_warning_is_one_line(tmp_path):
    out = ehsa_cli(
        "run",
        "pcomg2-mv",
        "--set",
        "friction.viscous_gain=2e7",
        "--set",
        "solver.duration=0.005",
        "--out",
        str(tmp_path),
    )
    assert out.returncode == 0
    assert out.stderr.count("\n") == 1
    assert out.stderr.startswith("warning: solver.dt = 1e-06: at or above")


def test_reproduce_writes_every_figure_and_the_report(tmp_path):
    out = ehsa_cli("reproduce", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    figures = [
        "fig10_pcomg2",
        "fig11_pcomg2-mv",
        "fig12_pcomg2-md",
        "fig13_pcarg2",
        "fig14_pcarg2-mv",
        "fig15_pcarg2-md",
        "pcarg2-ls",
        "comparison",
    ]
    for name in figures:
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    report = (tmp_path / "report.md").read_text()
    assert f"ehsa {ehsa.__version__}" in report
    assert "dt = 1e-06 s" in report
    for name in figures:
        assert f"({name}.png)" in report
    rows = {line.split("|")[1].strip(): line for line in report.splitlines() if line.startswith("| pc")}
    assert sorted(rows) == PAPER_PRESETS
    assert "| 0.02224 |" in rows["pcomg2"] and "| -1 |" in rows["pcomg2"]
    assert "| none |" in rows["pcomg2-md"]
    for preset in PAPER_PRESETS:  # the resolved scenarios
        assert f'### {preset}\n\n```toml\nkind = "ehsa"\n\n[solver]' in report
    from PIL import Image

    described = Image.open(tmp_path / "comparison.png").info["Description"]
    assert described.startswith(f"ehsa {ehsa.__version__}")
    for preset in PAPER_PRESETS:
        assert f'scenario: {preset}\nresolved scenario:\nkind = "ehsa"' in described


BAD_INVOCATIONS = [
    (("run", "pcomg3"), "scenario 'pcomg3': neither a preset"),
    (("run", "pcomg2", "--set", "solver.dt=5e-6"), "solver.dt = 5e-06: must be below the stability limit"),
    (("run", "pcomg2", "--set", "friction.model=coulomb"), "friction.model = 'coulomb': Input should be"),
    (("run", "pcomg2", "--set", "solver.dt"), "override 'solver.dt': expected KEY=VALUE"),
    (("show", "pcomg2", "--set", "valve.gain=2"), "unknown table 'valve'"),
    (("run", "pcomg2", "--bogus"), "No such option: --bogus"),
    (("run",), "Missing argument"),
    (("frobnicate",), "No such command"),
]


@pytest.mark.parametrize("args, message", BAD_INVOCATIONS)
def test_bad_input_is_one_line_on_stderr(args, message):
    out = ehsa_cli(*args)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1, out.stderr
    assert out.stderr.startswith("ehsa: error: ")
    assert message in out.stderr
    assert "Traceback" not in out.stderr


def test_unwritable_output_folder_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    out = ehsa_cli("run", "pcomg2", "--set", "solver.duration=0.001", "--out", str(blocker / "sub"))
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("ehsa: error: ")
    assert "Traceback" not in out.stderr


def test_convergence_command(tmp_path):
    out = ehsa_cli(
        "convergence",
        "coulomb-oscillator",
        "--models",
        "stick-slip,karnopp",
        "--levels",
        "3",
        "--out",
        str(tmp_path),
    )
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines()[1:7]]
    assert [r[0] for r in rows] == ["stick-slip"] * 3 + ["karnopp"] * 3
    errors = [float(r[2]) for r in rows[:3]]
    assert errors[0] > errors[1] > errors[2]  # the stick-slip error shrinks with dt
    import json

    table = (tmp_path / "coulomb-oscillator-convergence.csv").read_text()
    assert table.startswith("model,dt [s],")
    described = json.loads((tmp_path / "coulomb-oscillator-convergence.csv.json").read_text())
    assert described["ehsa_version"] == ehsa.__version__ and described["source"] == "coulomb-oscillator"
    assert (tmp_path / "coulomb-oscillator-convergence.png").exists()


def test_compare_command(tmp_path):
    out = ehsa_cli("compare", "pcarg2", "--models", "stick-slip,lugre", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[1].split()[0] == "stick-slip" and lines[2].split()[0] == "lugre"
    assert "no reference" in lines[2]
    assert float(lines[1].split()[-1]) < 1e-8  # stick-slip against its exact solution
    assert (tmp_path / "pcarg2-compare.png").exists() and (tmp_path / "pcarg2-compare.csv").exists()


def test_friction_map_command(tmp_path):
    out = ehsa_cli("friction-map", "lugre", "--amplitude", "1e-3", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "static band at rest ±0 N" in out.stdout
    energy = float(out.stdout.split("∮FF dx = ")[1].split()[0])
    assert energy > 0
    assert (tmp_path / "friction-map-lugre.png").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ("compare", "pcomg2", "--models", "stick-slip,coulomb"),
            "--models = 'stick-slip,coulomb': each must be one of",
        ),
        (("convergence", "pcomg2", "--models", "lugre"), "--models: lugre has no exact reference"),
        (("convergence", "pcomg2", "--levels", "0"), "--levels = 0: must be a whole number from 1 to 12"),
        (
            ("friction-map", "lugre", "--amplitude", "-1"),
            "--amplitude = -1.0: must be a finite number > 0 [m]",
        ),
        (("friction-map", "lugre", "--kind", "robot"), "kind = 'robot': must be one of 'ehsa', 'mechanism'"),
        (
            ("run", "pcomg2", "--set", "solver.method=event", "--set", "friction.model=lugre"),
            "solver.method = 'event': needs friction.model in",
        ),
    ],
)
def test_study_commands_reject_bad_input(args, message):
    out = ehsa_cli(*args)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and message in out.stderr, out.stderr
