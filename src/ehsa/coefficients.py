"""The compiled core's block ids and coefficient tuples of a scenario: each record's
id (:mod:`ehsa.blocks` names it), each family's coefficients from its table."""

from .blocks import Block, actuator, control, friction, servovalve
from .core import stepping as kernel


def kernel_id(block: Block) -> int:
    """The compiled core's id of ``block``: the constant its record names."""
    return getattr(kernel, block.kernel)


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
    return kernel_id(law), law.stops_on_reversal, kernel.FrictionCoeffs(**friction.coefficients(scenario))
