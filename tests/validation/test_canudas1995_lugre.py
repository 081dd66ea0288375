"""LuGre's properties, as Canudas de Wit, Olsson, Åström and Lischinsky state them.

C. Canudas de Wit, H. Olsson, K. J. Åström, P. Lischinsky, "A new model for control of
systems with friction", IEEE Trans. Autom. Control 40 (1995) 419-425,
doi:10.1109/9.376053: ``dz/dt = v − σ0·|v|·z/g(v)``, ``F = σ0·z + σ1·dz/dt + σ2·v``.

- Steady state (their Eq. 4): at constant ``v``, ``z → g(v)·sgn(v)/σ0`` and
  ``F → g(v)·sgn(v) + σ2·v``: the static Stribeck curve (σ2·v is the mechanism's own
  viscous coefficient in ehsa).
- Presliding: for small displacements ``z ≈ x`` and ``F ≈ σ0·x``: a spring of stiffness
  σ0 (their Fig. 2 and "presliding displacement").
- Dissipativity (their Property 2): the map ``v → z`` is passive, and the friction work
  over a closed cycle is non-negative.
"""

import numpy as np
import pytest

from ehsa import friction_map, reference_scenario
from ehsa.core import stepping as kernel
from ehsa.simulation import friction_arguments

BENCH = reference_scenario("mechanism", {"friction.model": "lugre"})
KIND, _, COEFFS = friction_arguments(BENCH)


def test_steady_state_is_the_stribeck_curve():
    fm = friction_map(BENCH, [1e-3], 1.0)
    f = BENCH.friction
    expected = np.sign(fm.velocity) * kernel.stribeck_curve(
        fm.velocity, f.static_force, f.dynamic_force, f.stribeck_velocity
    )
    moving = fm.velocity != 0
    assert np.allclose(fm.steady_force[moving], expected[moving], rtol=1e-12, atol=0)
    assert fm.static_force == 0.0  # no static band: LuGre presslides instead


def test_steady_state_is_reached_by_stepping_at_constant_velocity():
    v = np.full(200_001, 3e-3)
    ff = kernel.friction_under_motion(KIND, v, np.zeros_like(v), 0.0, 1e-5, COEFFS)
    f = BENCH.friction
    assert ff[-1] == pytest.approx(
        kernel.stribeck_curve(3e-3, f.static_force, f.dynamic_force, f.stribeck_velocity), rel=1e-9
    )


def test_bristle_update_is_exact_for_a_held_velocity():
    """One step of 1 ms equals a thousand of 1 µs: the exponential update is the exact
    solution, so it is stable at any step."""
    one = kernel.lugre_bristles(0.0, 2e-3, 1e-3, COEFFS)
    z = 0.0
    for _ in range(1000):
        z = kernel.lugre_bristles(z, 2e-3, 1e-6, COEFFS)
    assert z == pytest.approx(one, rel=1e-12)
    assert kernel.lugre_bristles(0.0, 2e-3, 1e9, COEFFS) == pytest.approx(
        kernel.stribeck_curve(2e-3, 10.0, 8.0, 1e-2) / COEFFS.sigma0, rel=1e-15
    )


def test_presliding_is_a_spring_of_stiffness_sigma0(run):
    """A constant force far below breakaway: the mass settles at x = F/σ0."""
    force = 0.01  # N, 0.1 % of FDJ
    r = run(
        "lugre-presliding",
        {
            "force.kind": "step",
            "force.initial": 0.0,
            "force.amplitude": force,
            "force.time": 0.0,
            "mechanism.damping": 50.0,
        },
    )
    assert r.x[-1] * r.scenario.friction.sigma0 / force == pytest.approx(1.0, abs=2e-3)
    assert r.ff[-1] == pytest.approx(force, rel=1e-3)


def test_presliding_preset_stays_within_the_bristle_range(run):
    r = run("lugre-presliding")
    f = r.scenario.friction
    amplitude = r.scenario.force.amplitude
    assert np.max(np.abs(r.x)) < 1.5 * amplitude / f.sigma0  # a spring, not sliding
    assert np.max(np.abs(r.x)) > 0.5 * amplitude / f.sigma0


def test_breakaway_near_the_static_force(run):
    r = run("lugre-breakaway")
    f = r.scenario.friction
    sliding = np.flatnonzero(r.v > 10 * f.stribeck_velocity)[0]
    assert f.dynamic_force < r.force[sliding] < 1.2 * f.static_force


@pytest.mark.parametrize("amplitude", [2e-6, 4e-5, 2e-3])
@pytest.mark.parametrize("model", ["lugre", "dahl"])
def test_friction_work_over_a_closed_cycle_is_non_negative(model, amplitude):
    scenario = reference_scenario("mechanism", {"friction.model": model})
    fm = friction_map(scenario, [amplitude], 1.0, periods=6)
    assert fm.loop_energy(amplitude) > 0.0


def test_closed_cycle_work_of_the_bench_is_non_negative(run):
    """The presliding preset's force is periodic; over its last period, the work done
    by friction on the mass is dissipated, not produced."""
    r = run("lugre-presliding", {"solver.output_dt": 1e-5})
    last = r.t >= r.t[-1] - 1.0
    x, ff = r.x[last], r.ff[last]
    assert np.sum(0.5 * (ff[1:] + ff[:-1]) * np.diff(x)) > 0.0
