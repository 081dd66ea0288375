"""Diagnosis on records ehsa did not make: false alarms, the right fault, faults outside
the list, and what it costs.

The records come from the independent simulator (``tests/independent_servo.py``: the
orifice valve, compressible oil, stick-slip solved exactly as a hybrid system), under a
profile of steps of both signs, a ramp and a load step, sampled at 10 kHz with noise
σ = 0.2 µm on the position and 0.5 bar on the load pressure. The monitor is ehsa's
second-order method at dt = 2 µs on the same servo, diagnosing against six candidate
faults. Each record carries a mismatch between the monitor's model and the servo that
made it (:data:`MISMATCHES`): none, LuGre friction, a 30 % heavier jack (the monitor
unaware of it, or fitting the mass as a nuisance, as an engineer unsure of it would), a
30 % lower supply, offsets on both sensors (fitted as nuisances), 5× the noise (stated
as such). A mismatch the monitor neither knows nor fits leaves its model inadequate (the
heavier jack's healthy model: χ²/N in the thousands), where the honest verdict is
unknown: the fault rows count it as a miss all the same.

Printed, with the targets of the issue:

- false alarms (a listed fault named) on healthy records: ≤ 1 in 20;
- single faults at twice their limit, under the mismatches of :data:`FAULT_MISMATCHES`:
  the right fault ≥ 95 %, its truth inside its 95 % interval;
- faults outside the list (leakage across the piston, a torque-motor dead band, a slower
  spool, a 0.5 ms sensor delay), diagnosed against the other candidates: unknown or
  ambiguous, never a listed fault, in ≥ 3 of 4 kinds;
- the wall time of a global 3-parameter fit of a 0.6 s, 10 kHz record (≤ 30 s) and of
  a diagnosis over the six candidates (≤ 2 min).

Run: ``python benchmarks/bench_diagnose.py [--healthy 20] [--quick]``
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/independent_servo.py

import ehsa
from tests import independent_servo as independent

Line = independent.PiecewiseLinear
SIGMA = {"xj": 2e-7, "p12": 5e4}
MONITOR = {**independent.EHSA_OPTIONS, "solver.method": "trapezoidal", "solver.dt": 2e-6}
DURATION = 0.25

#: The candidates: a scenario key, its bounds and its limit; and the record's fault at
#: twice its limit, as the independent simulator's parameter.
CANDIDATES = {
    "degradation.torque_motor_loss": ({"min": 0.0, "max": 0.5, "above": 0.1}, {"torque_motor_loss": 0.2}),
    "degradation.static_friction_growth": (
        {"min": -0.3, "max": 1.0, "above": 0.2},
        {"static_friction_growth": 0.4},
    ),
    "degradation.dynamic_friction_growth": (
        {"min": -0.3, "max": 0.5, "above": 0.1},
        {"dynamic_friction_growth": 0.2},
    ),
    "degradation.viscous_growth": ({"min": -0.5, "max": 3.0, "above": 0.5}, {"viscous_coefficient": 2000.0}),
    "degradation.spool_slowdown": ({"min": 0.0, "max": 2.0, "above": 0.3}, {"time_constant": 2.5e-3 * 1.6}),
    "degradation.piston_leakage": (
        {"min": 0.0, "max": 2e-11, "above": 2e-12},
        {"leakage_coefficient": 4e-12},
    ),
}
#: Faults outside the list: the record's change, and the candidates left (its own out).
OUTSIDE = {
    "leakage across the piston": ({"leakage_coefficient": 4e-12}, {}, "degradation.piston_leakage"),
    "torque-motor dead band": ({"threshold": 5e-4}, {}, None),
    "slower spool": ({"time_constant": 2.5e-3 * 1.6}, {}, "degradation.spool_slowdown"),
    "0.5 ms sensor delay": ({}, {"delay": {"xj": 5e-4, "p12": 5e-4}}, None),
}
#: The mismatches between the monitor's model and the servo of the record: the
#: simulator's parameters, the record's options, the diagnosis file's nuisances and
#: noise factor.
MISMATCHES = {
    "none": ({}, {}, {}, 1.0),
    "LuGre friction": ({"friction_model": "lugre"}, {}, {}, 1.0),
    "jack 30 % heavier": ({"mass": 13.0}, {}, {}, 1.0),
    "jack 30 % heavier, fitted": ({"mass": 13.0}, {}, {"actuator.mass": {"min": 5.0, "max": 20.0}}, 1.0),
    "supply 30 % lower": ({"supply_pressure_drop": 0.3}, {}, {}, 1.0),
    "sensor offsets": (
        {},
        {"bias": {"xj": 3e-6, "p12": 2e5}},
        {"offsets.xj": {"min": -1e-5, "max": 1e-5}, "offsets.p12": {"min": -1e6, "max": 1e6}},
        1.0,
    ),
    "5× the noise": ({}, {}, {}, 5.0),
}

#: The mismatches each fault's records carry (``--quick``: the first).
FAULT_MISMATCHES = ("none", "LuGre friction", "jack 30 % heavier", "jack 30 % heavier, fitted")


def profile() -> tuple[Line, Line]:
    """Steps of +0.6, −0.4 and +0.2 mm 30 ms apart, a ramp to +0.8 mm, a 5 kN load step."""
    command = Line(
        (0.0, 0.01, 0.01, 0.04, 0.04, 0.07, 0.07, 0.10, 0.16),
        (0.0, 0.0, 6e-4, 6e-4, -4e-4, -4e-4, 2e-4, 2e-4, 8e-4),
    )
    return command, Line((0.0, 0.2, 0.2), (0.0, 0.0, 5e3))


def make_record(change: dict, options: dict, noise: float, seed: int, duration: float = DURATION):
    parameters = dataclasses.replace(independent.ServoParameters(), **change)
    command, load = profile()
    trajectory = independent.simulate(parameters, command, load, duration=duration)
    noisy = {name: noise * sigma for name, sigma in SIGMA.items()}
    return independent.record(trajectory, noise=noisy, seed=seed, **options)


def diagnosis_file(candidates: dict, nuisances: dict, noise: float) -> dict:
    return {
        "scenario": "pcomg2",
        "overrides": MONITOR,
        "inputs": {"command": "com", "load": "fr"},
        "outputs": {name: noise * sigma for name, sigma in SIGMA.items()},
        "parameters": nuisances,
        "faults": candidates,
        # the records are another simulator's: the model's step error is part of each interval
        "intervals": {"step_check": True},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--healthy", type=int, default=20, help="healthy records (over the mismatches)")
    parser.add_argument("--quick", action="store_true", help="one mismatch per fault, the timing skipped")
    options = parser.parse_args()
    candidates = {key: bounds for key, (bounds, _) in CANDIDATES.items()}
    names = list(MISMATCHES)
    print(f"ehsa {ehsa.__version__}: diagnosis of independent records ({DURATION} s at 10 kHz)")

    alarms, times = 0, []
    for k in range(options.healthy):
        mismatch = names[k % len(names)]
        change, record_options, nuisances, noise = MISMATCHES[mismatch]
        record = make_record(change, record_options, noise, seed=100 + k)
        began = time.perf_counter()
        found = ehsa.diagnose(diagnosis_file(candidates, nuisances, noise), measurement=record)
        times.append(time.perf_counter() - began)
        alarms += found.verdict == "fault"
        print(f"  healthy, {mismatch:26s}: {found.verdict:12s} {found.explanation[:100]}")
    verdict = "met" if alarms <= options.healthy / 20 else "MISSED"
    print(f"false alarms: {alarms} in {options.healthy} healthy records (target ≤ 1 in 20) {verdict}")

    right = covered = total = wrong = 0
    for key, (_, fault) in CANDIDATES.items():
        for j, mismatch in enumerate(FAULT_MISMATCHES[:1] if options.quick else FAULT_MISMATCHES):
            change, record_options, nuisances, noise = MISMATCHES[mismatch]
            record = make_record({**change, **fault}, record_options, noise, seed=200 + j)
            began = time.perf_counter()
            found = ehsa.diagnose(diagnosis_file(candidates, nuisances, noise), measurement=record)
            times.append(time.perf_counter() - began)
            truth = _truth(key, fault)
            named = [f for f in found.faults if f["key"] == key]
            hit = found.verdict == "fault" and len(found.faults) == 1 and named
            inside = hit and named[0]["ci95"][0] <= truth <= named[0]["ci95"][1]
            right, covered, total = right + bool(hit), covered + bool(inside), total + 1
            wrong += found.verdict == "fault" and not hit  # another fault named: worse than unknown
            said = (
                f"{named[0]['value']:.7g} in [{named[0]['ci95'][0]:.7g}, {named[0]['ci95'][1]:.7g}]"
                if named
                else ""
            )
            print(f"  {key.split('.')[1]:24s} {mismatch:26s}: {found.verdict:12s} {said} truth {truth:.7g}")
    verdict = "met" if right >= 0.95 * total and covered == right else "MISSED"
    print(f"faults at twice their limit: {right} of {total} named right, {covered} with their truth in ci95, "
          f"{wrong} named another fault (target ≥ 95 %, every truth inside) {verdict}")  # fmt: skip

    unknown = 0
    for kind, (change, record_options, dropped) in OUTSIDE.items():
        listed = {key: bounds for key, bounds in candidates.items() if key != dropped}
        found = ehsa.diagnose(
            diagnosis_file(listed, {}, 1.0), measurement=make_record(change, record_options, 1.0, 300)
        )
        unknown += found.verdict in ("unknown", "ambiguous")
        print(f"  outside the list, {kind:26s}: {found.verdict:12s} {found.explanation[:90]}")
    verdict = "met" if unknown >= 3 else "MISSED"
    print(f"faults outside the list: {unknown} of {len(OUTSIDE)} unknown or ambiguous (target ≥ 3) {verdict}")

    slowest = max(times)
    print(f"a diagnosis over {len(candidates)} candidates: at most {slowest:.1f} s (target ≤ 120 s) "
          f"{'met' if slowest <= 120 else 'MISSED'}")  # fmt: skip
    if not options.quick:
        record = make_record(
            {"dynamic_friction_growth": 0.2, "torque_motor_loss": 0.15}, {}, 1.0, 400, duration=0.6
        )
        fit = {
            **diagnosis_file({}, {}, 1.0),
            "parameters": {
                "friction.dynamic_force": {"min": 800.0, "max": 1990.0},
                "degradation.torque_motor_loss": {"min": 0.0, "max": 0.5},
                "actuator.viscous_coefficient": {"min": 200.0, "max": 5000.0},
            },
            "optimizer": {"method": "global", "seed": 1},
        }
        del fit["faults"]
        began = time.perf_counter()
        found = ehsa.identify(fit, measurement=record)
        seconds = time.perf_counter() - began
        verdict = "met" if seconds <= 30 else "MISSED"
        print(f"a global 3-parameter fit of a 0.6 s record: {seconds:.1f} s, {found.evaluations} runs, "
              f"χ²/N = {found.chi2_per_point:.3g} (target ≤ 30 s) {verdict}")  # fmt: skip


def _truth(key: str, fault: dict) -> float:
    """The record's fault as the candidate's value."""
    defaults = independent.ServoParameters()
    if key == "degradation.viscous_growth":
        return fault["viscous_coefficient"] / defaults.viscous_coefficient - 1
    if key == "degradation.spool_slowdown":
        return fault["time_constant"] / defaults.time_constant - 1
    if key == "degradation.piston_leakage":
        return fault["leakage_coefficient"] - defaults.leakage_coefficient
    return next(iter(fault.values()))


if __name__ == "__main__":
    main()
