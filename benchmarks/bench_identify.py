"""Identification speed and fault isolation, measured side by side in one run.

1. Model evaluations per second on a 0.4 s record at dt = 1 µs (4·10⁵ steps a run):
   a population of candidates in one batch-core call against the same candidates one
   ``simulate_many`` call each (target: batched ≥ 1.8× one at a time on 2 cores).
2. Wall time of a global 3-parameter identification of that record from the bounds
   (target ≤ 60 s) and of a local one from 10 % away (target ≤ 5 s), noise-free.
3. Fault isolation over a seeded synthetic fleet: healthy servos and single faults of
   each kind (torque-motor demagnetisation, seal wear, spool wear, contamination, supply
   drop, backlash) at random magnitudes between the stated minimum and three times it,
   with noise; each record fitted locally from healthy for the six degradations, the
   fault declared where a degradation passes its threshold (half the minimum
   magnitude). The records carry com, fr, xj, p12 and the spool position xs. Prints the
   confusion matrix, the correct-isolation rate of the faults and
   the false-alarm rate on healthy records (targets ≥ 98 %, ≤ 1 %).

Run: ``python benchmarks/bench_identify.py [--fleet N] [--rounds R]``.
"""

import argparse
import os
import time

import numpy as np

import ehsa
from ehsa.health.fitfile import load_fit
from ehsa.health.objective import Objective
from ehsa.measurement import Measurement
from ehsa.records import on_record

SAMPLE = 1e-4  # the record's sampling [s]
SIGMA = {"xj": 2e-7, "p12": 5e4}


def times(duration: float) -> np.ndarray:
    return np.arange(round(duration / SAMPLE) + 1) * 100 * 1e-6


def speed_profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steps of +1 and −0.5 mm, a 0.1 s ramp to +0.3 mm, a 5 kN load step (0.4 s)."""
    command = np.where(t >= 0.005, 1e-3, 0.0)
    command = np.where(t >= 0.1, -0.5e-3, command)
    command = np.where(t >= 0.2, -0.5e-3 + 0.8e-3 * np.clip((t - 0.2) / 0.1, 0.0, 1.0), command)
    return command, np.where(t >= 0.32, 5e3, 0.0)


def fault_profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steps of ±1 mm against a load of ∓12 kN (the supply shows against a load), then a
    slow ramp (0.15 s)."""
    command = np.where(t >= 0.002, 1e-3, 0.0)
    command = np.where(t >= 0.05, -1e-3, command)
    command = np.where(t >= 0.1, -1e-3 + 1e-3 * np.clip((t - 0.1) / 0.04, 0.0, 1.0), command)
    load = np.where(t >= 0.025, 12e3, 0.0)
    return command, np.where(t >= 0.075, -12e3, load)


def scenario(profile, duration: float, overrides: dict | None = None) -> ehsa.Scenario:
    t = times(duration)
    command, load = profile(t)
    return ehsa.load_scenario(
        "pcomg2",
        {
            "solver.duration": float(t[-1]),
            "solver.output_dt": SAMPLE,
            "command.kind": "table",
            "command.times": t.tolist(),
            "command.values": command.tolist(),
            "load.kind": "table",
            "load.times": t.tolist(),
            "load.values": load.tolist(),
            **(overrides or {}),
        },
    )


def record(source: ehsa.Scenario, rng: np.random.Generator | None = None, sigma: dict = SIGMA) -> Measurement:
    """A record of ``source``: com, fr and the channels of ``sigma``, with that noise
    when ``rng`` is given."""
    result = ehsa.simulate(source)
    channels = {"com": result.com, "fr": result.fr, **{name: result.channels[name] for name in sigma}}
    if rng is not None:
        for name, noise in sigma.items():
            channels[name] = channels[name] + noise * rng.standard_normal(result.t.size)
    return Measurement("synthetic", result.t, channels, {name: name for name in channels})


def fit_tables(parameters: dict, method: str, **tables) -> dict:
    return {
        "scenario": "pcomg2",
        "inputs": {"command": "com", "load": "fr"},
        "outputs": dict(SIGMA),
        "parameters": parameters,
        "optimizer": {"method": method, "seed": 1},
        **tables,
    }


# ---------------------------------------------------------------- speed
THREE = {
    "friction.dynamic_force": (300.0, 1990.0, 1400.0),
    "servovalve.torque_motor_gain": (20.0, 80.0, 50.0),
    "actuator.viscous_coefficient": (200.0, 5000.0, 1000.0),
}


def evaluations_per_second(measured: Measurement, rounds: int) -> tuple[float, float]:
    fit = load_fit(fit_tables({k: {"min": lo, "max": hi} for k, (lo, hi, _) in THREE.items()}, "global"))
    objective = Objective(on_record(fit.base, measured, "com", "fr"), fit.keys, dict(SIGMA))
    rng = np.random.default_rng(0)
    lower, upper = fit.lower, fit.upper
    population = lower + (upper - lower) * rng.random((8 * len(THREE), len(THREE)))
    objective.residuals(population[:2])  # compile or load the core
    batched = alone = float("inf")
    for _ in range(rounds):  # interleaved: both see the same machine load
        start = time.perf_counter()
        objective.residuals(population)
        batched = min(batched, time.perf_counter() - start)
        start = time.perf_counter()
        for candidate in population:
            objective.residuals(candidate[None, :])
        alone = min(alone, time.perf_counter() - start)
    return len(population) / batched, len(population) / alone


def timed_fit(tables: dict, measured: Measurement) -> tuple[float, ehsa.Identification]:
    start = time.perf_counter()
    found = ehsa.identify(tables, measurement=measured)
    return time.perf_counter() - start, found


# ---------------------------------------------------------------- isolation
#: Each fault: its degradation key, the smallest magnitude drawn (up to three times it)
#: and the bound of its fit.
FAULTS = {
    "demagnetisation": ("degradation.torque_motor_loss", 0.05, 0.5),
    "seal wear": ("degradation.friction_growth", 0.2, 1.5),
    "spool wear": ("degradation.spool_leakage", 5e-14, 5e-13),
    "contamination": ("degradation.flow_gain_loss", 0.05, 0.5),
    "supply drop": ("degradation.supply_pressure_drop", 0.05, 0.5),
    "backlash": ("degradation.backlash", 5e-6, 5e-5),
}
#: The fleet's servo: an orifice valve (its gains follow √PS, so a supply drop shows
#: against a load) on compressible chambers (whose explicit pressures cost no iteration).
FLEET_SERVO = {"servovalve.characteristic": "orifice", "actuator.fluid": "compressible"}
#: The fleet's records also carry the spool position (a spool LVDT): without it a weaker
#: torque motor and a lower flow gain act only as their product, as the model says.
FLEET_SIGMA = {**SIGMA, "xs": 1e-7}


def isolation(records_per_class: int, healthy: int, workers: int) -> tuple[list[str], np.ndarray]:
    """The confusion matrix (rows: truth, columns: declared) over the seeded fleet of
    ``healthy`` healthy records and ``records_per_class`` of each fault."""
    import tempfile
    from pathlib import Path

    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    rng = np.random.default_rng(2026)
    classes = ["healthy", *FAULTS]
    folder = Path(tempfile.mkdtemp(prefix="ehsa-isolation-"))
    truth = {}
    for c, name in enumerate(classes):
        for k in range(healthy if name == "healthy" else records_per_class):
            overrides = dict(FLEET_SERVO)
            if name != "healthy":
                key, smallest, _ = FAULTS[name]
                overrides[key] = float(smallest * (1 + 2 * rng.random()))
            measured = record(scenario(fault_profile, 0.15, overrides), rng, FLEET_SIGMA)
            path = folder / f"{c}-{k:03d}.csv"
            pacsv.write_csv(pa.table({"t": measured.t, **measured.channels}), path)
            truth[str(path.resolve())] = name
    parameters = {key: {"min": 0.0, "max": bound, "start": 0.0} for key, _, bound in FAULTS.values()}
    thresholds = {key: 0.5 * smallest for key, smallest, _ in FAULTS.values()}
    tables = fit_tables(parameters, "local", thresholds=thresholds, overrides=FLEET_SERVO)
    tables["outputs"] = dict(FLEET_SIGMA)
    fleet = ehsa.fleet(tables, str(folder / "*.csv"))
    table = pq.read_table(ehsa.identify_fleet(fleet, folder / "out", workers=workers)).to_pylist()
    confusion = np.zeros((len(classes), len(classes)), dtype=int)
    for row in table:
        declared = "healthy"
        if row["status"] != "invalid":
            ratios = {
                name: row[key] / thresholds[key]
                for name, (key, _, _) in FAULTS.items()
                if row[f"{key}.exceeded"]
            }
            if ratios:
                declared = max(ratios, key=ratios.get)
        confusion[classes.index(truth[row["file"]]), classes.index(declared)] += 1
    return classes, confusion


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="repetitions of the speed test (best is kept)")
    parser.add_argument("--fleet", type=int, default=15, help="records of each fault in the isolation fleet")
    parser.add_argument("--healthy", type=int, default=100, help="healthy records in the isolation fleet")
    arguments = parser.parse_args()

    measured = record(scenario(speed_profile, 0.4, {key: truth for key, (_, _, truth) in THREE.items()}))
    batched, alone = evaluations_per_second(measured, arguments.rounds)
    print(f"ehsa {ehsa.__version__}: 0.4 s record, dt = 1e-6 s (4e5 steps a run), {os.cpu_count()} cores")
    print(f"{'evaluations/s, batched':38s} {batched:10.1f}")
    print(f"{'evaluations/s, one at a time':38s} {alone:10.1f}")
    ratio = batched / alone
    verdict = "met" if ratio >= 1.8 else "MISSED"
    print(f"{'batched / one at a time (target ≥ 1.8)':38s} {ratio:10.2f}   {verdict}")

    bounds = {k: {"min": lo, "max": hi} for k, (lo, hi, _) in THREE.items()}
    seconds, found = timed_fit(fit_tables(bounds, "global"), measured)
    worst = max(abs(e.value / THREE[k][2] - 1) for k, e in found.parameters.items())
    print(
        f"{'global, 3 parameters (target ≤ 60 s)':38s} {seconds:10.1f} s  {found.evaluations} runs, "
        f"largest error {worst:.1e}  {'met' if seconds <= 60 else 'MISSED'}"
    )
    started = {k: {"min": lo, "max": hi, "start": truth * 1.1} for k, (lo, hi, truth) in THREE.items()}
    seconds, found = timed_fit(fit_tables(started, "local"), measured)
    worst = max(abs(e.value / THREE[k][2] - 1) for k, e in found.parameters.items())
    print(
        f"{'local from 10 % away (target ≤ 5 s)':38s} {seconds:10.1f} s  {found.evaluations} runs, "
        f"largest error {worst:.1e}  {'met' if seconds <= 5 else 'MISSED'}"
    )

    classes, confusion = isolation(arguments.fleet, arguments.healthy, os.cpu_count() or 1)
    print(f"\nfault isolation: {arguments.healthy} healthy records and {arguments.fleet} of each fault")
    print(f"servo {FLEET_SERVO}, noise σ {FLEET_SIGMA}")
    width = max(map(len, classes)) + 2
    print(" " * width + "".join(f"{name[:12]:>14s}" for name in classes) + "   (declared)")
    for name, row in zip(classes, confusion):
        print(f"{name:{width}s}" + "".join(f"{n:14d}" for n in row))
    faults = confusion[1:]
    correct = np.trace(confusion[1:, 1:]) / faults.sum()
    alarms = 1 - confusion[0, 0] / confusion[0].sum()
    verdicts = ("met" if correct >= 0.98 else "MISSED", "met" if alarms <= 0.01 else "MISSED")
    print(f"{'correct isolation of faults (target ≥ 98 %)':46s} {correct:7.1%}  {verdicts[0]}")
    print(f"{'false alarms on healthy records (target ≤ 1 %)':46s} {alarms:7.1%}  {verdicts[1]}")
    smallest = ", ".join(f"{name} {s:g}" for name, (_, s, _) in FAULTS.items())
    print(f"magnitudes from the smallest to three times it: {smallest}")


if __name__ == "__main__":
    main()
