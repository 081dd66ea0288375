"""Joint fits of several records of one unit, measured side by side in one run.

Two 0.12 s records of the reference servo sampled at 10 kHz (steps of ±1 mm and a ramp
under a 5 kN load step; a 0.4 mm, 25 Hz sine without load), with noise and each its own
sensor offsets:

1. The batch: a population of candidates' runs of both records in one batch-core call
   (the joint objective) against one call per record.
2. The fits (local, from 13 % and 10 % off): the std of the shared parameters from the
   pair against the better record alone, and the wall time of the joint fit against the
   two single fits.

Run: ``python benchmarks/bench_joint.py``.
"""

import time

import numpy as np

import ehsa
from ehsa.health.fitfile import load_fit
from ehsa.health.joint import objective_on
from ehsa.measurement import Measurement, Measurements

SIGMA = {"xj": 2e-7, "p12": 5e4}
TIMES = np.arange(1201) * 1e-4
OFFSETS = ({"xj": 3e-6, "p12": -2e5}, {"xj": -2e-6, "p12": 1e5})
PARAMETERS = {
    "friction.dynamic_force": {"min": 1000.0, "max": 1900.0, "start": 1300.0},
    "servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0, "start": 45.0},
    "offsets.xj": {"min": -1e-5, "max": 1e-5},
    "offsets.p12": {"min": -1e6, "max": 1e6},
}


def profiles() -> list[tuple[str, np.ndarray, np.ndarray]]:
    step = np.where(TIMES >= 0.002, 1e-3, 0.0)
    step = np.where(TIMES >= 0.04, -0.5e-3, step)
    step = np.where(TIMES >= 0.07, -0.5e-3 + 0.8e-3 * np.clip((TIMES - 0.07) / 0.03, 0, 1), step)
    sine = 0.2e-3 + 0.4e-3 * np.sin(2 * np.pi * 25.0 * TIMES)
    return [
        ("step", step, np.where(TIMES >= 0.105, 5e3, 0.0)),
        ("sine", sine, np.zeros(TIMES.size)),
    ]


def record(name: str, command: np.ndarray, load: np.ndarray, offsets: dict, seed: int) -> Measurement:
    signals = {}
    for table, values in (("command", command), ("load", load)):
        signals.update(
            {f"{table}.kind": "table", f"{table}.times": TIMES.tolist(), f"{table}.values": values.tolist()}
        )
    scenario = ehsa.load_scenario(
        "pcomg2",
        {
            "solver.duration": float(TIMES[-1]),
            "solver.output_dt": 1e-4,
            "friction.dynamic_force": 1500.0,
            **signals,
        },
    )
    result = ehsa.simulate(scenario)
    rng = np.random.default_rng(seed)
    channels = {"com": result.com, "fr": result.fr}
    for channel, sigma in SIGMA.items():
        channels[channel] = (
            result.channels[channel] + offsets[channel] + sigma * rng.standard_normal(result.t.size)
        )
    return Measurement(name, result.t, channels, {c: c for c in channels})


def main() -> None:
    records = [record(*p, offsets, seed) for p, offsets, seed in zip(profiles(), OFFSETS, (4, 5))]
    spec = {
        "scenario": "pcomg2",
        "inputs": {"command": "com", "load": "fr", "hold": "linear"},  # as the records were made
        "outputs": SIGMA,
        "parameters": PARAMETERS,
        "optimizer": {"method": "local"},
    }
    joint_fit = load_fit({**spec, "measurement": ["step", "sine"]})
    single_fit = load_fit(spec)
    joint = objective_on(joint_fit, Measurements.of(records), 10**9)
    singles = [objective_on(single_fit, r, 10**9) for r in records]
    population = np.repeat(joint_fit.start[None, :], 16, axis=0)
    population[:, 0] = np.linspace(1200.0, 1800.0, 16)
    joint.costs(population)  # compiled
    began = time.perf_counter()
    joint.costs(population)
    together = time.perf_counter() - began
    began = time.perf_counter()
    for k, single in enumerate(singles):
        single.costs(population[:, joint.columns[k]])
    apart = time.perf_counter() - began
    print(
        f"batch of 16 candidates × 2 records: one call {together:.2f} s, a call per record {apart:.2f} s "
        f"(ratio {apart / together:.2f})"
    )
    walls, fits = {}, {}
    for name, given in (("step", records[0]), ("sine", records[1]), ("joint", records)):
        began = time.perf_counter()
        fits[name] = ehsa.identify(spec, measurement=given)
        walls[name] = time.perf_counter() - began
    for key in ("friction.dynamic_force", "servovalve.torque_motor_gain"):
        best = min(fits[name].parameters[key].std for name in ("step", "sine"))
        print(f"{key}: std joint / best record alone = {fits['joint'].parameters[key].std / best:.3f}")
    ratio = walls["joint"] / (walls["step"] + walls["sine"])
    print(
        f"wall time: joint {walls['joint']:.1f} s, step {walls['step']:.1f} s + sine {walls['sine']:.1f} s "
        f"(ratio {ratio:.2f}); runs: joint {fits['joint'].evaluations} candidates of 2 records, "
        f"alone {fits['step'].evaluations} + {fits['sine'].evaluations}"
    )


if __name__ == "__main__":
    main()
