"""Identification says no more than it knows: a fit stopped by its budget is not
converged, the budget bounds every run, a verdict is given only on an identifiable
estimate, fit.json is valid JSON for a parameter the outputs ignore, a loaded fit reads
its own record, one identification at a time writes a folder, and a fit with no finite
cost says why (issue 21)."""

import json
import re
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
TRUTH = {
    "friction.dynamic_force": 1400.0,
    "servovalve.torque_motor_gain": 50.0,
    "actuator.viscous_coefficient": 1000.0,
}
BOUNDS = {
    "friction.dynamic_force": {"min": 300.0, "max": 1990.0},
    "servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0},
    "actuator.viscous_coefficient": {"min": 200.0, "max": 5000.0},
}
GAIN = {"servovalve.torque_motor_gain": {"min": 20.0, "max": 80.0, "start": 45.0}}
#: The speed-loop gain acts only with controller.kind = "p-speed": the outputs ignore it.
BLIND = {"controller.speed_gain": {"min": 0.0, "max": 0.1, "start": 0.02}}


@pytest.fixture(scope="module")
def noisy():
    return synthetic.record(TRUTH, noise=1.0, seed=5)


def global_fit(budget: int, **tables) -> dict:
    return synthetic.fit_file(
        BOUNDS, optimizer={"method": "global", "seed": 1, "max_evaluations": budget}, **tables
    )


def write_record(path: Path, truth: dict, seed: int) -> Path:
    record = synthetic.record(truth, noise=1.0, seed=seed)
    pacsv.write_csv(pa.table({"t": record.t, **record.channels}), path)
    return path


def fit_toml(parameters: str, thresholds: str = "") -> str:
    return (
        'scenario = "pcomg2"\nmeasurement = "record.csv"\n'
        '[inputs]\ncommand = "com"\nload = "fr"\n[outputs]\nxj = 2e-7\np12 = 5e4\n'
        f'[parameters]\n{parameters}\n[optimizer]\nmethod = "local"\n'
        + (f"[thresholds]\n{thresholds}\n" if thresholds else "")
    )


def strict_json(text: str):
    """JSON as a strict reader takes it: Infinity and NaN are not numbers."""

    def refuse(token):
        raise ValueError(f"{token} is not JSON")

    return json.loads(text, parse_constant=refuse)


# ------------------------------------------------------- item 2: the budget
def test_a_global_fit_stopped_by_its_budget_is_not_converged_nor_identifiable(noisy):
    """150 runs: a few generations of differential evolution, its population still
    spread over the bounds. Its polished estimate may be close, but nothing proves it
    is the minimum: not converged, and no parameter reported as identifiable."""
    found = ehsa.identify(
        global_fit(150, thresholds={"servovalve.torque_motor_gain": {"below": 45.0}}), measurement=noisy
    )
    assert not found.converged
    assert "stopped: evaluation budget of 150 runs spent after " in found.stopped
    assert "of differential evolution, the population still spanning" in found.stopped
    assert found.stopped in found.message
    for key, e in found.parameters.items():
        assert not e.identifiable and e.reason.startswith("the fit did not converge"), key
    assert found.diagnosis["servovalve.torque_motor_gain"]["verdict"] == "inconclusive"
    assert (
        "**Not converged**: grown over " in found.report()
        and "stopped: evaluation budget of 150 runs spent" in found.report()
    )
    assert found.evaluations <= 150


@pytest.mark.parametrize(
    ("method", "budget"), [("global", 56), ("global", 101), ("local", 15), ("local", 25)]
)
def test_max_evaluations_bounds_every_run_of_the_fit(noisy, monkeypatch, method, budget):
    """The runs the batch core is given, counted where they are made: never more than
    the budget, the final Jacobian and the reported runs included."""
    import ehsa.simulation as simulation

    made = []
    original = simulation.simulate_many

    def counting(scenarios, *args, **kwargs):
        made.append(len(scenarios))
        return original(scenarios, *args, **kwargs)

    monkeypatch.setattr(simulation, "simulate_many", counting)
    start = {key: {**b, "start": 1.05 * TRUTH[key]} for key, b in BOUNDS.items()}
    fit = synthetic.fit_file(start, optimizer={"method": method, "seed": 1, "max_evaluations": budget})
    found = ehsa.identify(fit, measurement=noisy)
    assert sum(made) <= budget and found.evaluations == sum(made)
    assert not found.converged and "stopped: evaluation budget" in found.message


@pytest.mark.parametrize(
    ("method", "budget", "needed"),
    [("global", 1, 56), ("global", 55, 56), ("local", 14, 15)],
)
def test_a_budget_below_one_step_is_refused_in_one_line(method, budget, needed):
    """Three parameters: a generation of 24 candidates (and the first population), or a
    run and a Jacobian of 6; then the final Jacobian's 6 and the 2 reported runs."""
    fit = synthetic.fit_file(BOUNDS, method, optimizer={"method": method, "max_evaluations": budget})
    with pytest.raises(ehsa.ScenarioError) as refused:
        ehsa.load_fit(fit)
    assert str(refused.value).startswith(
        f"optimizer.max_evaluations = {budget}: a {method} fit of 3 parameters needs at least {needed} runs"
    )
    assert "\n" not in str(refused.value)


# ------------------------------------------ item 3: a loaded fit's own record
def test_a_loaded_fit_with_overrides_reads_the_record_beside_its_file(tmp_path, monkeypatch):
    """The fit file's record (gain 50) and another of the same name in the working
    folder (gain 40): overrides on a loaded fit keep its folder."""
    mine, elsewhere = tmp_path / "mine", tmp_path / "elsewhere"
    mine.mkdir()
    elsewhere.mkdir()
    write_record(mine / "record.csv", {"servovalve.torque_motor_gain": 50.0}, seed=1)
    write_record(elsewhere / "record.csv", {"servovalve.torque_motor_gain": 40.0}, seed=2)
    (mine / "fit.toml").write_text(fit_toml('"servovalve.torque_motor_gain" = { min = 20.0, max = 80.0 }'))
    monkeypatch.chdir(elsewhere)
    fit = ehsa.load_fit(mine / "fit.toml")
    found = ehsa.identify(fit, {"parameters.servovalve.torque_motor_gain.start": 45.0})
    assert Path(found.record.measurement.path).resolve() == (mine / "record.csv").resolve()
    assert found.parameters["servovalve.torque_motor_gain"].value == pytest.approx(50.0, rel=1e-3)
    assert found.fit.folder == mine.resolve()


# ------------------------------------------------ item 7: verdicts to trust
def test_the_cli_gives_no_verdict_on_a_parameter_that_is_not_identifiable(tmp_path):
    """A threshold on the speed-loop gain, which the record does not see (its estimate
    stays at its start, beyond the limit): inconclusive, with the reason, never FAULT;
    the torque-motor gain, identified at 50, is healthy against a lower limit of 45."""
    write_record(tmp_path / "record.csv", {}, seed=3)
    (tmp_path / "fit.toml").write_text(
        fit_toml(
            '"servovalve.torque_motor_gain" = { min = 20.0, max = 80.0, start = 45.0 }\n'
            '"controller.speed_gain" = { min = 0.0, max = 0.1, start = 0.02 }',
            '"controller.speed_gain" = 0.01\n"servovalve.torque_motor_gain" = { below = 45.0 }',
        )
    )
    out = tmp_path / "out"
    done = subprocess.run(
        [str(EHSA), "identify", str(tmp_path / "fit.toml"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert "FAULT" not in done.stdout
    assert (
        "controller.speed_gain: inconclusive (above 0.01: not identifiable: the outputs do not depend on it)"
        in done.stdout
    )
    assert "servovalve.torque_motor_gain: healthy (below 45: probability 0.000)" in done.stdout
    written = strict_json((out / "fit.json").read_text())
    blind = written["diagnosis"]["controller.speed_gain"]
    assert blind["verdict"] == "inconclusive" and blind["exceeded"]  # beyond, but not to be trusted
    assert written["diagnosis"]["servovalve.torque_motor_gain"]["verdict"] == "healthy"
    assert (
        "| inconclusive: not identifiable: the outputs do not depend on it |"
        in (out / "report.md").read_text()
    )


# ---------------------------------------------- item 9: a parameter ignored
def test_a_parameter_the_outputs_ignore_is_written_as_valid_json(tmp_path):
    found = ehsa.identify(synthetic.fit_file(BLIND, "local"), measurement=synthetic.record())
    blind = found.parameters["controller.speed_gain"]
    assert (
        blind.std == np.inf and not blind.identifiable and blind.reason == "the outputs do not depend on it"
    )
    found.write(tmp_path / "out")
    written = strict_json((tmp_path / "out" / "fit.json").read_text())
    entry = written["parameters"]["controller.speed_gain"]
    assert entry["std"] is None and entry["ci95"] is None and entry["value"] == 0.02
    assert entry["identifiable"] is False and written["covariance"] == [[None]]


# ------------------------------------------------- item 10: one at a time
HELD_FIT = """
import pathlib, sys, time
import ehsa.health.identification as identification
real, go = identification.identify, pathlib.Path(sys.argv[1])
def held(*args, **kwargs):  # the folder is held: wait for the test's go
    print("fitting", flush=True)
    while not go.exists():
        time.sleep(0.01)
    return real(*args, **kwargs)
identification.identify = held
sys.argv = ["ehsa", *sys.argv[2:]]
from ehsa.cli import main
main()
"""


def test_two_identifications_into_one_new_folder_one_is_refused(tmp_path):
    """The first holds the folder while it fits; the second, another fit into the
    same new folder, is refused at once in one line; the first then writes its own."""
    write_record(tmp_path / "record.csv", {}, seed=4)
    fit = tmp_path / "fit.toml"
    fit.write_text(fit_toml('"servovalve.torque_motor_gain" = { min = 20.0, max = 80.0, start = 45.0 }'))
    out, go = tmp_path / "out", tmp_path / "go"
    first = subprocess.Popen(
        [sys.executable, "-c", HELD_FIT, str(go), "identify", str(fit), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert first.stdout.readline() == "fitting\n"
        second = subprocess.run(
            [str(EHSA), "identify", str(fit), "--out", str(out), "--set", "outputs.xj=3e-7"],
            capture_output=True,
            text=True,
            timeout=600,
        )
        go.touch()
        stdout, stderr = first.communicate(timeout=600)
    finally:
        first.kill()
        first.wait()
    assert first.returncode == 0, stderr
    assert second.returncode == 2 and second.stderr.count("\n") == 1 and second.stdout == ""
    assert f"--out = '{out}': in use by another ehsa identification (pid {first.pid})" in second.stderr
    assert strict_json((out / "fit.json").read_text())["fit"]["outputs"]["xj"] == 2e-7  # the first's


HOLDER = """
import sys
from pathlib import Path
from ehsa._io import locked_folder
with locked_folder(Path(sys.argv[1]), "identification"):
    print("held", flush=True)
    sys.stdin.read()  # until the test closes it
"""


def test_writing_a_fit_into_a_folder_another_process_holds_is_refused(tmp_path):
    found = ehsa.identify(synthetic.fit_file(GAIN, "local"), measurement=synthetic.record())
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(
            ehsa.ScenarioError, match=rf"in use by another ehsa identification \(pid {holder.pid}\)"
        ):
            found.write(out)
    finally:
        holder.communicate(timeout=600)
    assert [p.name for p in out.iterdir()] == [".lock"]  # nothing written
    found.write(out)  # the holder has ended
    assert strict_json((out / "fit.json").read_text())["converged"] is True


# ----------------------------------------- item 16: why there is no fit
def test_a_noise_too_small_for_any_finite_cost_is_named(noisy):
    fit = synthetic.fit_file(GAIN, "local", outputs={"xj": 1e-300, "p12": 5e4})
    with pytest.raises(ehsa.ScenarioError) as refused:
        ehsa.identify(fit, measurement=noisy)
    message = str(refused.value)
    assert message.startswith("identify: no candidate has a finite χ²: ")
    assert "runs made, but χ² overflows (beyond 1e+150) in xj: its σ = 1e-300 [SI]" in message
    assert "no run could be made" not in message


def test_a_parameter_of_the_measured_command_is_refused():
    fit = synthetic.fit_file({"command.amplitude": {"min": 0.0, "max": 0.01, "start": 0.001}}, "local")
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"^parameters\.command\.amplitude: the measured command \(inputs\.command = 'com'\) drives "
        r"the model in place of \[command\]; its keys cannot be fitted$",
    ):
        ehsa.load_fit(fit)
    overridden = synthetic.fit_file(GAIN, "local", overrides={"load.amplitude": 100.0})
    with pytest.raises(
        ehsa.ScenarioError, match=r"^overrides\.load\.amplitude: the measured load \(inputs\.load = 'fr'\)"
    ):
        ehsa.load_fit(overridden)


@pytest.mark.parametrize("method", ["global", "local"])
def test_bounds_whose_span_overflows_are_refused(method):
    fit = synthetic.fit_file(
        {"friction.dynamic_force": {"min": -1e308, "max": 1e308, "start": 1000.0}}, method
    )
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"^parameters\.friction\.dynamic_force: min = -1e\+308, max = 1e\+308: the span max − min overflows",
    ):
        ehsa.load_fit(fit)


def test_candidates_the_scenario_refuses_are_named():
    """Bounds the scenario's key does not allow (a negative friction force): the
    refusal of the first candidate, not "no run could be made"."""
    fit = synthetic.fit_file({"friction.dynamic_force": {"min": -2000.0, "max": -1000.0}}, "global")
    with pytest.raises(ehsa.ScenarioError) as refused:
        ehsa.identify(fit, measurement=synthetic.record())
    message = str(refused.value)
    assert re.match(
        r"identify: no candidate has a finite χ²: (\d+) of the \1 candidates could not be run", message
    )
    assert "(the first: friction.dynamic_force = -1" in message
