"""Co-simulation overhead: the stepper and the FMU against one ``simulate()``.

The 1 s stick-slip run (pcomg2, dt = 1e-6 s) is stepped by ``ehsa.Stepper`` in calls of
10, 100 and 1000 steps, and by fmpy running the exported FMU at the same communication
steps; each is timed against one ``ehsa.simulate()`` of the same run, side by side in one
process (best of N rounds, each round running every one in turn). Printed: the ratios
and the overhead per call.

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


def interleaved(rounds: int, runs: dict) -> dict:
    """The best time [s] of each run over ``rounds`` rounds, each round running every
    one in turn (so that a busy spell of the machine falls on all of them alike)."""
    seconds = dict.fromkeys(runs, float("inf"))
    for _ in range(rounds):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            seconds[name] = min(seconds[name], time.perf_counter() - start)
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
    parser.add_argument("--rounds", type=int, default=5, help="rounds (the best of each is kept)")
    rounds = parser.parse_args().rounds
    steps = SCENARIO.solver.steps
    short = SCENARIO.updated({"solver.duration": 100 * SCENARIO.solver.dt})
    runs = {
        "simulate": lambda: ehsa.simulate(SCENARIO),
        "short": lambda: [ehsa.simulate(short) for _ in range(20)],
        **{interval: (lambda interval=interval: stepped(interval)) for interval in INTERVALS},
    }
    for run in runs.values():  # compiled or loaded from the cache
        run()
    seconds = interleaved(rounds, runs)
    simulated = seconds["simulate"]
    print(f"ehsa {ehsa.__version__}: 1 s pcomg2 run, {steps} steps; one simulate() {simulated * 1e3:.1f} ms")
    one_short = seconds["short"] / 20
    print(f"one simulate() of a 100-step run: {one_short * 1e6:.1f} µs (a 100-step call made that way)")
    for interval in INTERVALS:
        per_call = (seconds[interval] - simulated) / (steps // interval) * 1e6
        ratio = seconds[interval] / simulated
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
        runs = {
            interval: lambda interval=interval: fmpy.simulate_fmu(
                fmu, stop_time=1.0, output_interval=interval * SCENARIO.solver.dt
            )
            for interval in INTERVALS
        }
        runs["simulate"] = lambda: ehsa.simulate(SCENARIO)
        seconds = interleaved(max(1, rounds // 2), runs)
        for interval in INTERVALS:
            per_call = (seconds[interval] - seconds["simulate"]) / (steps // interval) * 1e6
            report("fmpy + FMU", interval, seconds[interval] / seconds["simulate"], per_call)


if __name__ == "__main__":
    main()
