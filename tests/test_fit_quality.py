"""The fit-quality verdict (:mod:`ehsa.health.quality`): the Ljung–Box statistic against
its formula (Ljung & Box 1978) and its distribution on white and AR(1) series, the
verdict's rule on residuals of known make, and the verdict on fits of records ehsa makes
itself (tests/synthetic.py): adequate at the truth, inadequate for a wrong mass, for a
model that fails its held-out window or record, and not converged on its budget."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pytest
from scipy import stats

import ehsa
from ehsa.health.quality import ADEQUATE_CHI2, CORRELATED_LIMIT, WHITENESS_LEVEL, judged, ljung_box
from tests import synthetic

EHSA = Path(sys.executable).with_name("ehsa")
TRUTH = {"friction.dynamic_force": 1400.0, "servovalve.torque_motor_gain": 50.0}
#: The unknowns, started at the truth (the local method then converges in a few steps).
PARAMETERS = {
    "friction.dynamic_force": {"min": 300.0, "max": 1990.0, "start": 1400.0},
    "servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0, "start": 50.0},
}
#: Twice the preset's moving mass: a model with the preset's is wrong.
HEAVY = {**TRUTH, "actuator.mass": 2 * ehsa.load_scenario("pcomg2").actuator.mass}


def direct_q(e: np.ndarray, lags: int) -> float:
    """Ljung & Box (1978), eq. (2.1), term by term."""
    n, z = e.size, e - e.mean()
    power = sum(v * v for v in z)
    rho = [sum(z[t] * z[t - k] for t in range(k, n)) / power for k in range(1, lags + 1)]
    return n * (n + 2) * sum(r * r / (n - k) for k, r in enumerate(rho, start=1))


def ar1(phi: float, n: int, rng) -> np.ndarray:
    e = rng.standard_normal(n)
    for t in range(1, n):
        e[t] += phi * e[t - 1]
    return e


def test_the_ljung_box_statistic_is_its_formula_and_its_p_value_the_chi2_tail():
    e = ar1(0.3, 400, np.random.default_rng(1))
    q, p = ljung_box(e, 10)
    assert q == pytest.approx(direct_q(e, 10), rel=1e-12)
    assert p == pytest.approx(stats.chi2.sf(direct_q(e, 10), 10), rel=1e-9)


def test_on_white_noise_the_p_value_is_uniform():
    rng = np.random.default_rng(2)
    p = np.array([ljung_box(rng.standard_normal(1000), 20)[1] for _ in range(400)])
    assert stats.kstest(p, "uniform").pvalue > 1e-3
    assert abs(np.mean(p < 0.05) - 0.05) < 3 * np.sqrt(0.05 * 0.95 / 400)


def test_on_an_ar1_series_q_is_n_times_the_sum_of_its_squared_autocorrelations():
    """``ρ_k = φ^k``: ``Q ≈ n·Σ φ^{2k}``, 1667 for φ = 0.5 over 20 lags at n = 5000."""
    rng = np.random.default_rng(3)
    n, phi, lags = 5000, 0.5, 20
    expected = n * sum(phi ** (2 * k) for k in range(1, lags + 1))
    q = np.mean([ljung_box(ar1(phi, n, rng), lags)[0] for _ in range(10)])
    assert q == pytest.approx(expected, rel=0.1)
    assert ljung_box(ar1(phi, n, rng), lags)[1] < 1e-100


def residuals_of(smooth: float, white: float, n: int = 10000, seed: int = 4) -> dict:
    """σ-weighted residuals: a slow sine of amplitude ``smooth`` and white noise."""
    t = np.arange(n)
    e = smooth * np.sin(2 * np.pi * t / 2000) + white * np.random.default_rng(seed).standard_normal(n)
    return {"xj": e}


def verdict(e: dict):
    return judged({"xj": 1.0}, e, np.ones(e["xj"].size, bool), None, "", [])


def test_white_residuals_at_the_noise_are_adequate():
    quality = verdict(residuals_of(0.0, 1.0))
    assert quality.adequate and not quality.warnings and quality.converged
    assert quality.outputs["xj"].p_value > WHITENESS_LEVEL


def test_white_residuals_above_the_noise_fail_on_chi2_alone():
    quality = verdict(residuals_of(0.0, 1.3))
    assert not quality.adequate and len(quality.reasons) == 1
    assert quality.reasons[0].startswith("xj: χ²/N = 1.6") and f"> {ADEQUATE_CHI2:g}" in quality.reasons[0]


def test_a_model_error_larger_than_chi2_allows_fails_on_whiteness_where_the_noise_is_below_sigma():
    """Noise 0.6σ and a model error of power 0.72σ²: χ²/N = 1.08 passes, the error does not."""
    quality = verdict(residuals_of(1.2, 0.6))
    (reason,) = quality.reasons
    assert quality.outputs["xj"].chi2_per_point < ADEQUATE_CHI2
    assert quality.outputs["xj"].correlated == pytest.approx(0.72, rel=0.05)
    assert reason.startswith("xj: residuals correlated (Ljung–Box") and f"> {CORRELATED_LIMIT:g}σ²" in reason


def test_a_small_model_error_is_a_warning_not_a_failure():
    """A slow error of 0.045σ² under noise at σ: the test sees it (p ≈ 0), it hardly matters."""
    quality = verdict(residuals_of(0.3, 1.0))
    assert quality.adequate and quality.outputs["xj"].p_value < 1e-10
    (warning,) = quality.warnings
    assert warning.startswith("xj: residuals correlated") and "within 0.5σ²" in warning


# ------------------------------------------------------------------ on fits
@pytest.fixture(scope="module")
def noisy():
    return synthetic.record(TRUTH, noise=1.0, seed=3)


def fitted(measurement, method="local", parameters=PARAMETERS, **tables):
    return ehsa.identify(synthetic.fit_file(parameters, method, **tables), measurement=measurement)


def test_a_fit_of_the_right_model_on_a_noisy_record_is_adequate(noisy):
    found = fitted(noisy)
    quality = found.quality
    assert found.converged and quality.converged and quality.adequate and quality.reasons == []
    for name, q in quality.outputs.items():
        assert 0.85 < q.chi2_per_point < 1.15 and q.p_value > WHITENESS_LEVEL, name
        assert q.rms == pytest.approx(found.rms[name]) and q.held_out_chi2_per_point is None
    written = json.loads(found.to_json())["quality"]
    assert written["adequate"] is True and set(written["outputs"]) == {"xj", "p12"}
    assert "**Model adequate**" in found.report()


def test_a_wrong_mass_leaves_correlated_residuals_in_the_pressure(noisy):
    found = fitted(synthetic.record(HEAVY, noise=1.0, seed=3))
    reasons = found.quality.reasons
    assert found.converged and not found.quality.adequate
    assert any(r.startswith("p12: χ²/N = ") for r in reasons), reasons
    assert any(r.startswith("p12: residuals correlated (Ljung–Box") for r in reasons), reasons
    assert "**Model inadequate**" in found.report() and "- p12: residuals correlated" in found.report()


def test_where_the_sigma_overstate_the_noise_the_whiteness_test_still_sees_the_wrong_mass():
    """σ of p12 at 1.5 times its noise: χ²/N passes, the correlated part does not."""
    outputs = {**synthetic.SIGMA, "p12": 1.5 * synthetic.SIGMA["p12"]}
    found = fitted(synthetic.record(HEAVY, noise=1.0, seed=3), outputs=outputs)
    assert all(q.chi2_per_point < ADEQUATE_CHI2 for q in found.quality.outputs.values())
    assert [r.split(" (")[0] for r in found.quality.reasons] == ["p12: residuals correlated"]


def test_a_model_that_misses_what_the_held_out_window_holds_is_inadequate(noisy):
    """The model is not given the load (its 5 kN step at 105 ms): held out from 0.1 s,
    the fit follows the rest as at the truth and fails the window."""
    found = fitted(noisy, inputs={"command": "com"}, validation={"window": [0.1, 0.12]})
    held = noisy.t >= 0.1
    assert found.points == 2 * np.count_nonzero(~held)  # the window is not fitted
    assert found.converged and all(0.85 < q.chi2_per_point < 1.15 for q in found.quality.outputs.values())
    assert found.quality.outputs["p12"].held_out_chi2_per_point > 100
    assert not found.quality.adequate
    assert any(r.startswith("p12: held-out window 0.1–0.12 s: χ²/N = ") for r in found.quality.reasons)


def write_record(path: Path, truth: dict, seed: int) -> Path:
    record = synthetic.record(truth, noise=1.0, seed=seed)
    pacsv.write_csv(pa.table({"t": record.t, **record.channels}), path)
    return path


@pytest.mark.parametrize("truth, adequate", [(TRUTH, True), (HEAVY, False)])
def test_a_held_out_record_judges_the_fitted_model(noisy, tmp_path, truth, adequate):
    other = write_record(tmp_path / "other.csv", truth, seed=4)
    found = fitted(noisy, validation={"record": str(other)})
    p12 = found.quality.outputs["p12"]
    assert found.quality.adequate is adequate, found.quality.reasons
    if adequate:
        assert 0.85 < p12.held_out_chi2_per_point < 1.15
    else:
        assert p12.chi2_per_point < ADEQUATE_CHI2 < p12.held_out_chi2_per_point
        assert any(r.startswith(f"p12: held-out record {other}: χ²/N") for r in found.quality.reasons)


def test_a_fit_ended_by_its_budget_is_not_converged(noisy):
    start = {key: {**b, "start": 0.9 * TRUTH[key]} for key, b in PARAMETERS.items()}
    found = fitted(noisy, parameters=start, optimizer={"method": "local", "max_evaluations": 11})
    assert not found.converged and not found.quality.converged and not found.quality.adequate
    reason = found.quality.reasons[0]
    assert (
        reason.startswith("the fit did not converge (") and "stopped: evaluation budget of 11 runs" in reason
    )


@pytest.mark.parametrize(
    "validation, message",
    [
        (
            {"window": [0.07, 0.04]},
            "validation.window = [0.07, 0.04]: must be two finite times [s], t0 below t1",
        ),
        ({"window": [0.04]}, "validation.window"),
        ({}, "validation: give one of window = [t0, t1] or record = FILE"),
        ({"window": [0.0, 0.1], "record": "x.csv"}, "validation: give one of window"),
        (
            {"window": [0.1, 0.2]},
            "validation.window = [0.1, 0.2]: must lie within the record's span [0, 0.12] s",
        ),
        (
            {"window": [0.04955, 0.05045]},
            "validation.window = [0.04955, 0.05045]: holds 9 of the record's 1201 samples; it must hold and leave 20",
        ),
        ({"record": "nowhere.csv"}, "validation.record = 'nowhere.csv': measurement "),
    ],
)
def test_a_bad_validation_is_one_line_naming_it(noisy, validation, message):
    with pytest.raises(ehsa.ScenarioError) as error:
        fitted(noisy, validation=validation)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_a_held_out_record_without_the_outputs_is_one_line(noisy, tmp_path):
    record = synthetic.record(TRUTH)
    pacsv.write_csv(
        pa.table({"t": record.t, "com": record["com"], "fr": record["fr"]}), tmp_path / "bare.csv"
    )
    with pytest.raises(ehsa.ScenarioError) as error:
        fitted(noisy, validation={"record": str(tmp_path / "bare.csv")})
    said = str(error.value)
    assert (
        said.startswith(f"validation.record = '{tmp_path / 'bare.csv'}': measurement ") and "xj, p12" in said
    )


def test_the_cli_prints_the_verdict_and_writes_it(tmp_path):
    write_record(tmp_path / "record.csv", TRUTH, seed=3)
    (tmp_path / "fit.toml").write_text(
        'scenario = "pcomg2"\nmeasurement = "record.csv"\n[inputs]\ncommand = "com"\n'
        "[outputs]\nxj = 2e-7\np12 = 5e4\n[parameters]\n"
        '"servovalve.torque_motor_gain" = { min = 20.0, max = 80.0, start = 50.0 }\n'
        '[optimizer]\nmethod = "local"\n[validation]\nwindow = [0.1, 0.12]\n'
    )
    out = tmp_path / "out"
    done = subprocess.run(
        [str(EHSA), "identify", str(tmp_path / "fit.toml"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert "held-out χ²/N" in done.stdout and "model inadequate" in done.stdout
    assert "  p12: held-out window 0.1–0.12 s: χ²/N = " in done.stdout
    written = json.loads((out / "fit.json").read_text())["quality"]
    assert written["adequate"] is False and written["held_out"] == "held-out window 0.1–0.12 s"
    assert written["outputs"]["p12"]["held_out_chi2_per_point"] > 100
    assert "| held-out window 0.1–0.12 s: χ²/N | RMS |" in (out / "report.md").read_text()


def test_a_joint_fit_is_judged_over_both_records_and_on_a_held_out_third(tmp_path):
    """Two records of the unit fitted together, a third held out: each output's χ²/N is
    over both records' samples and the whiteness test joins them with a gap (no pair
    across them: the first record's end and the second's start are not neighbours)."""
    first, second, third = (write_record(tmp_path / f"{k}.csv", TRUTH, seed=k) for k in (5, 6, 7))
    spec = synthetic.fit_file(PARAMETERS, "local", validation={"record": str(third)})
    found = ehsa.identify(spec, measurement=[first, second])
    quality = found.quality
    assert len(found.records) == 2 and quality.adequate, quality.reasons
    for name, q in quality.outputs.items():
        pooled = np.mean([((r.output(name) - r.record.measurement[name]) / synthetic.SIGMA[name]) ** 2
                          for r in found.records])  # fmt: skip
        assert q.chi2_per_point == pytest.approx(pooled) and 0.85 < q.held_out_chi2_per_point < 1.15


def test_a_window_of_a_joint_fit_is_refused_in_one_line(tmp_path):
    records = [write_record(tmp_path / f"{k}.csv", TRUTH, seed=k) for k in (5, 6)]
    with pytest.raises(ehsa.ScenarioError) as error:
        ehsa.identify(
            synthetic.fit_file(PARAMETERS, "local", validation={"window": [0.1, 0.12]}), measurement=records
        )
    assert str(error.value) == (
        "validation.window = [0.1, 0.12]: a window holds out part of one record, and this fit has 2; "
        "hold one of them out instead (validation.record)"
    )
