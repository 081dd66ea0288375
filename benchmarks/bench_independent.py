"""The independent simulator (tests/independent_servo.py): its run time per 0.6 s record,
and ehsa's agreement with it on the test profile.

Printed: the wall time of one record (simulation and 10 kHz sampling; best of N) for the
nominal servo, LuGre friction and three faults; then, per ehsa method and step, the
largest |Δxj| [µm] and |Δp12| [bar] at the 10 kHz samples, over the whole record and
before the ramp (t < 0.28 s), and the largest gap between the stick and breakaway times
[ms] (ehsa's located on its 1 µs rows; the fixed-step runs only), with ehsa's wall time.

Target: a record in at most a few seconds (it runs in the test suite).

Run: ``python benchmarks/bench_independent.py [--rounds N]`` from the repository root.
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

import ehsa

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests import independent_servo as servo

NOMINAL = servo.ServoParameters()
VARIANTS = {
    "nominal": NOMINAL,
    "LuGre friction": dataclasses.replace(NOMINAL, friction_model="lugre"),
    "torque-motor gain -30 %": dataclasses.replace(NOMINAL, torque_motor_loss=0.3),
    "dead band 0.1 mA": dataclasses.replace(NOMINAL, threshold=1e-4),
    "static friction +30 %": dataclasses.replace(NOMINAL, static_friction_growth=0.3),
}
RUNS = [
    ("fixed-step", 1e-6, 1e-6),
    ("fixed-step", 1e-7, 1e-6),
    ("fixed-step", 5e-8, 1e-6),
    ("trapezoidal", 1e-5, 1e-5),
    ("trapezoidal", 1e-6, 1e-6),
    ("trapezoidal", 5e-7, 1e-6),
    ("trapezoidal", 2.5e-7, 1e-6),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="repetitions (best is kept)")
    rounds = parser.parse_args().rounds
    print(f"ehsa {ehsa.__version__}; one 0.6 s record at 10 kHz, best of {rounds}:")
    for name, parameters in VARIANTS.items():
        best = float("inf")
        for _ in range(rounds):
            start = time.perf_counter()
            trajectory = servo.simulate(parameters)
            servo.record(trajectory, channels=tuple(servo.RECORD_CHANNELS))
            best = min(best, time.perf_counter() - start)
        verdict = "met" if best <= 3.0 else "MISSED"
        print(f"  {name:24s} {best:6.2f} s  {len(trajectory.events):3d} events  target 3 s: {verdict}")

    trajectory = servo.simulate(rtol=1e-11)
    times = np.arange(6001) * 1e-4
    exact = {**trajectory.channels(times), "t": times}
    mine = np.array([t for t, name in trajectory.events if name in ("stick", "breakaway")])
    columns = ["ehsa method", "dt [s]", "max |Δxj| [µm]", "max |Δp12| [bar]"]
    columns += ["before 0.28 s: |Δxj| [µm], |Δp12| [bar]", "events: max |Δt| [ms]", "ehsa run [s]"]
    print("\n| " + " | ".join(columns) + " |")
    print("|---|---|---|---|---|---|---|")
    for method, dt, output_dt in RUNS:
        scenario = ehsa.load_scenario("pcomg2", servo.ehsa_overrides(dt, method, output_dt))
        ehsa.simulate(scenario.updated({"solver.duration": 10 * dt}))  # compiled or loaded
        start = time.perf_counter()
        result = ehsa.simulate(scenario)
        seconds = time.perf_counter() - start
        whole = servo.largest_differences(result.t, result.xj, result.channels["p12"], exact)
        early = servo.largest_differences(result.t, result.xj, result.channels["p12"], exact, until=0.28)
        switches = servo.switch_times(result.t, result.channels["dxj"])
        timing = (
            f"{1e3 * np.abs(switches - mine).max():.3f}"
            if switches.size == mine.size
            else f"{switches.size} events"
        )
        print(
            f"| {method} | {dt:g} | {1e6 * whole[0]:.4f} | {whole[1] / 1e5:.4f} | "
            f"{1e6 * early[0]:.4f}, {early[1] / 1e5:.5f} | {timing} | {seconds:.2f} |"
        )


if __name__ == "__main__":
    main()
