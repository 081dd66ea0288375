"""The resumable stepper: a run cut into calls steps exactly as ``ehsa.simulate()``
does, for every preset and fidelity option; its state can be read, set and reset; bad
calls are refused with one line."""

import copy
import pickle

import numpy as np
import pytest

import ehsa

SERVO_PRESETS = ["pcomg2", "pcomg2-mv", "pcomg2-md", "pcarg2", "pcarg2-mv", "pcarg2-md", "pcarg2-ls"]
FIDELITY = {
    "compressible orifice": {"actuator.fluid": "compressible", "servovalve.characteristic": "orifice"},
    "second-order spool, pid": {
        "servovalve.dynamics": "second-order",
        "controller.kind": "pid",
        "controller.integral_gain": 50.0,
    },
    "digital loop, noise, delays": {
        "controller.sample_time": 1e-5,
        "controller.delay": 3e-6,
        "sensor.delay": 2e-6,
        "sensor.noise": 1e-7,
        "sensor.quantum": 1e-7,
    },
    "torque motor, backlash, elastic stops": {
        "servovalve.threshold": 1e-5,
        "servovalve.hysteresis": 2e-5,
        "actuator.transducer_play": 2e-6,
        "actuator.end_stops": "elastic",
    },
    "lugre": {"friction.model": "lugre"},
    "dahl": {"friction.model": "dahl"},
    "trapezoidal": {"solver.method": "trapezoidal"},
    "trapezoidal, compressible": {"solver.method": "trapezoidal", "actuator.fluid": "compressible"},
}


def stepped(scenario, interval: int) -> dict:
    """The run by the stepper, ``interval`` steps a call: its rows by step."""
    stepper, rows = ehsa.Stepper(scenario), {}
    steps = scenario.solver.steps
    while stepper.step < steps:
        out = stepper.advance(min(stepper.step + interval, steps) * scenario.solver.dt, traces=True)
        for j, t in enumerate(out.traces["t"]):
            rows[round(t / scenario.solver.dt)] = {name: out.traces[name][j] for name in out.traces}
    return rows


def assert_same_run(scenario, interval: int) -> None:
    reference = ehsa.simulate(scenario)
    rows = stepped(scenario, interval)
    kept = np.arange(0, scenario.solver.steps + 1, scenario.solver.output_every)
    kept = np.union1d(kept, [scenario.solver.steps])
    for name, values in reference.channels.items():
        assert np.array_equal(np.array([rows[i][name] for i in kept]), values), name


@pytest.mark.parametrize("interval", [1, 7, 100])
@pytest.mark.parametrize("preset", SERVO_PRESETS)
def test_every_preset_steps_as_simulate_does_bit_for_bit(preset, interval):
    duration = 0.01 if interval == 1 else 0.06
    assert_same_run(ehsa.load_scenario(preset, {"solver.duration": duration}), interval)


@pytest.mark.parametrize("interval", [1, 7, 100])
@pytest.mark.parametrize("case", list(FIDELITY))
def test_every_fidelity_option_steps_as_simulate_does_bit_for_bit(case, interval):
    duration = 0.005 if interval == 1 else 0.03
    assert_same_run(ehsa.load_scenario("pcomg2", {**FIDELITY[case], "solver.duration": duration}), interval)


def test_held_inputs_are_the_signals_they_stand_for():
    """A step command given call by call equals the scenario's own step command."""
    scenario = ehsa.load_scenario("pcarg2", {"solver.duration": 0.02})
    reference = ehsa.simulate(scenario)
    stepper = ehsa.Stepper(scenario)
    while stepper.step < scenario.solver.steps:
        t = stepper.t
        out = stepper.advance(t + 1e-4, com=scenario.command.value(t), fr=scenario.load.value(t))
    assert out["xj"] == reference.xj[-1] and out["fr"] == reference.fr[-1]


def test_a_snapshot_restores_the_run_exactly():
    stepper = ehsa.Stepper("pcomg2", {"sensor.noise": 1e-7, "controller.sample_time": 1e-5})
    stepper.advance(0.01)
    snapshot = stepper.state
    first = stepper.advance(0.02)
    stepper.advance(0.03, com=0.0)  # wander off
    stepper.state = snapshot
    assert stepper.t == pytest.approx(0.01)
    assert stepper.advance(0.02).values == first.values
    stepper.reset()
    assert stepper.step == 0 and stepper.advance(0.02).values == first.values


def set_state(stepper, **changed):
    stepper.state = {**stepper.state, **changed}


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda s: s.advance(0.005), r"^until = 0\.005: must not be before the stepper's t = 0\.01 s$"),
        (lambda s: s.advance(0.0100005), r"^until = 0\.0100005: must be a whole multiple of solver\.dt = 1e-06$"),
        (lambda s: s.advance(float("nan")), r"^until = nan: must be finite$"),
        (lambda s: s.advance(float("-inf")), r"^until = -inf: must be finite$"),
        (lambda s: s.advance(-1.0), r"^until = -1\.0: must not be before the stepper's t = 0\.01 s$"),
        (lambda s: s.advance(1e300), r"^until = 1e\+300: must be under 9\.007e\+15 steps of solver\.dt$"),
        (lambda s: s.advance(10**400), r"^until = 1000\d*: must be under 9\.007e\+15 steps of solver\.dt$"),
        (lambda s: s.advance(True), r"^until = True: must be a time in seconds$"),
        (lambda s: s.advance("0.02"), r"^until = '0\.02': must be a time in seconds$"),
        (lambda s: s.advance(0.005, traces=True), r"^until = 0\.005: must not be before the stepper's t = 0\.01 s$"),
        (lambda s: s.advance(0.0100005, traces=True), r"^until = 0\.0100005: must be a whole multiple of solver\.dt = 1e-06$"),
        (lambda s: s.advance(0.02, com=float("inf")), r"^com = inf: must be finite$"),
        (lambda s: s.advance(0.02, fr=10**400), r"^fr = 1000\d*: must be finite$"),
        (lambda s: s.advance(0.02, com=np.bool_(True)), r"^com = np\.True_: must be one number \(held over the call\)$"),
        (lambda s: set_state(s, step=2**60), r"^state\['step'\] = 1152921504606846976: must be a whole number from 0 to under 9\.007e\+15$"),
        (lambda s: set_state(s, next_row=1e9), r"^state\['next_row'\] = 1000000000\.0: must be 10000, the first trace row at or after step 10000"),
        (lambda s: set_state(s, xj="1e-3"), r"^state\['xj'\] = '1e-3': must be a finite number$"),
        (lambda s: set_state(s, xj=10**400), r"^state\['xj'\] = 1000\d*: must be a finite number$"),
        (lambda s: set_state(s, sensed=["0.0"]), r"^state\['sensed'\] = \['0\.0'\]: must be 1 finite numbers"),
        (lambda s: set_state(s, countdown=-3.0), r"^state\['countdown'\] = -3\.0: must be a whole number from 0 to 0$"),
        (lambda s: set_state(s, xj=1.0), r"^state\['xj'\] = 1\.0: must lie within ±actuator\.stroke_limit = 0\.05$"),
        (lambda s: set_state(s, xs=-0.01), r"^state\['xs'\] = -0\.01: must lie within ±servovalve\.spool_limit = 0\.0005$"),
        (lambda s: s.advance(0.02, fr=[1.0, 2.0]), r"^fr = \[1\.0, 2\.0\]: must be one number \(held over the call\)$"),
        (lambda s: setattr(s, "state", [0.0]), r"^state = list: must be a dict as Stepper\.state gives$"),
        (lambda s: setattr(s, "state", {"xj": 0.0}), r"^state: missing command_before, command_cursor, countdown, derivative, …: must be a dict as Stepper\.state gives$"),
    ],
)  # fmt: skip
def test_bad_calls_are_refused_with_one_line(call, message):
    stepper = ehsa.Stepper("pcomg2")
    stepper.advance(0.01)
    with pytest.raises(ehsa.ScenarioError, match=message):
        call(stepper)
    assert stepper.t == pytest.approx(0.01)  # nothing moved


def test_any_real_time_on_the_grid_is_a_call_end():
    """An integer or numpy time, and one a rounding away from the grid, end a call
    where a float exactly on it does."""
    stepper, reference = ehsa.Stepper("pcomg2"), ehsa.Stepper("pcomg2")
    for until, exact in ((np.float64(0.003), 0.003), (0.1 * 0.05, 0.005), (np.float32(0.25), 0.25)):
        out = stepper.advance(until)
        assert stepper.step == round(exact / 1e-6)
        assert out.values == reference.advance(exact).values
    with pytest.raises(ehsa.ScenarioError, match=r"^until = 0: must not be before"):
        stepper.advance(0)


def test_a_copy_steps_on_its_own_from_where_the_original_stood():
    """copy, deepcopy and pickle give a stepper with its own memory: it continues as
    the original would, and stepping one leaves the other where it was."""
    scenario = ehsa.load_scenario("pcomg2", {"controller.sample_time": 4e-6, "sensor.delay": 2e-6})
    original = ehsa.Stepper(scenario)
    original.advance(0.001)
    copies = [copy.copy(original), copy.deepcopy(original), pickle.loads(pickle.dumps(original))]
    expected = original.advance(0.002).values
    for twin in copies:
        assert twin.step == 1000
        assert twin.advance(0.002).values == expected
    copies[0].advance(0.003)
    assert original.step == copies[1].step == 2000


def test_the_event_method_and_the_bench_are_refused():
    with pytest.raises(
        ehsa.ScenarioError, match=r"^solver\.method = 'event': the stepper steps the fixed-step methods"
    ):
        ehsa.Stepper("pcomg2", {"solver.method": "event"})
    with pytest.raises(
        ehsa.ScenarioError, match=r"^kind = 'mechanism': the stepper steps the servomechanism"
    ):
        ehsa.Stepper("coulomb-oscillator")


def test_calls_without_traces_keep_the_trace_grid_of_those_with():
    scenario = ehsa.load_scenario("pcomg2", {"solver.duration": 0.01})
    reference = ehsa.simulate(scenario)
    grid = {round(t / scenario.solver.dt): k for k, t in enumerate(reference.t)}
    stepper, k = ehsa.Stepper(scenario), 0
    while stepper.step < scenario.solver.steps:
        k += 1
        out = stepper.advance(min(stepper.step + 7 * k, scenario.solver.steps) * 1e-6, traces=k % 2 == 0)
        if out.traces is None:
            continue
        for j, t in enumerate(out.traces["t"]):
            step = round(t / 1e-6)
            if step in grid:
                assert out.traces["xj"][j] == reference.xj[grid[step]]
            else:
                assert step == stepper.step  # the call's last step, off the grid


def test_table_signals_and_late_steps_step_as_one_run_across_long_calls():
    """Calls longer than the loop's signal chunk keep the table cursor at their end, and
    a step signal switching after the scenario's end still switches on time."""
    times = np.linspace(0.0, 0.02, 200)
    table = {
        "command.kind": "table",
        "command.times": times.tolist(),
        "command.values": (1e-4 * np.sin(300 * times)).tolist(),
    }
    scenario = ehsa.load_scenario("pcomg2", {**table, "solver.duration": 0.02})
    assert_same_run(scenario, 5000)
    late = ehsa.load_scenario("pcomg2", {"command.time": 0.1, "solver.duration": 0.06})
    stepper = ehsa.Stepper(late)
    assert stepper.advance(0.09)["com"] == late.command.initial
    assert stepper.advance(0.11)["com"] == late.command.amplitude


def test_after_a_divergence_the_stepper_asks_for_a_reset():
    stepper = ehsa.Stepper(
        "pcomg2", {"actuator.end_stops": "elastic", "actuator.aerodynamic_stiffness": -1e12}
    )
    with pytest.raises(ehsa.ScenarioError, match=r"^the state became non-finite at step"):
        stepper.advance(0.01)
    with pytest.raises(ehsa.ScenarioError, match=r"^the run diverged at step \d+: reset\(\) or set a state"):
        stepper.advance(0.02)
    with pytest.raises(ehsa.ScenarioError, match=r"^the run diverged at step \d+: reset\(\) or set a state"):
        stepper.advance(0.02, traces=True)
    # the memory stays at the failed call's start: cleared of its divergence, it diverges again
    state = stepper.state
    assert state["next_row"] == 0 and stepper.step == 0
    stepper.state = {**state, "diverged": -1}
    with pytest.raises(ehsa.ScenarioError, match=r"^the state became non-finite at step"):
        stepper.advance(0.01, traces=True)
    stepper.reset()
    assert stepper.step == 0 and np.isfinite(stepper.advance(1e-4, traces=True).traces["xj"]).all()


def test_a_state_with_indices_out_of_range_is_refused():
    stepper = ehsa.Stepper("pcomg2")
    state = stepper.state
    with pytest.raises(
        ehsa.ScenarioError, match=r"^state\['sensor_slot'\] = 5\.0: must be a whole number from 0 to 0$"
    ):
        stepper.state = {**state, "sensor_slot": 5.0}
    with pytest.raises(ehsa.ScenarioError, match=r"^state\['mode'\] = 0\.5: must be -1, 0 or 1$"):
        stepper.state = {**state, "mode": 0.5}


def test_positions_are_bounded_in_a_state_as_in_the_scenario():
    """The jack and the spool are checked as the scenario checks its initial state, with
    the same words; a state pressed into elastic end stops (which the loop reaches)
    still restores."""
    stepper, state = ehsa.Stepper("pcomg2"), ehsa.Stepper("pcomg2").state
    for name, key, value in (
        ("xj", "actuator.initial_position", 1.0),
        ("xs", "servovalve.initial_position", 0.01),
    ):
        with pytest.raises(ehsa.ScenarioError) as refused_state:
            stepper.state = {**state, name: value}
        with pytest.raises(ehsa.ScenarioError) as refused_key:
            ehsa.load_scenario("pcomg2", {key: value})
        assert (
            str(refused_state.value)
            == f"state[{name!r}] = {value!r}: " + str(refused_key.value).split(": ", 1)[1]
        )
    pressed = ehsa.Stepper(
        "pcomg2",
        {"actuator.end_stops": "elastic", "actuator.initial_position": 0.05, "command.amplitude": 0.08},
    )
    pressed.advance(0.005)
    snapshot = pressed.state
    assert snapshot["xj"] > 0.05  # into the stop
    ahead = pressed.advance(0.006).values
    pressed.state = snapshot
    assert pressed.advance(0.006).values == ahead
    with pytest.raises(
        ehsa.ScenarioError, match=r"^state\['xj'\] = 1\.0: must lie within ±2·actuator\.stroke_limit = 0\.1"
    ):
        pressed.state = {**snapshot, "xj": 1.0}
