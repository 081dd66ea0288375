"""The jack: its hydraulic fluid and its end stops (paper §2.3), one record per choice.

The piston area ``AJ``, the moving mass ``MJ``, the viscous coefficient ``CJ``, the
leakage ``CL``, the aerodynamic spring ``KA`` and the stroke ``±XJM`` are common to every
choice.
"""

from dataclasses import dataclass
from typing import Any

from ..stability import compressible_step_limit, explicit_step_limit
from .base import Block, Expression, scaled, summed


# ------------------------------------------------------------------- the fluid
@dataclass(frozen=True)
class Fluid(Block):
    """The hydraulic fluid (see :class:`~ehsa.blocks.base.Block`): whether its chamber
    pressures are states (``compressible``), and what that does to the stepping's
    stability bound, the linearised model and the initial state."""

    compressible: bool = False

    def step_limit(self, scenario: Any, damping: float, stiffness: float) -> float:
        """The largest stable step of the velocity update [s] with the total
        ``damping`` [N·s/m] and ``stiffness`` [N/m] of the velocity update."""
        raise NotImplementedError

    def limit_formula(self, scenario: Any) -> str:
        """The bound :meth:`step_limit` solves, for messages."""
        raise NotImplementedError

    def pressure(self, scenario: Any, spool: Expression, derivatives: dict[str, Expression]) -> Expression:
        """``P12`` of the linearised model for the spool position ``spool``, adding the
        fluid's states' derivatives to ``derivatives``."""
        raise NotImplementedError

    def chamber_pressures(self, middle: float, p12: float) -> tuple[float, float]:
        """The chamber pressures ``(P1, P2)`` [Pa] of a trimmed start at the load
        pressure ``p12``, about ``middle = (PS + PR)/2``."""
        raise NotImplementedError


@dataclass(frozen=True)
class Incompressible(Fluid):
    """``P12`` is whatever makes the valve's flow equal the piston's (and the leakage's)."""

    def damping_terms(self, scenario: Any) -> dict[str, float]:
        """The valve's share of the damping the velocity update carries, at null (where
        the orifice characteristic is stiffest): ``AJ²·GP/(GQ + GP·CL)`` [N·s/m]."""
        a = scenario.actuator
        gp, gq = scenario.blocks.characteristic.null_gains(scenario.servovalve)
        label = "AJ²·GP/(GQ + GP·CL)" if a.leakage_coefficient else "AJ²·GP/GQ"
        return {label: a.piston_area * a.piston_area * gp / (gq + gp * a.leakage_coefficient)}

    def step_limit(self, scenario: Any, damping: float, stiffness: float) -> float:
        return explicit_step_limit(scenario.actuator.mass, damping, stiffness)

    def limit_formula(self, scenario: Any) -> str:
        return "dt²·k/MJ + 2·dt·c/MJ < 4"

    def pressure(self, scenario: Any, spool: Expression, derivatives: dict[str, Expression]) -> Expression:
        """``P12 = GP·(XS − AJ·DXJ/GQ)/(1 + GP·CL/GQ)``."""
        a = scenario.actuator
        gp, gq = scenario.blocks.characteristic.null_gains(scenario.servovalve)
        gain = gp / (1 + gp * a.leakage_coefficient / gq)
        return summed(scaled(spool, gain), {"v": -gain * a.piston_area / gq})

    def chamber_pressures(self, middle: float, p12: float) -> tuple[float, float]:
        return middle, middle


@dataclass(frozen=True)
class Compressible(Fluid):
    """Each chamber a spring of bulk modulus ``β``: ``dP1/dt = β/V1·(Q1 − AJ·DXJ −
    CL·P12)``, ``dP2/dt = β/V2·(AJ·DXJ + CL·P12 − Q2)``, ``V1,2 = V0 ± AJ·XJ``."""

    def stiffness_terms(self, scenario: Any) -> dict[str, float]:
        """The chambers' hydraulic stiffness at the stroke end, where it peaks:
        ``Kh = β·AJ²·(1/V1 + 1/V2)`` [N/m]."""
        return {"β·AJ²·(1/V1 + 1/V2)": scenario.actuator.hydraulic_stiffness()}

    def pressure_decay(self, scenario: Any) -> float:
        """``λ = β·(Kc + CL)·(1/V1 + 1/V2)`` [1/s]: how fast the chamber pressures relax
        through the valve's largest flow–pressure coefficient ``Kc`` and the piston
        leakage, at the stroke end."""
        a = scenario.actuator
        flow_pressure = scenario.blocks.characteristic.flow_pressure_coefficient(scenario.servovalve)
        swept = a.piston_area * a.stroke_limit
        return (
            a.bulk_modulus
            * (flow_pressure + a.leakage_coefficient)
            * (1 / (a.chamber_volume - swept) + 1 / (a.chamber_volume + swept))
        )

    def step_limit(self, scenario: Any, damping: float, stiffness: float) -> float:
        return compressible_step_limit(
            scenario.actuator.mass, damping, stiffness, self.pressure_decay(scenario)
        )

    def limit_formula(self, scenario: Any) -> str:
        return (
            f"4 − 2a − 2l − e + a·l > 0 (a = dt·c/MJ, l = dt·λ, e = dt²·k/MJ, "
            f"λ = β·(Kc + CL)·(1/V1 + 1/V2) = {self.pressure_decay(scenario):.4g} 1/s)"
        )

    def pressure(self, scenario: Any, spool: Expression, derivatives: dict[str, Expression]) -> Expression:
        """``dP12/dt = (2β/V0)·(GQ·XS − (GQ/GP + CL)·P12 − AJ·DXJ)``, about the middle."""
        a = scenario.actuator
        gp, gq = scenario.blocks.characteristic.null_gains(scenario.servovalve)
        k = 2 * a.bulk_modulus / a.chamber_volume
        derivatives["p12"] = summed(
            scaled(spool, k * gq), {"p12": -k * (gq / gp + a.leakage_coefficient), "v": -k * a.piston_area}
        )
        return {"p12": 1.0}

    def chamber_pressures(self, middle: float, p12: float) -> tuple[float, float]:
        return middle + p12 / 2, middle - p12 / 2


FLUIDS = {
    "incompressible": Incompressible(
        name="incompressible",
        kernel="FLUID_INCOMPRESSIBLE",
        exact=True,
        law="AJ·DXJ + CL·P12 = QL(XS, P12)",
        behaviour="The paper's rigid fluid.",
    ),
    "compressible": Compressible(
        name="compressible",
        kernel="FLUID_COMPRESSIBLE",
        compressible=True,
        keys=("actuator.bulk_modulus", "actuator.chamber_volume", "servovalve.return_pressure"),
        law="dP1,2/dt = ±β/V1,2·(Q1,2 − AJ·DXJ − CL·P12)",
        behaviour="The chamber pressures are states: the oil column is a spring that "
        "the valve's flow loads, held within [PR, PS].",
    ),
}


# --------------------------------------------------------------- the end stops
@dataclass(frozen=True)
class EndStops(Block):
    """The jack's end stops at ``±XJM`` (see :class:`~ehsa.blocks.base.Block`)."""

    elastic: bool = False

    def damping_terms(self, scenario: Any) -> dict[str, float]:
        return {"actuator.stop_damping": scenario.actuator.stop_damping} if self.elastic else {}

    def stiffness_terms(self, scenario: Any) -> dict[str, float]:
        return {"actuator.stop_stiffness": scenario.actuator.stop_stiffness} if self.elastic else {}


END_STOPS = {
    "inelastic": EndStops(
        name="inelastic",
        kernel="STOPS_INELASTIC",
        exact=True,
        law="XJ clamped to ±XJM, the velocity into the stop zeroed",
        behaviour="Rigid stops: the jack lands and stays while it is pushed against them.",
    ),
    "elastic": EndStops(
        name="elastic",
        kernel="STOPS_ELASTIC",
        elastic=True,
        keys=("actuator.stop_stiffness", "actuator.stop_damping"),
        law="beyond ±XJM: −KS·δ − CS·DXJ, pushing only",
        behaviour="A stiff, damped contact: the jack bounces into its stops.",
    ),
}


#: Each field of the kernel's ``ActuatorCoeffs`` and the ``[actuator]`` key it takes.
COEFFICIENT_KEYS = {
    "AJ": "piston_area",
    "MJ": "mass",
    "CJ": "viscous_coefficient",
    "CL": "leakage_coefficient",
    "KA": "aerodynamic_stiffness",
    "XJM": "stroke_limit",
    "BETA": "bulk_modulus",
    "V0": "chamber_volume",
    "KS": "stop_stiffness",
    "CS": "stop_damping",
    "BL": "transducer_play",
}


def coefficients(actuator: Any) -> dict[str, float]:
    """The kernel's ``ActuatorCoeffs`` of an ``[actuator]`` table, field by field."""
    return {field: getattr(actuator, key) for field, key in COEFFICIENT_KEYS.items()}
