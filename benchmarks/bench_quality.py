"""The fit-quality verdict (``ehsa.health.quality``) on records of known make: what it
says of the right model, of wrong ones, and of ehsa's model of another simulator's servo.

Two families of records, each at 10 kHz with white noise at the stated σ (0.2 µm on the
position, 0.5 bar on the load pressure):

- ehsa's own (``tests/synthetic.py``, 0.12 s): the model's own parameters, twice the
  moving mass, the same with the pressure's σ stated 1.5 × its noise, and the load not
  given to the model, its step held out in the last 20 ms (``[validation] window``);
- the independent simulator's (``tests/independent_servo.py``, 0.25 s: orifice valve,
  compressible oil, stick-slip solved as a hybrid system), under the mismatches of
  ``bench_diagnose.py``.

Each is fitted by least squares (the dynamic friction force and the torque-motor gain,
from the preset's values); printed per output: χ²/N, the correlated part γ₁ [σ²], the
Ljung–Box p over 20 lags, the held-out χ²/N, and the verdict with its reasons.

Run: ``python benchmarks/bench_quality.py``
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/

import ehsa
from benchmarks.bench_diagnose import MISMATCHES, MONITOR, make_record
from tests import synthetic

PARAMETERS = {
    "friction.dynamic_force": {"min": 300.0, "max": 1990.0},
    "servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0},
}
TRUTH = {"friction.dynamic_force": 1400.0, "servovalve.torque_motor_gain": 50.0}
HEAVY = {**TRUTH, "actuator.mass": 2 * ehsa.load_scenario("pcomg2").actuator.mass}


def show(name: str, found: ehsa.Identification) -> None:
    quality = found.quality
    cells = []
    for output, q in quality.outputs.items():
        held = "" if q.held_out_chi2_per_point is None else f", held out {q.held_out_chi2_per_point:.3g}"
        cells.append(f"{output} {q.chi2_per_point:.3g}, γ₁ {q.correlated:.2g}, p {q.p_value:.2g}{held}")
    said = "adequate" if quality.adequate else "INADEQUATE"
    print(f"  {name:34s} {'; '.join(cells)}: {said}")
    for line in quality.reasons + [f"warning: {w}" for w in quality.warnings]:
        print(f"      {line}")


def main() -> None:
    print(f"ehsa {ehsa.__version__}: the quality verdict (χ²/N, γ₁ [σ²], Ljung–Box p per output)")
    print("ehsa's own records (0.12 s):")
    own = synthetic.record(TRUTH, noise=1.0, seed=3)
    heavy = synthetic.record(HEAVY, noise=1.0, seed=3)
    wide = {**synthetic.SIGMA, "p12": 1.5 * synthetic.SIGMA["p12"]}
    unloaded = {"inputs": {"command": "com"}, "validation": {"window": [0.1, 0.12]}}
    for name, record, tables in [
        ("the model's own", own, {}),
        ("twice the moving mass", heavy, {}),
        ("the same, σ of p12 × 1.5", heavy, {"outputs": wide}),
        ("no load given, 0.1–0.12 s held out", own, unloaded),
    ]:
        show(name, ehsa.identify(synthetic.fit_file(PARAMETERS, "local", **tables), measurement=record))
    print("the independent simulator's records (0.25 s), healthy:")
    for k, (mismatch, (change, options, nuisances, noise)) in enumerate(MISMATCHES.items()):
        record = make_record(change, options, noise, seed=100 + k)
        fit = {
            "scenario": "pcomg2",
            "overrides": MONITOR,
            "inputs": {"command": "com", "load": "fr"},
            "outputs": {name: noise * sigma for name, sigma in synthetic.SIGMA.items()},
            "parameters": {**PARAMETERS, **nuisances},
            "optimizer": {"method": "local"},
        }
        show(mismatch, ehsa.identify(fit, measurement=record))


if __name__ == "__main__":
    main()
