"""Stability limits of the explicit stepping (SPEC §4 and its generalisations)."""

import math


def compressible_step_limit(mass: float, damping: float, stiffness: float, decay: float) -> float:
    """Largest stable step [s] of the velocity update coupled to a pressure state: with
    ``a = dt·c/m``, ``l = dt·λ`` (the pressure's own decay rate [1/s]) and
    ``e = dt²·k/m`` (``k`` the hydraulic and other stiffness [N/m]), Jury's test on the
    two-step recurrence asks ``4 − 2a − 2l − e + a·l > 0`` and ``|(1 − a)(1 − l)| < 1``."""
    def stable(dt):
        a, l, e = dt * damping / mass, dt * decay, dt * dt * stiffness / mass
        return 4 - 2 * a - 2 * l - e + a * l > 0 and abs((1 - a) * (1 - l)) < 1

    low, high = 0.0, 1.0
    while stable(high):
        high *= 2
    for _ in range(200):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if stable(middle) else (low, middle)
    return low


def explicit_step_limit(mass: float, damping: float, stiffness: float) -> float:
    """Largest stable step [s] of the velocity-then-position update of a mass [kg] with
    a damping [N·s/m] and a stiffness [N/m]: ``dt²·k/m + 2·dt·c/m < 4`` (Jury's test on
    its two-step recurrence); ``2·m/c`` without stiffness, ``2·√(m/k)`` without damping."""
    if stiffness == 0.0:
        return 2 * mass / damping if damping > 0 else math.inf
    return (math.sqrt(damping**2 + 4 * stiffness * mass) - damping) / stiffness
