"""The frictionless, unsaturated servo against the exact response of its linear system.

With ``friction.model = "none"``, no current or pressure saturation and no end stop,
SPEC §2 is the linear time-invariant system with state ``(XS, XJ, DXJ)``::

    dXS/dt  = (GM/KFS·GAP·(Com − XJ) − XS)/TS
    dXJ/dt  = DXJ
    dDXJ/dt = (AJ·GP·XS − (AJ²·GP/GQ + CJ)·DXJ − FR)/MJ

whose response to constant inputs scipy.signal computes exactly (matrix exponential).
SPEC §4's stepping is first order, so halving ``dt`` must halve the error.
"""

import numpy as np
import pytest
from scipy import signal

FRICTIONLESS = {"friction.model": "none", "solver.duration": 0.03}


def exact_response(result):
    """``XJ(t)`` of the linear system for the scenario's constant command and load."""
    s = result.scenario
    v, a = s.servovalve, s.actuator
    position_gain = v.torque_motor_gain / v.feedback_spring * s.controller.proportional_gain
    damping = a.piston_area**2 * v.pressure_gain / v.flow_gain + a.viscous_coefficient
    A = [
        [-1 / v.time_constant, -position_gain / v.time_constant, 0.0],
        [0.0, 0.0, 1.0],
        [a.piston_area * v.pressure_gain / a.mass, 0.0, -damping / a.mass],
    ]
    B = [[position_gain / v.time_constant, 0.0], [0.0, 0.0], [0.0, -1 / a.mass]]
    system = signal.StateSpace(A, B, [[0.0, 1.0, 0.0]], [[0.0, 0.0]])
    inputs = np.column_stack([result.com, result.fr])
    _, xj, _ = signal.lsim(system, inputs, result.t)
    return xj


def max_error(result):
    return np.max(np.abs(result.xj - exact_response(result)))


@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_frictionless_servo_matches_the_linear_system(run, case):
    r = run(case, {**FRICTIONLESS, "solver.dt": 1e-7})
    s = r.scenario
    # the premise: nothing saturates
    assert np.max(np.abs(r.cor)) < s.controller.current_limit
    assert np.max(np.abs(r.p12)) < s.servovalve.supply_pressure
    assert np.max(np.abs(r.xs)) < s.servovalve.spool_limit
    scale = np.max(np.abs(r.xj))
    assert max_error(r) < 5e-5 * scale


@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_stepping_converges_at_first_order(run, case):
    errors = [max_error(run(case, {**FRICTIONLESS, "solver.dt": dt})) for dt in (4e-7, 2e-7, 1e-7)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert ratios == pytest.approx([2.0, 2.0], abs=0.02)
