"""The compiled core's block ids and coefficient tuples of a scenario: each record's
id (:mod:`ehsa.blocks` names it), each family's coefficients from its table."""

import numpy as np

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
    """The friction law's kernel id, its stop-on-reversal flag and its coefficients;
    for ``solver.method = "trapezoidal"``, those of its event form (the exact
    reference's): no friction, or stick-slip with the thresholds its record names,
    load-sensitive where it is."""
    law = scenario.blocks.friction
    coefficients = friction.coefficients(scenario)
    if not scenario.solver.chosen.in_step_events:
        return kernel_id(law), law.stops_on_reversal, kernel.FrictionCoeffs(**coefficients)
    if law.event_thresholds is None:
        return kernel.FRICTION_NONE, False, kernel.FrictionCoeffs(**coefficients)
    static, dynamic = (getattr(scenario.friction, key) for key in law.event_thresholds)
    form = kernel.FRICTION_LOAD_SENSITIVE if law.load_sensitive else kernel.FRICTION_STICK_SLIP
    return form, True, kernel.FrictionCoeffs(**{**coefficients, "FSJ": static, "FDJ": dynamic})


_NO_SAMPLES = np.empty(0)


#: A table's time within this fraction of a step of a grid time ``i·dt`` is that grid time.
GRID_TOLERANCE = 1e-9


def on_the_grid(times: np.ndarray, dt: float) -> np.ndarray:
    """A table's times as the loops see them: each within :data:`GRID_TOLERANCE` of a
    step of a grid time ``i·dt`` made that float, the one the loops compute (a sample
    at 0.45 s is not 450000·1e-6 = 0.44999999999999996 s, and would otherwise switch a
    step late); a point just before a jump stays one rounding step before its grid time."""
    steps = np.round(times / dt)
    grid = steps * dt
    snapped = np.where(np.abs(times - grid) <= GRID_TOLERANCE * dt, grid, times)
    onto = np.flatnonzero(snapped[:-1] >= snapped[1:])  # a point moved onto the next: just before it
    snapped[onto] = np.nextafter(snapped[onto + 1], -np.inf)
    return snapped


def signal_coefficients(signal, steps: int, dt: float) -> kernel.SignalCoeffs:
    """The kernel's form of a command, load or force signal on the grid ``i·dt``,
    ``i = 0 … steps``: the shape's id and numbers (a table's samples as arrays)."""
    shape = {"kind": getattr(kernel, f"SIGNAL_{signal.kind.upper()}")}
    fields = kernel.SignalCoeffs._fields
    values = {name: 0.0 for name in fields if name not in ("kind", "switch_step", "times", "values")}
    values.update(switch_step=0, times=_NO_SAMPLES, values=_NO_SAMPLES)
    if signal.kind == "table":
        times, samples = (np.ascontiguousarray(a, dtype=float) for a in signal.data())
        values.update(times=on_the_grid(times, dt), values=samples)
    else:
        own = signal.model_dump()
        renamed = {"initial": "offset", "time": "start", "start_frequency": "frequency"}
        values.update({renamed.get(k, k): float(v) for k, v in own.items() if k != "kind"})
    if signal.kind == "step":
        values["switch_step"] = round(min(signal.time / dt, steps + 1))
    return kernel.SignalCoeffs(**shape, **values)
