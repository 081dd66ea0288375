"""The model on a record, as the record's scenario asks: its solver method (the
trapezoidal one against a converged fixed-step run; the event-located one refused),
the holds of a command that carries noise, flicker or a spike, and a glitch in the
sampling that neither densifies the run nor changes the errors."""

import re

import numpy as np
import pytest

import ehsa
from ehsa.measurement import Measurement
from ehsa.records import rest_segments
from tests import synthetic


@pytest.fixture(scope="module")
def own_record():
    return synthetic.record()


def models(record: Measurement, method: str, dt: float) -> dict[str, np.ndarray]:
    done = ehsa.replay(synthetic.driven({"solver.method": method, "solver.dt": dt}), record)
    assert done.result.scenario.solver.method == method
    return done.model


# ------------------------------------------------------------ solver.method
def test_a_trapezoidal_replay_is_the_converged_model_on_the_record(own_record):
    """The trapezoidal method at the record's step (1 µs) against the fixed-step runs'
    Richardson limit ``2·x(dt/2) − x(dt)`` at 0.2 and 0.1 µs (first order): it is far
    closer to it than the fixed-step run at its own step."""
    coarse, fine = models(own_record, "fixed-step", 2e-7), models(own_record, "fixed-step", 1e-7)
    limit = {name: 2 * fine[name] - coarse[name] for name in ("xj", "p12")}
    trapezoidal = models(own_record, "trapezoidal", 1e-6)
    fixed = models(own_record, "fixed-step", 1e-6)
    for name, converged in limit.items():
        assert np.max(np.abs(trapezoidal[name] - converged)) < 0.02 * np.max(np.abs(fixed[name] - converged))


def test_identify_fits_with_the_trapezoidal_method_of_its_scenario():
    """On a record the trapezoidal method made, a fit with that method finds the
    friction exactly (noise-free); with the fixed-step method it would be off by a
    newton and χ²/N ≈ 0.1."""
    record = synthetic.record({"friction.dynamic_force": 1400.0, "solver.method": "trapezoidal"})
    fit = synthetic.fit_file(
        {"friction.dynamic_force": {"min": 300.0, "max": 1990.0, "start": 1300.0}}, "local"
    )
    found = ehsa.identify(fit, {"solver.method": "trapezoidal"}, measurement=record)
    assert found.result.scenario.solver.method == "trapezoidal"
    assert found.parameters["friction.dynamic_force"].value == pytest.approx(1400.0, rel=1e-9)
    assert found.chi2_per_point < 1e-12


def test_the_event_method_on_a_record_is_refused_in_one_line(own_record):
    message = (
        r"^solver\.method = 'event': a record's 1201 samples drive the model as a table, each a "
        r"restart of the event-located solution; on a record use 'fixed-step' or 'trapezoidal'$"
    )
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.replay(synthetic.driven({"solver.method": "event"}), own_record)
    fit = synthetic.fit_file({"friction.dynamic_force": {"min": 300.0, "max": 1990.0}}, "local")
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.identify(fit, {"solver.method": "event"}, measurement=own_record)


# ------------------------------------------------------------ the holds
def with_command(record: Measurement, command: np.ndarray) -> Measurement:
    return Measurement("altered", record.t, {**record.channels, "com": command}, record.columns)


def test_a_command_with_noise_holds_where_the_clean_one_does(own_record):
    """1 nm of noise on the 1 mm command: the same three holds, to a sample, with the
    same rests and final errors to within the noise."""
    clean = ehsa.replay(synthetic.driven(), own_record)
    noise = 1e-9 * np.random.default_rng(3).standard_normal(own_record.t.size)
    noisy = ehsa.replay(synthetic.driven(), with_command(own_record, own_record["com"] + noise))
    assert len(noisy.segments) == len(clean.segments) == 3 and noisy.segments_note == ""
    sample = synthetic.SAMPLE * 1.001
    for a, b in zip(noisy.segments, clean.segments):
        assert abs(a.start - b.start) <= sample and a.end == b.end
        assert abs(a.measured_rest - b.measured_rest) <= sample
        assert abs(a.model_rest - b.model_rest) <= sample
        assert a.measured_final_error == pytest.approx(b.measured_final_error, abs=1e-8)
        assert a.model_final_error == pytest.approx(b.model_final_error, abs=1e-8)


def test_a_quantised_command_that_flickers_and_a_spike_do_not_split_a_hold():
    """A 1 mm step read through a 1 µm quantiser with 0.15 to 0.45 µm of noise before
    it (the reading flickers between two levels, from a few in a hundred samples to
    half of them), and a clean step with a one-sample spike in its hold: the hold of
    the clean step, and the jack's rest in it to within a sample."""
    t = np.arange(6000) * 1e-4
    step = np.where(t >= 0.1, 1e-3, 0.0)
    jack = step * (1 - np.exp(-np.maximum(t - 0.1, 0.0) / 0.005))
    [clean] = rest_segments(t, step, jack, jack)
    assert (clean.start, clean.end) == (t[1000], t[-1]) and 0.13 < clean.measured_rest < 0.14
    rng = np.random.default_rng(4)
    spiked = step.copy()
    spiked[3000] += 5e-6
    commands = [spiked] + [
        np.round((step + offset + noise * rng.standard_normal(t.size)) / 1e-6) * 1e-6
        for noise in (0.15e-6, 0.25e-6, 0.35e-6, 0.45e-6)
        for offset in (0.0, 0.25e-6, 0.5e-6)  # the level on a step of the quantiser, or between two
    ]
    for command in commands:
        [segment] = rest_segments(t, command, jack, jack)
        assert (segment.start, segment.end) == (clean.start, clean.end)
        assert abs(segment.measured_rest - clean.measured_rest) <= 1.001e-4


def test_a_command_that_never_holds_says_so(own_record):
    """A sine command has no hold: no segment, and the replay says why."""
    sine = 1e-3 * np.sin(2 * np.pi * 25.0 * own_record.t)
    done = ehsa.replay(synthetic.driven(), with_command(own_record, sine))
    assert done.segments == []
    assert re.fullmatch(
        r"no rest segments: the command 'com' holds nowhere after a move for 10 samples or more "
        r"within ±6σ of its level \(σ = [0-9.e+-]+ m, its noise estimated from the record\)",
        done.segments_note,
    )


# ------------------------------------------------------------ a glitch
def test_a_glitch_keeps_the_rows_and_the_errors_of_the_record_without_it():
    """The record of the model at 0.1 ms, and the same with one more sample 1 µs after
    another while the jack moves: the model keeps a row per 0.1 ms (not one per step)
    and every error is that of the record without the glitch, but the glitch's own,
    which is within the chord error that the 0.1 ms sampling allows,
    ``i·(m − i)/2 · max |Δ²x|`` for a sample ``i`` steps into a chord of ``m``."""
    truth = ehsa.simulate(synthetic.driven({"solver.output_dt": 1e-6}))
    sampled = np.arange(0, truth.t.size, 100)
    k = 25  # the glitch 1 µs after the record's 2.5 ms, as the jack rises after the first step
    rows = np.sort(np.r_[sampled, sampled[k] + 1])
    names = ("com", "fr", "xj", "p12")
    plain = Measurement("plain", truth.t[sampled], {n: truth.channels[n][sampled] for n in names}, {})
    glitch = Measurement("glitch", truth.t[rows], {n: truth.channels[n][rows] for n in names}, {})
    assert np.diff(glitch.t).min() == pytest.approx(1e-6)
    assert truth.dxj[sampled[k]] > 0.01  # [m/s]: moving
    without, done = ehsa.replay(synthetic.driven(), plain), ehsa.replay(synthetic.driven(), glitch)
    assert done.result.t.size == plain.t.size  # a row per 0.1 ms: the record's count
    others = np.flatnonzero(rows != sampled[k] + 1)
    for name in ("xj", "p12"):
        assert np.array_equal(done.model[name][others], without.model[name])
        chord = truth.channels[name][sampled[k] : sampled[k + 1] + 1]
        allowed = 1 * 99 / 2 * np.max(np.abs(np.diff(chord, 2)))
        assert without.max_error[name] == 0.0 and 0.0 < done.max_error[name] <= allowed
        assert done.rms[name] == pytest.approx(done.max_error[name] / np.sqrt(glitch.t.size), rel=1e-12)
