"""The FMU ``ehsa export-fmu`` writes, read and run by a real FMI client (fmpy): it
validates, carries units, parameters and the ehsa version, and gives ehsa's own
answers, open loop and in a closed loop around it, instantiated and freed as an
importing tool does, several times in one process."""

import subprocess
import sys

import numpy as np
import pytest

import ehsa

fmpy = pytest.importorskip("fmpy", reason="fmpy is the FMI client of these tests (pip install 'ehsa[test]')")
pytest.importorskip("pythonfmu", reason="pythonfmu builds the FMU (pip install 'ehsa[fmu]')")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

CASES = {
    "pcomg2": ("pcomg2", []),
    "pcarg2": ("pcarg2", []),
    "compressible, second-order, pid": (
        "pcomg2",
        [
            "actuator.fluid=compressible",
            "servovalve.dynamics=second-order",
            "controller.kind=pid",
            "controller.integral_gain=50",
        ],
    ),
}


def export(tmp_path, preset: str, sets: list[str]) -> str:
    out = tmp_path / f"{preset}.fmu"
    command = [sys.executable, "-m", "ehsa", "export-fmu", preset, "--out", str(out)]
    for assignment in sets:
        command += ["--set", assignment]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return str(out)


def scenario_of(preset: str, sets: list[str]):
    overrides = dict(assignment.split("=", 1) for assignment in sets)
    typed = {k: float(v) if v.replace(".", "", 1).isdigit() else v for k, v in overrides.items()}
    return ehsa.load_scenario(preset, typed)


def inputs_of(scenario) -> np.ndarray:
    """The scenario's command and load, as the inputs an importing tool would give."""
    t = np.arange(0, scenario.solver.steps + 1, scenario.solver.output_every) * scenario.solver.dt
    table = np.zeros(t.size, dtype=[("time", float), ("com", float), ("fr", float)])
    table["time"], table["com"] = t, [scenario.command.value(x) for x in t]
    table["fr"] = [scenario.load.value(x) for x in t]
    return table


@pytest.mark.parametrize("case", list(CASES))
def test_fmpy_runs_the_fmu_to_ehsas_own_answers(tmp_path, case):
    preset, sets = CASES[case]
    fmu = export(tmp_path, preset, sets)
    assert validate_fmu(fmu) == []
    scenario = scenario_of(preset, sets)
    reference = ehsa.simulate(scenario)
    result = fmpy.simulate_fmu(
        fmu,
        stop_time=scenario.solver.duration,
        output_interval=scenario.solver.output_dt,
        input=inputs_of(scenario),
    )
    assert np.allclose(result["time"], reference.t, rtol=0, atol=1e-12)
    for name in ("xj", "dxj", "xs", "p12", "qj", "cor", "ff", "fatt"):
        assert np.array_equal(result[name], reference.channels[name]), name


def test_the_model_description_carries_units_parameters_and_the_version(tmp_path):
    from ehsa.scenario.describe import key_infos

    md = fmpy.read_model_description(export(tmp_path, "pcomg2", []))
    assert md.version == ehsa.__version__
    variables = {v.name: v for v in md.modelVariables}
    units = {u.name for u in md.unitDefinitions}
    for name, unit in (("com", "m"), ("fr", "N"), ("xj", "m"), ("p12", "Pa"), ("dxj", "m/s")):
        assert variables[name].unit == unit and unit in units
    assert variables["com"].causality == "input" and variables["xj"].causality == "output"
    scenario = ehsa.load_scenario("pcomg2")
    infos = {i.key: i for i in key_infos("ehsa")}
    gain = variables["controller.proportional_gain"]
    assert gain.causality == "parameter" and float(gain.start) == scenario.controller.proportional_gain
    assert gain.unit == infos["controller.proportional_gain"].unit
    assert gain.description == infos["controller.proportional_gain"].description
    assert all(v.unit in units for v in md.modelVariables if v.unit)
    assert not any(name.startswith(("command.", "load.")) for name in variables)


def test_parameters_set_through_the_client_match_the_same_set(tmp_path):
    fmu = export(tmp_path, "pcomg2", [])
    changed = {"controller.proportional_gain": 5.0, "friction.static_force": 1600.0}
    result = fmpy.simulate_fmu(fmu, stop_time=0.06, output_interval=1e-5, start_values=changed)
    reference = ehsa.simulate(ehsa.load_scenario("pcomg2", changed))
    assert np.array_equal(result["xj"], reference.xj)


def outer_loop(target: float, xj: float, com: float) -> float:
    """An outer position loop, as a flight-control law around the actuator would be:
    the command integrates a third of the position error each period."""
    return com + 0.3 * (target - xj)


def test_a_closed_loop_around_the_fmu_matches_the_same_loop_around_the_stepper(tmp_path):
    fmu = export(tmp_path, "pcarg2", [])
    period, periods, target = 1e-3, 40, 1e-4
    stepper, com, python_loop = ehsa.Stepper("pcarg2"), 0.0, []
    out = stepper.advance(0.0, com=com)
    for k in range(periods):
        com = outer_loop(target, out["xj"], com)
        out = stepper.advance((k + 1) * period, com=com, fr=8000.0)
        python_loop.append(out["xj"])

    md = fmpy.read_model_description(fmu)
    refs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=fmpy.extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([refs["com"], refs["fr"]], [0.0, 8000.0])
    slave.exitInitializationMode()
    com, fmu_loop = 0.0, []
    xj = slave.getReal([refs["xj"]])[0]
    for k in range(periods):
        com = outer_loop(target, xj, com)
        slave.setReal([refs["com"], refs["fr"]], [com, 8000.0])
        slave.doStep(currentCommunicationPoint=k * period, communicationStepSize=period)
        xj = slave.getReal([refs["xj"]])[0]
        fmu_loop.append(xj)
    slave.terminate()
    slave.freeInstance()
    assert fmu_loop == python_loop
    assert abs(fmu_loop[-1] - target) < 0.2 * target  # the outer loop brought the jack near its target


#: A Python host's session: one run, its communication step ``argv[2]`` [s], then the
#: interpreter's exit.
HOST_SESSION = """
import sys

import fmpy
from fmpy.fmi1 import FMICallException

try:
    print("ran to", fmpy.simulate_fmu(sys.argv[1], stop_time=1e-4, output_interval=float(sys.argv[2]))["time"][-1])
except FMICallException as refusal:
    print("refused with status", refusal.status)
"""


def test_a_step_off_the_grid_raises_in_fmpy_and_the_host_exits_cleanly(tmp_path):
    """A communication step of 1.5 solver.dt is an error status fmpy raises (fmi2Fatal:
    pythonfmu 0.7 has no other for a slave's refusal), and a Python host exits with 0,
    session after session, after a refused run or a run on the grid: pythonfmu's
    teardown at exit corrupted the heap of most of those whose instances were all freed
    (exit 134), as fmpy frees them after a run on the grid (not after an error)."""
    fmu = export(tmp_path, "pcomg2", [])
    for interval in [1.5e-6, 2e-6, 2e-6] * 3:
        done = subprocess.run(
            [sys.executable, "-c", HOST_SESSION, fmu, str(interval)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 0, done.stderr
        if interval == 1.5e-6:
            assert done.stdout == "refused with status 4\n"  # fmi2Fatal
        else:
            assert done.stdout.startswith("ran to") and float(done.stdout.split()[-1]) == pytest.approx(1e-4)


def heard_when_refused(fmu: str, call: str, **options) -> list:
    """The messages (status, text) a host's logger hears in a run fmpy raises on."""
    heard = []

    def logger(component, instance, status, category, message):
        heard.append((status, message.decode()))

    with pytest.raises(FMICallException, match=f"^{call} failed"):
        fmpy.simulate_fmu(fmu, stop_time=1e-3, debug_logging=True, logger=logger, **options)
    return heard


def test_a_refusal_reaches_the_hosts_logger_with_debug_logging(tmp_path):
    fmu = export(tmp_path, "pcomg2", [])
    why = "communication step 1.5e-06 s: must be a whole multiple of solver.dt = 1e-06 s (the FMU's internal step)"
    assert (3, why) in heard_when_refused(fmu, "fmi2DoStep", output_interval=1.5e-6)  # fmi2Error
    wrong = {"actuator.initial_position": 1.0}
    why = "actuator.initial_position = 1.0: must lie within ±actuator.stroke_limit = 0.05"
    assert (3, why) in heard_when_refused(
        fmu, "fmi2ExitInitializationMode", output_interval=1e-5, start_values=wrong
    )


def test_the_run_length_and_sampling_follow_the_host(tmp_path):
    """The FMU exposes neither solver.output_dt nor solver.duration: a solver.dt set
    through the client off the scenario's output grid runs (the traces every step, the
    host sampling them), and a delay longer than the exported run but within the host's
    experiment is the scenario's own."""
    fmu = export(tmp_path, "pcomg2", [])
    changed = {"solver.dt": 3e-7, "controller.sample_time": 3e-6, "controller.delay": 0.09}
    result = fmpy.simulate_fmu(fmu, stop_time=0.096, output_interval=2.4e-5, start_values=changed)
    same = {**changed, "solver.duration": 0.096, "solver.output_dt": 2.4e-5}
    reference = ehsa.simulate(ehsa.load_scenario("pcomg2", same))
    assert np.allclose(result["time"], reference.t, rtol=0, atol=1e-12)
    assert np.array_equal(result["xj"], reference.xj) and reference.xj[-1] != 0.0


def test_the_hosts_start_time_is_the_fmus_first_step(tmp_path):
    fmu = export(tmp_path, "pcomg2", [])
    result = fmpy.simulate_fmu(fmu, start_time=0.5, stop_time=0.52, output_interval=1e-5)
    reference = ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.duration": 0.02}))
    assert np.allclose(result["time"], 0.5 + reference.t, rtol=0, atol=1e-12)
    assert np.array_equal(result["xj"], reference.xj)


def test_export_refuses_what_it_cannot_write(tmp_path):
    for args, message in (
        (["pcomg2", "--out", str(tmp_path / "x.zip")], "--out = "),
        (
            ["pcomg2", "--set", "solver.method=event", "--out", str(tmp_path / "x.fmu")],
            "solver.method = 'event'",
        ),
    ):
        done = subprocess.run(
            [sys.executable, "-m", "ehsa", "export-fmu", *args], capture_output=True, text=True, timeout=300
        )
        assert done.returncode != 0 and done.stderr.count("\n") == 1 and message in done.stderr
        assert not (tmp_path / "x.fmu").exists()
