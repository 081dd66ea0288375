"""The core run with numba disabled (NUMBA_DISABLE_JIT=1) is a pure-Python reference.

Laws built of arithmetic only must give the compiled core's results bit for bit; laws
with ``exp`` and ``pow`` (Stribeck, LuGre, Dahl) may differ in the last bits of those
functions (numba calls LLVM's maths library, pure Python numpy's), so they must agree
to 1e-9."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

SCRIPT = """
import json, sys, ehsa
out = {}
for preset, overrides in json.loads(sys.argv[1]):
    r = ehsa.simulate(ehsa.load_scenario(preset, {"solver.duration": 0.03, **overrides}))
    position = r.x if r.scenario.kind == "mechanism" else r.xj
    out[f"{preset} {overrides}"] = {"metrics": r.metrics, "x": position.tolist(), "ff": r.ff.tolist()}
json.dump(out, sys.stdout)
"""

ARITHMETIC = [
    ("pcomg2", {}),
    ("pcarg2-ls", {}),
    ("pcarg2-md", {}),
    ("pcarg2", {"friction.model": "karnopp"}),
    ("coulomb-oscillator", {}),
    (
        "pcomg2",
        {
            "controller.kind": "pid",
            "controller.sample_time": 1e-5,
            "controller.delay": 2e-6,
            "sensor.delay": 3e-6,
            "sensor.quantum": 1e-7,
            "servovalve.hysteresis": 1e-4,
            "servovalve.threshold": 1e-5,
        },
    ),
    (
        "pcarg2",
        {
            "servovalve.characteristic": "orifice",
            "actuator.fluid": "compressible",
            "servovalve.dynamics": "second-order",
            "actuator.end_stops": "elastic",
            "actuator.stroke_limit": 5e-6,
            "solver.initial_state": "trim",
            "load.initial": 1000.0,
            "load.time": 0.001,
        },
    ),
]
TRANSCENDENTAL = [
    ("pcomg2", {"friction.model": "lugre"}),
    ("belt-stick-slip", {"friction.model": "dahl"}),
    ("belt-stick-slip", {"friction.model": "stribeck"}),
]


def run_in_subprocess(cases, disable_jit: bool) -> dict:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable_jit else "0"}
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, json.dumps(cases)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
        timeout=600,
    )
    return json.loads(out.stdout)


def test_pure_python_core_equals_the_compiled_core():
    pure, compiled = run_in_subprocess(ARITHMETIC, True), run_in_subprocess(ARITHMETIC, False)
    assert pure == compiled
    assert pure["pcomg2 {}"]["metrics"]["rest_time"] is not None


def test_pure_python_core_agrees_where_transcendental_functions_enter():
    pure = run_in_subprocess(TRANSCENDENTAL, True)
    compiled = run_in_subprocess(TRANSCENDENTAL, False)
    for case in pure:
        for key in ("x", "ff"):
            a, b = np.array(pure[case][key]), np.array(compiled[case][key])
            assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b)), (case, key)
        for name, value in pure[case]["metrics"].items():
            expected = compiled[case]["metrics"][name]
            assert value == (expected if expected is None else pytest.approx(expected, rel=1e-9))
