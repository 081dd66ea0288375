"""The block families of the servomechanism, one record per choice.

Every interchangeable block (the controller, the spool dynamics, the valve
characteristic, the fluid, the end stops, the friction law) is a :class:`Block`: a
record of everything the rest of ehsa asks about that choice. The scenario schema takes
its choices from the registries below, the stability bound, the linearised model, the
trim, the event-located reference and the reports consult the records, and the
simulation resolves each record's kernel id; nothing compares block names as strings.

This package imports neither numba nor the scenario layer: a record reads the tables of
a validated scenario handed to it, and names its kernel id, which only the simulation
resolves (:func:`ehsa.coefficients.kernel_id`).
"""

from .actuator import END_STOPS, FLUIDS, EndStops, Fluid
from .base import Block
from .control import CONTROLLERS, ControlLaw
from .friction import FRICTION_LAWS, FrictionLaw
from .servovalve import SPOOL_DYNAMICS, VALVE_CHARACTERISTICS, Characteristic, SpoolDynamics

#: Every family: the scenario key that chooses it and its registry.
FAMILIES: dict[str, tuple[str, dict[str, Block]]] = {
    "controller": ("controller.kind", CONTROLLERS),
    "spool": ("servovalve.dynamics", SPOOL_DYNAMICS),
    "characteristic": ("servovalve.characteristic", VALVE_CHARACTERISTICS),
    "fluid": ("actuator.fluid", FLUIDS),
    "stops": ("actuator.end_stops", END_STOPS),
    "friction": ("friction.model", FRICTION_LAWS),
}

__all__ = [
    "CONTROLLERS",
    "END_STOPS",
    "FAMILIES",
    "FLUIDS",
    "FRICTION_LAWS",
    "SPOOL_DYNAMICS",
    "VALVE_CHARACTERISTICS",
    "Block",
    "Characteristic",
    "ControlLaw",
    "EndStops",
    "Fluid",
    "FrictionLaw",
    "SpoolDynamics",
]
