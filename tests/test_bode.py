"""Frequency response: sine sweeps of the nonlinear model against the linearised one."""

import subprocess
import sys

import numpy as np
import pytest

import ehsa
from ehsa.studies import bode

FREQUENCIES = [1.0, 5.0, 20.0, 50.0]


def test_linearised_bandwidth_of_the_velocity_servo():
    """Instantaneous spool, light jack: XJ/Com = 1/(1 + s/Kv), Kv = GAP·GM/KFS·GQ/AJ =
    150 rad/s, so the −3 dB bandwidth is Kv/2π = 23.87 Hz and the phase there −45°."""
    s = ehsa.load_scenario("pcomg2", {"servovalve.dynamics": "instantaneous",
                                      "friction.model": "none", "solver.duration": 0.01})
    b = bode(s, 1e-6, np.logspace(0, 2, 41))
    kv = 15 * 50 / 1000 * 0.2 / 1e-3
    assert b.bandwidth(linear=True) == pytest.approx(kv / (2 * np.pi), rel=0.005)
    assert b.phase_at(kv / (2 * np.pi), linear=True) == pytest.approx(-45.0, abs=0.5)


def test_small_frictionless_sweep_is_the_linear_response(run):
    s = ehsa.load_scenario("pcomg2", {"friction.model": "none"})
    b = bode(s, 1e-5, FREQUENCIES)
    assert np.allclose(b.db(b.gain), b.db(b.linear_gain), atol=0.01)
    assert np.allclose(b.phase, b.linear_phase, atol=0.1)


def test_friction_makes_the_response_amplitude_dependent():
    s = ehsa.load_scenario("pcomg2")
    small, large = bode(s, 5e-6, [2.0]), bode(s, 1e-3, [2.0])
    linear = small.db(small.linear_gain)[0]
    assert abs(small.db(small.gain)[0] - linear) > 5 * abs(large.db(large.gain)[0] - linear)


def test_bandwidth_none_when_the_gain_never_drops():
    s = ehsa.load_scenario("pcomg2", {"friction.model": "none"})
    assert bode(s, 1e-5, [0.5, 1.0]).bandwidth() is None


def test_bode_command(tmp_path):
    out = subprocess.run([sys.executable, "-m", "ehsa", "bode", "pcomg2", "--amplitude", "1e-5",
                          "--frequencies", "1,10,40,100", "--set", "friction.model=none",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    band = float(out.stdout.split("linearised: −3 dB bandwidth ")[1].split()[0])
    assert 24 < band < 32
    assert (tmp_path / "pcomg2-bode.png").exists()


@pytest.mark.parametrize("args, message", [
    (("--amplitude", "0"), "--amplitude = 0.0: must be > 0 [m]"),
    (("--frequencies", "1,x"), "--frequencies = '1,x': expected numbers [Hz]"),
    (("--frequencies", "-1"), "--frequencies: must be positive [Hz]"),
])
def test_bode_rejects_bad_input(args, message):
    out = subprocess.run([sys.executable, "-m", "ehsa", "bode", "pcomg2", *args],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and message in out.stderr, out.stderr
