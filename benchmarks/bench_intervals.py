"""Honest intervals: coverage and width of the profile-likelihood intervals over seeded
records, and the noise scale's correction for correlated residuals.

Printed, with the targets of the issue:

- ehsa-made records (tests/synthetic.py, 0.12 s at 10 kHz, the stated white noise), the
  dynamic friction force and the viscous coefficient fitted locally from 2 % away: the
  share of the 95 % intervals holding the truth (target 93–97 %) and the mean width over
  the spread of the estimates across seeds, ``2·1.96·std`` (target ≤ 1.5), for the
  profile and the linearised intervals;
- records of the independent simulator (tests/independent_servo.py, 0.1 s at 10 kHz),
  with white noise and with AR(1) noise (φ = 0.9, the stated σ), monitored by ehsa's
  trapezoidal method at dt = 2 µs, the dynamic friction force and the torque-motor loss
  fitted: the truth inside ci95 of every identifiable parameter, with the correlation
  correction (prewhitened, the kernel alone, the block bootstrap) and without it;
- the long-run variance factor of AR(1) series against (1 + φ)/(1 − φ), by the Bartlett
  kernel with Andrews' bandwidth after AR(1) prewhitening (the default), the kernel
  alone, and the moving-block bootstrap.

Run: ``python benchmarks/bench_intervals.py [--seeds 60] [--independent 6]``
"""

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/

import ehsa
from ehsa.health.intervals import bartlett_factor, block_bootstrap_factor, prewhitened_factor
from ehsa.measurement import Measurement
from tests import independent_servo as independent
from tests import synthetic

TRUTH = {"friction.dynamic_force": 1400.0, "actuator.viscous_coefficient": 1000.0}
BOUNDS = {"friction.dynamic_force": (300.0, 1990.0), "actuator.viscous_coefficient": (200.0, 5000.0)}
INDEPENDENT_TRUTH = {"friction.dynamic_force": 1400.0, "degradation.torque_motor_loss": 0.0}
MONITOR = {**independent.EHSA_OPTIONS, "solver.method": "trapezoidal", "solver.dt": 2e-6}


def ar1(n: int, phi: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """An AR(1) series of marginal std ``sigma``: ``e_t = φ·e_{t−1} + √(1 − φ²)·σ·w_t``."""
    w = rng.standard_normal(n) * sigma * np.sqrt(1 - phi**2)
    w[0] /= np.sqrt(1 - phi**2)  # the stationary start
    return lfilter([1.0], [1.0, -phi], w)


def ehsa_made(seeds: int) -> None:
    parameters = {
        key: {"min": low, "max": high, "start": 1.02 * TRUTH[key]} for key, (low, high) in BOUNDS.items()
    }
    fit = ehsa.load_fit(synthetic.fit_file(parameters, "local", optimizer={"method": "local", "horizons": 1}))
    records = (synthetic.record(TRUTH, noise=1.0, seed=1000 + s) for s in range(seeds))
    fits = [ehsa.identify(fit, measurement=record) for record in records]
    print(f"ehsa-made records: {seeds} seeds, {sum(f.converged for f in fits)} converged, "
          f"mean χ²/N {np.mean([f.chi2_per_point for f in fits]):.3f}, "
          f"profile runs per fit {np.mean([f.intervals.evaluations for f in fits]):.0f}")  # fmt: skip
    for label, attribute in (("profile", "ci95"), ("linearised", "ci95_linear")):
        inside, ratios = [], []
        for key, truth in TRUTH.items():
            ends = np.array([getattr(f.parameters[key], attribute) for f in fits])
            values = np.array([f.parameters[key].value for f in fits])
            held = (ends[:, 0] <= truth) & (truth <= ends[:, 1])
            inside += list(held)
            ratio = np.mean(ends[:, 1] - ends[:, 0]) / (2 * 1.959964 * np.std(values, ddof=1))
            ratios.append(ratio)
            print(f"  {label:10s} {key:30s} coverage {np.mean(held):.3f}  width / spread {ratio:.3f}")
        coverage = np.mean(inside)
        met = "met" if 0.93 <= coverage <= 0.97 and max(ratios) <= 1.5 else "MISSED"
        print(f"  {label}: coverage {coverage:.3f} over {len(inside)} intervals (target 0.93–0.97), "
              f"width / spread at most {max(ratios):.3f} (target ≤ 1.5) {met}")  # fmt: skip


def independent_records(count: int) -> None:
    command, load = (
        independent.PiecewiseLinear(
            (0.0, 0.01, 0.01, 0.04, 0.04, 0.07, 0.07, 0.10, 0.16),
            (0.0, 0.0, 6e-4, 6e-4, -4e-4, -4e-4, 2e-4, 2e-4, 8e-4),
        ),
        independent.PiecewiseLinear((0.0, 0.2, 0.2), (0.0, 0.0, 5e3)),
    )
    trajectory = independent.simulate(None, command, load, duration=0.1)
    clean = independent.record(trajectory)
    parameters = {
        "friction.dynamic_force": {"min": 500.0, "max": 1990.0, "start": 1300.0},
        "degradation.torque_motor_loss": {"min": 0.0, "max": 0.5, "start": 0.05},
    }
    for phi in (0.0, 0.9):
        for correlation in ("prewhitened", "bartlett", "block-bootstrap", "none"):
            inside = total = 0
            scales = []
            for s in range(count):
                rng = np.random.default_rng(500 + s)
                channels = {
                    name: values + ar1(values.size, phi, synthetic.SIGMA[name], rng)
                    if name in synthetic.SIGMA
                    else values
                    for name, values in clean.channels.items()
                }
                record = Measurement(clean.path, clean.t, channels, clean.columns)
                fit = {
                    **synthetic.fit_file(parameters, "local", intervals={"correlation": correlation}),
                    "overrides": MONITOR,
                }
                found = ehsa.identify(fit, measurement=record)
                scales.append(found.intervals.noise.scale)
                for key, truth in INDEPENDENT_TRUTH.items():
                    e = found.parameters[key]
                    if e.identifiable:
                        total += 1
                        inside += e.ci95[0] <= truth <= e.ci95[1]
            met = "met" if inside == total else "MISSED"
            print(f"independent records, AR(1) φ = {phi}, correlation = {correlation!r}: the truth in ci95 "
                  f"in {inside} of {total} identifiable estimates, s² {np.mean(scales):.3g} "
                  f"(target: all) {met if correlation == 'prewhitened' else ''}")  # fmt: skip


def factors() -> None:
    print("long-run variance factor of AR(1) series (n = 5000, 20 series each): mean ± std")
    for phi in (0.0, 0.5, 0.9, 0.97):
        found = {"prewhitened": [], "Bartlett–Andrews": [], "moving-block bootstrap": []}
        for s in range(20):
            e = ar1(5000, phi, 1.0, np.random.default_rng(s))
            factor, bandwidth = bartlett_factor(e)
            found["prewhitened"].append(prewhitened_factor(e)[0])
            found["Bartlett–Andrews"].append(factor)
            found["moving-block bootstrap"].append(block_bootstrap_factor(e, round(bandwidth)))
        said = "; ".join(f"{name} {np.mean(v):.3g} ± {np.std(v):.2g}" for name, v in found.items())
        print(f"  φ = {phi}: (1 + φ)/(1 − φ) = {(1 + phi) / (1 - phi):.3g}; {said}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=60, help="ehsa-made records")
    parser.add_argument("--independent", type=int, default=6, help="independent records per noise")
    options = parser.parse_args()
    print(f"ehsa {ehsa.__version__}: honest intervals")
    factors()
    if options.seeds:
        ehsa_made(options.seeds)
    if options.independent:
        independent_records(options.independent)


if __name__ == "__main__":
    main()
