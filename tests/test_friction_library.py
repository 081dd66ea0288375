"""Karnopp, Stribeck and Dahl, directly (Karnopp 1985; Armstrong-Hélouvry et al. 1994;
Dahl 1968: see ehsa.blocks) and in the servo."""

import math

import numpy as np
import pytest

from ehsa import friction_map, reference_scenario
from ehsa.core import stepping as kernel
from ehsa.simulation import friction_arguments
from tests.conftest import EVERY_STEP


def coeffs(model, kind="ehsa", overrides=None):
    return friction_arguments(reference_scenario(kind, {"friction.model": model, **(overrides or {})}))


def test_karnopp_band_is_dt_scaled():
    kind, _, c = coeffs("karnopp")
    assert c.DV == pytest.approx(1e-6 * (2000 + 1400) / (2 * 10))
    _, _, halved = coeffs("karnopp", overrides={"solver.dt": 5e-7})
    assert halved.DV == pytest.approx(c.DV / 2)
    _, _, fixed = coeffs("karnopp", overrides={"friction.velocity_threshold": 1e-3})
    assert fixed.DV == 1e-3


def test_karnopp_law():
    kind, _, c = coeffs("karnopp")
    inside = 0.5 * c.DV
    assert kernel.friction_force(kind, inside, 1234.0, 0.0, 0.0, c) == 1234.0
    assert kernel.friction_force(kind, -inside, 5000.0, 0.0, 0.0, c) == 2000.0
    assert kernel.friction_force(kind, 2 * c.DV, -5000.0, 0.0, 0.0, c) == 1400.0


def test_karnopp_band_catches_a_stopping_mass():
    """From any speed above the band, a mass that is stopping (``Fatt·sgn(v) < FDJ``,
    ``|Fatt| ≤ FSJ``) lands inside ±DV: one step changes v by less than
    dt·(FSJ + FDJ)/m = 2·DV."""
    scenario = reference_scenario("mechanism", {"friction.model": "karnopp"})
    kind, _, c = friction_arguments(scenario)
    dt, m = scenario.solver.dt, scenario.mechanism.mass
    for v0 in np.linspace(c.DV, 3 * c.DV, 101):
        for fatt in (-0.999 * c.FSJ, 0.0, 0.999 * c.FDJ):
            v, steps = v0, 0
            while v >= c.DV and steps < 10_000:
                steps += 1
                v += dt * (fatt - kernel.friction_force(kind, v, fatt, 0.0, 0.0, c)) / m
            assert abs(v) < c.DV, (v0, fatt)


def test_stribeck_curve():
    kind, _, c = coeffs("stribeck")
    assert kernel.friction_force(kind, c.VS, 0.0, 0.0, 0.0, c) == pytest.approx(1400 + 600 / math.e)
    assert kernel.friction_force(kind, -50 * c.VS, 0.0, 0.0, 0.0, c) == pytest.approx(-1400)
    assert kernel.friction_force(kind, 0.0, 1999.0, 0.0, 0.0, c) == 1999.0
    assert kernel.friction_force(kind, 0.0, 2001.0, 0.0, 0.0, c) == 2000.0


def test_stribeck_servo_rests_exactly(run):
    r = run("pcomg2", {**EVERY_STEP, "friction.model": "stribeck"})
    rest = np.searchsorted(r.t, r.metrics["rest_time"])
    assert r.metrics["velocity_reversals"] == 0
    assert np.all(r.dxj[rest:] == 0.0) and np.all(r.xj[rest:] == r.xj[rest])


@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0])
def test_dahl_update_is_exact_over_a_displacement(alpha):
    _, _, c = coeffs("dahl", "mechanism", {"friction.dahl_exponent": alpha})
    one = kernel.dahl_force(0.0, 4e-5, c)
    F = 0.0
    for _ in range(400):
        F = kernel.dahl_force(F, 1e-7, c)
    assert F == pytest.approx(one, rel=1e-10)
    assert 0.0 < one < c.FDJ


@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0])
def test_dahl_stiffness_at_rest_is_sigma0_and_it_saturates_at_fdj(alpha):
    _, _, c = coeffs("dahl", "mechanism", {"friction.dahl_exponent": alpha})
    dx = 1e-10
    assert kernel.dahl_force(0.0, dx, c) / dx == pytest.approx(c.sigma0, rel=1e-4)
    assert kernel.dahl_force(0.0, -100.0, c) == pytest.approx(-c.FDJ, rel=1e-4)


def test_dahl_steady_friction_is_coulomb():
    scenario = reference_scenario("mechanism", {"friction.model": "dahl"})
    fm = friction_map(scenario, [1e-3], 1.0)
    moving = fm.velocity != 0
    assert np.allclose(fm.steady_force[moving], 8.0 * np.sign(fm.velocity[moving]), rtol=1e-12)


@pytest.mark.parametrize(
    "model, static",
    [
        ("stick-slip", 10.0),
        ("karnopp", 10.0),
        ("stribeck", 10.0),
        ("discontinuous", 0.0),
        ("hyperviscous", 0.0),
        ("lugre", 0.0),
        ("dahl", 0.0),
    ],
)
def test_friction_map_static_band(model, static):
    fm = friction_map(reference_scenario("mechanism", {"friction.model": model}), [1e-3], 1.0)
    assert fm.static_force == static


def test_bristle_laws_enter_the_stability_bound():
    from ehsa.scenario import explicit_step_limit

    plain = reference_scenario("ehsa")
    lugre = reference_scenario("ehsa", {"friction.model": "lugre"})
    f = lugre.friction
    assert lugre.dt_limit == pytest.approx(
        explicit_step_limit(10.0, plain.hydraulic_damping + f.sigma1, f.sigma0)
    )
    assert lugre.dt_limit < plain.dt_limit
    assert explicit_step_limit(2.0, 0.0, 8.0) == pytest.approx(2 * math.sqrt(2.0 / 8.0))
    assert explicit_step_limit(2.0, 4.0, 0.0) == pytest.approx(1.0)


def test_step_limit_is_the_edge_of_stability():
    """Just below the bound the free mass–spring–damper decays; just above it grows."""
    m, c, k = 1.0, 30.0, 1e5
    from ehsa.scenario import explicit_step_limit

    limit = explicit_step_limit(m, c, k)
    for factor, grows in [(0.99, False), (1.01, True)]:
        dt, x, v = factor * limit, 1.0, 0.0
        for _ in range(20000):
            v += dt * (-k * x - c * v) / m
            x += dt * v
        assert (not abs(x) <= 1.0) == grows
