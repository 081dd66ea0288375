"""The frictionless, unsaturated servo against the exact response of its linear system.

With ``friction.model = "none"``, no current or pressure saturation and no end stop,
SPEC §2 is a linear time-invariant system. With ``K = GM/KFS`` [m/A], the effective
pressure gain ``GPe = GP/(1 + GP·CL/GQ)`` (piston leakage ``CL``), the current
``Cor = GAP·(Com − XJ) − GDJ·DXJ`` (``GDJ`` for the p-speed controller only) and the
load ``FR + KA·XJ``::

    instantaneous:  XS = K·Cor
    first-order:    dXS/dt = (K·Cor − XS)/TS
    second-order:   d²XS/dt² = ωS²·(K·Cor − XS) − 2·ζS·ωS·dXS/dt
    jack:           MJ·dDXJ/dt = AJ·GPe·XS − (AJ²·GPe/GQ + CJ)·DXJ − FR − KA·XJ

scipy.signal computes its response to constant inputs exactly (matrix exponential).
SPEC §4's stepping is first order, so halving ``dt`` must halve the error.
"""

import numpy as np
import pytest
from scipy import signal

FRICTIONLESS = {"friction.model": "none", "solver.duration": 0.03}


def linear_system(scenario) -> signal.StateSpace:
    """The LTI system from (Com, FR) to XJ; states [XS, dXS,] XJ, DXJ."""
    v, a, c = scenario.servovalve, scenario.actuator, scenario.controller
    k = v.torque_motor_gain / v.feedback_spring
    gpe = v.pressure_gain / (1 + v.pressure_gain * a.leakage_coefficient / v.flow_gain)
    damping = a.piston_area**2 * gpe / v.flow_gain + a.viscous_coefficient
    gdj = c.speed_gain if c.kind == "p-speed" else 0.0
    gap, m, force = c.proportional_gain, a.mass, a.piston_area * gpe
    # jack rows over (XJ, DXJ) given XS; spool rows given Cor = gap·(Com − XJ) − gdj·DXJ
    if v.dynamics == "instantaneous":
        A = [[0, 1], [-(force * k * gap + a.aerodynamic_stiffness) / m, -(damping + force * k * gdj) / m]]
        B = [[0, 0], [force * k * gap / m, -1 / m]]
        C = [[1, 0]]
    elif v.dynamics == "first-order":
        ts = v.time_constant
        A = [
            [-1 / ts, -k * gap / ts, -k * gdj / ts],
            [0, 0, 1],
            [force / m, -a.aerodynamic_stiffness / m, -damping / m],
        ]
        B = [[k * gap / ts, 0], [0, 0], [0, -1 / m]]
        C = [[0, 1, 0]]
    else:
        w, z = v.natural_frequency, v.damping_ratio
        A = [
            [0, 1, 0, 0],
            [-(w**2), -2 * z * w, -(w**2) * k * gap, -(w**2) * k * gdj],
            [0, 0, 0, 1],
            [force / m, 0, -a.aerodynamic_stiffness / m, -damping / m],
        ]
        B = [[0, 0], [w**2 * k * gap, 0], [0, 0], [0, -1 / m]]
        C = [[0, 0, 1, 0]]
    return signal.StateSpace(A, B, C, [[0, 0]])


def exact_response(result):
    """``XJ(t)`` of the linear system for the scenario's command and load signal."""
    s = result.scenario
    load_signal = np.array([s.load.value(t) for t in result.t])
    _, xj, _ = signal.lsim(linear_system(s), np.column_stack([result.com, load_signal]), result.t)
    return xj


def max_error(result):
    return np.max(np.abs(result.xj - exact_response(result)))


VARIANTS = {
    "first-order": {},
    "instantaneous": {"servovalve.dynamics": "instantaneous", "command.amplitude": 1e-5},
    "second-order": {"servovalve.dynamics": "second-order"},
    "leakage, aerodynamic spring, speed loop": {
        "actuator.leakage_coefficient": 2e-12,
        "actuator.aerodynamic_stiffness": 2e8,
        "controller.kind": "p-speed",
    },
}


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_frictionless_servo_matches_the_linear_system(run, case, variant):
    r = run(case, {**FRICTIONLESS, **VARIANTS[variant], "solver.dt": 1e-7})
    s = r.scenario
    # the premise: nothing saturates
    assert np.max(np.abs(r.cor)) < s.controller.current_limit
    assert np.max(np.abs(r.p12)) < s.servovalve.supply_pressure
    assert np.max(np.abs(r.xs)) < s.servovalve.spool_limit
    scale = np.max(np.abs(r.xj))
    assert max_error(r) < 1e-4 * scale


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_stepping_converges_at_first_order(run, case, variant):
    errors = [
        max_error(run(case, {**FRICTIONLESS, **VARIANTS[variant], "solver.dt": dt}))
        for dt in (4e-7, 2e-7, 1e-7)
    ]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert ratios == pytest.approx([2.0, 2.0], abs=0.05)


LIBRARY_VARIANTS = {
    "pi": {"controller.kind": "pi"},
    "pid": {
        "controller.kind": "pid",
        "command.kind": "ramp",
        "command.initial": 0.0,
        "command.amplitude": 2e-4,
        "command.time": 0.0,
        "command.duration": 0.01,
    },
    "compressible": {"actuator.fluid": "compressible"},
    "orifice at null": {"servovalve.characteristic": "orifice", "command.amplitude": 1e-6},
}


@pytest.mark.parametrize("variant", LIBRARY_VARIANTS)
def test_library_linearisation_matches_the_stepping(run, variant):
    """ehsa.linear's LTI (controller states, compressible pressure, gains at null)
    against the fixed-step model, frictionless and unsaturated (the PID follows a ramp:
    a step would kick its derivative into saturation)."""
    from ehsa import linear_system as library

    r = run("pcomg2", {**FRICTIONLESS, **LIBRARY_VARIANTS[variant], "solver.dt": 1e-7})
    _, xj, _ = signal.lsim(library(r.scenario), np.column_stack([r.com, np.zeros_like(r.t)]), r.t)
    tolerance = 2e-3 if variant == "orifice at null" else 1e-4
    assert np.max(np.abs(r.xj - xj)) < tolerance * np.max(np.abs(r.xj))


@pytest.mark.parametrize("variant", VARIANTS)
def test_library_linearisation_equals_the_hand_derived_system(variant):
    import ehsa
    from ehsa.linear import command_response

    s = ehsa.load_scenario("pcomg2", VARIANTS[variant])
    hand = linear_system(s)
    frequencies = np.logspace(-1, 3, 20)
    expected = [
        (hand.C @ np.linalg.solve(2j * np.pi * f * np.eye(len(hand.A)) - hand.A, hand.B[:, 0]))[0]
        for f in frequencies
    ]
    assert np.allclose(command_response(s, frequencies), expected, rtol=1e-9)
