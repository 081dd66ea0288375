"""SPEC §4 (the reference stepping) and §5 (outputs and metrics), property by property."""

import numpy as np
import pytest

from tests.conftest import EVERY_STEP


def test_end_stop_holds_the_jack(run):
    """Commanded beyond a 0.1 mm stroke, the jack stops exactly on it, at rest, and the
    stop (not friction) carries the active force."""
    r = run("pcomg2", {**EVERY_STEP, "actuator.stroke_limit": 1e-4, "solver.duration": 0.03})
    xjm = r.scenario.actuator.stroke_limit
    assert np.max(r.xj) == xjm
    on_stop = np.flatnonzero(r.xj == xjm)
    assert on_stop.size > 1000 and np.all(np.diff(on_stop) == 1)  # it stays there
    assert np.all(r.dxj[on_stop] == 0.0)
    pressed = on_stop[r.fatt[on_stop] > 0.0]
    assert pressed.size > 1000
    assert np.all(r.ff[pressed] == 0.0)


def test_end_stop_holds_against_a_load(run):
    r = run("pcarg2", {**EVERY_STEP, "actuator.stroke_limit": 5e-6})
    assert np.min(r.xj) == -5e-6
    assert r.metrics["rest_time"] is not None
    assert r.metrics["velocity_reversals"] == 0


def test_spool_end_stops(run):
    """A large command and current drive the spool onto XSM and no further; the jack
    speed is then bounded by the flow at full opening, GQ·XSM/AJ."""
    r = run("pcomg2", {"command.amplitude": 0.01, "controller.current_limit": 0.1, "solver.duration": 0.03})
    v, a = r.scenario.servovalve, r.scenario.actuator
    assert np.max(np.abs(r.xs)) == v.spool_limit
    assert np.max(r.dxj) <= v.flow_gain * v.spool_limit / a.piston_area


def test_current_saturation(run):
    r = run("pcomg2", {"command.amplitude": 0.01, "solver.duration": 0.01})
    assert np.max(r.cor) == r.scenario.controller.current_limit


def test_instantaneous_spool_follows_the_current_eq1(run):
    """Eq. 1: ``XS[i+1] = GM/KFS·Cor[i]``; at t = 0 it opens fully and P12 saturates."""
    r = run("pcomg2", {**EVERY_STEP, "servovalve.dynamics": "instantaneous", "solver.duration": 0.03})
    v = r.scenario.servovalve
    assert np.array_equal(r.xs[1:], v.torque_motor_gain / v.feedback_spring * r.cor[:-1])
    assert r.p12[0] == v.supply_pressure


def test_first_order_spool_lags_the_current(run):
    r = run("pcomg2", EVERY_STEP)
    v = r.scenario.servovalve
    target = v.torque_motor_gain / v.feedback_spring * r.cor[:-1]
    expected = r.xs[:-1] + r.scenario.solver.dt * (target - r.xs[:-1]) / v.time_constant
    assert np.array_equal(r.xs[1:], expected)


@pytest.mark.parametrize("preset", ["pcomg2", "pcomg2-md", "pcarg2-mv", "pcarg2-ls"])
def test_metrics_follow_their_definitions(run, preset):
    """SPEC §5, recomputed from every-step traces."""
    r = run(preset, EVERY_STEP)
    m, dt = r.metrics, r.scenario.solver.dt
    assert m["final_error"] == r.com[-1] - r.xj[-1]
    assert m["velocity_reversals"] == np.count_nonzero(r.dxj[:-1] * r.dxj[1:] < 0.0)
    assert m["friction_work"] == pytest.approx(np.sum(r.ff[:-1] * r.dxj[:-1]) * dt, rel=1e-12)
    moving = np.flatnonzero(r.dxj != 0.0)
    expected_rest = None if r.dxj[-1] != 0.0 else r.t[moving[-1] + 1] if moving.size else 0.0
    assert m["rest_time"] == expected_rest
    nonzero = np.flatnonzero(r.err != 0.0)
    flips = nonzero[1:][r.err[nonzero[1:]] * r.err[nonzero[:-1]] < 0.0]
    assert m["error_sign_change_time"] == (r.t[flips[0]] if flips.size else None)
    assert m["steps"] == r.t.size - 1


@pytest.mark.parametrize("preset", ["pcomg2", "pcarg2-md"])
def test_coarse_traces_sample_the_every_step_run(run, preset):
    """Rows 0, k, 2k, … and always N; metrics do not depend on the sampling."""
    fine = run(preset, EVERY_STEP)
    coarse = run(preset, {"solver.output_dt": 7e-6})
    rows = np.append(np.arange(0, 60001, 7), 60000)
    assert coarse.t.size == rows.size and coarse.t[-1] == fine.t[-1]
    for name in ("t", "com", "xj", "dxj", "xs", "p12", "qj", "cor", "fr", "fatt", "ff"):
        assert np.array_equal(getattr(coarse, name), getattr(fine, name)[rows]), name
    assert coarse.metrics == fine.metrics


def test_trace_rows_hold_the_state_and_what_its_step_computes(run):
    r = run("pcomg2", EVERY_STEP)
    s = r.scenario
    a, v = s.actuator, s.servovalve
    assert r.t[0] == 0.0 and r.xj[0] == 0.0 and r.dxj[0] == 0.0 and r.xs[0] == 0.0
    assert np.array_equal(r.qj, a.piston_area * r.dxj)
    assert np.array_equal(r.fatt, a.piston_area * r.p12 - r.fr - a.viscous_coefficient * r.dxj)
    assert np.allclose(
        r.cor,
        np.clip(
            s.controller.proportional_gain * r.err, -s.controller.current_limit, s.controller.current_limit
        ),
        rtol=0,
        atol=1e-18,
    )
    assert np.all(np.abs(r.p12) <= v.supply_pressure)


def test_signal_switches_at_its_grid_index(run):
    """A step at T takes its new value from index round(T/dt)."""
    r = run("pcomg2", {**EVERY_STEP, "command.time": 0.0100004, "solver.duration": 0.02})
    switch = np.flatnonzero(r.com == 2e-4)[0]
    assert switch == 10000
    assert np.all(r.com[:switch] == 0.0)
