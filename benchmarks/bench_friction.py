"""Per friction model: speed of the compiled core and error against the exact reference.

For each law, on the servomechanism (pcomg2) and on the friction bench
(belt-stick-slip) at their default steps: steps per second of the compiled core (best of
several 10⁶-step runs), and the maximum position error on the output grid against the
event-located exact solution of the physics the law approximates (stick-slip and
Karnopp against stick-slip; discontinuous and hyperviscous against the Filippov
solution; load-sensitive and none against themselves; "–" where no exact reference
exists).

Run: ``python benchmarks/bench_friction.py [--rounds N]``
"""

import argparse
import time

import ehsa
from ehsa.blocks import FRICTION_LAWS
from ehsa.simulation import kernel_call
from ehsa.studies import Deviation, References

CASES = {"pcomg2": 1e-6, "belt-stick-slip": 1e-5}  # preset → its default step [s]
LABELS = {"pcomg2": "servo", "belt-stick-slip": "bench"}


def steps_per_second(scenario, rounds: int) -> float:
    run, args = kernel_call(scenario)
    run(**args)  # compile or load
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        run(**args)
        best = min(best, time.perf_counter() - start)
    return scenario.solver.steps / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="repetitions (best is kept)")
    rounds = parser.parse_args().rounds
    print(
        f"ehsa {ehsa.__version__}: servo = pcomg2 at dt = 1e-6 s, bench = belt-stick-slip at "
        "dt = 1e-5 s; speed over 10^6 steps, max position error against the exact reference"
    )
    print(
        f"{'model':15s}"
        + "".join(f"{LABELS[c] + ' Msteps/s':>17s}{LABELS[c] + ' error [m]':>17s}" for c in CASES)
    )
    references = {case: References(ehsa.load_scenario(case)) for case in CASES}
    for model in FRICTION_LAWS:
        line = f"{model:15s}"
        for case, dt in CASES.items():
            long_run = ehsa.load_scenario(case, {"friction.model": model, "solver.duration": 1e6 * dt})
            speed = steps_per_second(long_run, rounds)
            reference = references[case].of(model)
            if reference is None:
                error = "–"
            else:
                result = ehsa.simulate(ehsa.load_scenario(case, {"friction.model": model}))
                error = f"{Deviation.between(result, reference).position:.3e}"
            line += f"{speed / 1e6:17.1f}{error:>17s}"
        print(line)


if __name__ == "__main__":
    main()
