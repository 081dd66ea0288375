"""The FMU in a host that is not Python (a small C program, as OpenModelica's or
Simulink's FMU import is): pythonfmu starts the interpreter inside it, the FMU gives
ehsa's own answer, refuses a step off the grid with an error status and its message,
and the host process exits cleanly, run after run.

The host is compiled with the system's C compiler against the running interpreter's
shared ``libpython`` (the test is skipped without either)."""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

import ehsa
from ehsa.fmu import export_fmu

fmpy = pytest.importorskip("fmpy", reason="fmpy reads the FMU's model description (pip install 'ehsa[test]')")
pytest.importorskip("pythonfmu", reason="pythonfmu builds the FMU (pip install 'ehsa[fmu]')")

HOST_SOURCE = Path(__file__).with_name("fmu_host") / "host.c"
COMPILER = shutil.which(os.environ.get("CC", "cc"))
LIBDIR, LIBPYTHON = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux")
    or COMPILER is None
    or not sysconfig.get_config_var("Py_ENABLE_SHARED")
    or not (Path(LIBDIR) / LIBPYTHON).is_file(),
    reason="needs Linux, a C compiler and a shared libpython to build the host",
)


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    built = tmp_path_factory.mktemp("host") / "host"
    library = LIBPYTHON.removeprefix("lib").split(".so")[0]
    command = [COMPILER, "-o", str(built), str(HOST_SOURCE), "-ldl", "-Wl,--no-as-needed"]
    command += [f"-L{LIBDIR}", f"-l{library}", f"-Wl,-rpath,{LIBDIR}"]
    subprocess.run(command, check=True, capture_output=True, timeout=120)
    return built


@pytest.fixture(scope="module")
def fmu(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("fmu")
    path = export_fmu(ehsa.load_scenario("pcomg2"), folder / "pcomg2.fmu")
    with zipfile.ZipFile(path) as archive:
        archive.extractall(folder / "unzipped")
    md = fmpy.read_model_description(str(path))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    binary = folder / "unzipped" / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    resources = (folder / "unzipped" / "resources").as_uri()
    return {"binary": str(binary), "resources": resources, "guid": md.guid, "xj": refs["xj"]}


def run_host(host: Path, fmu: dict, step: float, steps: int) -> subprocess.CompletedProcess:
    # the embedded interpreter: this one's standard library, ehsa and the packages it sees
    found = [str(Path(ehsa.__file__).parents[1]), *(p for p in sys.path if p.endswith("site-packages"))]
    environment = {**os.environ, "PYTHONHOME": sys.base_prefix, "PYTHONPATH": os.pathsep.join(found)}
    arguments = [fmu["binary"], fmu["resources"], fmu["guid"], repr(step), str(steps), str(fmu["xj"])]
    return subprocess.run(
        [str(host), *arguments], capture_output=True, text=True, timeout=300, env=environment
    )


def test_the_host_gets_ehsas_answer_and_exits_cleanly_run_after_run(host, fmu):
    """pythonfmu 0.7.0's teardown at exit corrupted this host's heap every run (exit
    134) before the slave released its state as the interpreter finalized."""
    reference = ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.duration": 2e-4}))
    for _ in range(3):
        done = run_host(host, fmu, 2e-6, 100)
        assert done.returncode == 0, done.stderr
        calls = dict(line.split(" ", 1) for line in done.stdout.splitlines() if not line.startswith("log"))
        assert calls == {
            "setup": "0",
            "enter": "0",
            "exit": "0",
            "step": "0",
            "output": calls["output"],
            "terminate": "0",
        }
        assert float(calls["output"]) == reference.xj[-1] != 0.0


def test_the_host_is_refused_a_step_off_the_grid_with_an_error_status_and_why(host, fmu):
    done = run_host(host, fmu, 1.5e-6, 10)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    why = "communication step 1.5e-06 s: must be a whole multiple of solver.dt = 1e-06 s (the FMU's internal step)"
    assert f"log 3 {why}" in lines  # fmi2Error, the message
    assert "step 4" in lines  # fmi2Fatal: pythonfmu's status for a refusal
