"""Accuracy per CPU-second: the reference stepping against the trapezoidal method.

For the paper's two cases (pcomg2, pcarg2) each method runs on a ladder of steps (the
reference from just below its stability limit down, halving; the trapezoidal method
from 4e-4 s down, halving; traces every 0.4 ms), and each run's rest-position error against the exact,
event-located solution is measured with its CPU time (best of N, interleaved). Printed:
the ladders, and for each case the CPU time each method needs to reach a rest-position
error of 1e-8 m (its cheapest run that does) and their ratio.

Target: the trapezoidal method reaches 1e-8 m at least 5x faster than the reference.

Run: ``python benchmarks/bench_accuracy.py [--rounds N]``
"""

import argparse
import time

import ehsa

CASES = ("pcomg2", "pcarg2")
TOLERANCE = 1e-8  # [m]
LADDERS = {
    "fixed-step": [2.5e-6 / 2**k for k in range(5)],
    "trapezoidal": [4e-4 / 2**k for k in range(8)],
}


def cpu_time(scenario, rounds: int) -> tuple[float, ehsa.Result]:
    best = float("inf")
    for _ in range(rounds):
        start = time.process_time()
        result = ehsa.simulate(scenario)
        best = min(best, time.process_time() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="repetitions (best is kept)")
    rounds = parser.parse_args().rounds
    print(f"ehsa {ehsa.__version__}: rest-position error against the exact solution, best of {rounds}")
    for case in CASES:
        base = ehsa.load_scenario(case, {"solver.output_dt": 4e-4})
        exact = ehsa.simulate(base.updated({"solver.method": "event"})).metrics["final_error"]
        cheapest = {}
        for method, ladder in LADDERS.items():
            for dt in ladder:
                scenario = base.updated({"solver.method": method, "solver.dt": dt})
                ehsa.simulate(scenario.updated({"solver.duration": dt}))  # compiled or loaded
                seconds, result = cpu_time(scenario, rounds)
                error = abs(result.metrics["final_error"] - exact)
                print(f"  {case} {method:12s} dt {dt:9.3g} s error {error:8.3g} m CPU {1e3 * seconds:.3f} ms")
                if error <= TOLERANCE:
                    cheapest[method] = min(cheapest.get(method, float("inf")), seconds)
        reference, trapezoidal = cheapest.get("fixed-step"), cheapest.get("trapezoidal")
        if reference is None or trapezoidal is None:
            print(f"{case}: a method never reached {TOLERANCE:g} m on its ladder: MISSED")
            continue
        speed_up = reference / trapezoidal
        verdict = "met" if speed_up >= 5 else "MISSED"
        print(
            f"{case}: to {TOLERANCE:g} m the reference takes {reference * 1e3:.3f} ms, the trapezoidal "
            f"method {trapezoidal * 1e3:.3f} ms: {speed_up:.1f}x (target ≥ 5) {verdict}"
        )


if __name__ == "__main__":
    main()
