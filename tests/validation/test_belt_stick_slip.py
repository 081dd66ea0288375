"""The belt-driven stick-slip oscillator: analytic limit cycle against ehsa's bench.

A mass ``m`` riding a belt at ``vb``, tied to ground by a spring ``k``; dry friction
``FSJ`` static, ``FDJ`` sliding, acting on ``v − vb``. Starting stuck at x = 0:

- **stick**: ``x = vb·t`` until the spring force reaches ``FSJ``, at ``x_b = FSJ/k``;
- **slip**: the mass falls behind the belt, friction ``+FDJ`` pulls it on, and
  ``m·x'' = −k·x + FDJ`` is harmonic about ``x_c = FDJ/k``, with ``ω = √(k/m)``:
  ``x = x_c + A·cos(ω·τ + φ)``, ``A = √((x_b − x_c)² + (vb/ω)²)``,
  ``cos φ = (x_b − x_c)/A``, ``sin φ = −vb/(A·ω)``. The velocity returns to ``vb`` at
  ``ω·τ = π − 2·φ``, at ``x_s = 2·x_c − x_b``, where ``|k·x_s| ≤ FSJ``: it sticks;
- **stick** again from ``x_s`` to ``x_b``: ``2·(x_b − x_c)/vb``.

So the cycle has slip duration ``(π − 2φ)/ω``, stick duration ``2(x_b − x_c)/vb``, their
sum the period, and peak ``x_c + A`` (see e.g. Popp & Stelter, Phil. Trans. R. Soc. A
332 (1990) 89-105, doi:10.1098/rsta.1990.0102). With the reference set and vb = 0.1 m/s:
slip 0.16302 s, stick 0.04 s, period 0.20302 s, peak 11.742 mm.
"""

import math

import numpy as np
import pytest


def analytic(k=1000.0, m=1.0, fs=10.0, fd=8.0, vb=0.1):
    omega = math.sqrt(k / m)
    xb, xc = fs / k, fd / k
    amplitude = math.hypot(xb - xc, vb / omega)
    phi = math.atan2(-vb / (amplitude * omega), (xb - xc) / amplitude)
    slip = (math.pi - 2 * phi) / omega
    stick = 2 * (xb - xc) / vb
    return {
        "first_stick": xb / vb,
        "slip": slip,
        "stick": stick,
        "period": slip + stick,
        "peak": xc + amplitude,
    }


def phases(result):
    """Start times of the stick and slip phases (velocity relative to the belt)."""
    stuck = (result.v - result.scenario.mechanism.belt_velocity) == 0.0
    changes = np.flatnonzero(np.diff(stuck.astype(int)))
    return result.t[changes + 1], stuck[changes + 1]


def test_analytic_cycle_of_the_reference_set():
    a = analytic()
    assert a["slip"] == pytest.approx(0.16302, abs=1e-5)
    assert a["period"] == pytest.approx(0.20302, abs=1e-5)
    assert a["peak"] == pytest.approx(0.011742, abs=1e-6)


@pytest.mark.parametrize("method, tolerance", [("event", 2e-5), ("fixed-step", 3e-4)])
def test_stick_and_slip_durations_period_and_peak(run, method, tolerance):
    r = run("belt-stick-slip", {"solver.method": method, "solver.output_dt": 1e-5})
    a = analytic()
    starts, stuck = phases(r)
    slip_starts, stick_starts = starts[~stuck], starts[stuck]
    assert slip_starts[0] == pytest.approx(a["first_stick"], abs=tolerance)
    slips = stick_starts - slip_starts[: stick_starts.size]
    sticks = slip_starts[1:] - stick_starts[: slip_starts.size - 1]
    assert slips.size >= 4 and sticks.size >= 4
    assert slips == pytest.approx(a["slip"], abs=tolerance)
    assert sticks == pytest.approx(a["stick"], abs=tolerance)
    assert np.diff(slip_starts) == pytest.approx(a["period"], abs=tolerance)
    assert np.max(r.x) == pytest.approx(a["peak"], abs=1e-6 if method == "event" else 2e-5)
