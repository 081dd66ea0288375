"""The friction bench scenario kind: contract, stepping and results."""

import numpy as np
import pytest

import ehsa
from ehsa import MechanismScenario


def test_bench_presets_are_mechanisms():
    for name in ("coulomb-oscillator", "belt-stick-slip", "lugre-presliding", "lugre-breakaway"):
        assert isinstance(ehsa.load_scenario(name), MechanismScenario)


def test_bench_result_arrays(run):
    r = run("coulomb-oscillator")
    assert list(r.channels) == ["t", "x", "v", "force", "fatt", "ff"]
    assert set(r.metrics) == {"final_position", "rest_time", "velocity_reversals", "friction_work", "steps"}
    assert r.x[0] == 0.05 and r.v[0] == 0.0
    with pytest.raises(AttributeError, match=r"Result has no trace 'xj' \(traces: t, x, v"):
        r.xj


def test_frictionless_bench_is_the_harmonic_oscillator(run):
    r = run("coulomb-oscillator", {"friction.model": "none", "solver.dt": 1e-6})
    exact = 0.05 * np.cos(np.sqrt(1000.0) * r.t)
    assert np.max(np.abs(r.x - exact)) < 1e-3 * 0.05
    energy = 0.5 * r.v**2 + 0.5 * 1000.0 * r.x**2
    assert np.ptp(energy) < 1e-4 * energy[0]  # symplectic Euler keeps it bounded


def test_moving_anchor_drags_the_mass(run):
    """A spring pulled at 0.1 m/s past a 10 N static force: the mass starts when the
    spring force reaches FSJ, at x_anchor = FSJ/k, t = 0.1 s."""
    r = run(
        "coulomb-oscillator",
        {"mechanism.initial_position": 0.0, "mechanism.anchor_velocity": 0.1, "solver.output_dt": 1e-5},
    )
    start = r.t[np.flatnonzero(r.v != 0.0)[0]]
    assert start == pytest.approx(0.1, abs=2e-5)


def test_relative_velocity_drives_the_friction(run):
    r = run("belt-stick-slip")
    stuck = r.v == r.scenario.mechanism.belt_velocity
    assert stuck.any() and (~stuck).any()
    assert np.all(np.abs(r.ff[stuck]) <= r.scenario.friction.static_force)
    assert np.all(np.abs(r.ff[~stuck]) == r.scenario.friction.dynamic_force)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"mechanism.mass": 0.0}, r"mechanism\.mass = 0\.0: Input should be greater than 0"),
        (
            {"mechanism.stiffness": -1.0},
            r"mechanism\.stiffness = -1\.0: Input should be greater than or equal to 0",
        ),
        ({"mechanism.spring": 1.0}, r"mechanism\.spring: unknown key \(allowed: mass, stiffness, damping"),
        (
            {"solver.dt": 0.07, "solver.output_dt": 0.07},
            r"solver\.dt = 0\.07: must be below the stability limit 0\.06325 s of this scenario \(dt²·k/m \+ 2·dt·c/m < 4 with m = mechanism\.mass = 1 kg, k = 1000 N/m \(mechanism\.stiffness 1000\)\)",
        ),
        (
            {"command.amplitude": 1.0},
            r"override 'command\.amplitude': unknown table 'command' \(allowed: solver, mechanism, force, friction\)",
        ),
    ],
)
def test_bench_errors(overrides, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario("coulomb-oscillator", overrides)


def test_bench_csv_and_figure(tmp_path, run):
    r = run("belt-stick-slip")
    import json

    text = r.to_csv(tmp_path / "b.csv").read_text()
    assert text.startswith("t,x,v,force,fatt,ff\n")
    units = json.loads((tmp_path / "b.csv.json").read_text())["traces"]
    assert [units[name]["unit"] for name in ("t", "x", "v", "force")] == ["s", "m", "m/s", "N"]
    r.plot(tmp_path / "b.png")
    assert (tmp_path / "b.png").read_bytes()[:4] == b"\x89PNG"
