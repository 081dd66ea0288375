"""Synthetic records for the identification tests: ehsa's own runs of a rich test profile
(steps of both signs, a slow ramp, a load step), sampled every 0.1 ms, with seeded noise."""

import numpy as np

import ehsa
from ehsa.measurement import Measurement

DURATION = 0.12
SAMPLE = 1e-4
#: The record's times: whole multiples of the model's step (dt = 1 µs).
TIMES = np.arange(round(DURATION / SAMPLE) + 1) * 100 * 1e-6

#: The noise σ of the outputs [SI] and the fit file's [outputs] table.
SIGMA = {"xj": 2e-7, "p12": 5e4}


def profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Command [m] (+1 mm, −0.5 mm, a 30 ms ramp to +0.3 mm) and load [N] (a 5 kN step)."""
    command = np.where(t >= 0.002, 1e-3, 0.0)
    command = np.where(t >= 0.04, -0.5e-3, command)
    ramp = np.clip((t - 0.07) / 0.03, 0.0, 1.0)
    command = np.where(t >= 0.07, -0.5e-3 + 0.8e-3 * ramp, command)
    return command, np.where(t >= 0.105, 5e3, 0.0)


#: The profile's jumps, each made one rounding step long in its table: a true step,
#: whose value at its time is the new one and just before it the old one.
EDGES = (0.002, 0.04, 0.105)


def profile_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The profile as tables (times, command, load): at the record's times and one
    rounding step before each jump."""
    times = np.sort(np.r_[TIMES, np.nextafter(np.array(EDGES), -np.inf)])
    return (times, *profile(times))


def sine_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Another test profile, at the record's times: a sine command of 0.4 mm at 25 Hz
    about +0.2 mm, and no load."""
    return TIMES, 0.2e-3 + 0.4e-3 * np.sin(2 * np.pi * 25.0 * TIMES), np.zeros(TIMES.size)


def driven(overrides: dict | None = None, preset: str = "pcomg2", tables=profile_table) -> ehsa.Scenario:
    """The preset driven by the profile (or another's ``tables``), as a tabulated
    command and load with true steps (a record of it holds the sampled steps, and a
    model driven by the record holds them at their jumps, the fit files' default)."""
    times, command, load = tables()
    times = times.tolist()
    return ehsa.load_scenario(
        preset,
        {
            "solver.duration": float(TIMES[-1]),
            "solver.output_dt": 100e-6,
            "command.kind": "table",
            "command.times": times,
            "command.values": command.tolist(),
            "load.kind": "table",
            "load.times": times,
            "load.values": load.tolist(),
            **(overrides or {}),
        },
    )


def record(
    truth: dict | None = None, noise: float = 0.0, seed: int = 0, preset: str = "pcomg2", tables=profile_table
) -> Measurement:
    """A record of the servo with the parameters ``truth`` (driven by the profile, or
    another's ``tables``): com, fr, and xj and p12 with ``noise`` times :data:`SIGMA` of
    white noise."""
    result = ehsa.simulate(driven(truth, preset, tables))
    rng = np.random.default_rng(seed)
    channels = {"com": result.com, "fr": result.fr}
    for name, sigma in SIGMA.items():
        channels[name] = result.channels[name] + noise * sigma * rng.standard_normal(result.t.size)
    return Measurement("synthetic", result.t, channels, {name: name for name in channels})


def fit_file(parameters: dict, method: str = "global", **tables) -> dict:
    """A fit file's tables for the profile's records."""
    return {
        "scenario": "pcomg2",
        "inputs": {"command": "com", "load": "fr"},
        "outputs": dict(SIGMA),
        "parameters": parameters,
        "optimizer": {"method": method, "seed": 1},
        **tables,
    }
