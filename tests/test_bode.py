"""Frequency response: sine sweeps of the nonlinear model against the linearised one."""

import subprocess
import sys

import numpy as np
import pytest

import ehsa
from ehsa import bode

FREQUENCIES = [1.0, 5.0, 20.0, 50.0]


def test_linearised_bandwidth_of_the_velocity_servo():
    """Instantaneous spool, light jack: XJ/Com = 1/(1 + s/Kv), Kv = GAP·GM/KFS·GQ/AJ =
    150 rad/s, so the −3 dB bandwidth is Kv/2π = 23.87 Hz and the phase there −45°."""
    s = ehsa.load_scenario(
        "pcomg2", {"servovalve.dynamics": "instantaneous", "friction.model": "none", "solver.duration": 0.01}
    )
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
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "ehsa",
            "bode",
            "pcomg2",
            "--amplitude",
            "1e-5",
            "--frequencies",
            "1,10,40,100",
            "--set",
            "friction.model=none",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    band = float(out.stdout.split("linearised: −3 dB bandwidth ")[1].split()[0])
    from ehsa.linear import bandwidth, linear_system

    exact = bandwidth(linear_system(ehsa.load_scenario("pcomg2", {"friction.model": "none"})))
    assert band == pytest.approx(exact, rel=1e-3)  # as printed, 4 digits
    assert (tmp_path / "pcomg2-bode.png").exists()
    header, *rows = (tmp_path / "pcomg2-bode.csv").read_text().splitlines()
    assert header == "f [Hz],gain [dB],phase [deg],linear gain [dB],linear phase [deg]"
    frequencies = [float(row.split(",")[0]) for row in rows]
    assert {1.0, 10.0, 40.0, 100.0} <= set(frequencies) and frequencies == sorted(frequencies)


@pytest.mark.parametrize(
    "args, message",
    [
        (("--amplitude", "0"), "--amplitude = 0.0: must be a finite number > 0 [m]"),
        (("--amplitude", "nan"), "--amplitude = nan: must be a finite number > 0 [m]"),
        (("--frequencies", "1,x"), "--frequencies = '1,x': expected numbers [Hz]"),
        (("--frequencies", "-1"), "--frequencies = -1.0: must be a finite number > 0 [Hz]"),
        (("--frequencies", "nan"), "--frequencies = nan: must be a finite number > 0 [Hz]"),
        (("--frequencies", "1,inf"), "--frequencies = inf: must be a finite number > 0 [Hz]"),
        (("--at", "inf"), "--at = inf: must be a finite number > 0 [Hz]"),
    ],
)
def test_bode_rejects_bad_input(args, message):
    out = subprocess.run(
        [sys.executable, "-m", "ehsa", "bode", "pcomg2", *args], capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and message in out.stderr, out.stderr


def test_linearised_bandwidth_is_the_root_of_the_lti_gain_whatever_the_sweep():
    """The −3 dB point of the LTI model itself, not an interpolation between sweep
    points: the gain there is 10^(−3/20) of the DC gain, above it at every lower
    frequency, and the same from a sweep of 3 points or of 12."""
    from ehsa.linear import frequency_response

    s = ehsa.load_scenario("pcomg2", {"friction.model": "none", "solver.duration": 0.01})
    coarse, fine = bode(s, 1e-5, [1.0, 20.0, 100.0]), bode(s, 1e-5, np.logspace(0, 2.5, 12))
    band = coarse.bandwidth(linear=True)
    assert band == fine.bandwidth(linear=True)
    dc, at_band = np.abs(frequency_response(coarse.system, [0.0, band]))
    assert at_band / dc == pytest.approx(10 ** (-3 / 20), rel=1e-9)
    below = np.abs(frequency_response(coarse.system, np.linspace(0.01, 0.999, 200) * band))
    assert np.all(below / dc > 10 ** (-3 / 20))
    assert coarse.dense_frequency.size >= 200  # the linear curve is drawn densely


def test_nonlinear_bandwidth_is_refined_around_its_crossing():
    """From a coarse sweep, the nonlinear −3 dB point is located by more sweeps near the
    crossing: the same as from a fine sweep, and (frictionless, small amplitude) the
    linearised model's."""
    s = ehsa.load_scenario("pcomg2", {"friction.model": "none"})
    coarse, fine = bode(s, 1e-5, [1.0, 20.0, 100.0]), bode(s, 1e-5, np.logspace(0, 2.5, 12))
    assert coarse.bandwidth() == pytest.approx(fine.bandwidth(), rel=2e-3)
    assert coarse.bandwidth() == pytest.approx(coarse.bandwidth(linear=True), rel=5e-3)
    assert coarse.frequency.size > 3  # refinement runs were added
