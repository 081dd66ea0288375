"""The core run with numba disabled (NUMBA_DISABLE_JIT=1) is a pure-Python reference:
it must give the compiled core's results bit for bit."""

import json
import os
import subprocess
import sys

SCRIPT = """
import json, sys, ehsa
out = {}
for preset in ("pcomg2", "pcarg2-ls", "pcarg2-md"):
    r = ehsa.simulate(ehsa.load_scenario(preset, {"solver.duration": 0.03}))
    out[preset] = {"metrics": r.metrics, "xj": r.xj.tolist(), "ff": r.ff.tolist()}
json.dump(out, sys.stdout)
"""


def run_in_subprocess(disable_jit: bool) -> dict:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable_jit else "0"}
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         env=env, check=True, timeout=600)
    return json.loads(out.stdout)


def test_pure_python_core_equals_the_compiled_core():
    pure, compiled = run_in_subprocess(True), run_in_subprocess(False)
    assert pure == compiled
    assert pure["pcomg2"]["metrics"]["rest_time"] is not None
