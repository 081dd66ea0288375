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
    (SPEC §3, Eq. 5), its law and source, how it behaves at rest (for reports), which
    event-located model is its exact reference (``None``: none exists), and the
    ``friction`` keys of the stiffness [N/m] and damping [N·s/m] it adds to the
    mechanism, which enter the stability bound of the explicit stepping; ``keys``: the
    ``friction`` keys the law reads (cross-key checks apply only to those in use)."""

    kernel_id: int
    stops_on_reversal: bool
    law: str
    behaviour: str
    reference: str | None
    keys: tuple[str, ...] = ()
    stiffness_key: str | None = None
    damping_key: str | None = None

    @property
    def has_event_solution(self) -> bool:
        """Whether ``solver.method = "event"`` solves this law exactly."""
        return self.reference is not None and FRICTION_LAWS[self.reference] is self


FRICTION_LAWS = {
    "stick-slip": FrictionLaw(
        kernel_id=kernel.FRICTION_STICK_SLIP,
        stops_on_reversal=True,
        law="v = 0, |Fatt| ≤ FSJ: FF = Fatt; v = 0, |Fatt| > FSJ: FF = FSJ·sgn(Fatt); "
        "v ≠ 0: FF = FDJ·sgn(v) (paper Eq. 4-5)",
        behaviour="The paper's proposed model. Static friction balances the active force "
        "exactly, and a velocity reversal within a step stops the jack, so it comes to "
        "an exact rest with a persistent, constant position error.",
        reference="stick-slip",
        keys=("static_force", "dynamic_force"),
    ),
    "load-sensitive": FrictionLaw(
        kernel_id=kernel.FRICTION_LOAD_SENSITIVE,
        stops_on_reversal=True,
        law="stick-slip with FSJ and FDJ raised by ΔF = (1/ηopp − 1)·|FR| where the load "
        "opposes the motion, ΔF = (1 − ηaid)·|FR| where it aids it (paper Eq. 6-7)",
        behaviour="The proposed model with friction that grows with the load, as in a "
        "drive of finite efficiency: it rests exactly, inside a static band widened by the "
        "load; with ηaid ≤ 0 an aiding load alone cannot move the jack.",
        reference="load-sensitive",
        keys=("static_force", "dynamic_force", "opposing_efficiency", "aiding_efficiency"),
    ),
    "discontinuous": FrictionLaw(
        kernel_id=kernel.FRICTION_DISCONTINUOUS,
        stops_on_reversal=False,
        law="FF = FDJ·sgn(v), zero at rest",
        behaviour="The sign-function model. It has no static state: near rest the "
        "velocity reverses at nearly every step, and the chattering's mean friction is "
        "zero, so at this step the jack drifts towards the frictionless answer.",
        reference="discontinuous",
        keys=("dynamic_force",),
    ),
    "hyperviscous": FrictionLaw(
        kernel_id=kernel.FRICTION_HYPERVISCOUS,
        stops_on_reversal=False,
        law="FF = clamp(CHV·v, −FDJ, +FDJ)",
        behaviour="The continuous, saturated model. Friction vanishes with the velocity, "
        "so the jack never rests: it creeps slowly to the frictionless answer; with an "
        "excessive CHV it chatters like the discontinuous model.",
        reference="discontinuous",
        keys=("dynamic_force", "viscous_gain"),
    ),
    "none": FrictionLaw(
        kernel_id=kernel.FRICTION_NONE,
        stops_on_reversal=False,
        law="FF = 0",
        behaviour="No dry friction: the linear servo, only viscous damping CJ.",
        reference="none",
        keys=(),
    ),
    "karnopp": FrictionLaw(
        kernel_id=kernel.FRICTION_KARNOPP,
        stops_on_reversal=False,
        law="|v| < DV: FF = clamp(Fatt, −FSJ, FSJ); otherwise FF = FDJ·sgn(v) "
        "(Karnopp, J. Dyn. Syst. Meas. Control 107 (1985) 100-103, doi:10.1115/1.3140698)",
        behaviour="Sticks inside a velocity band DV: friction balances the active force, "
        "so the velocity is frozen rather than zeroed and the jack drifts slowly inside "
        "the band. The default band, dt·(FSJ + FDJ)/(2·MJ), is the least that a stopping "
        "jack cannot step over, and vanishes with dt, so the model converges at first "
        "order to the exact stick-slip solution.",
        reference="stick-slip",
        keys=("static_force", "dynamic_force", "velocity_threshold"),
    ),
    "stribeck": FrictionLaw(
        kernel_id=kernel.FRICTION_STRIBECK,
        stops_on_reversal=True,
        law="as stick-slip, sliding with g(v)·sgn(v), g(v) = FDJ + (FSJ − FDJ)·exp(−(v/VS)²) "
        "(the static/Coulomb/Stribeck curve of Armstrong-Hélouvry, Dupont, Canudas de Wit, "
        "Automatica 30 (1994) 1083-1138, doi:10.1016/0005-1098(94)90209-7)",
        behaviour="The proposed model with friction that falls from FSJ to FDJ as the "
        "speed grows past VS: exact rest and the stop-on-reversal rule, plus the "
        "negative-slope region that drives stick-slip limit cycles.",
        reference=None,
        keys=("static_force", "dynamic_force", "stribeck_velocity"),
    ),
    "lugre": FrictionLaw(
        kernel_id=kernel.FRICTION_LUGRE,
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
        keys=("static_force", "dynamic_force", "stribeck_velocity", "sigma0", "sigma1"),
        stiffness_key="sigma0",
        damping_key="sigma1",
    ),
    "dahl": FrictionLaw(
        kernel_id=kernel.FRICTION_DAHL,
        stops_on_reversal=False,
        law="dF/dx = σ0·|1 − F/FDJ·sgn(v)|^α·sgn(1 − F/FDJ·sgn(v)) (Dahl, Aerospace Corp. "
        "report TOR-0158(3107-18)-1, 1968)",
        behaviour="A rate-independent hysteretic model: friction builds up with the "
        "displacement at stiffness σ0 towards the Coulomb level FDJ; no static friction, "
        "so it never sticks but creeps. Advanced by the exact solution over each step's "
        "displacement; σ0 enters the stability bound.",
        reference=None,
        keys=("dynamic_force", "sigma0", "dahl_exponent"),
        stiffness_key="sigma0",
    ),
}

SPOOL_DYNAMICS = {
    "instantaneous": kernel.SPOOL_INSTANTANEOUS,  # paper Eq. 1: XS = GM/KFS·Cor
    "first-order": kernel.SPOOL_FIRST_ORDER,  # dXS/dt = (GM/KFS·Cor − XS)/TS
    "second-order": kernel.SPOOL_SECOND_ORDER,  # XS'' = WS²·(GM/KFS·Cor − XS) − 2·ZS·WS·XS'
}

#: Pressure–flow characteristics of the servovalve's second stage (paper §2.2.2, Fig. 4).
VALVE_CHARACTERISTICS = {
    "linear": kernel.VALVE_LINEAR,  # the paper's linearised gains GP, GQ
    "orifice": kernel.VALVE_ORIFICE,  # critically centred four-way valve, √Δp edges
}

#: The hydraulic fluid: rigid, or a spring of bulk modulus β in each chamber.
FLUIDS = {
    "incompressible": kernel.FLUID_INCOMPRESSIBLE,  # P12 from the flow balance
    "compressible": kernel.FLUID_COMPRESSIBLE,  # chamber pressures are states
}

#: End stops of the jack: rigid and inelastic (SPEC §4), or a stiff damped contact.
END_STOPS = {
    "inelastic": kernel.STOPS_INELASTIC,
    "elastic": kernel.STOPS_ELASTIC,
}

#: Position control laws (paper §2.1), all saturated to ±CorMax.
CONTROLLERS = {
    "p": kernel.CONTROLLER_P,  # Cor = GAP·Err
    "pi": kernel.CONTROLLER_PI,  # + integral, conditional integration (anti-windup)
    "pd": kernel.CONTROLLER_PD,  # + filtered derivative GD·s/(1 + TF·s)·Err
    "pid": kernel.CONTROLLER_PID,  # all three
    "p-speed": kernel.CONTROLLER_P_SPEED,  # Cor = GAP·Err − GDJ·DXJ
}
