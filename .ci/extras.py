"""CI: the base install and each extra alone, each in a fresh virtual environment, with
the code that needs it.

For the base and for each extra of ``pyproject.toml``: a new venv with only
``pip install -e ".[EXTRA]"``, then a check that imports and exercises what uses it, so
an import that only another extra brings in fails here. The base, ``docs`` and ``test``
run the README's own commands, their ``.venv`` the new venv: the first command
(``ehsa reproduce``), the documentation build and the whole test suite, in that order
(the suite reads the built site). Every extra must have a check below.

    python3 .ci/extras.py [NAME...]      # every check, or the named ones: base, frame, …

Each venv is removed after its check; the numba cache (``NUMBA_CACHE_DIR``) is shared.
"""

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: What the base install must do without any extra: import every module, and refuse
#: each optional feature with an error that names its extra.
BASE = """
import importlib
import pathlib
import pkgutil

import ehsa
from ehsa.fmu import export_fmu

modules = [m.name for m in pkgutil.walk_packages(ehsa.__path__, "ehsa.") if m.name != "ehsa.__main__"]
for name in modules:
    importlib.import_module(name)


def refused(extra, call):
    try:
        call()
    except (ImportError, ehsa.ScenarioError) as error:
        assert f"ehsa[{extra}]" in str(error), error
    else:
        raise AssertionError(f"ran without ehsa[{extra}]")


result = ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.duration": 0.002}))
refused("frame", result.to_frame)
refused("fmu", lambda: export_fmu(result.scenario, pathlib.Path("pcomg2.fmu")))
pathlib.Path("r73.mat").write_bytes(b"MATLAB 7.3 MAT-file".ljust(116) + bytes(8) + b"\\x00\\x02IM" + bytes(384))
refused("mat", lambda: ehsa.read_measurement("r73.mat"))
pathlib.Path("sweep.toml").write_text(SWEEP)
refused("cluster", lambda: ehsa.run_sweep(ehsa.load_sweep("sweep.toml"), "sweep", scheduler="tcp://127.0.0.1:9"))
print(f"base: {len(modules)} modules import; frame, fmu, mat and cluster name their extra")
"""

#: A sweep of four short runs.
SWEEP = """
scenario = "pcomg2"
metrics = ["final_error", "rest_time"]
[overrides]
"solver.duration" = 0.005
[parameters]
"friction.static_force" = [1900.0, 2100.0]
"servovalve.flow_gain" = [0.19, 0.21]
"""

#: Each extra's exercise, run with only it on top of the base.
EXERCISES = {
    "cluster": """
import pathlib

import pyarrow.parquet
from distributed import LocalCluster

import ehsa

if __name__ == "__main__":  # the cluster's worker processes import this file
    pathlib.Path("sweep.toml").write_text(SWEEP)
    sweep = ehsa.load_sweep("sweep.toml")
    local = pyarrow.parquet.read_table(ehsa.run_sweep(sweep, "local"))
    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
        remote = pyarrow.parquet.read_table(ehsa.run_sweep(sweep, "dask", scheduler=cluster.scheduler_address))
    assert remote.equals(local), "the cluster's table differs from the local one"
    print(f"cluster: {remote.num_rows} runs on a Dask worker, the local table")
""",
    "frame": """
import ehsa

result = ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.duration": 0.002}))
frame = result.to_frame()
assert frame.index.name == "t" and (frame["xj"].to_numpy() == result.xj).all()
print(f"frame: a DataFrame of {len(frame)} rows and {len(frame.columns)} traces")
""",
    "mat": """
import h5py
import numpy as np

import ehsa

t = np.linspace(0.0, 0.01, 11)
with h5py.File("r73.mat", "w", userblock_size=512) as content:
    for name, values in (("t", t), ("xj", 1e-4 * t)):
        content.create_dataset(name, data=values.reshape(1, -1))
        content[name].attrs["MATLAB_class"] = np.bytes_("double")
with open("r73.mat", "r+b") as raw:
    raw.write(b"MATLAB 7.3 MAT-file".ljust(116) + bytes(8) + b"\\x00\\x02IM")
record = ehsa.read_measurement("r73.mat")
assert np.array_equal(record.t, t) and np.array_equal(record["xj"], 1e-4 * t)
print(f"mat: a v7.3 record of {record.t.size} samples")
""",
    "fmu": """
import importlib.util
import pathlib
import zipfile

import ehsa
import ehsa.fmu

path = ehsa.fmu.export_fmu(ehsa.load_scenario("pcomg2"), pathlib.Path("pcomg2.fmu"))
assert "modelDescription.xml" in zipfile.ZipFile(path).namelist()
slave = pathlib.Path(ehsa.fmu.__file__).with_name("fmu_template") / "EhsaActuator.py"
spec = importlib.util.spec_from_file_location("EhsaActuator", slave)
spec.loader.exec_module(importlib.util.module_from_spec(spec))  # as the FMU's host imports it
print(f"fmu: {path} written, its slave imports")
""",
}


def readme_commands() -> dict[str, str]:
    """The README's commands: the quick start's two (``ehsa reproduce``, the test
    suite) and the documentation build, as written."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"^```sh\n(.*?)^```", quick, re.M | re.S)
    assert len(blocks) == 2, "the README's quick start has two commands"
    reproduce, suite = (" ".join(block.split()) for block in blocks)
    assert "ehsa reproduce" in reproduce and "pytest" in suite, blocks
    docs = re.findall(r"`([^`]*\.venv/bin/python -m sphinx [^`]*)`", text)
    assert len(docs) == 1, "the README names one documentation build"
    return {"base": reproduce, "docs": docs[0], "test": suite}


def in_venv(command: str, venv: Path) -> str:
    """A README command with ``venv`` for its ``.venv``."""
    return re.sub(r"(?<![\w./-])\.venv(?=/|\s|$)", str(venv), command)


def check(name: str, scratch: Path) -> bool:
    """Run the check of the base (``name = "base"``) or of one extra in a fresh venv
    under ``scratch``; whether it passed."""
    venv, work = scratch / f"venv-{name}", scratch / f"work-{name}"
    work.mkdir()
    readme = readme_commands()
    started = time.monotonic()
    if name in readme:
        status = subprocess.run(["bash", "-c", in_venv(readme[name], venv)], cwd=ROOT).returncode
        if name == "test" and status == 5:
            print("ci: pytest collected no tests", file=sys.stderr)
            status = 1
        if name == "base" and status == 0:
            status = run_script(venv, work, BASE)
    else:
        install = [sys.executable, "-m", "venv", str(venv)]
        status = subprocess.run(install).returncode or subprocess.run(
            [venv / "bin" / "pip", "install", "-e", f".[{name}]"], cwd=ROOT
        ).returncode
        status = status or run_script(venv, work, EXERCISES[name])
    shutil.rmtree(venv, ignore_errors=True)
    verdict = "ok" if status == 0 else f"FAILED ({status})"
    print(f"ci: {name}: {verdict} in {time.monotonic() - started:.0f} s", flush=True)
    return status == 0


def run_script(venv: Path, work: Path, script: str) -> int:
    path = work / "check.py"
    path.write_text(f"SWEEP = {SWEEP!r}\n{script}", encoding="utf-8")
    return subprocess.run([venv / "bin" / "python", path.name], cwd=work).returncode


def main(names: list[str]) -> int:
    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
    checked = {"base", *EXERCISES, *readme_commands()} - {"base"}
    if checked != extras:
        print(f"ci: extras without a check here, or checks of no extra: {sorted(extras ^ checked)}")
        return 1
    order = ["base", *EXERCISES, "docs", "test"]
    unknown = set(names) - set(order)
    if unknown:
        print(f"ci: no such check: {', '.join(sorted(unknown))} (the checks: {', '.join(order)})")
        return 2
    os.environ.setdefault("PIP_QUIET", "1")
    os.environ.setdefault("PIP_DISABLE_PIP_VERSION_CHECK", "1")
    with tempfile.TemporaryDirectory(prefix="ehsa-extras-") as scratch:
        passed = [check(name, Path(scratch)) for name in order if not names or name in names]
    return 0 if all(passed) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
