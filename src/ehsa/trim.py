"""The servomechanism's initial state: as given, or trimmed to equilibrium.

Trim (``solver.initial_state = "trim"``) finds the rest state under the command and the
load at t = 0 with no friction force needed (``Fatt = 0``): ``DXJ = 0``, the spool at
its target ``XS = GM/KFS·Cor``, and the jack force balancing the load,
``AJ·P12(XS) = FR + KA·XJ``, where ``P12(XS)`` is the valve's pressure at zero piston
flow (its characteristic, leakage included). With an integral term the error is zero and
the integral holds the current; without one the jack settles where the proportional
current makes that balance. Both are one-dimensional roots (scipy's brentq). A
compressible fluid starts with the chambers at ``(PS + PR)/2 ± P12/2``.
"""

import math

from .coefficients import kernel_id, servovalve_coefficients
from .core import stepping as kernel
from .errors import ScenarioError


def _static_force(scenario, cor: float) -> float:
    """``AJ·P12`` [N] at rest with the spool settled at ``GM/KFS·cor``: the valve's
    characteristic at zero piston flow, its leakage included."""
    v, a = scenario.servovalve, scenario.actuator
    xs = v.torque_motor_gain / v.feedback_spring * cor
    p12 = kernel.differential_pressure(
        kernel_id(scenario.blocks.characteristic),
        xs,
        0.0,
        a.piston_area,
        a.leakage_coefficient,
        servovalve_coefficients(v),
    )
    return a.piston_area * p12


def force_per_current(scenario) -> float:
    """The jack force at rest per ampere of settled current near null [N/A]."""
    small = 1e-6 * scenario.controller.current_limit
    return _static_force(scenario, small) / small


def initial_state(scenario) -> kernel.InitialState:
    """The state at t = 0 of a servomechanism scenario; ``ScenarioError`` naming why
    where a trim has no equilibrium."""
    v, a, c = scenario.servovalve, scenario.actuator, scenario.controller
    middle = 0.5 * (v.supply_pressure + v.return_pressure)
    if scenario.solver.initial_state == "given":
        return kernel.InitialState(
            xs=v.initial_position,
            dxs=0.0,
            xj=a.initial_position,
            v=a.initial_velocity,
            integral=0.0,
            p1=middle,
            p2=middle,
        )
    from scipy.optimize import brentq  # only trimming needs scipy: keep start-up light

    com, fr, ka = scenario.command.value(0.0), scenario.load.value(0.0), a.aerodynamic_stiffness
    limit = c.current_limit
    if abs(com) > a.stroke_limit:
        raise _no_trim(
            f"the command at t = 0, {com:.4g} m, lies beyond ±actuator.stroke_limit = {a.stroke_limit:.4g} m"
        )
    integral = scenario.blocks.controller.integral
    if integral:
        xj = com
        residual = lambda cor: _static_force(scenario, cor) - fr - ka * xj  # noqa: E731
        bracket = (-limit, limit)
    else:

        def residual(xj):
            cor = min(max(c.proportional_gain * (com - xj), -limit), limit)
            return _static_force(scenario, cor) - fr - ka * xj

        bracket = (-a.stroke_limit, a.stroke_limit)
    if residual(bracket[0]) * residual(bracket[1]) > 0:
        raise _no_trim(_why_no_equilibrium(scenario, com, fr + ka * com, integral))
    # the tolerance scaled to the unknown: the root finder never chases denormals
    root, found = brentq(
        residual, *bracket, xtol=1e-18 * bracket[1], rtol=8.9e-16, maxiter=500, full_output=True, disp=False
    )
    if not found.converged or not math.isfinite(root):
        raise _no_trim(
            f"the equilibrium equation cannot be solved between {bracket[0]:.4g} and "
            f"{bracket[1]:.4g} ({found.flag}): a parameter is beyond the range trim can follow"
        )
    if integral:
        cor, integral_state = root, root
    else:
        xj, integral_state = root, 0.0
        cor = c.proportional_gain * (com - xj)
    if abs(cor) >= limit:
        raise _no_trim(f"the current {cor:.4g} A it needs reaches controller.current_limit = {limit:.4g} A")
    xs = v.torque_motor_gain / v.feedback_spring * cor
    p1, p2 = scenario.blocks.fluid.chamber_pressures(middle, _static_force(scenario, cor) / a.piston_area)
    return kernel.InitialState(xs=xs, dxs=0.0, xj=xj, v=0.0, integral=integral_state, p1=p1, p2=p2)


def _no_trim(why: str):
    return ScenarioError(f"solver.initial_state = 'trim': no equilibrium at t = 0: {why}")


def _why_no_equilibrium(scenario, com: float, load: float, integral: bool) -> str:
    """The limit that leaves no equilibrium: the jack's force, the current, or (without
    an integral term) the stroke the proportional error would need."""
    v, a, c = scenario.servovalve, scenario.actuator, scenario.controller
    span, formula = scenario.blocks.characteristic.pressure_span(v)
    most = a.piston_area * span
    if abs(load) >= most:
        return f"the load {load:.4g} N exceeds the jack's largest force AJ·{formula} = {most:.4g} N"
    at_limit = abs(_static_force(scenario, c.current_limit))
    if abs(load) >= at_limit:
        return (
            f"the load {load:.4g} N needs more than the {at_limit:.4g} N the valve gives at "
            f"controller.current_limit = {c.current_limit:.4g} A"
        )
    return (
        f"the proportional error that holds the load {load:.4g} N would put the jack beyond "
        f"±actuator.stroke_limit = {a.stroke_limit:.4g} m"
    )
