"""Several records of one unit fitted together (ehsa.health.joint): two test profiles of
one servo (tests/synthetic.py's steps and ramp under a load step, and a sine without
load), read by sensors with other offsets in each; the parameters shared, each record's
offsets its own."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ehsa
from tests import synthetic

EHSA = Path(sys.executable).with_name("ehsa")

TRUTH = {"friction.dynamic_force": 1500.0}
#: Each record's sensor offsets [m], [Pa]: the sensors were zeroed again between the tests.
OFFSETS = ({"xj": 3e-6, "p12": -2e5}, {"xj": -2e-6, "p12": 1e5})
PROFILES = (("step", synthetic.profile_table), ("sine", synthetic.sine_table))

PARAMETERS = {
    "friction.dynamic_force": {"min": 1000.0, "max": 1900.0, "start": 1300.0},
    "servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0, "start": 45.0},
    # the current saturates in the steps (a 1.5 mm error asks 22 mA), never in the sine (5.6 mA)
    "controller.current_limit": {"min": 0.005, "max": 0.02, "start": 0.012},
    "offsets.xj": {"min": -1e-5, "max": 1e-5},
    "offsets.p12": {"min": -1e6, "max": 1e6},
}
SHARED = {
    "friction.dynamic_force": 1500.0,
    "servovalve.torque_motor_gain": 50.0,
    "controller.current_limit": 0.01,
}


def records(truth: dict, seed: int = 4) -> list[ehsa.Measurement]:
    """The unit's two records (named ``step`` and ``sine``), with noise and offsets."""
    found = []
    for k, (name, tables) in enumerate(PROFILES):
        record = synthetic.record(truth, noise=1.0, seed=seed + k, tables=tables)
        for channel, offset in OFFSETS[k].items():
            record.channels[channel] = record.channels[channel] + offset
        found.append(dataclasses.replace(record, path=name))
    return found


@pytest.fixture(scope="module")
def fits():
    """The fits of each record alone and of both together (the local method)."""
    step, sine = records(TRUTH)
    spec = synthetic.fit_file(PARAMETERS, "local")
    return {
        "step": ehsa.identify(spec, measurement=step),
        "sine": ehsa.identify(spec, measurement=sine),
        "joint": ehsa.identify(spec, measurement=[step, sine]),
    }


def test_the_joint_fit_finds_the_shared_parameters_and_each_records_offsets(fits):
    joint = fits["joint"]
    assert joint.converged and joint.chi2_per_point == pytest.approx(1.0, abs=0.1)
    assert list(joint.parameters) == [
        *SHARED, "offsets.xj@1", "offsets.xj@2", "offsets.p12@1", "offsets.p12@2"
    ]  # fmt: skip
    truth = dict(SHARED)
    for k, offsets in enumerate(OFFSETS, 1):
        truth.update({f"offsets.{name}@{k}": value for name, value in offsets.items()})
    for key, value in truth.items():
        estimate = joint.parameters[key]
        assert estimate.identifiable and estimate.ci95[0] <= value <= estimate.ci95[1], key
    # each record's residuals are its noise, and the pooled RMS is theirs
    for record in joint.records:
        for name, sigma in synthetic.SIGMA.items():
            assert record.rms[name] == pytest.approx(sigma, rel=0.1)
    sizes = [r.record.measurement.t.size for r in joint.records]
    pooled = np.sqrt(sum(n * r.rms["xj"] ** 2 for n, r in zip(sizes, joint.records)) / sum(sizes))
    assert joint.rms["xj"] == pytest.approx(pooled)
    assert joint.points == sum(sizes) * len(synthetic.SIGMA)
    # each record's fitted output is its sensor's reading: its run plus its own offset
    second = joint.records[1]
    model = second.record.sampled(second.result, ["p12"])["p12"]
    assert second.output("p12") - model == pytest.approx(joint.parameters["offsets.p12@2"].value)


def test_information_adds_over_the_records(fits):
    """Both records inform the friction and the gain: the joint interval is narrower
    than either record's alone."""
    for key in ("friction.dynamic_force", "servovalve.torque_motor_gain"):
        joint = fits["joint"].parameters[key].std
        assert joint < fits["step"].parameters[key].std and joint < fits["sine"].parameters[key].std, key


def test_a_parameter_one_record_excites_is_identifiable_jointly(fits):
    """The sine never saturates the current: alone it cannot say where the limit is;
    with the steps beside it, the limit is found within its interval."""
    key = "controller.current_limit"
    alone = fits["sine"].parameters[key]
    assert not alone.identifiable and "the outputs do not depend on it" in alone.reason
    joint = fits["joint"].parameters[key]
    assert joint.identifiable and joint.ci95[0] <= SHARED[key] <= joint.ci95[1]


def test_a_diagnosis_over_two_records_names_the_fault():
    faults = {"degradation.torque_motor_loss": {"min": 0.0, "max": 0.5, "above": 0.1}}
    spec = synthetic.fit_file(
        {"offsets.xj": PARAMETERS["offsets.xj"], "offsets.p12": PARAMETERS["offsets.p12"]}, "local"
    )
    found = ehsa.diagnose(
        {**spec, "faults": faults}, measurement=records({"degradation.torque_motor_loss": 0.2})
    )
    assert found.verdict == "fault", found.explanation
    (fault,) = found.faults
    assert fault["ci95"][0] <= 0.2 <= fault["ci95"][1]
    candidate = found.models[1].fit
    for k, offsets in enumerate(OFFSETS, 1):
        estimate = candidate.parameters[f"offsets.xj@{k}"]
        assert estimate.ci95[0] <= offsets["xj"] <= estimate.ci95[1]
    # without the loss, the healthy model cannot follow the records
    assert found.models[0].chi2_per_point > 10
    written = json.loads(found.to_json())
    assert written["measurement"]["path"] == "step + sine"
    assert [r["path"] for r in written["records"]] == ["step", "sine"]


def test_the_command_line_fits_the_records_a_fit_file_lists(tmp_path):
    for name, record in zip(("step.csv", "sine.csv"), records(TRUTH)):
        table = np.column_stack([record.t] + [record[c] for c in ("com", "fr", "xj", "p12")])
        np.savetxt(tmp_path / name, table, delimiter=",", header="t,com,fr,xj,p12", comments="")
    (tmp_path / "fit.toml").write_text(
        """scenario = "pcomg2"
measurement = ["step.csv", "sine.csv"]
inputs = { command = "com", load = "fr" }
outputs = { xj = 2e-7, p12 = 5e4 }
optimizer = { method = "local" }
[parameters]
"friction.dynamic_force" = { min = 1000.0, max = 1900.0, start = 1300.0 }
"offsets.xj" = { min = -1e-5, max = 1e-5 }
""",
        encoding="utf-8",
    )
    done = subprocess.run(
        [str(EHSA), "identify", str(tmp_path / "fit.toml"), "--out", str(tmp_path / "out")],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"record 2 ({tmp_path / 'sine.csv'}): RMS error xj " in done.stdout
    written = json.loads((tmp_path / "out" / "fit.json").read_text())
    listed = [(r["path"], r["sha256"]) for r in written["records"]]
    assert listed == [
        (str(tmp_path / name), ehsa.read_measurement(tmp_path / name).digest)
        for name in ("step.csv", "sine.csv")
    ]
    for k, offsets in enumerate(OFFSETS, 1):
        ci95 = written["parameters"][f"offsets.xj@{k}"]["ci95"]
        assert ci95[0] <= offsets["xj"] <= ci95[1]
    # the folder is this fit's: the records, read again, are the ones it claims
    fit = ehsa.load_fit(tmp_path / "fit.toml")
    assert written["measurement"]["sha256"] == fit.read().digest


@pytest.mark.parametrize(
    "measurement, message",
    [
        ([], r"^measurement = \[\]: name a record, or a list of records of one unit$"),
        (["step.csv", "step.csv"], r"^measurement: 'step\.csv' is listed twice; list each record once$"),
    ],
)
def test_a_list_of_records_is_not_empty_nor_repeated(measurement, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_fit({**synthetic.fit_file(PARAMETERS, "local"), "measurement": measurement})


def test_an_offset_is_given_once_for_every_record():
    spec = synthetic.fit_file({"offsets.xj@2": {"min": -1e-5, "max": 1e-5}}, "local")
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"^parameters\.offsets\.xj@2: give offsets\.xj once; with several records each record's "
        r"offset is fitted as offsets\.xj@k$",
    ):
        ehsa.load_fit({**spec, "measurement": ["step.csv", "sine.csv"]})


def test_each_record_is_new_and_has_every_output():
    step, sine = records(TRUTH)
    spec = synthetic.fit_file(PARAMETERS, "local")
    again = dataclasses.replace(step, path="again")
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"^measurement: 'again' is the same record as 'step' \(equal content\); list each record once$",
    ):
        ehsa.identify(spec, measurement=[step, again])
    lacking = dataclasses.replace(sine, channels={k: v for k, v in sine.channels.items() if k != "p12"})
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"^measurement 'sine': comparing the outputs needs the channel p12, which it does not have \(it has com, fr, xj;",
    ):
        ehsa.identify(spec, measurement=[step, lacking])


def test_a_fleet_refuses_a_fit_file_of_several_records():
    spec = {**synthetic.fit_file(PARAMETERS, "local"), "measurement": ["step.csv", "sine.csv"]}
    with pytest.raises(
        ehsa.ScenarioError, match=r"^measurement: a list of 2 records, fitted together; a fleet fits each"
    ):
        ehsa.fleet(spec, ["step.csv"])
