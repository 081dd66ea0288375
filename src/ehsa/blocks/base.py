"""The contract of a block record (see :class:`Block`)."""

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Block:
    """One choice of a block family. A record provides:

    1. ``name``: its configuration value (``friction.model = "stick-slip"``), the key of
       its family's registry.
    2. ``kernel``: the name of its id in :mod:`ehsa.core.stepping`
       (``"FRICTION_STICK_SLIP"``); every kernel function that dispatches on the family
       has a branch for that id and refuses any other (a test walks them all).
    3. ``keys``: the dotted scenario keys it reads beyond its family's common ones; the
       cross-key checks apply to the keys in use only. How keys become the kernel's
       coefficients is its family's ``coefficients(scenario)``, one field per key.
    4. ``damping_terms(scenario)`` and ``stiffness_terms(scenario)``: what it adds to
       the stability bound of the explicit stepping [N·s/m] and [N/m], each term by the
       key (or formula of keys) that sets it.
    5. its part of the linearised model (:mod:`ehsa.linear`), where the family has one:
       the controller's current, the spool's and the fluid's states.
    6. its part of the trim equation (:mod:`ehsa.trim`), where the family has one.
    7. ``exact``: whether the event-located reference (:mod:`ehsa.reference`) solves it,
       and the family's form of it there.
    8. ``law`` and ``behaviour``: its equation and what it does, for reports.
    """

    name: str
    kernel: str
    keys: tuple[str, ...] = ()
    exact: bool = False
    law: str = ""
    behaviour: str = ""

    def damping_terms(self, scenario: Any) -> dict[str, float]:
        """Damping the block adds to the velocity update within a step [N·s/m]."""
        return {}

    def stiffness_terms(self, scenario: Any) -> dict[str, float]:
        """Stiffness the block adds to the velocity update within a step [N/m]."""
        return {}


#: A linear expression of the linearised model: state or input name → coefficient.
Expression = dict[str, float]


def scaled(expression: Expression, factor: float) -> Expression:
    """``factor·expression``."""
    return {name: factor * value for name, value in expression.items()}


def summed(*expressions: Expression) -> Expression:
    """The sum of linear expressions."""
    total: Expression = {}
    for expression in expressions:
        for name, value in expression.items():
            total[name] = total.get(name, 0.0) + value
    return total
