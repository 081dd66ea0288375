"""``ehsa reproduce``, the README's first command, as a newcomer sees it: on a terminal,
each stage as it runs; one line when numba compiles the core, none when it loads it."""

import os
import pty
import re
import subprocess
import sys
import threading

from ehsa.reproduce import CASES

PROBE = """
from numba import njit

from ehsa.reproduce import compile_notice


@njit(cache=True)
def twice(x):
    return 2 * x


@njit(cache=True)
def thrice(x):
    return 3 * x


@njit(cache=True)
def later(x):
    return 4 * x


said = []
with compile_notice(lambda: said.append("compiling")):
    twice(1.0)
    thrice(1.0)
later(1.0)  # after the notice's time
print(len(said))
"""


def test_the_compile_notice_is_said_once_when_numba_compiles_and_never_from_its_cache(tmp_path):
    (tmp_path / "probe.py").write_text(PROBE)
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    said = [
        subprocess.run(
            [sys.executable, "probe.py"],
            cwd=tmp_path,
            env=environment,
            capture_output=True,
            text=True,
            timeout=300,
        )
        for _ in range(2)
    ]
    assert [run.stdout.strip() for run in said] == ["1", "0"], [run.stderr for run in said]


def test_reproduce_shows_each_stage_on_a_terminal(tmp_path):
    """stderr on a pseudo-terminal, as in a shell: every stage is drawn, in order."""
    reader, terminal = pty.openpty()
    environment = {**os.environ, "TERM": "xterm-256color", "COLUMNS": "120"}
    environment.pop("NO_COLOR", None)
    run = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ehsa",
            "reproduce",
            "--set",
            "solver.duration=0.03",
            "--out",
            str(tmp_path / "out"),
        ],
        stdout=subprocess.PIPE,
        stderr=terminal,
        env=environment,
        text=True,
    )
    os.close(terminal)
    drawn = bytearray()

    def read() -> None:
        while True:
            try:
                chunk = os.read(reader, 65536)
            except OSError:  # the terminal's other end has closed
                return
            if not chunk:
                return
            drawn.extend(chunk)

    reading = threading.Thread(target=read)
    reading.start()
    printed, _ = run.communicate(timeout=900)
    reading.join(timeout=60)
    os.close(reader)
    assert run.returncode == 0
    screen = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", drawn.decode("utf-8", "replace"))
    stages = [f"run {case.preset} ({case.figure})" for case in CASES]
    stages += [f"draw {case.stem}.png" for case in CASES] + ["draw comparison.png and write report.md"]
    where = [screen.find(stage) for stage in stages]
    assert -1 not in where and where == sorted(where), dict(zip(stages, where))
    assert f"{len(stages)}/{len(stages)}" in screen
    assert printed.splitlines()[-1] == f"wrote the figures and {tmp_path / 'out' / 'report.md'}"
