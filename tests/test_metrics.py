"""What the run metrics mean where the command is not a step: the step-response metrics
have no meaning and are None; a velocity reversal is a change of the direction of
motion, whether the velocity jumps across zero or the jack stops on the way."""

import numpy as np
import pytest

#: A 50 Hz sine command of 0.2 mm from t = 0, three periods, every step kept.
SINE = {
    "command.kind": "sine",
    "command.offset": 0.0,
    "command.amplitude": 2e-4,
    "command.frequency": 50.0,
    "command.phase": 0.0,
    "command.time": 0.0,
    "solver.output_dt": 1e-6,
}
STEP_METRICS = ("rise_time", "overshoot", "settling_time")


def direction_changes(v: np.ndarray) -> int:
    """Sign changes between consecutive non-zero velocities of a trace of every step."""
    moving = v[v != 0.0]
    return int(np.sum(moving[1:] * moving[:-1] < 0.0))


def test_a_sine_has_no_step_response_metrics(run):
    metrics = run("pcomg2", SINE).metrics
    assert all(metrics[name] is None for name in STEP_METRICS)
    assert metrics["peak_velocity"] > 0.0 and metrics["error_sign_change_time"] is not None


def test_a_stick_slip_jack_following_a_sine_reverses_through_its_stops(run):
    """The stop-on-reversal rule halts the jack at each turn of the sine (velocity exactly
    0), so no two consecutive steps have opposite velocities; the reversals count the
    turns all the same: one per half period after the first, the jack lagging the command."""
    result = run("pcomg2", SINE)
    v = result.dxj
    assert not np.any(v[1:] * v[:-1] < 0.0)  # every turn passes through a stop
    assert result.metrics["velocity_reversals"] == direction_changes(v)
    assert result.metrics["velocity_reversals"] >= 5  # six turns of the command in 0.06 s


@pytest.mark.parametrize("method", ["trapezoidal", "event"])
def test_every_method_counts_the_same_reversals_of_a_sine(run, method):
    fixed = run("pcomg2", SINE).metrics["velocity_reversals"]
    other = {**SINE, "solver.method": method, "solver.output_dt": 1e-5}
    if method == "trapezoidal":
        other["solver.dt"] = 1e-5
    assert run("pcomg2", other).metrics["velocity_reversals"] == fixed


def test_chatter_still_counts_a_reversal_per_sign_change(run):
    result = run("pcomg2-md", {"solver.output_dt": 1e-6})
    v = result.dxj
    assert result.metrics["velocity_reversals"] == direction_changes(v) > 10_000


def test_a_bench_mass_that_stops_and_turns_counts_a_reversal(run):
    """The Coulomb oscillator: a mass on a spring released from a stretch swings,
    stopping at each turn, until it sticks inside the static band."""
    result = run("coulomb-oscillator", {"solver.output_dt": 1e-4})
    assert result.metrics["velocity_reversals"] == direction_changes(result.channels["v"]) >= 1


@pytest.mark.parametrize(
    "values, moves_once",
    [([0.0, 1e-4, 2e-4, 2e-4], True), ([0.0, -1e-4, -2e-4, -2e-4], True), ([0.0, 2e-4, 1e-4, 1e-4], False)],
)
def test_a_table_command_has_step_metrics_only_when_it_moves_once(run, values, moves_once):
    table = {
        "command.kind": "table",
        "command.times": [0.0, 1e-3, 2e-3, 0.06],
        "command.values": values,
    }
    metrics = run("pcomg2", table).metrics
    assert all((metrics[name] is not None) == moves_once for name in STEP_METRICS)


def test_a_ramp_keeps_its_step_response(run):
    ramp = {"command.kind": "ramp", "command.initial": 0.0, "command.amplitude": 2e-4}
    ramp |= {"command.time": 0.0, "command.duration": 5e-3}
    metrics = run("pcomg2", ramp).metrics
    assert 0.0 < metrics["rise_time"] < 0.05 and metrics["settling_time"] is not None
