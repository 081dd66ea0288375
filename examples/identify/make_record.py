"""How bench-17.csv was made: ehsa's own run of a servo with a grown friction and a
weakened torque motor, under a test profile (true steps of both signs, a ramp, a load
step), sampled at 10 kHz with the noise of a bench's transducers, written in the bench's
units.

Run: ``python examples/identify/make_record.py`` (it rewrites bench-17.csv beside it).
"""

from pathlib import Path

import numpy as np

import ehsa

TRUTH = {"friction.dynamic_force": 1650.0, "degradation.torque_motor_loss": 0.12}
NOISE = {"xj": 2e-7, "p12": 5e4}  # [m], [Pa]


def main() -> None:
    samples = np.arange(1201) * 100 * 1e-6  # 0.12 s at 10 kHz, whole steps of the model
    # the profile's tables jump within a rounding step before each edge: true steps
    t = np.sort(np.r_[samples, np.nextafter([0.002, 0.04, 0.105], -np.inf)])
    command = np.where(t >= 0.002, 1e-3, 0.0)
    command = np.where(t >= 0.04, -0.5e-3, command)
    command = np.where(t >= 0.07, -0.5e-3 + 0.8e-3 * np.clip((t - 0.07) / 0.03, 0.0, 1.0), command)
    load = np.where(t >= 0.105, 5e3, 0.0)
    table = {"times": t.tolist()}
    scenario = ehsa.load_scenario(
        "pcomg2",
        {
            "solver.duration": float(t[-1]),
            "solver.output_dt": 1e-4,
            "command.kind": "table",
            **{f"command.{k}": v for k, v in table.items()},
            "command.values": command.tolist(),
            "load.kind": "table",
            **{f"load.{k}": v for k, v in table.items()},
            "load.values": load.tolist(),
            **TRUTH,
        },
    )
    result = ehsa.simulate(scenario)
    rng = np.random.default_rng(17)
    position = result.xj + NOISE["xj"] * rng.standard_normal(result.t.size)
    pressure = result.p12 + NOISE["p12"] * rng.standard_normal(result.t.size)
    lines = ["time_s,cmd_mm,load_kN,pos_mm,dp_bar"]
    lines += [
        f"{a:.4f},{b * 1e3:.6f},{c * 1e-3:.3f},{d * 1e3:.7f},{e * 1e-5:.4f}"
        for a, b, c, d, e in zip(result.t, result.com, result.fr, position, pressure)
    ]
    (Path(__file__).parent / "bench-17.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
