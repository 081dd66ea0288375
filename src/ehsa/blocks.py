"""Registries of the interchangeable blocks: configuration name → kernel id and law.

Adding a friction law is one entry here plus its branch in
:func:`ehsa.core.stepping.friction_force`; the scenario schema, the CLI and the reports
read their choices from these tables.
"""

from dataclasses import dataclass

from .core import stepping as kernel


@dataclass(frozen=True)
class FrictionLaw:
    """A friction model: its kernel id, whether it applies the stop-on-reversal rule
    (SPEC §3, Eq. 5), its law, and how it behaves at rest (for reports)."""

    kernel_id: int
    stops_on_reversal: bool
    law: str
    behaviour: str


FRICTION_LAWS = {
    "stick-slip": FrictionLaw(
        kernel_id=kernel.FRICTION_STICK_SLIP,
        stops_on_reversal=True,
        law="v = 0, |Fatt| ≤ FSJ: FF = Fatt; v = 0, |Fatt| > FSJ: FF = FSJ·sgn(Fatt); "
        "v ≠ 0: FF = FDJ·sgn(v) (paper Eq. 4-5)",
        behaviour="The paper's proposed model. Static friction balances the active force "
        "exactly, and a velocity reversal within a step stops the jack, so it comes to "
        "an exact rest with a persistent, constant position error.",
    ),
    "load-sensitive": FrictionLaw(
        kernel_id=kernel.FRICTION_LOAD_SENSITIVE,
        stops_on_reversal=True,
        law="stick-slip with FSJ and FDJ raised by ΔF = (1/ηopp − 1)·|FR| where the load "
        "opposes the motion, ΔF = (1 − ηaid)·|FR| where it aids it (paper Eq. 6-7)",
        behaviour="The proposed model with friction that grows with the load, as in a "
        "drive of finite efficiency: it rests exactly, inside a static band widened by the "
        "load; with ηaid ≤ 0 an aiding load alone cannot move the jack.",
    ),
    "discontinuous": FrictionLaw(
        kernel_id=kernel.FRICTION_DISCONTINUOUS,
        stops_on_reversal=False,
        law="FF = FDJ·sgn(v), zero at rest",
        behaviour="The sign-function model. It has no static state: near rest the "
        "velocity reverses at nearly every step, and the chattering's mean friction is "
        "zero, so at this step the jack drifts towards the frictionless answer.",
    ),
    "hyperviscous": FrictionLaw(
        kernel_id=kernel.FRICTION_HYPERVISCOUS,
        stops_on_reversal=False,
        law="FF = clamp(CHV·v, −FDJ, +FDJ)",
        behaviour="The continuous, saturated model. Friction vanishes with the velocity, "
        "so the jack never rests: it creeps slowly to the frictionless answer; with an "
        "excessive CHV it chatters like the discontinuous model.",
    ),
    "none": FrictionLaw(
        kernel_id=kernel.FRICTION_NONE,
        stops_on_reversal=False,
        law="FF = 0",
        behaviour="No dry friction: the linear servo, only viscous damping CJ.",
    ),
}

SPOOL_DYNAMICS = {
    "instantaneous": kernel.SPOOL_INSTANTANEOUS,  # paper Eq. 1: XS = GM/KFS·Cor
    "first-order": kernel.SPOOL_FIRST_ORDER,  # dXS/dt = (GM/KFS·Cor − XS)/TS
}
