"""Friction laws (paper §2.4–2.5 and the library), one record each.

Adding a law: its kernel function and its branch in
:func:`ehsa.core.stepping.friction_force` (and :func:`~ehsa.core.stepping.friction_state`
for a law with a state), its record here, its keys' defaults in the reference files,
its tests.
"""

from dataclasses import dataclass
from typing import Any

from .base import Block


def _keys(*names: str) -> tuple[str, ...]:
    return tuple(f"friction.{name}" for name in names)


@dataclass(frozen=True)
class FrictionLaw(Block):
    """A friction model (see :class:`~ehsa.blocks.base.Block`), and what only friction
    laws have: whether the law applies the stop-on-reversal rule (the paper's Eq. 5); the
    model whose exact solution is the physics it approximates (``reference``; None:
    none exists); the ``friction`` keys of the stiffness [N/m] and damping [N·s/m] it
    adds to the mechanism; its event form, where ``exact``: the keys of its static and
    dynamic thresholds (None: frictionless) and whether they grow with the load; whether
    it ``chatters`` at a step above its own bound (its viscous gain ``CHV`` joins the
    damping the explicit step must hold: ``hyperviscous_dt_limit``)."""

    stops_on_reversal: bool = False
    reference: str | None = None
    stiffness_key: str | None = None
    damping_key: str | None = None
    event_thresholds: tuple[str, str] | None = None
    load_sensitive: bool = False
    chatters: bool = False

    def damping_terms(self, scenario: Any) -> dict[str, float]:
        key = self.damping_key
        return {f"friction.{key}": getattr(scenario.friction, key)} if key else {}

    def stiffness_terms(self, scenario: Any) -> dict[str, float]:
        key = self.stiffness_key
        return {f"friction.{key}": getattr(scenario.friction, key)} if key else {}


#: Each field of the kernel's ``FrictionCoeffs`` and the ``[friction]`` key it takes
#: (``velocity_threshold``: Karnopp's band ``DV``, "auto" resolved for the step and mass).
COEFFICIENT_KEYS = {
    "FSJ": "static_force",
    "FDJ": "dynamic_force",
    "CHV": "viscous_gain",
    "eta_opp": "opposing_efficiency",
    "eta_aid": "aiding_efficiency",
    "DV": "velocity_threshold",
    "VS": "stribeck_velocity",
    "sigma0": "sigma0",
    "sigma1": "sigma1",
    "alpha": "dahl_exponent",
}


def coefficients(scenario: Any) -> dict[str, float]:
    """The kernel's ``FrictionCoeffs`` of a scenario, field by field."""
    f = scenario.friction
    values = {field: getattr(f, key) for field, key in COEFFICIENT_KEYS.items()}
    values["DV"] = f.velocity_band(scenario.solver.dt, scenario.moving_mass)
    return values


FRICTION_LAWS = {
    "stick-slip": FrictionLaw(
        name="stick-slip",
        kernel="FRICTION_STICK_SLIP",
        stops_on_reversal=True,
        law="v = 0, |Fatt| ≤ FSJ: FF = Fatt; v = 0, |Fatt| > FSJ: FF = FSJ·sgn(Fatt); "
        "v ≠ 0: FF = FDJ·sgn(v) (paper Eq. 4-5)",
        behaviour="The paper's proposed model. Static friction balances the active force "
        "exactly, and a velocity reversal within a step stops the jack, so it comes to "
        "an exact rest with a persistent, constant position error.",
        reference="stick-slip",
        keys=_keys("static_force", "dynamic_force"),
        exact=True,
        event_thresholds=("static_force", "dynamic_force"),
    ),
    "load-sensitive": FrictionLaw(
        name="load-sensitive",
        kernel="FRICTION_LOAD_SENSITIVE",
        stops_on_reversal=True,
        law="stick-slip with FSJ and FDJ raised by ΔF = (1/ηopp − 1)·|FR| where the load "
        "opposes the motion, ΔF = (1 − ηaid)·|FR| where it aids it (paper Eq. 6-7)",
        behaviour="The proposed model with friction that grows with the load, as in a "
        "drive of finite efficiency: it rests exactly, inside a static band widened by the "
        "load; with ηaid ≤ 0 an aiding load alone cannot move the jack.",
        reference="load-sensitive",
        keys=_keys("static_force", "dynamic_force", "opposing_efficiency", "aiding_efficiency"),
        exact=True,
        event_thresholds=("static_force", "dynamic_force"),
        load_sensitive=True,
    ),
    "discontinuous": FrictionLaw(
        name="discontinuous",
        kernel="FRICTION_DISCONTINUOUS",
        stops_on_reversal=False,
        law="FF = FDJ·sgn(v), zero at rest",
        behaviour="The sign-function model. It has no static state: near rest the "
        "velocity reverses at nearly every step, and the chattering's mean friction is "
        "zero, so at this step the jack drifts towards the frictionless answer.",
        reference="discontinuous",
        keys=_keys("dynamic_force"),
        exact=True,
        event_thresholds=("dynamic_force", "dynamic_force"),  # Filippov: at rest while |Fatt| ≤ FDJ
    ),
    "hyperviscous": FrictionLaw(
        name="hyperviscous",
        kernel="FRICTION_HYPERVISCOUS",
        stops_on_reversal=False,
        law="FF = clamp(CHV·v, −FDJ, +FDJ)",
        behaviour="The continuous, saturated model. Friction vanishes with the velocity, "
        "so the jack never rests: it creeps slowly to the frictionless answer; with an "
        "excessive CHV it chatters like the discontinuous model.",
        reference="discontinuous",
        keys=_keys("dynamic_force", "viscous_gain"),
        chatters=True,
    ),
    "none": FrictionLaw(
        name="none",
        kernel="FRICTION_NONE",
        stops_on_reversal=False,
        law="FF = 0",
        behaviour="No dry friction: the linear servo, only viscous damping CJ.",
        reference="none",
        keys=_keys(),
        exact=True,
    ),
    "karnopp": FrictionLaw(
        name="karnopp",
        kernel="FRICTION_KARNOPP",
        stops_on_reversal=False,
        law="|v| < DV: FF = clamp(Fatt, −FSJ, FSJ); otherwise FF = FDJ·sgn(v) "
        "(Karnopp, J. Dyn. Syst. Meas. Control 107 (1985) 100-103, doi:10.1115/1.3140698)",
        behaviour="Sticks inside a velocity band DV: friction balances the active force, "
        "so the velocity is frozen rather than zeroed and the jack drifts slowly inside "
        "the band. The default band, dt·(FSJ + FDJ)/(2·MJ), is the least that a stopping "
        "jack cannot step over, and vanishes with dt, so the model converges at first "
        "order to the exact stick-slip solution.",
        reference="stick-slip",
        keys=_keys("static_force", "dynamic_force", "velocity_threshold"),
    ),
    "stribeck": FrictionLaw(
        name="stribeck",
        kernel="FRICTION_STRIBECK",
        stops_on_reversal=True,
        law="as stick-slip, sliding with g(v)·sgn(v), g(v) = FDJ + (FSJ − FDJ)·exp(−(v/VS)²) "
        "(the static/Coulomb/Stribeck curve of Armstrong-Hélouvry, Dupont, Canudas de Wit, "
        "Automatica 30 (1994) 1083-1138, doi:10.1016/0005-1098(94)90209-7)",
        behaviour="The proposed model with friction that falls from FSJ to FDJ as the "
        "speed grows past VS: exact rest and the stop-on-reversal rule, plus the "
        "negative-slope region that drives stick-slip limit cycles.",
        reference=None,
        keys=_keys("static_force", "dynamic_force", "stribeck_velocity"),
    ),
    "lugre": FrictionLaw(
        name="lugre",
        kernel="FRICTION_LUGRE",
        stops_on_reversal=False,
        law="FF = σ0·z + σ1·dz/dt, dz/dt = v − σ0·|v|·z/g(v), g the Stribeck curve; "
        "σ2·v is the viscous coefficient of the mechanism (Canudas de Wit, Olsson, Åström, "
        "Lischinsky, IEEE Trans. Autom. Control 40 (1995) 419-425, doi:10.1109/9.376053)",
        behaviour="A bristle model: at rest it acts as a stiff spring σ0 (presliding) with "
        "damping σ1, breaks away through the Stribeck curve and shows frictional lag. "
        "The bristle state is advanced by the exact solution of its equation for the "
        "step's velocity, so it is stable at any step; σ0 and σ1 enter the stepping's "
        "stability bound.",
        reference=None,
        keys=_keys("static_force", "dynamic_force", "stribeck_velocity", "sigma0", "sigma1"),
        stiffness_key="sigma0",
        damping_key="sigma1",
    ),
    "dahl": FrictionLaw(
        name="dahl",
        kernel="FRICTION_DAHL",
        stops_on_reversal=False,
        law="dF/dx = σ0·|1 − F/FDJ·sgn(v)|^α·sgn(1 − F/FDJ·sgn(v)) (Dahl, Aerospace Corp. "
        "report TOR-0158(3107-18)-1, 1968)",
        behaviour="A rate-independent hysteretic model: friction builds up with the "
        "displacement at stiffness σ0 towards the Coulomb level FDJ; no static friction, "
        "so it never sticks but creeps. Advanced by the exact solution over each step's "
        "displacement; σ0 enters the stability bound.",
        reference=None,
        keys=_keys("dynamic_force", "sigma0", "dahl_exponent"),
        stiffness_key="sigma0",
    ),
}
