"""Speed of the stepping core, measured side by side in one run.

Prints, for a 1 s stick-slip run (pcomg2 with solver.duration = 1) at dt = 1e-6 s:
steps per second of the compiled core, of the same stepping with numba disabled (pure
Python), and of the same loop in C (benchmarks/stepping.c, built here with ``cc -O3``);
the first-call compile time and the cached start-up time; the wall time of
``ehsa run pcomg2`` end to end (warm cache) and of ``ehsa --help``.

Targets: compiled core within 1.5x of the C loop; ``ehsa run pcomg2`` under 3 s warm;
``ehsa --help`` under 0.5 s.

Run: ``python benchmarks/bench_core.py [--rounds N]``
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ehsa
from ehsa.coefficients import kernel_id
from ehsa.core import stepping as kernel
from ehsa.simulation import kernel_call

HERE = Path(__file__).resolve().parent
SCENARIO = ehsa.load_scenario("pcomg2", {"solver.duration": 1.0})
EHSA = Path(sys.executable).with_name("ehsa")


def time_compiled(args) -> float:
    start = time.perf_counter()
    kernel.run_steps(**args)
    return time.perf_counter() - start


def build_c() -> Path:
    binary = HERE / "build" / "stepping"
    binary.parent.mkdir(exist_ok=True)
    subprocess.run(["cc", "-O3", "-o", str(binary), str(HERE / "stepping.c"), "-lm"], check=True)
    return binary


def c_command(binary: Path) -> list[str]:
    s = SCENARIO
    law = ehsa.blocks.FRICTION_LAWS[s.friction.model]
    c, v, a, f = s.controller, s.servovalve, s.actuator, s.friction
    values = [
        s.solver.steps,
        s.solver.output_every,
        1,
        kernel_id(law),
        int(law.stops_on_reversal),
        s.command.amplitude,
        s.load.amplitude,
        s.solver.dt,
        c.proportional_gain,
        c.current_limit,
        v.torque_motor_gain,
        v.feedback_spring,
        v.time_constant,
        v.spool_limit,
        v.pressure_gain,
        v.flow_gain,
        v.supply_pressure,
        f.static_force,
        f.dynamic_force,
        f.viscous_gain,
        f.opposing_efficiency,
        f.aiding_efficiency,
        a.piston_area,
        a.mass,
        a.viscous_coefficient,
        a.stroke_limit,
    ]
    return [str(binary), *(repr(x) for x in values)]


def time_c(command: list[str]) -> tuple[float, list[str]]:
    out = subprocess.run(command, capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), out[1:]


PURE_PYTHON = """
import json, time, ehsa
from ehsa.core import stepping as kernel
from ehsa.coefficients import kernel_id
from ehsa.simulation import kernel_call
run, args = kernel_call(ehsa.load_scenario("pcomg2", {"solver.duration": 1.0}))
start = time.perf_counter()
run(**args)
print(json.dumps(time.perf_counter() - start))
"""

START_UP = """
import json, time
start = time.perf_counter()
import ehsa
from ehsa.core import stepping
imported = time.perf_counter()
ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.duration": 0.001}))
print(json.dumps([imported - start, time.perf_counter() - imported]))
"""


def python_snippet(code: str, **env) -> object:
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env={**os.environ, **env}
    )
    return json.loads(out.stdout)


def wall_time(command: list[str], rounds: int) -> float:
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        subprocess.run(command, capture_output=True, check=True)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="repetitions (best is kept)")
    rounds = parser.parse_args().rounds
    steps = SCENARIO.solver.steps

    _, args = kernel_call(SCENARIO)
    time_compiled(args)  # compile (or load from cache) before timing
    command = c_command(build_c())
    compiled, in_c = float("inf"), float("inf")
    for _ in range(rounds):  # interleaved, so that both see the same machine load
        compiled = min(compiled, time_compiled(args))
        seconds, c_metrics = time_c(command)
        in_c = min(in_c, seconds)
    _, summary = kernel.run_steps(**args)
    final_error, sign_change, rest, reversals = (
        summary[kernel.SERVO_SUMMARY.index(name)]
        for name in ("final_error", "sign_change_step", "rest_step", "reversals")
    )
    same = [
        repr(float(final_error)),
        str(int(sign_change)),
        str(int(rest)),
        str(int(reversals)),
    ] == c_metrics[:4]
    pure = python_snippet(PURE_PYTHON, NUMBA_DISABLE_JIT="1")

    cache = tempfile.mkdtemp(prefix="ehsa-bench-cache-")
    try:
        import_cold, first_call = python_snippet(START_UP, NUMBA_CACHE_DIR=cache)
        import_warm, cached_call = python_snippet(START_UP, NUMBA_CACHE_DIR=cache)
    finally:
        shutil.rmtree(cache)

    out = tempfile.mkdtemp(prefix="ehsa-bench-run-")
    try:
        run = [str(EHSA), "run", "pcomg2", "--out", out]
        subprocess.run(run, capture_output=True, check=True)  # warm the cache
        end_to_end = wall_time(run, rounds)
    finally:
        shutil.rmtree(out)
    help_time = wall_time([str(EHSA), "--help"], rounds)
    show_time = wall_time([str(EHSA), "show", "pcomg2"], rounds)
    presets_time = wall_time([str(EHSA), "presets"], rounds)

    ratio = compiled / in_c
    print(
        f"ehsa {ehsa.__version__}: 1 s stick-slip run (pcomg2), dt = {SCENARIO.solver.dt:g} s, "
        f"{steps} steps, best of {rounds}"
    )
    print(f"{'compiled core (numba)':34s} {steps / compiled:14.4g} steps/s  {compiled * 1e3:9.2f} ms")
    print(f"{'pure Python (NUMBA_DISABLE_JIT=1)':34s} {steps / pure:14.4g} steps/s  {pure * 1e3:9.2f} ms")
    print(f"{'C loop (cc -O3)':34s} {steps / in_c:14.4g} steps/s  {in_c * 1e3:9.2f} ms")
    print(f"{'ratio ehsa/C (target ≤ 1.5)':34s} {ratio:14.3f}   {'met' if ratio <= 1.5 else 'MISSED'}")
    print(f"{'C metrics equal the core':34s} {same!s:>14s}")
    print(f"{'speed-up over pure Python':34s} {pure / compiled:14.1f}x")
    print(f"{'first call, compiling':34s} {first_call:14.3f} s  (import {import_cold:.3f} s)")
    print(f"{'first call, cached':34s} {cached_call:14.3f} s  (import {import_warm:.3f} s)")
    print(
        f"{'ehsa run pcomg2 (target < 3 s)':34s} {end_to_end:14.3f} s  "
        f"{'met' if end_to_end < 3 else 'MISSED'}"
    )
    print(
        f"{'ehsa --help (target < 0.5 s)':34s} {help_time:14.3f} s  {'met' if help_time < 0.5 else 'MISSED'}"
    )
    for label, seconds in (("ehsa show pcomg2", show_time), ("ehsa presets", presets_time)):
        print(f"{label + ' (target < 0.3 s)':34s} {seconds:14.3f} s  {'met' if seconds < 0.3 else 'MISSED'}")


if __name__ == "__main__":
    main()
