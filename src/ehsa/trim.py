"""The servomechanism's initial state: as given, or trimmed to equilibrium.

Trim (``solver.initial_state = "trim"``) finds the rest state under the command and the
load at t = 0, with no friction force needed (``Fatt = 0``): ``DXJ = 0``, the spool at
its target ``XS = GM/KFS·Cor``, and the jack force ``AJ·P12 = FR + KA·XJ`` with
``P12 = GP·XS/(1 + GP·CL/GQ)``. With an integral term the error is zero and the integral
holds the current; without one the jack settles where ``g·GAP·(Com − XJ) = FR + KA·XJ``,
``g = AJ·GP·GM/KFS/(1 + GP·CL/GQ)`` [N/A].
"""

from .core.stepping import InitialState
from .errors import ScenarioError


def force_per_current(scenario) -> float:
    """``g`` [N/A]: the jack force at rest per ampere of settled servovalve current."""
    v, a = scenario.servovalve, scenario.actuator
    valve = v.pressure_gain / (1 + v.pressure_gain * a.leakage_coefficient / v.flow_gain)
    return a.piston_area * valve * v.torque_motor_gain / v.feedback_spring


def initial_state(scenario) -> InitialState:
    """The state at t = 0 of a servomechanism scenario."""
    v, a = scenario.servovalve, scenario.actuator
    if scenario.solver.initial_state == "given":
        return InitialState(xs=v.initial_position, dxs=0.0, xj=a.initial_position,
                            v=a.initial_velocity, integral=0.0)
    com, fr = scenario.command.value(0.0), scenario.load.value(0.0)
    c, g, ka = scenario.controller, force_per_current(scenario), a.aerodynamic_stiffness
    if c.kind in ("pi", "pid"):
        xj = com
        cor = (fr + ka * xj) / g
        integral = cor
    else:
        if g * c.proportional_gain + ka == 0:
            raise ScenarioError(
                "solver.initial_state = 'trim': no equilibrium, the loop stiffness "
                "g·GAP + KA is zero (controller.proportional_gain = 0 and no aerodynamic spring)"
            )
        xj = (g * c.proportional_gain * com - fr) / (g * c.proportional_gain + ka)
        cor, integral = c.proportional_gain * (com - xj), 0.0
    xs = v.torque_motor_gain / v.feedback_spring * cor
    checks = [
        (abs(cor) < c.current_limit, f"the current {cor:.4g} A reaches controller.current_limit"),
        (abs(xs) < v.spool_limit, f"the spool {xs:.4g} m reaches servovalve.spool_limit"),
        (abs(xj) < a.stroke_limit, f"the jack {xj:.4g} m reaches actuator.stroke_limit"),
        (abs(fr + ka * xj) < a.piston_area * v.supply_pressure,
         "the load reaches the supply pressure's force AJ·PS"),
    ]
    for ok, why in checks:
        if not ok:
            raise ScenarioError(f"solver.initial_state = 'trim': no equilibrium, {why}")
    return InitialState(xs=xs, dxs=0.0, xj=xj, v=0.0, integral=integral)
