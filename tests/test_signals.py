"""Command, load and force signals: grid sampling, values at any time, breakpoints."""

import math

import numpy as np
import pytest

import ehsa
from ehsa.signals import RampSignal, SineSignal, StepSignal


def test_step_switches_at_the_rounded_grid_index():
    s = StepSignal(kind="step", initial=1.0, amplitude=3.0, time=0.00105)
    values = s.sample(2000, 1e-6)
    assert np.flatnonzero(values == 3.0)[0] == 1050
    assert s.value(0.00104) == 1.0 and s.value(0.00105) == 3.0
    assert s.breakpoints() == [0.00105]


def test_ramp():
    r = RampSignal(kind="ramp", initial=2.0, amplitude=12.0, time=1.0, duration=2.0)
    t = np.array([0.0, 1.0, 1.5, 2.0, 3.0, 4.0])
    assert r.sample(4, 1.0).tolist() == [2.0, 2.0, 7.0, 12.0, 12.0]
    assert [r.value(x) for x in t] == [2.0, 2.0, 4.5, 7.0, 12.0, 12.0]
    assert r.breakpoints() == [1.0, 3.0]


def test_sine():
    s = SineSignal(kind="sine", offset=1.0, amplitude=2.0, frequency=5.0, phase=0.5, time=0.1)
    assert s.value(0.05) == 1.0
    assert s.value(0.1 + 0.03) == pytest.approx(1.0 + 2.0 * math.sin(2 * math.pi * 5 * 0.03 + 0.5))
    grid = s.sample(1000, 1e-3)
    assert grid[500] == pytest.approx(s.value(0.5))


def test_a_signal_kind_change_replaces_the_table(tmp_path):
    path = tmp_path / "sine.toml"
    path.write_text('[command]\nkind = "sine"\noffset = 0.0\namplitude = 1e-4\n'
                    'frequency = 10.0\nphase = 0.0\ntime = 0.0\n')
    s = ehsa.load_scenario(path)
    assert s.command.kind == "sine" and s.command.frequency == 10.0
    r = ehsa.simulate(s.updated({"solver.duration": 0.01}))
    assert r.com[25] == pytest.approx(1e-4 * math.sin(2 * math.pi * 10 * 25e-5))


def test_signal_errors_name_the_key():
    with pytest.raises(ehsa.ScenarioError, match=r"command\.frequency = -1\.0: Input should be greater than 0"):
        ehsa.load_scenario("pcomg2", {"command.kind": "sine", "command.offset": 0.0,
                                      "command.amplitude": 1e-4, "command.frequency": -1.0,
                                      "command.phase": 0.0, "command.time": 0.0})
    with pytest.raises(ehsa.ScenarioError, match=r"load\.duration = 0\.0: Input should be greater than 0"):
        ehsa.load_scenario("pcarg2", {"load.kind": "ramp", "load.initial": 0.0,
                                      "load.amplitude": 1.0, "load.time": 0.0, "load.duration": 0.0})
    with pytest.raises(ehsa.ScenarioError, match=r"load\.rate: unknown key \(allowed: kind, initial, amplitude, time, duration\)"):
        ehsa.load_scenario("pcarg2", {"load.kind": "ramp", "load.rate": 3.0})
