"""The Coulomb-damped free oscillator: analytic solution against ehsa's bench.

A mass ``m`` on a spring ``k``, released at rest from ``x0``, with dry friction ``FDJ``
sliding and ``FSJ`` static. Within a half cycle the velocity keeps its sign ``s``, the
friction is the constant ``s·FDJ`` and the motion is harmonic about the shifted centre
``−s·FDJ/k``. Released at rest at ``x_n > 0``, it moves with ``s = −1``::

    x(t) = FDJ/k + (x_n − FDJ/k)·cos(ω·(t − t_n)),     ω = √(k/m)

so after a half period ``π/ω`` it turns at ``x_{n+1} = −(x_n − 2·FDJ/k)``: the
amplitude falls by ``2·FDJ/k`` per half cycle (a linear decay, not exponential). At
each turning point the mass is at rest with ``Fatt = −k·x_n``; it stays there for good
once ``|k·x_n| ≤ FSJ``. With the bench's reference set (m = 1 kg, k = 1 kN/m, FSJ = 10 N,
FDJ = 8 N) and x0 = 50 mm: turning points 50, −34, 18, −2 mm; it stops at −2 mm at
``t = 3π/ω = 0.2980 s``. (See e.g. Den Hartog, Mechanical Vibrations, §2.10.)
"""

import math

import numpy as np
import pytest


def analytic(x0, k, m, fs, fd):
    """Turning points, their times, and the rest position and time."""
    omega = math.sqrt(k / m)
    points, x = [x0], x0
    while abs(k * x) > fs:
        x = -(x - math.copysign(2 * fd / k, x))
        points.append(x)
    times = [n * math.pi / omega for n in range(len(points))]
    return points, times


def test_analytic_sequence_of_the_reference_set():
    points, times = analytic(0.05, 1000.0, 1.0, 10.0, 8.0)
    assert points == pytest.approx([0.05, -0.034, 0.018, -0.002])
    assert times[-1] == pytest.approx(0.29804, abs=1e-5)


def test_event_reference_is_the_analytic_solution(run):
    r = run("coulomb-oscillator", {"solver.method": "event"})
    m = r.scenario.mechanism
    points, times = analytic(m.initial_position, m.stiffness, m.mass, 10.0, 8.0)
    assert r.metrics["final_position"] == pytest.approx(points[-1], abs=1e-9)
    assert r.metrics["rest_time"] == pytest.approx(times[-1], abs=1e-8)
    omega = math.sqrt(m.stiffness / m.mass)
    for n in range(len(points) - 1):  # every half cycle, point by point
        inside = (r.t > times[n]) & (r.t < times[n + 1])
        centre = math.copysign(8.0 / m.stiffness, points[n])
        expected = centre + (points[n] - centre) * np.cos(omega * (r.t[inside] - times[n]))
        assert np.max(np.abs(r.x[inside] - expected)) < 1e-9
    assert r.metrics["friction_work"] == pytest.approx(
        0.5 * m.stiffness * (points[0] ** 2 - points[-1] ** 2), rel=1e-9
    )  # all energy lost


def test_fixed_step_stick_slip_stops_where_the_analysis_says(run):
    r = run("coulomb-oscillator")
    points, times = analytic(0.05, 1000.0, 1.0, 10.0, 8.0)
    dt = r.scenario.solver.dt
    assert r.metrics["final_position"] == pytest.approx(points[-1], abs=1e-6)
    assert r.metrics["rest_time"] == pytest.approx(times[-1], abs=10 * dt)
    rest = np.searchsorted(r.t, r.metrics["rest_time"])
    assert np.all(r.v[rest:] == 0.0) and np.all(r.x[rest:] == r.x[rest])
