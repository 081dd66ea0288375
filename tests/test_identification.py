"""Identification on records ehsa makes itself with known parameters (tests/synthetic.py):
recovery of the truth, honest intervals, identifiability, the verdict, the diagnosis, the
outputs and the batch core."""

import json
import math

import numpy as np
import pytest

import ehsa
from tests import synthetic

TRUTH = {
    "friction.dynamic_force": 1400.0,
    "servovalve.torque_motor_gain": 50.0,
    "actuator.viscous_coefficient": 1000.0,
}
BOUNDS = {
    "friction.dynamic_force": (300.0, 1990.0),
    "servovalve.torque_motor_gain": (20.0, 80.0),
    "actuator.viscous_coefficient": (200.0, 5000.0),
}
#: The local method's start: 10 % from the truth, each in the direction away from it.
LOCAL_START = {
    "friction.dynamic_force": 1.1,
    "servovalve.torque_motor_gain": 0.9,
    "actuator.viscous_coefficient": 1.1,
}


def parameters(start: dict | None = None) -> dict:
    return {
        key: {"min": low, "max": high, **({"start": TRUTH[key] * start[key]} if start else {})}
        for key, (low, high) in BOUNDS.items()
    }


@pytest.fixture(scope="module")
def clean():
    return synthetic.record(TRUTH)


def test_global_recovers_the_truth_from_the_bounds(clean):
    found = ehsa.identify(synthetic.fit_file(parameters()), measurement=clean)
    for key, value in TRUTH.items():
        assert found.parameters[key].value == pytest.approx(value, rel=1e-4), key
        assert found.parameters[key].identifiable, found.parameters[key].reason
    assert found.converged and found.message == ""
    assert "differential evolution: the population shrank within 1e-06" in found.stopped
    assert found.evaluations <= 20000
    assert found.chi2_per_point < 1e-6


def test_local_recovers_the_truth_from_ten_percent_away(clean):
    found = ehsa.identify(synthetic.fit_file(parameters(LOCAL_START), "local"), measurement=clean)
    for key, value in TRUTH.items():
        assert found.parameters[key].start == pytest.approx(value * LOCAL_START[key])
        assert found.parameters[key].value == pytest.approx(value, rel=1e-4), key
    assert found.converged


def static_force_fit(start: float) -> dict:
    return synthetic.fit_file(
        {
            "friction.static_force": {"min": 1410.0, "max": 4000.0, "start": start},
            "servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0, "start": 45.0},
            "friction.dynamic_force": {"min": 300.0, "max": 1405.0, "start": 1300.0},
        },
        "local",
    )


STARTS = (1600.0, 2050.0, 2400.0, 3000.0)


def test_coarse_differences_find_the_truth_or_say_they_did_not(clean, monkeypatch):
    """With differences of 1 % of the bounds (coarser than the staircase of the static
    force, whose breakaways move by whole steps), a fit reported converged holds the
    truth within its interval in every parameter it calls identifiable (the staircase
    may stop it a step of the grid away)."""
    from ehsa.health import optimizers

    monkeypatch.setattr(optimizers, "JACOBIAN_STEP", 1e-2)
    truth = {**TRUTH, "friction.static_force": 2000.0}
    for start in STARTS:
        found = ehsa.identify(static_force_fit(start), measurement=clean)
        if found.converged:
            for key, e in found.parameters.items():
                assert not e.identifiable or e.ci95[0] <= truth[key] <= e.ci95[1], (start, key)
        else:
            assert "Jacobian jumps" in found.message and "global" in found.message


def test_a_stall_where_the_jacobian_jumps_is_reported_not_fitted(clean, monkeypatch):
    """Least squares stopped 1 % (17 std) from the truth in the dynamic friction force,
    where the Jacobian jumps: the probe along it finds the lower cost, and the fit says
    so."""
    from ehsa.health import identification, optimizers

    stalled = np.array([TRUTH[key] * (1.01 if key.startswith("friction") else 1.0) for key in TRUTH])

    def stop_there(objective, start, lower, upper, budget):
        return optimizers._Optimum(
            stalled, float(objective.costs(stalled[None])[0]), True, "least squares: stopped"
        )

    def jumping(objective, x, r0, lower, upper):
        J, jumps = original(objective, x, r0, lower, upper)
        return J, np.where(np.arange(jumps.size) == 0, 1.0, jumps)

    original = identification.jacobian
    monkeypatch.setattr(optimizers, "_local", stop_there)
    monkeypatch.setattr(identification, "jacobian", jumping)
    found = ehsa.identify(synthetic.fit_file(parameters(LOCAL_START), "local"), measurement=clean)
    assert not found.converged
    assert (
        "the Jacobian jumps for friction.dynamic_force" in found.message
        and "use method = 'global'" in found.message
    )
    reason = found.parameters["friction.dynamic_force"].reason
    assert reason.startswith("the fit did not converge") and "its derivative jumps" in reason


def test_a_fit_stopped_by_its_budget_is_not_converged(clean):
    fit = synthetic.fit_file(
        parameters(LOCAL_START), "local", optimizer={"method": "local", "max_evaluations": 20}
    )
    found = ehsa.identify(fit, measurement=clean)
    assert not found.converged and "stopped: evaluation budget of 20 runs spent" in found.message
    assert found.evaluations <= 20  # every run counted: the final Jacobian and reported runs too
    assert not any(e.identifiable for e in found.parameters.values())


def test_the_default_differences_step_below_the_staircase(clean):
    """The Jacobian's step (10⁻⁶ of the bounds) is finer than the staircase's treads:
    the fit lands on the truth from most starts; where a tread holds it elsewhere (the
    record hardly shows the static force), it does not call the static force
    identifiable."""
    exact = 0
    for start in STARTS:
        found = ehsa.identify(static_force_fit(start), measurement=clean)
        assert found.converged, start
        static = found.parameters["friction.static_force"]
        exact += static.value == pytest.approx(2000.0, rel=1e-6)
        assert static.value == pytest.approx(2000.0, rel=1e-6) or not static.identifiable, start
    assert exact >= len(STARTS) - 1


@pytest.fixture(scope="module")
def noisy_fits():
    """Fifty seeded records with the stated noise, each fitted locally from 5 % away."""
    start = dict.fromkeys(TRUTH, 1.05)
    fit = ehsa.load_fit(synthetic.fit_file(parameters(start), "local"))
    return [
        ehsa.identify(fit, measurement=synthetic.record(TRUTH, noise=1.0, seed=100 + s)) for s in range(50)
    ]


def test_the_95_percent_interval_covers_the_truth_85_to_99_percent_of_the_time(noisy_fits):
    inside = [
        fit.parameters[key].ci95[0] <= value <= fit.parameters[key].ci95[1]
        for fit in noisy_fits
        for key, value in TRUTH.items()
    ]
    assert 0.85 <= np.mean(inside) <= 0.99
    assert all(fit.converged for fit in noisy_fits)
    assert np.mean([fit.chi2_per_point for fit in noisy_fits]) == pytest.approx(1.0, abs=0.05)


def test_the_stated_noise_too_small_is_a_chi2_far_above_one(clean):
    noisy = synthetic.record(TRUTH, noise=1.0, seed=7)
    fit = synthetic.fit_file(parameters(LOCAL_START), "local", outputs={"xj": 2e-8, "p12": 5e3})
    found = ehsa.identify(fit, measurement=noisy)
    assert found.chi2_per_point == pytest.approx(100, rel=0.1)
    assert not found.converged and "far above 1" in found.message
    assert "far above 1" in found.report()


def test_a_pair_that_acts_only_as_a_ratio_is_not_identifiable():
    """XS∞ = GM/KFS·Cor: the torque-motor gain and the feedback spring act together."""
    fit = synthetic.fit_file(
        {
            "servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0, "start": 45.0},
            "servovalve.feedback_spring": {"min": 500.0, "max": 2000.0, "start": 1000.0},
        },
        "local",
    )
    found = ehsa.identify(fit, measurement=synthetic.record(noise=1.0, seed=1))
    for key, other in (
        ("servovalve.torque_motor_gain", "feedback_spring"),
        ("servovalve.feedback_spring", "torque_motor_gain"),
    ):
        assert not found.parameters[key].identifiable
        assert "correlated" in found.parameters[key].reason and other in found.parameters[key].reason
    assert abs(found.correlation[0, 1]) > 0.99
    ratio = (
        found.parameters["servovalve.torque_motor_gain"].value
        / found.parameters["servovalve.feedback_spring"].value
    )
    assert ratio == pytest.approx(50.0 / 1000.0, rel=1e-3)  # what the record does determine


def test_a_parameter_the_record_does_not_see_is_not_identifiable(clean):
    """The speed-loop gain acts only with controller.kind = "p-speed"."""
    fit = synthetic.fit_file(
        {
            "servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0, "start": 45.0},
            "controller.speed_gain": {"min": 0.0, "max": 0.1, "start": 0.02},
        },
        "local",
    )
    found = ehsa.identify(fit, measurement=clean)
    blind = found.parameters["controller.speed_gain"]
    assert not blind.identifiable and "do not depend on it" in blind.reason
    assert found.parameters["servovalve.torque_motor_gain"].value == pytest.approx(50.0, rel=1e-6)


def test_the_diagnosis_gives_the_probability_beyond_each_threshold():
    faulty = synthetic.record({"degradation.torque_motor_loss": 0.2}, noise=1.0, seed=3)
    fit = synthetic.fit_file(
        {
            "degradation.torque_motor_loss": {"min": 0.0, "max": 0.6, "start": 0.0},
            "degradation.friction_growth": {"min": -0.5, "max": 1.0, "start": 0.0},
        },
        "local",
        thresholds={"degradation.torque_motor_loss": 0.15, "degradation.friction_growth": {"above": 0.2}},
    )
    found = ehsa.identify(fit, measurement=faulty)
    loss, growth = (
        found.diagnosis["degradation.torque_motor_loss"],
        found.diagnosis["degradation.friction_growth"],
    )
    assert loss["exceeded"] and loss["probability"] > 0.999 and loss["direction"] == "above"
    assert not growth["exceeded"] and growth["probability"] < 0.001
    e = found.parameters["degradation.torque_motor_loss"]
    assert e.value == pytest.approx(0.2, abs=4 * e.std)
    assert loss["probability"] == pytest.approx(0.5 * math.erfc(-(e.value - 0.15) / e.std / math.sqrt(2)))
    lower = synthetic.fit_file(
        {"servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0, "start": 45.0}},
        "local",
        thresholds={"servovalve.torque_motor_gain": {"below": 45.0}},
    )
    below = ehsa.identify(lower, measurement=faulty).diagnosis["servovalve.torque_motor_gain"]
    assert below["exceeded"] and below["direction"] == "below"  # 50·(1 − 0.2) = 40 < 45


def test_the_outputs_and_the_identified_scenario_reproduce_the_fit(clean, tmp_path):
    found = ehsa.identify(synthetic.fit_file(parameters(LOCAL_START), "local"), measurement=clean)
    written = found.write(tmp_path)
    assert set(written) == {"fit.json", "identified.toml", "command.csv", "load.csv", "fit.png", "report.md"}
    content = json.loads((tmp_path / "fit.json").read_text())
    for key in TRUTH:
        entry = content["parameters"][key]
        assert set(entry) >= {"value", "std", "ci95", "start", "min", "max", "identifiable"}
        assert entry["ci95"][0] <= entry["value"] <= entry["ci95"][1]
    assert set(content) >= {
        "correlation",
        "cost",
        "rms",
        "evaluations",
        "wall_time",
        "converged",
        "diagnosis",
        "ehsa_version",
        "fit",
    }
    assert np.array(content["correlation"]).shape == (3, 3)
    again = ehsa.simulate(ehsa.load_scenario(tmp_path / "identified.toml"))
    for name in ("xj", "p12"):
        assert np.array_equal(again.channels[name], found.result.channels[name])
    assert (tmp_path / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "χ²/N" in (tmp_path / "report.md").read_text()


def test_each_generation_and_each_jacobian_is_one_batch_call(clean, monkeypatch):
    import ehsa.simulation as simulation

    calls = []
    original = simulation.simulate_many

    def counting(scenarios, *args, **kwargs):
        calls.append(len(scenarios))
        return original(scenarios, *args, **kwargs)

    monkeypatch.setattr(simulation, "simulate_many", counting)
    fit = synthetic.fit_file(parameters(), optimizer={"method": "global", "seed": 1, "max_evaluations": 300})
    found = ehsa.identify(fit, measurement=clean)
    population = 8 * len(TRUTH)
    assert calls[0] == population and calls.count(population) >= 2  # the first generations
    assert 2 * len(TRUTH) in calls  # a Jacobian's perturbed runs
    assert found.evaluations == sum(calls)


def test_a_start_on_the_bound_of_a_tiny_parameter_stays_in_its_bounds_scale():
    """A leakage of at most 2e-11 m³/(s·Pa), started at its lower bound 0 on a healthy
    record of the independent simulator (orifice valve, compressible oil): least squares
    steps in fractions of the bounds, so the start stays at 0, where the model meets the
    record. Nudged inside by least squares' absolute 1e-10, it started at half the bounds
    and stalled in another basin, at χ²/N ≈ 18 000."""
    from tests import independent_servo as independent

    steps = independent.PiecewiseLinear(
        (0.0, 0.01, 0.01, 0.04, 0.04, 0.07, 0.07, 0.10, 0.16),
        (0.0, 0.0, 6e-4, 6e-4, -4e-4, -4e-4, 2e-4, 2e-4, 8e-4),
    )
    load = independent.PiecewiseLinear((0.0, 0.2, 0.2), (0.0, 0.0, 5e3))
    record = independent.record(
        independent.simulate(None, steps, load, duration=0.25), noise=synthetic.SIGMA, seed=3
    )
    fit = {
        **synthetic.fit_file(
            {"degradation.piston_leakage": {"min": 0.0, "max": 2e-11, "start": 0.0}}, "local"
        ),
        "overrides": {**independent.EHSA_OPTIONS, "solver.method": "trapezoidal", "solver.dt": 2e-6},
    }
    found = ehsa.identify(fit, measurement=record)
    assert found.parameters["degradation.piston_leakage"].value < 1e-15
    assert found.chi2_per_point == pytest.approx(1.0, abs=0.15)


@pytest.fixture(scope="module")
def independent_record():
    """A healthy servo of the independent simulator (orifice valve, compressible oil,
    stick-slip solved exactly) under steps of both signs, a ramp and a load step, 0.25 s
    at 10 kHz with the stated noise."""
    from tests import independent_servo as independent

    steps = independent.PiecewiseLinear(
        (0.0, 0.01, 0.01, 0.04, 0.04, 0.07, 0.07, 0.10, 0.16),
        (0.0, 0.0, 6e-4, 6e-4, -4e-4, -4e-4, 2e-4, 2e-4, 8e-4),
    )
    load = independent.PiecewiseLinear((0.0, 0.2, 0.2), (0.0, 0.0, 5e3))
    return independent.record(
        independent.simulate(None, steps, load, duration=0.25), noise=synthetic.SIGMA, seed=5
    )


@pytest.mark.parametrize("horizons, converges", [(5, True), (1, False)])
def test_a_growing_horizon_fits_the_friction_forces_from_30_percent_off(
    independent_record, horizons, converges
):
    """The static and dynamic friction forces and the viscous coefficient, each started
    30 % off: grown from the record's first 16 ms (its first step), least squares lands
    on the truth, inside every interval; over the whole record at once it stalls on the
    rough cost that the record's stick-slip makes, far from the noise."""
    from tests import independent_servo as independent

    truth = {
        "friction.dynamic_force": 1400.0,
        "friction.static_force": 2000.0,
        "actuator.viscous_coefficient": 1000.0,
    }
    bounds = {"friction.dynamic_force": (500.0, 1990.0), "friction.static_force": (1000.0, 4000.0),
              "actuator.viscous_coefficient": (100.0, 5000.0)}  # fmt: skip
    starts = {
        "friction.dynamic_force": 0.7,
        "friction.static_force": 1.3,
        "actuator.viscous_coefficient": 0.7,
    }
    parameters = {
        k: {"min": low, "max": high, "start": starts[k] * truth[k]} for k, (low, high) in bounds.items()
    }
    fit = {
        **synthetic.fit_file(parameters, "local", optimizer={"method": "local", "horizons": horizons}),
        "overrides": {**independent.EHSA_OPTIONS, "solver.method": "trapezoidal", "solver.dt": 2e-6},
    }
    found = ehsa.identify(fit, measurement=independent_record)
    if converges:
        assert found.converged and found.chi2_per_point == pytest.approx(1.0, abs=0.1)
        for key, value in truth.items():
            assert found.parameters[key].ci95[0] <= value <= found.parameters[key].ci95[1], key
    else:
        assert found.chi2_per_point > 10
