"""The servovalve: the spool's dynamics (paper §2.2.1, Eq. 1) and the second stage's
pressure–flow characteristic (paper §2.2.2, Fig. 4), one record per choice.

The torque motor drives the spool towards ``XS∞ = GM/KFS·Cor``; its threshold and
hysteresis, the spool end stops ``±XSM`` and the supply ``PS`` are common to every
choice.
"""

import math
from dataclasses import dataclass
from typing import Any

from .base import Block, Expression, scaled, summed


# ------------------------------------------------------------------ the spool
@dataclass(frozen=True)
class SpoolDynamics(Block):
    """How the spool follows ``XS∞`` (see :class:`~ehsa.blocks.base.Block`): ``order``
    0 jumps there (Eq. 1), 1 lags with ``TS``, 2 rings with ``ωS``, ``ζS``."""

    order: int = 1

    def step_limit(self, servovalve: Any) -> tuple[float, str] | None:
        """The largest stable step of the spool's own explicit update [s] and its
        formula (None: the spool sets no limit)."""
        if self.order == 1:
            return 2 * servovalve.time_constant, "2·servovalve.time_constant"
        if self.order == 2:
            w, z = servovalve.natural_frequency, servovalve.damping_ratio
            return 2 / w / (math.hypot(1, z) + z), "2·(√(1 + ζS²) − ζS)/ωS"  # without cancellation
        return None

    def slowed(self, servovalve: Any, growth: float) -> dict[str, float]:
        """The ``servovalve`` keys a spool slowed by ``growth`` (a fraction) changes:
        ``TS × (1 + growth)`` (first order), ``ωS/(1 + growth)`` (second order); an
        instantaneous spool has no time to grow."""
        if self.order == 1:
            return {"servovalve.time_constant": servovalve.time_constant * (1 + growth)}
        if self.order == 2:
            return {"servovalve.natural_frequency": servovalve.natural_frequency / (1 + growth)}
        return {}

    def spool(self, servovalve: Any, target: Expression, derivatives: dict[str, Expression]) -> Expression:
        """``XS`` of the linearised model for the target ``XS∞`` (an expression), adding
        the spool's states' derivatives to ``derivatives``."""
        if self.order == 0:
            return target
        if self.order == 1:
            derivatives["xs"] = scaled(summed(target, {"xs": -1.0}), 1 / servovalve.time_constant)
            return {"xs": 1.0}
        w, z = servovalve.natural_frequency, servovalve.damping_ratio
        derivatives["xs"] = {"dxs": 1.0}
        derivatives["dxs"] = summed(scaled(summed(target, {"xs": -1.0}), w * w), {"dxs": -2 * z * w})
        return {"xs": 1.0}


SPOOL_DYNAMICS = {
    "instantaneous": SpoolDynamics(
        name="instantaneous",
        kernel="SPOOL_INSTANTANEOUS",
        order=0,
        exact=True,
        law="XS = GM/KFS·Cor (paper Eq. 1)",
        behaviour="The spool follows the current at once.",
    ),
    "first-order": SpoolDynamics(
        name="first-order",
        kernel="SPOOL_FIRST_ORDER",
        order=1,
        exact=True,
        keys=("servovalve.time_constant",),
        law="dXS/dt = (GM/KFS·Cor − XS)/TS",
        behaviour="The feedback spring re-centres the first stage: the spool lags the current.",
    ),
    "second-order": SpoolDynamics(
        name="second-order",
        kernel="SPOOL_SECOND_ORDER",
        order=2,
        keys=("servovalve.natural_frequency", "servovalve.damping_ratio"),
        law="d²XS/dt² = ωS²·(GM/KFS·Cor − XS) − 2·ζS·ωS·dXS/dt",
        behaviour="The spool's mass and damping: it can ring before it settles.",
    ),
}


# ------------------------------------------------------------ the characteristic
@dataclass(frozen=True)
class Characteristic(Block):
    """The second stage's pressure–flow law (see :class:`~ehsa.blocks.base.Block`)."""

    def null_gains(self, servovalve: Any) -> tuple[float, float]:
        """``(GP, GQ)`` at null [Pa/m, m²/s]: the gains the linearised model uses."""
        raise NotImplementedError

    def flow_pressure_coefficient(self, servovalve: Any) -> float:
        """The largest flow–pressure coefficient ``Kc = −∂Q/∂P12`` [m³/(s·Pa)], which
        sets how fast a compressible chamber's pressure relaxes through the valve."""
        raise NotImplementedError

    def pressure_span(self, servovalve: Any) -> tuple[float, str]:
        """The largest load pressure [Pa] the valve holds, and its formula."""
        raise NotImplementedError

    def degraded(self, servovalve: Any, degradation: Any) -> dict[str, float]:
        """The ``servovalve`` keys a flow-gain loss and a supply drop change, with the
        values they take (a pressure gain or null leakage the spool-sleeve leakage
        lowers included)."""
        raise NotImplementedError


@dataclass(frozen=True)
class Linear(Characteristic):
    """The paper's linearised gains: ``QL = GQ·(XS − P12/GP)``, saturated to ``±PS``."""

    def null_gains(self, servovalve: Any) -> tuple[float, float]:
        return servovalve.pressure_gain, servovalve.flow_gain

    def flow_pressure_coefficient(self, servovalve: Any) -> float:
        return servovalve.flow_gain / servovalve.pressure_gain

    def pressure_span(self, servovalve: Any) -> tuple[float, str]:
        return servovalve.supply_pressure, "PS"

    def degraded(self, servovalve: Any, degradation: Any) -> dict[str, float]:
        """``GQ`` falls with the flow loss and with ``√(1 − drop)``; the flow–pressure
        coefficient at null ``GQ/GP`` grows by the spool–sleeve leakage ``CLs``, so
        ``GP = GQ'/(GQ/GP + CLs)``."""
        v, d = servovalve, degradation
        flow_gain = v.flow_gain * math.sqrt(1 - d.supply_pressure_drop) * (1 - d.flow_gain_loss)
        return {
            "servovalve.flow_gain": flow_gain,
            "servovalve.pressure_gain": flow_gain / (v.flow_gain / v.pressure_gain + d.spool_leakage),
        }


@dataclass(frozen=True)
class Orifice(Characteristic):
    """A critically centred four-way valve with matched orifices:
    ``QL = KV·XS·√((PS − PR − sgn(XS)·P12)/2) − CN·P12``, ``KV`` from the rated flow at
    the rated drop; its gains at null are ``GQ = KV·√((PS − PR)/2)``, ``GP = GQ/CN``."""

    def null_gains(self, servovalve: Any) -> tuple[float, float]:
        v = servovalve
        flow = v.orifice_coefficient * math.sqrt(v.supply_pressure - v.return_pressure) / math.sqrt(2)
        return flow / v.null_leakage, flow

    def flow_pressure_coefficient(self, servovalve: Any) -> float:
        """Widest open, with half the supply across each edge."""
        v = servovalve
        half_supply = math.sqrt(v.supply_pressure - v.return_pressure) / math.sqrt(2)
        return v.orifice_coefficient * v.spool_limit / (4 * half_supply) + v.null_leakage

    def pressure_span(self, servovalve: Any) -> tuple[float, str]:
        return servovalve.supply_pressure - servovalve.return_pressure, "(PS − PR)"

    def degraded(self, servovalve: Any, degradation: Any) -> dict[str, float]:
        """The rated flow falls with the flow loss (the gains follow √PS by
        themselves); the spool–sleeve leakage adds to the null leakage ``CN``."""
        v, d = servovalve, degradation
        return {
            "servovalve.rated_flow": v.rated_flow * (1 - d.flow_gain_loss),
            "servovalve.null_leakage": v.null_leakage + d.spool_leakage,
        }


VALVE_CHARACTERISTICS = {
    "linear": Linear(
        name="linear",
        kernel="VALVE_LINEAR",
        exact=True,
        keys=("servovalve.pressure_gain", "servovalve.flow_gain"),
        law="QL = GQ·(XS − P12/GP)",
        behaviour="The paper's linearised gains GP, GQ.",
    ),
    "orifice": Orifice(
        name="orifice",
        kernel="VALVE_ORIFICE",
        keys=(
            "servovalve.return_pressure",
            "servovalve.rated_flow",
            "servovalve.rated_pressure_drop",
            "servovalve.null_leakage",
        ),
        law="QL = KV·XS·√((PS − PR − sgn(XS)·P12)/2) − CN·P12",
        behaviour="A critically centred four-way valve: the flow falls as the load "
        "pressure rises, and the gains at null follow √PS.",
    ),
}


#: Each field of the kernel's ``ServovalveCoeffs`` and the ``[servovalve]`` key it takes
#: (``orifice_coefficient``: ``KV``, derived from the rated flow and drop).
COEFFICIENT_KEYS = {
    "GM": "torque_motor_gain",
    "KFS": "feedback_spring",
    "TS": "time_constant",
    "WS": "natural_frequency",
    "ZS": "damping_ratio",
    "XSM": "spool_limit",
    "GP": "pressure_gain",
    "GQ": "flow_gain",
    "PS": "supply_pressure",
    "PR": "return_pressure",
    "KV": "orifice_coefficient",
    "CN": "null_leakage",
    "ITH": "threshold",
    "IHY": "hysteresis",
}


def coefficients(servovalve: Any) -> dict[str, float]:
    """The kernel's ``ServovalveCoeffs`` of a ``[servovalve]`` table, field by field."""
    return {field: getattr(servovalve, key) for field, key in COEFFICIENT_KEYS.items()}
