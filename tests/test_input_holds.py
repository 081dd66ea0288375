"""Measured inputs as they were: how a record's command and load are held between their
samples (linear, a zero-order hold, or held at their jumps), and the delay after which
the model sees them, on records whose inputs were made each of those ways."""

import numpy as np
import pytest

import ehsa
from ehsa.measurement import Measurement
from ehsa.records import held_table, jumps
from tests import synthetic


def chi2_per_point(done: ehsa.Replay) -> float:
    """The replay's σ-weighted squared errors per compared sample."""
    total = sum(
        np.sum((done.model[name] - done.measurement[name]) ** 2) / s**2 for name, s in synthetic.SIGMA.items()
    )
    return float(total / (len(synthetic.SIGMA) * done.measurement.t.size))


@pytest.fixture(scope="module")
def step_record():
    """The profile's true steps, ramp and load step, sampled at 10 kHz with the noise
    the fit files state."""
    return synthetic.record({}, noise=1.0, seed=3)


def test_a_record_of_true_steps_fits_at_the_truth_when_its_steps_are_held(step_record):
    """Interpolated linearly, each sampled step is smeared over 0.1 ms and the model at
    the truth misses the record by many σ; held at its jumps it meets it within its noise."""
    held = ehsa.replay(synthetic.driven(), step_record)  # the default: hold = "steps"
    smeared = ehsa.replay(synthetic.driven(), step_record, hold="linear")
    assert chi2_per_point(held) == pytest.approx(1.0, abs=0.1)
    assert chi2_per_point(smeared) > 3.0


def test_jumps_are_found_above_the_noise_and_ramps_are_not():
    t = np.arange(2001) * 1e-4
    clean = np.where(t >= 0.05, 1e-3, 0.0) + np.clip((t - 0.1) / 0.05, 0.0, 1.0) * 5e-4
    clean = np.where(t >= 0.17, -2e-4, clean)
    noisy = clean + 1e-7 * np.random.default_rng(5).standard_normal(t.size)
    for values in (clean, noisy):
        found = np.flatnonzero(jumps(values))
        assert list(found) == [499, 1699], found  # 0 → 1 mm at 0.05 s, then down at 0.17 s


def test_jumps_holds_and_noise_do_not_depend_on_the_signals_scale():
    """Found on the same signal scaled up to ±1.7e308 (a hostile record's values, whose
    differences overflow a float unless scaled): the same jumps and holds, the noise
    scaled with it, and no overflow on the way."""
    from ehsa.records import command_holds, noise_level

    t = np.arange(2001) * 1e-4
    clean = np.where(t >= 0.05, 1e-3, 0.0) + np.clip((t - 0.1) / 0.05, 0.0, 1.0) * 5e-4 - 7.5e-4
    noisy = clean + 1e-7 * np.random.default_rng(5).standard_normal(t.size)
    unit = noisy / np.max(np.abs(noisy))  # a jump from −0.75 to +0.25, a ramp to +0.75
    with np.errstate(all="raise"):
        for scale in (1.0, 1e150, 1.7e308):
            assert list(np.flatnonzero(jumps(unit * scale))) == [499]
            assert command_holds(unit * scale) == command_holds(unit)
            assert noise_level(unit * scale) == pytest.approx(scale * noise_level(unit), rel=1e-9)


def test_a_jump_is_held_to_its_sample_and_a_half_caught_one_is_not():
    values = np.array([0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0])
    assert not jumps(values).any()
    step = np.where(np.arange(40) >= 20, 1.0, 0.0)
    times, held = held_table(np.arange(40.0), step, "steps")
    assert times.size == 41 and times[20] == np.nextafter(20.0, -np.inf) and held[20] == 0.0
    assert np.array_equal(np.delete(held, 20), step)  # the jump, and the samples as they were


def test_a_digital_command_is_held_until_its_next_sample():
    """A command that a 1 kHz controller updates, recorded at its updates: held, the
    model's command is the staircase the servo saw; interpolated, it is not."""
    updates = np.arange(61) * 1000 * 1e-6  # on the model's grid, i·dt
    levels = 5e-4 * np.sin(2 * np.pi * 10 * updates)
    times = np.sort(np.r_[updates, np.nextafter(updates[1:], -np.inf)])
    staircase = np.interp(times, updates, levels, left=0.0)
    staircase[1::2] = levels[:-1]  # the point just before each update keeps the last level
    truth = ehsa.simulate(
        ehsa.load_scenario(
            "pcomg2",
            {
                "solver.duration": 0.06,
                "solver.output_dt": 1e-3,
                "command.kind": "table",
                "command.times": times.tolist(),
                "command.values": staircase.tolist(),
            },
        )
    )
    record = Measurement("digital", truth.t, {"com": truth.com, "xj": truth.xj}, {"com": "com", "xj": "xj"})
    assert np.array_equal(record["com"], levels)
    held = ehsa.replay("pcomg2", record, hold="previous")
    smeared = ehsa.replay("pcomg2", record, hold="linear")
    assert held.max_error["xj"] < 1e-12 < 1e-7 < smeared.max_error["xj"]


def test_the_input_delay_is_fitted_like_any_parameter():
    """A record whose command and load reached the servo 0.35 ms after they were
    measured: the fit finds the delay, and its interval holds it."""
    times, command, load = synthetic.profile_table()
    late = synthetic.driven(
        {"command.times": (times + 3.5e-4).tolist(), "load.times": (times + 3.5e-4).tolist()}
    )
    result = ehsa.simulate(late)
    rng = np.random.default_rng(11)
    channels = dict(zip(("com", "fr"), synthetic.profile(result.t)))  # as measured: not yet delayed
    for name, sigma in synthetic.SIGMA.items():
        channels[name] = result.channels[name] + sigma * rng.standard_normal(result.t.size)
    record = Measurement("late", result.t, channels, {name: name for name in channels})
    fit = synthetic.fit_file(
        {
            "inputs.delay": {"min": 0.0, "max": 1e-3, "start": 2e-4},
            "friction.dynamic_force": {"min": 1000.0, "max": 1800.0, "start": 1300.0},
        },
        "global",
    )
    found = ehsa.identify(fit, measurement=record)
    delay = found.parameters["inputs.delay"]
    assert found.converged and delay.identifiable
    assert delay.ci95[0] <= 3.5e-4 <= delay.ci95[1] and delay.std < 2e-5


@pytest.mark.parametrize(
    "inputs, message",
    [
        ({"hold": "cubic"}, r"^inputs\.hold = 'cubic': allowed: 'linear', 'previous', 'steps'$"),
        (
            {"hold": {"com": "spline"}},
            r"^inputs\.hold\.com = 'spline': allowed: 'linear', 'previous', 'steps'$",
        ),
        ({"hold": {"xj": "linear"}}, r"^inputs\.hold\.xj: not an input channel \(the inputs: com, fr\)$"),
        ({"delay": float("nan")}, r"^inputs\.delay = nan: Input should be a finite number$"),
    ],
)
def test_a_bad_hold_or_delay_is_one_line(inputs, message):
    fit = synthetic.fit_file({"friction.dynamic_force": {"min": 1000.0, "max": 1800.0}})
    fit["inputs"] = {**fit["inputs"], **inputs}
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_fit(fit)


def test_replay_refuses_a_bad_hold_in_one_line(step_record):
    with pytest.raises(
        ehsa.ScenarioError, match=r"^inputs\.hold = 'cubic': allowed: 'linear', 'previous', 'steps'$"
    ):
        ehsa.replay(synthetic.driven(), step_record, hold="cubic")
