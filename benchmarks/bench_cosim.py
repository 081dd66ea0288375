"""Co-simulation overhead: the stepper and the FMU against one ``simulate()``.

The 1 s stick-slip run (pcomg2, dt = 1e-6 s) is stepped by ``ehsa.Stepper`` in calls of
10, 100 and 1000 steps, and by fmpy running the exported FMU at the same communication
steps; each is timed against one ``ehsa.simulate()`` of the same run, side by side in one
process (best of N). Printed: the ratios and the overhead per call.

Target: at 100 steps a call the stepper costs ≤ 1.5x one ``simulate()``.

Run: ``python benchmarks/bench_cosim.py [--rounds N]`` (the FMU part needs ehsa[fmu] and fmpy)
"""

import argparse
import tempfile
import time
from pathlib import Path

import ehsa

SCENARIO = ehsa.load_scenario("pcomg2", {"solver.duration": 1.0, "solver.output_dt": 1e-3})
INTERVALS = (10, 100, 1000)


def best(rounds: int, run) -> float:
    seconds = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        run()
        seconds = min(seconds, time.perf_counter() - start)
    return seconds


def report(what: str, interval: int, ratio: float, per_call: float, note: str = "") -> None:
    print(f"{what:10s} {interval:5d} steps a call: {ratio:7.2f}x simulate(), {per_call:6.2f} µs a call{note}")


def stepped(interval: int) -> None:
    """The run in calls of ``interval`` steps, as a co-simulation master makes them."""
    stepper, dt = ehsa.Stepper(SCENARIO), SCENARIO.solver.dt
    for step in range(interval, SCENARIO.solver.steps + 1, interval):
        stepper.advance(step * dt)
    if stepper.step != SCENARIO.solver.steps:
        raise SystemExit(f"{interval} steps a call do not divide the run's {SCENARIO.solver.steps}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="repetitions (best is kept)")
    rounds = parser.parse_args().rounds
    steps = SCENARIO.solver.steps
    ehsa.simulate(SCENARIO)
    stepped(1000)
    simulated = best(rounds, lambda: ehsa.simulate(SCENARIO))
    print(f"ehsa {ehsa.__version__}: 1 s pcomg2 run, {steps} steps; one simulate() {simulated * 1e3:.1f} ms")
    short = SCENARIO.updated({"solver.duration": 100 * SCENARIO.solver.dt})
    ehsa.simulate(short)
    one_short = best(rounds * 20, lambda: ehsa.simulate(short))
    print(f"one simulate() of a 100-step run: {one_short * 1e6:.1f} µs (a 100-step call made that way)")
    for interval in INTERVALS:
        seconds = best(rounds, lambda interval=interval: stepped(interval))
        calls = steps // interval
        per_call = (seconds - simulated) / calls * 1e6
        ratio = seconds / simulated
        target = f"   (target ≤ 1.5: {'met' if ratio <= 1.5 else 'MISSED'})" if interval == 100 else ""
        report("stepper", interval, ratio, per_call, target)
    try:
        import fmpy

        from ehsa.fmu import export_fmu
    except ImportError as missing:
        print(f"fmpy or pythonfmu missing ({missing.name}): the FMU's overhead is not measured")
        return
    with tempfile.TemporaryDirectory() as folder:
        fmu = str(export_fmu(SCENARIO, Path(folder) / "pcomg2.fmu"))
        for interval in INTERVALS:
            seconds = best(
                max(1, rounds // 2),
                lambda interval=interval: fmpy.simulate_fmu(
                    fmu, stop_time=1.0, output_interval=interval * SCENARIO.solver.dt
                ),
            )
            per_call = (seconds - simulated) / (steps // interval) * 1e6
            report("fmpy + FMU", interval, seconds / simulated, per_call)


if __name__ == "__main__":
    main()
