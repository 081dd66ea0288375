"""The compiled core's coefficient tuples of a scenario, built by each block family
from its table (:mod:`ehsa.blocks`)."""

from .blocks import actuator, control, friction, servovalve
from .core import stepping as kernel


def controller_coefficients(controller) -> kernel.ControllerCoeffs:
    """The kernel's controller coefficients of a ``[controller]`` table."""
    return kernel.ControllerCoeffs(**control.coefficients(controller))


def servovalve_coefficients(valve) -> kernel.ServovalveCoeffs:
    """The kernel's servovalve coefficients of a ``[servovalve]`` table."""
    return kernel.ServovalveCoeffs(**servovalve.coefficients(valve))


def actuator_coefficients(jack) -> kernel.ActuatorCoeffs:
    """The kernel's actuator coefficients of an ``[actuator]`` table."""
    return kernel.ActuatorCoeffs(**actuator.coefficients(jack))


def friction_arguments(scenario) -> tuple[int, bool, kernel.FrictionCoeffs]:
    """The friction law's kernel id, its stop-on-reversal flag and its coefficients."""
    law = scenario.blocks.friction
    return law.kernel_id, law.stops_on_reversal, kernel.FrictionCoeffs(**friction.coefficients(scenario))
