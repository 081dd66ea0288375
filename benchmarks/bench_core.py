"""Speed of the stepping core, measured side by side in one run.

Prints, for a 1 s stick-slip run (pcomg2 with solver.duration = 1) at dt = 1e-6 s:
the compiled loop (``kernel.run_steps``) and ``ehsa.simulate()`` end to end against
two C yardsticks (benchmarks/stepping.c): the same work (the law chosen at run time,
traces recorded; ``cc -O3``) and the limit (the law fixed at compile time, no traces;
``cc -O3 -march=native -DLIMIT``); the same stepping with numba disabled; the batch
core's cost per run against a single run's (one thread each); the peak memory of a
100 s run at dt = 1e-6 s with output_dt = 1e-3 s; the compile and cached start-up
times of each combination of blocks measured; the wall time of ``ehsa run pcomg2``
(warm cache), ``ehsa --help``, ``ehsa show`` and ``ehsa presets``.

Targets: ``run_steps`` ≤ 1.15x and ``simulate()`` ≤ 1.25x the limit C loop; the batch
core's per-run cost within 1.2x of a single run's; ``ehsa run pcomg2`` under 3 s warm;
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
    kernel.call_specialised(kernel.run_steps, args)
    return time.perf_counter() - start


def time_simulate(scenario) -> float:
    start = time.perf_counter()
    ehsa.simulate(scenario)
    return time.perf_counter() - start


def build_c(name: str, *flags: str) -> Path:
    binary = HERE / "build" / name
    binary.parent.mkdir(exist_ok=True)
    subprocess.run(["cc", "-O3", *flags, "-o", str(binary), str(HERE / "stepping.c"), "-lm"], check=True)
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

#: The combinations of blocks whose compile and cached start-up times are measured.
COMBINATIONS = {
    "pcomg2 (p, first-order, linear, incompressible, stick-slip)": {},
    "the same, trapezoidal": {"solver.method": "trapezoidal"},
    "pid, second-order spool, orifice, compressible": {
        "controller.kind": "pid",
        "servovalve.dynamics": "second-order",
        "servovalve.characteristic": "orifice",
        "actuator.fluid": "compressible",
    },
    "lugre, elastic stops, digital loop": {
        "friction.model": "lugre",
        "actuator.end_stops": "elastic",
        "controller.sample_time": 1e-4,
    },
}

START_UP = """
import json, sys, time
start = time.perf_counter()
import ehsa
from ehsa.core import stepping
imported = time.perf_counter()
ehsa.simulate(ehsa.load_scenario("pcomg2", {**json.loads(sys.argv[1]), "solver.duration": 0.001}))
print(json.dumps([imported - start, time.perf_counter() - imported]))
"""

PEAK_MEMORY = """
import json, resource, ehsa
scenario = ehsa.load_scenario("pcomg2", {"solver.duration": 100.0, "solver.output_dt": 1e-3})
ehsa.simulate(scenario.updated({"solver.duration": 1e-3}))
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
ehsa.simulate(scenario)
print(json.dumps([before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss]))
"""

BATCH = """
import json, sys, time, numba, ehsa
numba.set_num_threads(1)
runs = int(sys.argv[1])
gains = [0.2 * (1 + 0.01 * k) for k in range(runs)]
scenarios = [ehsa.load_scenario("pcomg2", {"solver.duration": 0.2, "servovalve.flow_gain": g}) for g in gains]
ehsa.simulate_many(scenarios[:2])
single = batch = float("inf")
for _ in range(int(sys.argv[2])):
    start = time.perf_counter()
    ehsa.simulate(scenarios[0])
    single = min(single, time.perf_counter() - start)
    start = time.perf_counter()
    ehsa.simulate_many(scenarios)
    batch = min(batch, time.perf_counter() - start)
print(json.dumps([single, batch / runs]))
"""


def python_snippet(code: str, *args: str, **env) -> object:
    out = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, **env},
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
    time_simulate(SCENARIO)
    same_work, limit = (
        c_command(build_c("stepping")),
        c_command(build_c("stepping-limit", "-march=native", "-ffp-contract=off", "-DLIMIT")),
    )
    compiled = simulated = in_c = in_c_limit = float("inf")
    for _ in range(rounds):  # interleaved, so that all see the same machine load
        compiled = min(compiled, time_compiled(args))
        simulated = min(simulated, time_simulate(SCENARIO))
        seconds, c_metrics = time_c(same_work)
        in_c = min(in_c, seconds)
        seconds, limit_metrics = time_c(limit)
        in_c_limit = min(in_c_limit, seconds)
    _, summary = kernel.call_specialised(kernel.run_steps, args)
    ours = [
        repr(float(summary[kernel.SERVO_SUMMARY.index(name)]))
        if name == "final_error"
        else str(int(summary[kernel.SERVO_SUMMARY.index(name)]))
        for name in ("final_error", "sign_change_step", "rest_step", "reversals")
    ]
    same = ours == c_metrics[:4] == limit_metrics[:4]
    pure = python_snippet(PURE_PYTHON, NUMBA_DISABLE_JIT="1")
    single, per_run = python_snippet(BATCH, "16", str(rounds))
    before, after = python_snippet(PEAK_MEMORY)

    start_up = {}
    cache = tempfile.mkdtemp(prefix="ehsa-bench-cache-")
    try:
        for label, overrides in COMBINATIONS.items():
            _, first_call = python_snippet(START_UP, json.dumps(overrides), NUMBA_CACHE_DIR=cache)
            import_warm, cached_call = python_snippet(START_UP, json.dumps(overrides), NUMBA_CACHE_DIR=cache)
            start_up[label] = (first_call, cached_call, import_warm)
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

    def verdict(ok: bool) -> str:
        return "met" if ok else "MISSED"

    print(
        f"ehsa {ehsa.__version__}: 1 s stick-slip run (pcomg2), dt = {SCENARIO.solver.dt:g} s, "
        f"{steps} steps, best of {rounds}"
    )
    for label, seconds in (
        ("run_steps (numba, specialised)", compiled),
        ("ehsa.simulate() end to end", simulated),
        ("pure Python (NUMBA_DISABLE_JIT=1)", pure),
        ("C, same work (cc -O3)", in_c),
        ("C, the limit (-march=native)", in_c_limit),
    ):
        print(f"{label:38s} {steps / seconds:12.4g} steps/s {seconds * 1e9 / steps:8.2f} ns/step")

    def ratio(label: str, value: float, target: float | None = None, note: str = "") -> None:
        judged = "" if target is None else f"   {verdict(value <= target)}"
        print(f"{label:38s} {value:12.3f}{judged}{note}")

    ratio("run_steps / C same work", compiled / in_c)
    ratio("run_steps / C limit (target ≤ 1.15)", compiled / in_c_limit, 1.15)
    ratio("simulate() / C limit (target ≤ 1.25)", simulated / in_c_limit, 1.25)
    print(f"{'C metrics equal the core':38s} {same!s:>12s}")
    print(f"{'speed-up over pure Python':38s} {pure / compiled:12.1f}x")
    batch_note = f"  (16 runs of 0.2 s, one thread: {per_run * 1e3:.2f} vs {single * 1e3:.2f} ms)"
    ratio("batch per run / single (target ≤ 1.2)", per_run / single, 1.2, batch_note)
    grown = (after - before) / 1024
    print(f"{'100 s run at dt 1e-6: peak memory grew':38s} {grown:12.1f} MiB  (per-step inputs: 1.5 GiB)")
    print("compile and cached start-up (first ehsa.simulate() in a new process, new cache):")
    for label, (first_call, cached_call, imported) in start_up.items():
        times = f"compile {first_call:6.2f} s, cached {cached_call:5.2f} s (import {imported:.2f} s)"
        print(f"  {label:58s} {times}")
    print(f"{'ehsa run pcomg2 (target < 3 s)':38s} {end_to_end:12.3f} s  {verdict(end_to_end < 3)}")
    print(f"{'ehsa --help (target < 0.5 s)':38s} {help_time:12.3f} s  {verdict(help_time < 0.5)}")
    for label, seconds in (("ehsa show pcomg2", show_time), ("ehsa presets", presets_time)):
        print(f"{label + ' (target < 0.3 s)':38s} {seconds:12.3f} s  {verdict(seconds < 0.3)}")


if __name__ == "__main__":
    main()
