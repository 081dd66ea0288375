"""Diagnosis as a product: on records of known faults (and of faults outside the list)
the verdict is the right one of healthy, fault, ambiguous, unknown and inconclusive, a
found fault's interval holds its truth, and the files and messages keep the contract."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pytest

import ehsa
from tests import synthetic

EHSA = Path(sys.executable).with_name("ehsa")

#: Candidates the profile's record shows (its rests are short: the static friction and
#: the viscous coefficient it hardly shows, see the inconclusive test).
FAULTS = {
    "degradation.torque_motor_loss": {"min": 0.0, "max": 0.5, "above": 0.1},
    "degradation.dynamic_friction_growth": {"min": -0.3, "max": 0.4, "above": 0.1},
    "degradation.spool_slowdown": {"min": 0.0, "max": 2.0, "above": 0.3},
}


def diagnosis_file(faults: dict | None = None, **tables) -> dict:
    spec = synthetic.fit_file({}, "local")
    spec.pop("parameters")
    return {**spec, "faults": faults or FAULTS, **tables}


def diagnosed(truth: dict, faults: dict | None = None, seed: int = 2, **tables) -> ehsa.Diagnosis:
    return ehsa.diagnose(
        diagnosis_file(faults, **tables), measurement=synthetic.record(truth, noise=1.0, seed=seed)
    )


def test_a_healthy_record_is_healthy():
    found = diagnosed({})
    assert found.verdict == "healthy" and not found.faults and found.adequate
    assert all(found.statistics[m.name] < found.quantiles[m.name] for m in found.models[1:])


@pytest.mark.parametrize(
    "key, value",
    [
        ("degradation.torque_motor_loss", 0.2),
        ("degradation.dynamic_friction_growth", 0.2),
        ("degradation.spool_slowdown", 0.6),
    ],
)
def test_a_fault_at_twice_its_limit_is_named_and_its_interval_holds_it(key, value):
    found = diagnosed({key: value})
    assert found.verdict == "fault", found.explanation
    (fault,) = found.faults
    assert fault["key"] == key and fault["ci95"][0] <= value <= fault["ci95"][1]
    assert fault["probability"] > 0.95 and found.adequate


def test_faults_that_act_alike_on_what_was_measured_are_ambiguous_and_the_spool_would_tell():
    """A weaker torque motor and a lower flow gain both scale the flow per ampere:
    without the spool's position the record cannot tell them apart."""
    faults = {**FAULTS, "degradation.flow_gain_loss": {"min": 0.0, "max": 0.5, "above": 0.1}}
    found = diagnosed({"degradation.torque_motor_loss": 0.2}, faults)
    assert found.verdict == "ambiguous" and not found.faults
    assert found.ambiguous == [["degradation.flow_gain_loss", "degradation.torque_motor_loss"]]
    assert found.separating.startswith("a record of xs [m] would separate them")


@pytest.mark.parametrize(
    "truth", [{"degradation.piston_leakage": 3e-12}, {"degradation.spool_leakage": 3e-13}]
)
def test_a_fault_outside_the_list_is_unknown(truth):
    found = diagnosed(truth, {k: v for k, v in FAULTS.items() if k != "degradation.spool_slowdown"})
    assert found.verdict == "unknown" and not found.faults and not found.adequate
    assert "residuals are largest in" in found.explanation


def test_a_fault_the_record_hardly_shows_is_inconclusive():
    """The profile's holds are short and its loads small: the static friction's 95 %
    interval spans its limit on a healthy record; the diagnosis says it cannot tell."""
    faults = {"degradation.static_friction_growth": {"min": -0.3, "max": 1.0, "above": 0.2}}
    found = diagnosed({}, faults)
    assert found.verdict == "inconclusive" and "degradation.static_friction_growth" in found.explanation


def test_the_command_writes_the_verdict_and_keeps_its_folder(tmp_path):
    record = synthetic.record({"degradation.dynamic_friction_growth": 0.3}, noise=1.0, seed=2)
    pacsv.write_csv(pa.table({"t": record.t, **record.channels}), tmp_path / "rec.csv")
    spec = diagnosis_file(measurement="rec.csv")
    lines = [f'scenario = "{spec["scenario"]}"', 'measurement = "rec.csv"', "[inputs]", 'command = "com"',
             'load = "fr"', "[outputs]", "xj = 2e-7", "p12 = 5e4", "[faults]"]  # fmt: skip
    lines += [
        f'"{k}" = {{ min = {v["min"]}, max = {v["max"]}, above = {v["above"]} }}' for k, v in FAULTS.items()
    ]
    (tmp_path / "diag.toml").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    done = subprocess.run(
        [EHSA, "diagnose", tmp_path / "diag.toml", "--out", out], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("verdict: fault: degradation.dynamic_friction_growth explains the record")
    found = json.loads((out / "diagnosis.json").read_text())
    assert found["verdict"] == "fault" and found["ambiguous"] == [] and found["adequate"] is True
    (fault,) = found["faults"]
    assert (
        set(fault) == {"key", "value", "ci95", "probability"} and fault["ci95"][0] <= 0.3 <= fault["ci95"][1]
    )
    assert set(found["quality"]) == {"xj", "p12"} and (out / "report.md").read_text().startswith(
        "# Diagnosis"
    )
    assert (out / "diagnosis.png").stat().st_size > 0
    other = subprocess.run(
        [EHSA, "diagnose", tmp_path / "diag.toml", "--out", out, "--set", "outputs.xj=3e-7"],
        capture_output=True,
        text=True,
    )
    assert other.returncode == 2 and other.stderr.count("\n") == 1
    assert "holds another diagnosis's results" in other.stderr


def test_a_model_stopped_by_its_budget_is_never_the_verdicts():
    """Each model's fit has ``[optimizer] max_evaluations`` runs (3000 unless said): a
    model stopped by them is not converged, so not adequate, and no fault is called on
    it, however much it lowers χ²."""
    assert ehsa.load_diagnosis(diagnosis_file()).spec.optimizer.max_evaluations == 3000
    found = diagnosed(
        {"degradation.torque_motor_loss": 0.2}, optimizer={"method": "local", "max_evaluations": 12}
    )
    assert found.verdict not in ("fault", "healthy") and not found.faults
    for model in found.models[1:]:  # the candidates (the healthy model has nothing to fit here)
        assert not model.fit.converged and not model.adequate
        assert any("budget" in reason for reason in model.reasons), model.reasons


@pytest.mark.parametrize(
    "edit, message",
    [
        ({"faults": {}}, r"^faults = \{\}: Dictionary should have at least 1 item"),
        ({"faults": {"degradation.rust": {"min": 0.0, "max": 1.0, "above": 0.1}}}, r"degradation\.rust: unknown key"),
        (
            {"faults": {"degradation.torque_motor_loss": {"min": 0.0, "max": 0.5, "above": 0.1, "below": 0.2}}},
            r"give one of above = LIMIT or below = LIMIT",
        ),
        (
            {"faults": {"degradation.torque_motor_loss": {"min": 0.0, "max": 0.5, "above": 0.9}}},
            r"the limit 0\.9 must lie within \[0\.0, 0\.5\]",
        ),
        ({"faults": {"offsets.xj": {"min": -1.0, "max": 1.0, "above": 0.5}}}, r"a sensor's offset is a nuisance, never a fault"),
        ({"thresholds": {"degradation.torque_motor_loss": 0.1}}, r"^thresholds: a diagnosis file gives its limits in \[faults\]$"),
        ({"optimizer": {"method": "global"}}, r"^optimizer\.method = 'global': Input should be 'local'$"),
        ({"optimizer": {"max_evaluations": 2}}, r"^optimizer\.max_evaluations = 2: a local fit of 1 parameter needs at least 7 runs"),
        (
            {"optimizer": {"max_evaluations": 8}, "diagnosis": {"pairs": True}},
            r"^optimizer\.max_evaluations = 8: a local fit of 2 parameters needs at least 11 runs",
        ),
    ],
)  # fmt: skip
def test_a_bad_diagnosis_file_is_one_line(edit, message):
    with pytest.raises(ehsa.ScenarioError, match=message) as caught:
        ehsa.load_diagnosis({**diagnosis_file(), **edit})
    assert "\n" not in str(caught.value)


def test_a_fleet_of_records_gets_a_diagnosis_row_each(tmp_path):
    import pyarrow.parquet as pq

    truths = {"healthy.csv": {}, "worn.csv": {"degradation.dynamic_friction_growth": 0.3}}
    for name, truth in truths.items():
        record = synthetic.record(truth, noise=1.0, seed=2)
        pacsv.write_csv(pa.table({"t": record.t, **record.channels}), tmp_path / name)
    plan = ehsa.fleet(diagnosis_file(), str(tmp_path / "*.csv"), diagnose=True)
    rows = {
        Path(r["file"]).name: r
        for r in pq.read_table(ehsa.identify_fleet(plan, tmp_path / "out", 1)).to_pylist()
    }
    assert rows["healthy.csv"]["verdict"] == "healthy" and rows["healthy.csv"]["faults"] == ""
    worn = rows["worn.csv"]
    assert worn["verdict"] == "fault" and worn["faults"] == "degradation.dynamic_friction_growth"
    assert worn["degradation.dynamic_friction_growth.value"] == pytest.approx(0.3, abs=0.01)
    assert worn["degradation.dynamic_friction_growth.probability"] > 0.95


INDEPENDENT_SIGMA = {"xj": 2e-7, "p12": 5e4}


def independent_record(seed: int, bias: dict | None = None, **change):
    """A record of the independent simulator's servo (``tests/independent_servo.py``)
    under steps of both signs, a ramp and a load step, at 10 kHz with the stated noise."""
    from tests import independent_servo as independent

    command = independent.PiecewiseLinear(
        (0.0, 0.01, 0.01, 0.04, 0.04, 0.07, 0.07, 0.10, 0.16),
        (0, 0, 6e-4, 6e-4, -4e-4, -4e-4, 2e-4, 2e-4, 8e-4),
    )
    load = independent.PiecewiseLinear((0.0, 0.2, 0.2), (0.0, 0.0, 5e3))
    parameters = independent.ServoParameters(**change)
    return independent.record(
        independent.simulate(parameters, command, load, duration=0.25),
        noise=INDEPENDENT_SIGMA, seed=seed, bias=bias,
    )  # fmt: skip


def independent_diagnosis(faults: dict, parameters: dict | None = None) -> ehsa.Fit:
    """ehsa's second-order method at 2 µs on the independent simulator's servo."""
    from tests import independent_servo as independent

    return ehsa.load_diagnosis(
        {
            "scenario": "pcomg2",
            "overrides": {**independent.EHSA_OPTIONS, "solver.method": "trapezoidal", "solver.dt": 2e-6},
            "inputs": {"command": "com", "load": "fr"},
            "outputs": INDEPENDENT_SIGMA,
            "parameters": parameters or {},
            "faults": faults,
        }
    )


def test_a_candidates_fit_never_ends_above_its_start_nor_the_healthy_model():
    """A candidate contains the healthy model and starts from its fitted nuisances; least
    squares only descends, so its fit ends at or below the χ² of the scan's best value it
    starts from and of the healthy model, even where the record's short leading parts
    pull a nuisance away (on another simulator's record of a torque-motor loss with
    offset sensors, a leakage candidate's fit had ended at 3.6 times its start's χ²,
    after thousands of runs)."""
    from ehsa.health import diagnosis
    from ehsa.health.joint import objective_on
    from ehsa.health.quality import held_out

    record = independent_record(200, bias={"xj": 3e-6, "p12": 2e5}, torque_motor_loss=0.2)
    fit = independent_diagnosis(
        {"degradation.piston_leakage": {"min": 0.0, "max": 2e-11, "above": 2e-12}},
        {"offsets.xj": {"min": -1e-5, "max": 1e-5}, "offsets.p12": {"min": -1e6, "max": 1e6}},
    )
    healthy = diagnosis._healthy(fit, record)
    model = diagnosis._candidate(fit, record, ("degradation.piston_leakage",), healthy)
    started = model.fit.fit
    objective = objective_on(started, record, 10**9, held_out(started, record).kept)
    (start_cost,) = objective.costs(np.clip(started.start, started.lower, started.upper)[None, :])
    assert model.cost <= start_cost * (1 + 1e-12), (model.cost, start_cost)
    assert model.cost <= healthy.cost * (1 + 1e-12), (model.cost, healthy.cost)


def test_candidates_that_absorb_a_slight_model_error_within_their_limits_are_healthy():
    """On a healthy record of another simulator, the friction and spool candidates each
    lower χ² significantly (by 8–10.5 against the 1 % quantile 6.6) by absorbing the
    small difference between the two tools, at values a millionth of their limits:
    several explain the record equally, none beyond its limit, so the unit is healthy,
    not ambiguous between faults it does not have."""
    faults = {
        "degradation.static_friction_growth": {"min": -0.3, "max": 1.0, "above": 0.2},
        "degradation.dynamic_friction_growth": {"min": -0.3, "max": 0.5, "above": 0.1},
        "degradation.viscous_growth": {"min": -0.5, "max": 3.0, "above": 0.5},
    }
    found = ehsa.diagnose(independent_diagnosis(faults), measurement=independent_record(114))
    significant = [m for m in found.models[1:] if found.statistics[m.name] > found.quantiles[m.name]]
    assert len(significant) >= 2, found.statistics
    assert found.verdict == "healthy" and not found.faults and not found.ambiguous, found.explanation
    assert "slight drift" in found.explanation and "within its limit" in found.explanation


def test_least_squares_stops_where_its_progress_is_insignificant_and_loses_nothing(monkeypatch):
    """A candidate that cannot follow the record (a torque-motor loss, on a record of a
    dynamic friction growth by a 30 % heavier jack whose mass is fitted as a nuisance)
    crawls down a narrow valley: least squares stops once ten trial steps have lowered
    χ² by less than a hundredth of the noise scale, and ends where it would have, on
    fewer runs."""
    from ehsa.health import diagnosis, optimizers

    record = independent_record(203, mass=13.0, dynamic_friction_growth=0.2)
    fit = independent_diagnosis(
        {"degradation.torque_motor_loss": {"min": 0.0, "max": 0.5, "above": 0.1}},
        {"actuator.mass": {"min": 5.0, "max": 20.0}},
    )
    healthy = diagnosis._healthy(fit, record)
    stopped = diagnosis._candidate(fit, record, ("degradation.torque_motor_loss",), healthy)
    monkeypatch.setattr(optimizers, "STALL_STEPS", 10**9)
    crawled = diagnosis._candidate(fit, record, ("degradation.torque_motor_loss",), healthy)
    scale = crawled.chi2_per_point
    assert stopped.cost <= crawled.cost + optimizers.STALL_CHI2 * scale, (stopped.cost, crawled.cost)
    assert stopped.fit.evaluations < 0.8 * crawled.fit.evaluations, (
        stopped.fit.evaluations,
        crawled.fit.evaluations,
    )
