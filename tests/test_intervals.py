"""Honest intervals (ehsa.health.intervals): the profile likelihood against analytic
intervals (a linear model's, an exponential decay's asymmetric one), the long-run variance
factor of AR(1) noise against (1 + φ)/(1 − φ), the discrepancy term, the coverage over
seeded ehsa-made records, and the truth inside the intervals on a record of the
independent simulator with correlated noise."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar
from scipy.signal import lfilter

import ehsa
from ehsa.errors import ScenarioError
from ehsa.health.intervals import (
    CHI2_95,
    PROFILE_TOLERANCE,
    STEP_ERROR_FACTOR,
    bartlett_factor,
    block_bootstrap_factor,
    noise_scale,
    prewhitened_factor,
    profiles,
)
from ehsa.measurement import Measurement
from tests import synthetic


def ar1(n: int, phi: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """AR(1) noise of marginal std ``sigma``: ``e_t = φ·e_{t−1} + √(1 − φ²)·σ·w_t``."""
    w = rng.standard_normal(n) * sigma * math.sqrt(1 - phi**2)
    w[0] /= math.sqrt(1 - phi**2)  # the stationary start
    return lfilter([1.0], [1.0, -phi], w)


# ------------------------------------------------------------- analytic profiles
def test_the_profile_of_a_linear_model_is_its_analytic_interval():
    """y = Aθ + e with correlated columns: the profile's ends are θ̂ ± √(Δ·(AᵀA)⁻¹_kk),
    Δ = 3.84·s², found from the linear prediction in one round."""
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 200)
    A = np.column_stack([np.ones_like(t), t, t**2 + 0.3 * t])
    y = A @ [1.0, -2.0, 0.5] + rng.standard_normal(t.size)
    x = np.linalg.lstsq(A, y, rcond=None)[0]
    r0 = A @ x - y
    lower, upper = np.full(3, -50.0), np.full(3, 50.0)
    found, runs = profiles(lambda X: X @ A.T - y, x, r0, A, lower, upper, 2.0, 1000)
    half = np.sqrt(CHI2_95 * 2.0 * np.diag(np.linalg.inv(A.T @ A)))
    for k, p in enumerate(found):
        assert p.low == pytest.approx(x[k] - half[k], abs=1e-9 * half[k])
        assert p.high == pytest.approx(x[k] + half[k], abs=1e-9 * half[k])
        assert p.found and p.open == (False, False)
    assert runs == 2 * 3  # one point per side: the prediction is the re-fit


@pytest.fixture(scope="module")
def decay():
    """y = a·exp(−b·t) + noise at 12 points: a cost far from quadratic in b."""
    t = np.linspace(0.0, 4.0, 12)
    y = 1.0 * np.exp(-1.5 * t) + 0.05 * np.random.default_rng(3).standard_normal(t.size)

    def residuals(X):
        return (X[:, :1] * np.exp(-X[:, 1:] * t) - y) / 0.05

    def best_a(b):  # the least-squares amplitude for the rate b
        g = np.exp(-b * t)
        return float(g @ y / (g @ g))

    fitted = minimize_scalar(lambda b: np.sum(residuals(np.array([[best_a(b), b]])) ** 2), (0.5, 3.0))
    x = np.array([best_a(fitted.x), fitted.x])
    r0 = residuals(x[None])[0]
    step = 1e-7
    J = np.column_stack(
        [
            (residuals((x + step * e)[None])[0] - residuals((x - step * e)[None])[0]) / (2 * step)
            for e in np.eye(2)
        ]
    )
    return residuals, best_a, x, r0, J


def test_an_asymmetric_profile_is_the_exact_one(decay):
    """The profile of the rate b (the amplitude re-fitted) against the exact profile, its
    ends where χ²(a(b), b) − χ²_min = 3.84 (brentq on the closed-form a(b)): within the
    tolerance, and asymmetric as the exact one is; the linearised interval is not."""
    residuals, best_a, x, r0, J = decay
    cost = float(r0 @ r0)
    lower, upper = np.array([0.01, 0.01]), np.array([10.0, 10.0])
    found, _ = profiles(residuals, x, r0, J, lower, upper, 1.0, 2000)

    def rise(b):
        return float(np.sum(residuals(np.array([[best_a(b), b]])) ** 2)) - cost - CHI2_95

    exact = brentq(rise, 0.05, x[1]), brentq(rise, x[1], 9.0)
    half = exact[1] - exact[0]
    assert found[1].low == pytest.approx(exact[0], abs=2 * PROFILE_TOLERANCE * half)
    assert found[1].high == pytest.approx(exact[1], abs=2 * PROFILE_TOLERANCE * half)
    asymmetry = (exact[1] - x[1]) / (x[1] - exact[0])
    assert abs(asymmetry - 1) > 0.1
    assert (found[1].high - x[1]) / (x[1] - found[1].low) == pytest.approx(asymmetry, rel=0.05)


def test_a_side_flat_to_its_bound_is_open(decay):
    """An upper bound on the rate inside its interval: the side ends at the bound, open."""
    residuals, _, x, r0, J = decay
    lower, upper = np.array([0.01, 0.01]), np.array([10.0, x[1] * 1.02])
    found, _ = profiles(residuals, x, r0, J, lower, upper, 1.0, 2000)
    assert found[1].high == upper[1] and found[1].open == (False, True)
    assert found[1].low < x[1]


def test_a_spent_budget_stops_the_profile():
    """A budget below one batch: no run, nothing settled."""
    A = np.column_stack([np.ones(20), np.arange(20.0)])
    y = A @ [1.0, 0.1]
    found, runs = profiles(lambda X: X @ A.T - y, np.array([1.0, 0.1]), np.zeros(20), A,
                           np.full(2, -9.0), np.full(2, 9.0), 1.0, 3)  # fmt: skip
    assert runs == 0 and not any(p.found for p in found)


# ---------------------------------------------------------------- the noise scale
@pytest.mark.parametrize("phi", [0.0, 0.5, 0.8])
def test_the_long_run_factor_of_ar1_noise_is_analytic(phi):
    """(1 + φ)/(1 − φ), averaged over 8 series of 20 000 samples: prewhitened, to 3 %; by
    the Bartlett kernel alone and by the moving-block bootstrap, biased low by about
    (2φ/(1 − φ)²)/S, S the bandwidth (5 % at φ = 0.8)."""
    exact = (1 + phi) / (1 - phi)
    prewhitened, bartlett, bootstrap = [], [], []
    for seed in range(8):
        e = ar1(20000, phi, 1.0, np.random.default_rng(seed))
        factor, bandwidth = bartlett_factor(e)
        prewhitened.append(prewhitened_factor(e)[0])
        bartlett.append(factor)
        bootstrap.append(block_bootstrap_factor(e, round(bandwidth)))
    assert np.mean(prewhitened) == pytest.approx(exact, rel=0.03)
    assert np.mean(bartlett) == pytest.approx(exact, rel=0.08)
    assert np.mean(bootstrap) == pytest.approx(exact, rel=0.1)


def test_the_noise_scale_adds_the_discrepancy_and_the_correlation():
    """Two outputs of 5000 samples: one white at twice its σ (χ²/N = 4: a discrepancy of
    σ·√3 RMS), one AR(1) at its σ (φ = 0.5): s² = max(1, χ²/(N − p))·f, f the χ²-weighted
    factor of the two."""
    rng = np.random.default_rng(7)
    white, correlated = 2 * rng.standard_normal(5000), ar1(5000, 0.5, 1.0, rng)
    noise = noise_scale({"xj": white, "p12": correlated}, {"xj": 1e-6, "p12": 1e4}, 2)
    chi2 = np.array([white @ white, correlated @ correlated])
    factors = [prewhitened_factor(white)[0], prewhitened_factor(correlated)[0]]
    assert noise.discrepancy == pytest.approx(chi2.sum() / (10000 - 2))
    assert noise.inflation == pytest.approx(max(1.0, np.dot(chi2, factors) / chi2.sum()))
    assert noise.scale == pytest.approx(noise.discrepancy * noise.inflation)
    assert noise.model_error["xj"] == pytest.approx(1e-6 * math.sqrt(3), rel=0.05)
    assert noise.effective_points == pytest.approx(10000 / noise.inflation)
    white_only = noise_scale({"xj": rng.standard_normal(4000)}, {"xj": 1e-6}, 1)
    assert white_only.inflation == pytest.approx(1.0, abs=0.05)


# ---------------------------------------------------------- on ehsa's records
TRUTH = {"friction.dynamic_force": 1400.0, "actuator.viscous_coefficient": 1000.0}


@pytest.fixture(scope="module")
def seeded_fits():
    """20 seeded records with the stated noise, the two parameters fitted from 2 % away."""
    fit = ehsa.load_fit(
        synthetic.fit_file(
            {"friction.dynamic_force": {"min": 300.0, "max": 1990.0, "start": 1428.0},
             "actuator.viscous_coefficient": {"min": 200.0, "max": 5000.0, "start": 1020.0}},
            "local",
            optimizer={"method": "local", "horizons": 1},
        )
    )  # fmt: skip
    return [
        ehsa.identify(fit, measurement=synthetic.record(TRUTH, noise=1.0, seed=2000 + s)) for s in range(40)
    ]


def test_profile_intervals_cover_the_truth_without_widening(seeded_fits):
    """On records made at the model's own step, over 20 seeds × 2 parameters the intervals hold the truth 85–100 % of the time (the
    93–97 % target needs more draws than a test affords: benchmarks/bench_intervals.py
    fits 60 seeds), and are as wide as the estimates' spread across seeds, 2·1.96·std,
    within 0.6–1.5 (no coverage bought by widening)."""
    assert all(f.converged and f.intervals.method == "profile" for f in seeded_fits)
    inside = []
    for key, truth in TRUTH.items():
        ends = np.array([f.parameters[key].ci95 for f in seeded_fits])
        values = np.array([f.parameters[key].value for f in seeded_fits])
        inside += list((ends[:, 0] <= truth) & (truth <= ends[:, 1]))
        width = np.mean(ends[:, 1] - ends[:, 0])
        assert 0.6 <= width / (2 * 1.959964 * np.std(values, ddof=1)) <= 1.5, key
    assert 0.85 <= np.mean(inside) <= 1.0


def test_the_fit_reports_both_intervals_labelled(seeded_fits, tmp_path):
    found = seeded_fits[0]
    found.write(tmp_path)
    content = json.loads((tmp_path / "fit.json").read_text())
    for key, e in found.parameters.items():
        entry = content["parameters"][key]
        assert entry["ci95"] == list(e.ci95) and entry["ci95_linear"] == list(e.ci95_linear)
        assert entry["ci95_linear_label"] == "linearised, fast estimate"
        assert entry["interval"] == "profile likelihood"
        assert e.ci95[0] < e.value < e.ci95[1]
    intervals = content["intervals"]
    assert intervals["method"] == "profile" and intervals["ci95_linear"] == "linearised, fast estimate"
    assert intervals["noise_scale"] == pytest.approx(
        intervals["discrepancy"] * intervals["correlation_inflation"]
    )
    assert found.evaluations == content["evaluations"] and intervals["evaluations"] > 0
    report = (tmp_path / "report.md").read_text()
    assert "linearised (fast estimate)" in report and "profile likelihood" in report


def test_linear_intervals_on_request_make_no_profile_run():
    fit = synthetic.fit_file(
        {"actuator.viscous_coefficient": {"min": 200.0, "max": 5000.0, "start": 1020.0}},
        "local",
        optimizer={"method": "local", "horizons": 1},
        intervals={"method": "linear", "step_check": True},
    )
    found = ehsa.identify(fit, measurement=synthetic.record(TRUTH, noise=1.0, seed=1))
    e = found.parameters["actuator.viscous_coefficient"]
    # the linearised interval, widened on both sides by the step check's error
    low, high = e.ci95_linear
    assert e.ci95 == pytest.approx((low - e.step_error, high + e.step_error)) and e.step_error > 0
    assert e.interval == "linearised, fast estimate"
    assert found.intervals.method == "linear" and found.intervals.evaluations == 0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"intervals.method": "exact"}, "intervals.method"),
        ({"intervals.max_evaluations": -1}, "intervals.max_evaluations"),
        ({"intervals.correlation": "hac"}, "intervals.correlation"),
    ],
)
def test_bad_interval_keys_are_one_line(override, message):
    fit = synthetic.fit_file({"actuator.viscous_coefficient": {"min": 200.0, "max": 5000.0}})
    with pytest.raises(ScenarioError) as refused:
        ehsa.load_fit(fit, override)
    assert message in str(refused.value) and "\n" not in str(refused.value)


# ------------------------------------------------------- an independent record
def test_correlated_noise_on_an_independent_record_is_covered():
    """A record of the independent simulator (0.1 s, orifice valve, compressible oil,
    exact stick-slip) with AR(1) sensor noise of the stated σ (φ = 0.9: the stated σ hold,
    but only N/f samples count): the noise scale finds f ≈ 19, and the truth lies inside
    ci95 for each identifiable parameter."""
    from tests import independent_servo as independent

    command = independent.PiecewiseLinear(
        (0.0, 0.01, 0.01, 0.04, 0.04, 0.07, 0.07, 0.10), (0.0, 0.0, 6e-4, 6e-4, -4e-4, -4e-4, 2e-4, 2e-4)
    )
    load = independent.PiecewiseLinear.constant(0.0)
    clean = independent.record(independent.simulate(None, command, load, duration=0.1))
    rng = np.random.default_rng(11)
    channels = {
        name: values + ar1(values.size, 0.9, synthetic.SIGMA[name], rng)
        if name in synthetic.SIGMA
        else values
        for name, values in clean.channels.items()
    }
    record = Measurement(clean.path, clean.t, channels, clean.columns)
    truth = {"friction.dynamic_force": 1400.0, "degradation.torque_motor_loss": 0.0}
    fit = {
        **synthetic.fit_file(
            {"friction.dynamic_force": {"min": 500.0, "max": 1990.0, "start": 1300.0},
             "degradation.torque_motor_loss": {"min": 0.0, "max": 0.5, "start": 0.05}},
            "local",
        ),
        "overrides": {**independent.EHSA_OPTIONS, "solver.method": "trapezoidal", "solver.dt": 2e-6},
    }  # fmt: skip
    found = ehsa.identify(fit, measurement=record)
    assert found.converged and found.chi2_per_point == pytest.approx(1.0, abs=0.15)
    assert 19 / 1.4 < found.intervals.noise.inflation < 19 * 1.4
    identifiable = [key for key in truth if found.parameters[key].identifiable]
    assert identifiable
    for key in identifiable:
        e = found.parameters[key]
        assert e.ci95[0] <= truth[key] <= e.ci95[1], key
    assert found.parameters["degradation.torque_motor_loss"].ci95[0] == 0.0  # open to its bound


# ---------------------------------------------------------- the step check
def test_the_step_check_predicts_what_a_refit_at_half_the_step_finds():
    """A record made at a step 16× finer than the model's: the optimum's shift that one
    run at half the step predicts (doubled: Richardson for a first-order error) is twice
    what a whole refit at half the step moves the estimates, halves with the step (first
    order), and the interval widened by it holds the truth."""
    record = synthetic.record({**TRUTH, "solver.dt": 1.25e-7}, noise=1.0, seed=5)
    bounds = {
        "friction.dynamic_force": {"min": 300.0, "max": 1990.0, "start": 1428.0},
        "actuator.viscous_coefficient": {"min": 200.0, "max": 5000.0, "start": 1020.0},
    }
    fits = {
        dt: ehsa.identify(
            synthetic.fit_file(
                bounds,
                "local",
                optimizer={"method": "local", "horizons": 1},
                intervals={"step_check": True},
                overrides={"solver.dt": dt},
            ),
            measurement=record,
        )
        for dt in (2e-6, 1e-6)
    }
    coarse, fine = fits[2e-6].parameters, fits[1e-6].parameters
    for key, truth in TRUTH.items():
        refitted = STEP_ERROR_FACTOR * abs(coarse[key].value - fine[key].value)
        assert coarse[key].step_error == pytest.approx(refitted, rel=0.15), key
        assert fine[key].step_error == pytest.approx(coarse[key].step_error / 2, rel=0.25), key
        for found in (coarse, fine):
            low, high = found[key].ci95
            assert low <= truth <= high, key
    assert fits[2e-6].to_dict()["parameters"]["actuator.viscous_coefficient"]["step_error"] > 0
