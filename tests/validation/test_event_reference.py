"""The event-located exact reference, and the fixed-step models converging to it.

The frictionless, unsaturated servo is linear, so the reference must equal the exact
response of its LTI system (scipy.signal, see test_linear_response.py) to the
integrator's tolerance. With friction, SPEC §4's stepping is first order: the stick-slip
model's error against the reference halves with ``dt``. Karnopp's model (Karnopp, J.
Dyn. Syst. Meas. Control 107 (1985) 100-103) with its band scaled with ``dt`` reaches
the same first order once the band is narrow enough that the slow drift it allows
inside the band no longer spans the static band. The discontinuous model tends to the
sliding-mode (Filippov) solution (SPEC §6), slowly.
"""

import numpy as np
import pytest

from ehsa import Deviation
from tests.validation.test_linear_response import exact_response


@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_frictionless_reference_is_the_exact_linear_response(run, case):
    r = run(case, {"friction.model": "none", "solver.method": "event", "solver.duration": 0.03})
    assert np.max(np.abs(r.xj - exact_response(r))) < 1e-9 * np.max(np.abs(r.xj))


def deviations(run, case, model, levels, base_dt):
    reference = run(
        case,
        {
            "solver.method": "event",
            "friction.model": "discontinuous"
            if model == "discontinuous"
            else "stick-slip"
            if model in ("stick-slip", "karnopp")
            else model,
        },
    )
    return [
        Deviation.between(run(case, {"friction.model": model, "solver.dt": base_dt / 2**j}), reference)
        for j in levels
    ]


@pytest.mark.parametrize(
    "case, dt", [("pcomg2", 1e-6), ("pcarg2", 1e-6), ("coulomb-oscillator", 1e-5), ("belt-stick-slip", 1e-5)]
)
def test_stick_slip_converges_at_first_order(run, case, dt):
    d = deviations(run, case, "stick-slip", range(4), dt)
    order = np.log2(d[0].position / d[-1].position) / 3
    assert order == pytest.approx(1.0, abs=0.15)
    assert all(d[j + 1].position < d[j].position for j in range(3))
    assert d[-1].final < d[0].final / 6
    if d[0].rest_time is not None:  # the servo cases and the oscillator rest
        assert d[-1].rest_time < d[0].rest_time / 4


@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_karnopp_converges_at_first_order_once_its_band_is_narrow(run, case):
    d = deviations(run, case, "karnopp", range(3, 6), 1e-6)
    ratios = [d[j].position / d[j + 1].position for j in range(2)]
    assert ratios == pytest.approx([2, 2], abs=0.3)


def test_karnopp_drifts_where_the_stop_rule_rests(run):
    """At the reference step Karnopp's frozen velocity drifts ~µm; stick-slip is exact
    to 3e-8 m."""
    (karnopp,) = deviations(run, "pcomg2", "karnopp", [0], 1e-6)
    (stick_slip,) = deviations(run, "pcomg2", "stick-slip", [0], 1e-6)
    assert karnopp.position > 20 * stick_slip.position
    assert run("pcomg2", {"friction.model": "karnopp"}).metrics["rest_time"] is None


def test_discontinuous_tends_to_the_filippov_solution(run):
    d = deviations(run, "pcomg2", "discontinuous", [0, 2, 4], 1e-6)
    assert d[0].position > d[1].position > d[2].position
    assert d[2].position < d[0].position / 2


def test_filippov_reference_rests_where_stick_slip_with_fsj_equal_fdj_rests(run):
    filippov = run("pcomg2", {"solver.method": "event", "friction.model": "discontinuous"})
    equal = run("pcomg2", {"solver.method": "event", "friction.static_force": 1400.0})
    assert np.array_equal(filippov.xj, equal.xj)
    assert filippov.metrics["rest_time"] == equal.metrics["rest_time"]


@pytest.mark.parametrize("preset", ["pcomg2", "pcarg2", "pcarg2-ls"])
def test_reference_rests_exactly_inside_the_static_band(run, preset):
    r = run(preset, {"solver.method": "event"})
    fixed = run(preset)
    rest = np.searchsorted(r.t, r.metrics["rest_time"], side="right")
    assert np.all(r.dxj[rest:] == 0.0) and np.all(r.xj[rest:] == r.xj[-1])
    assert r.metrics["rest_time"] == pytest.approx(fixed.metrics["rest_time"], abs=2e-5)
    assert r.metrics["final_error"] == pytest.approx(fixed.metrics["final_error"], rel=0.01)
    assert r.metrics["friction_work"] == pytest.approx(fixed.metrics["friction_work"], rel=0.01)


def test_reference_holds_the_end_stop(run):
    r = run("pcomg2", {"solver.method": "event", "actuator.stroke_limit": 1e-4, "solver.duration": 0.03})
    assert np.max(r.xj) == 1e-4
    on_stop = r.xj == 1e-4
    assert np.all(r.dxj[on_stop] == 0.0) and np.all(r.ff[on_stop & (r.fatt > 0)] == 0.0)


def test_reference_follows_the_saturations(run):
    """A large command saturates the current and the spool; the reference and the
    fixed-step run agree within the stepping's first-order error."""
    overrides = {"command.amplitude": 0.01, "controller.current_limit": 0.1, "solver.duration": 0.03}
    r = run("pcomg2", {**overrides, "solver.method": "event"})
    fixed = run("pcomg2", {**overrides, "solver.dt": 2.5e-7})
    assert np.max(np.abs(r.xs)) == r.scenario.servovalve.spool_limit
    assert np.max(np.abs(r.xj - fixed.xj)) < 1e-3 * np.max(np.abs(r.xj))
