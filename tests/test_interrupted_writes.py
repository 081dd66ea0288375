"""A writer killed (SIGKILL) while it puts its files in place leaves temporaries (and,
for an identification, some of its files): the next run into the folder, holding its
lock, recovers from them instead of refusing the folder or leaving them (issue 21).

Each writer here is the real command in a process that stops, just before renaming a
given file into its folder, until the test kills it: a kill at a known point."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
import pytest

from ehsa.health.identification import OUTPUT_FILES
from tests import synthetic

EHSA = Path(sys.executable).with_name("ehsa")
KILLED_BEFORE = """
import os, sys
from pathlib import Path
folder, name = Path(sys.argv[1]).resolve(), sys.argv[2]
rename = os.replace
def replace(source, target, *args, **kwargs):
    if Path(target).name == name and Path(target).resolve().parent == folder:
        print("renaming", flush=True)
        sys.stdin.read()  # until the test kills this process
    return rename(source, target, *args, **kwargs)
os.replace = replace
sys.argv = ["ehsa", *sys.argv[3:]]
from ehsa.cli import main
main()
"""
FIT = """scenario = "pcomg2"
measurement = "record.csv"
[inputs]
command = "com"
load = "fr"
[outputs]
xj = 2e-7
p12 = 5e4
[parameters]
"servovalve.torque_motor_gain" = { min = 20.0, max = 80.0, start = 45.0 }
[optimizer]
method = "local"
"""
SWEEP = """scenario = "pcomg2"
seed = 4
samples = 2
metrics = ["final_error"]
[overrides]
"solver.duration" = 0.01
[parameters]
"friction.static_force" = [1800.0, 2200.0]
"""


def killed_before(name: str, folder: Path, *command: str) -> None:
    """Run ``ehsa command`` and kill it just before it renames ``folder/name``."""
    writer = subprocess.Popen(
        [sys.executable, "-c", KILLED_BEFORE, str(folder), name, *command],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        while (line := writer.stdout.readline()) not in ("renaming\n", ""):
            pass
        assert line == "renaming\n", f"ehsa {' '.join(command)} ended before renaming {name}"
        writer.send_signal(signal.SIGKILL)
        assert writer.wait(timeout=600) == -signal.SIGKILL
    finally:
        writer.kill()
        writer.wait()
        writer.stdin.close()
        writer.stdout.close()


def ehsa(*command: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(EHSA), *command], capture_output=True, text=True, timeout=600)


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*.tmp"))


@pytest.fixture(scope="module")
def fit_file(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fit")
    record = synthetic.record(noise=1.0, seed=6)
    pacsv.write_csv(pa.table({"t": record.t, **record.channels}), folder / "record.csv")
    (folder / "fit.toml").write_text(FIT)
    return folder / "fit.toml"


@pytest.mark.parametrize(
    ("before", "again"),
    [
        ("report.md", []),  # every temporary written, none in place
        ("command.csv", ["--set", "outputs.xj=3e-7"]),  # three in place; another fit then
        ("fit.json", []),  # all in place but fit.json
    ],
)
def test_an_identification_killed_while_writing_is_done_again(fit_file, tmp_path, before, again):
    out = tmp_path / "out"
    killed_before(before, out, "identify", str(fit_file), "--out", str(out))
    assert not (out / "fit.json").exists() and any(n.startswith(".fit.json.") for n in temporaries(out))
    done = ehsa("identify", str(fit_file), "--out", str(out), *again)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted([".lock", *OUTPUT_FILES])
    written = json.loads((out / "fit.json").read_text())
    assert written["fit"]["outputs"]["xj"] == (3e-7 if again else 2e-7)


def test_a_finished_identification_killed_while_written_again_keeps_no_temporaries(fit_file, tmp_path):
    out = tmp_path / "out"
    assert ehsa("identify", str(fit_file), "--out", str(out)).returncode == 0
    killed_before("report.md", out, "identify", str(fit_file), "--out", str(out))
    assert temporaries(out)
    done = ehsa("identify", str(fit_file), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert temporaries(out) == [] and (out / "fit.json").exists()


def test_a_sweep_killed_while_writing_its_manifest_starts_again(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    killed_before("sweep.json", out, "sweep", str(sweep), "--out", str(out))
    assert temporaries(out) and not (out / "sweep.json").exists()
    done = ehsa("sweep", str(sweep), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert temporaries(out) == [] and (out / "runs.parquet").exists()


def test_a_sweep_killed_while_compacting_resumes_without_its_temporaries(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    killed_before("runs.parquet", out, "sweep", str(sweep), "--out", str(out))
    left = temporaries(out)
    assert left and all(name.startswith(".runs.parquet.") for name in left)
    done = ehsa("sweep", str(sweep), "--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    assert temporaries(out) == [] and (out / "runs.parquet").exists()


def test_a_fleet_killed_while_writing_its_manifest_starts_again(fit_file, tmp_path):
    out = tmp_path / "out"
    records = str(fit_file.parent / "*.csv")
    command = ["identify", str(fit_file), "--measurements", records, "--out", str(out), "--workers", "1"]
    killed_before("fleet.json", out, *command)
    assert temporaries(out) and not (out / "fleet.json").exists()
    done = ehsa(*command)
    assert done.returncode == 0, done.stderr
    assert temporaries(out) == [] and (out / "identified.parquet").exists()
