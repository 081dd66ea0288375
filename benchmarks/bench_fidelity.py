"""Speed of the compiled core at each hydraulic fidelity level, side by side.

A 1 s run of pcomg2 at dt = 1e-6 s (10⁶ steps) for: the paper's linear, incompressible
valve; the orifice characteristic (a safeguarded Newton solve for P12 every step); the
compressible fluid (chamber pressures as states); both; and the full loop (PID, second-
order spool, orifice, compressible, sensor noise). Best of several runs, interleaved.

Run: ``python benchmarks/bench_fidelity.py [--rounds N]``
"""

import argparse
import time

import ehsa
from ehsa.core import stepping as kernel
from ehsa.simulation import kernel_call

LEVELS = {
    "linear, incompressible": {},
    "orifice, incompressible": {"servovalve.characteristic": "orifice"},
    "linear, compressible": {"actuator.fluid": "compressible"},
    "orifice, compressible": {"servovalve.characteristic": "orifice", "actuator.fluid": "compressible"},
    "full loop": {
        "servovalve.characteristic": "orifice",
        "actuator.fluid": "compressible",
        "controller.kind": "pid",
        "servovalve.dynamics": "second-order",
        "sensor.noise": 1e-8,
        "controller.sample_time": 1e-4,
    },
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="repetitions (best is kept)")
    rounds = parser.parse_args().rounds
    args = {
        name: kernel_call(ehsa.load_scenario("pcomg2", {**overrides, "solver.duration": 1.0}))[1]
        for name, overrides in LEVELS.items()
    }
    best = dict.fromkeys(LEVELS, float("inf"))
    for name in LEVELS:
        kernel.run_steps(**args[name])  # compile or load
    for _ in range(rounds):
        for name in LEVELS:
            start = time.perf_counter()
            kernel.run_steps(**args[name])
            best[name] = min(best[name], time.perf_counter() - start)
    base = best["linear, incompressible"]
    print(f"ehsa {ehsa.__version__}: pcomg2, 10^6 steps at dt = 1e-6 s, best of {rounds}")
    print(f"{'fidelity':26s}{'Msteps/s':>10s}{'× cost':>9s}")
    for name, seconds in best.items():
        print(f"{name:26s}{1e6 / seconds / 1e6:10.1f}{seconds / base:9.2f}")


if __name__ == "__main__":
    main()
