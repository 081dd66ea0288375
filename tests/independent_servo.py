"""An independent simulator of the electro-hydraulic servo-actuator: records that ehsa
did not make, for testing identification and fault diagnosis against them.

Written from the physics (the theory pages: servomechanism, hydraulics, friction), not
from ehsa's code: nothing here comes from ehsa's numeric core or its solvers, and the
only thing taken from ehsa is :class:`ehsa.measurement.Measurement`, the record type.
The model is the proportional position servo with a first-order spool, the orifice
valve and the compressible jack, with stick-slip (or LuGre) friction, solved as the
hybrid system it is, exactly up to the integrator's tolerance:

- **controller**: ``Cor = clamp(GAP·(Com − XJ), ±CorMax)`` [A], and the torque motor's
  dead band ``Ia = sgn(Cor)·max(|Cor| − ITH, 0)`` [A];
- **spool**: ``dXS/dt = (GM/KFS·Ia − XS)/TS`` [m/s]. Its end stops ``±XSM`` never bind:
  the parameters are refused when ``GM/KFS·CorMax > XSM``;
- **valve**: four metering edges, each passing ``KV·opening·sgn(Δp)·√|Δp|`` (an open
  edge passes a reversed drop backwards), with ``KV = Qr/(XSM·√(Δpr/2))`` [m²/(s·√Pa)]
  from the rated flow ``Qr`` at full opening and the rated drop ``Δpr``. For ``XS > 0``
  the edges supply→1 and 2→return are open by ``XS``, for ``XS < 0`` the edges supply→2
  and 1→return by ``−XS``. The laminar null leakage ``CN`` [m³/(s·Pa)] runs between the
  two control ports, ``CN·(P1 − P2)``;
- **chambers**: ``dP1/dt = β/(V0 + AJ·XJ)·(Q1 − AJ·v − CL·(P1 − P2))``,
  ``dP2/dt = β/(V0 − AJ·XJ)·(AJ·v + CL·(P1 − P2) − Q2)``, ``Q1`` into chamber 1 and ``Q2``
  out of chamber 2 through the valve. The pressures are not clamped (cavitation is not
  modelled): a record whose chambers leave ``[PR, PS]`` says so in ``p1`` and ``p2``;
- **jack**: ``MJ·dv/dt = Fatt − FF``, ``Fatt = AJ·(P1 − P2) − CJ·v − FR`` [N], inelastic
  end stops at ``±XJM``;
- **stick-slip friction** (static ``FSJ``, dynamic ``FDJ``) as modes: sliding in
  ``d = ±1`` with ``FF = FDJ·d``; stuck with ``v = 0`` and ``XJ`` held exactly while
  ``|Fatt| ≤ FSJ``. Events, each located by the integrator on its dense output and
  restarting it: sliding, ``v`` reaches 0 (stick if ``|Fatt| ≤ FSJ``, else reverse);
  stuck, ``|Fatt|`` reaches ``FSJ`` (breakaway in ``sgn(Fatt)``); sliding, a stop is
  reached (held on it; it leaves when ``Fatt`` points away with more than ``FSJ``). Every
  input breakpoint (a jump, a ramp's corner) restarts the integration too, and a stuck
  jack may break away there;
- **LuGre friction** (Canudas de Wit et al. 1995): bristles of deflection ``z`` [m],
  ``dz/dt = v − σ0·|v|·z/g(v)``, ``FF = σ0·z + σ1·dz/dt + σ2·v``,
  ``g(v) = FDJ + (FSJ − FDJ)·exp(−(v/VS)²)``; ``σ2`` acts besides ``CJ`` (ehsa has
  ``CJ`` alone for both).

The kinks of a continuous right-hand side (the current limit, the dead band's edges,
the valve's edges switching at ``XS = 0``) are left to the integrator's error control.

Parameters (:class:`ServoParameters`) carry the names of ehsa's scenario keys
(:data:`SCENARIO_KEYS`), with the reference set as defaults, read from
``src/ehsa/presets/reference.toml``; the faults and model variants are fields too.
The variants ehsa's monitor would not match exactly or that lie outside its candidate
faults, and how to make each (``dataclasses.replace(ServoParameters(), ...)``):

======================  =================================================  ===========
variant                 fields                                             unit
======================  =================================================  ===========
LuGre friction          ``friction_model="lugre"``, ``sigma0``,            N/m, N·s/m,
                        ``sigma1``, ``sigma2``, ``stribeck_velocity``      N·s/m, m/s
viscous friction +30 %  ``viscous_coefficient=1300.0``                     N·s/m
moving mass +20 %       ``mass=12.0``                                      kg
torque-motor dead band  ``threshold``                                      A
slower spool (TS × k)   ``time_constant=k·2.5e-3``                         s
cross-piston leakage    ``leakage_coefficient``                            m³/(s·Pa)
supply pressure drop    ``supply_pressure_drop`` (PS × (1 − d))            –
friction growth         ``static_friction_growth`` (FSJ × (1 + g)),        –
                        ``dynamic_friction_growth`` (FDJ × (1 + g))
torque-motor gain loss  ``torque_motor_loss`` (GM × (1 − ℓ))               –
flow gain loss          ``flow_gain_loss`` (Qr × (1 − f))                  –
======================  =================================================  ===========

Use::

    command, load = profile()
    trajectory = simulate(ServoParameters(torque_motor_loss=0.2), command, load)
    measurement = record(trajectory, noise={"xj": 2e-7}, delay={"xj": 5e-4}, seed=1)
    write_csv(measurement, "bench.csv")

References
----------
- H. E. Merritt, *Hydraulic Control Systems*, Wiley, 1967: the critically centred
  four-way valve, its orifice flows, the compressible chambers.
- C. Canudas de Wit, H. Olsson, K. J. Åström, P. Lischinsky, "A new model for control of
  systems with friction", IEEE Trans. Autom. Control 40 (1995) 419–425,
  doi:10.1109/9.376053.
- P. Alimhillaj, L. Lamani, M. D. L. Dalla Vedova, J. Phys.: Conf. Ser. 2716 (2024)
  012052, doi:10.1088/1742-6596/2716/1/012052: the servomechanism and the stick-slip law.
"""

from __future__ import annotations

import itertools
import math
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from ehsa.measurement import Measurement

#: Each field of :class:`ServoParameters` that is one of ehsa's scenario keys, and the key.
SCENARIO_KEYS = {
    "proportional_gain": "controller.proportional_gain",
    "current_limit": "controller.current_limit",
    "torque_motor_gain": "servovalve.torque_motor_gain",
    "feedback_spring": "servovalve.feedback_spring",
    "time_constant": "servovalve.time_constant",
    "spool_limit": "servovalve.spool_limit",
    "supply_pressure": "servovalve.supply_pressure",
    "return_pressure": "servovalve.return_pressure",
    "rated_flow": "servovalve.rated_flow",
    "rated_pressure_drop": "servovalve.rated_pressure_drop",
    "null_leakage": "servovalve.null_leakage",
    "threshold": "servovalve.threshold",
    "piston_area": "actuator.piston_area",
    "mass": "actuator.mass",
    "viscous_coefficient": "actuator.viscous_coefficient",
    "leakage_coefficient": "actuator.leakage_coefficient",
    "stroke_limit": "actuator.stroke_limit",
    "bulk_modulus": "actuator.bulk_modulus",
    "chamber_volume": "actuator.chamber_volume",
    "static_force": "friction.static_force",
    "dynamic_force": "friction.dynamic_force",
    "stribeck_velocity": "friction.stribeck_velocity",
    "sigma0": "friction.sigma0",
    "sigma1": "friction.sigma1",
    "torque_motor_loss": "degradation.torque_motor_loss",
    "flow_gain_loss": "degradation.flow_gain_loss",
    "supply_pressure_drop": "degradation.supply_pressure_drop",
}

FRICTION_MODELS = ("stick-slip", "lugre")

#: The fields of :class:`ServoParameters` that must be > 0 (the others: >= 0).
POSITIVE_FIELDS = frozenset(
    {
        *("proportional_gain", "current_limit", "torque_motor_gain", "feedback_spring", "time_constant"),
        *("spool_limit", "supply_pressure", "rated_flow", "rated_pressure_drop", "piston_area", "mass"),
        *("stroke_limit", "bulk_modulus", "chamber_volume", "stribeck_velocity", "sigma0"),
    }
)


@dataclass(frozen=True)
class ServoParameters:
    """The servo's parameters [SI]; defaults: ehsa's reference set (the scenario key of
    each field in :data:`SCENARIO_KEYS`), with the orifice valve and compressible oil.

    Controller: ``proportional_gain`` GAP [A/m], ``current_limit`` CorMax [A].
    Servovalve: ``torque_motor_gain`` GM [N/A], ``feedback_spring`` KFS [N/m],
    ``time_constant`` TS [s], ``spool_limit`` XSM [m], ``supply_pressure`` PS [Pa],
    ``return_pressure`` PR [Pa], ``rated_flow`` Qr [m³/s], ``rated_pressure_drop`` Δpr
    [Pa], ``null_leakage`` CN [m³/(s·Pa)], ``threshold`` ITH [A] (the torque motor's
    dead band).
    Actuator: ``piston_area`` AJ [m²], ``mass`` MJ [kg], ``viscous_coefficient`` CJ
    [N·s/m], ``leakage_coefficient`` CL [m³/(s·Pa)] (across the piston),
    ``stroke_limit`` XJM [m], ``bulk_modulus`` β [Pa], ``chamber_volume`` V0 [m³].
    Friction: ``friction_model`` (``"stick-slip"`` or ``"lugre"``), ``static_force``
    FSJ [N], ``dynamic_force`` FDJ [N], ``stribeck_velocity`` VS [m/s], ``sigma0`` σ0
    [N/m], ``sigma1`` σ1 [N·s/m], ``sigma2`` σ2 [N·s/m] (LuGre only).
    Faults, fractions [–]: ``static_friction_growth`` (FSJ × (1 + g)),
    ``dynamic_friction_growth`` (FDJ × (1 + g)), ``torque_motor_loss`` (GM × (1 − ℓ)),
    ``flow_gain_loss`` (Qr × (1 − f)), ``supply_pressure_drop`` (PS × (1 − d)).
    """

    proportional_gain: float = 15.0
    current_limit: float = 0.01
    torque_motor_gain: float = 50.0
    feedback_spring: float = 1000.0
    time_constant: float = 2.5e-3
    spool_limit: float = 5e-4
    supply_pressure: float = 21e6
    return_pressure: float = 0.0
    rated_flow: float = 5.7735e-5
    rated_pressure_drop: float = 7e6
    null_leakage: float = 1.4286e-13
    threshold: float = 0.0
    piston_area: float = 1e-3
    mass: float = 10.0
    viscous_coefficient: float = 1000.0
    leakage_coefficient: float = 0.0
    stroke_limit: float = 0.05
    bulk_modulus: float = 1e9
    chamber_volume: float = 7e-5
    friction_model: str = "stick-slip"
    static_force: float = 2000.0
    dynamic_force: float = 1400.0
    stribeck_velocity: float = 1e-3
    sigma0: float = 1e8
    sigma1: float = 6e4
    sigma2: float = 0.0
    static_friction_growth: float = 0.0
    dynamic_friction_growth: float = 0.0
    torque_motor_loss: float = 0.0
    flow_gain_loss: float = 0.0
    supply_pressure_drop: float = 0.0

    def __post_init__(self):
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, str):
                continue
            if not math.isfinite(value):
                raise ValueError(f"{item.name} = {value!r}: must be a finite number")
            if item.name in POSITIVE_FIELDS and value <= 0:
                raise ValueError(f"{item.name} = {value!r}: must be > 0")
            if value < 0:
                raise ValueError(f"{item.name} = {value!r}: must be >= 0")
        for name in ("torque_motor_loss", "flow_gain_loss", "supply_pressure_drop"):
            if getattr(self, name) >= 1:
                raise ValueError(f"{name} = {getattr(self, name)!r}: must be in [0, 1)")
        if self.friction_model not in FRICTION_MODELS:
            raise ValueError(f"friction_model = {self.friction_model!r}: must be one of {FRICTION_MODELS}")
        if self.friction_model == "lugre" and self.friction_dynamic == 0:
            raise ValueError("dynamic_force = 0.0: LuGre's Stribeck curve needs a dynamic friction > 0")
        if self.friction_static < self.friction_dynamic:
            raise ValueError(
                f"static_force = {self.static_force!r}: with the growths, the static friction "
                f"{self.friction_static} N must be >= the dynamic {self.friction_dynamic} N"
            )
        if self.supply_effective <= self.return_pressure:
            raise ValueError(
                f"return_pressure = {self.return_pressure!r}: must be below the supply "
                f"{self.supply_effective} Pa"
            )
        if self.chamber_volume <= self.piston_area * self.stroke_limit:
            raise ValueError(
                f"chamber_volume = {self.chamber_volume!r}: must exceed AJ·XJM = "
                f"{self.piston_area * self.stroke_limit} m³ (a chamber would empty at a stop)"
            )
        spool_reach = self.torque_motor_gain / self.feedback_spring * self.current_limit
        if spool_reach > self.spool_limit * (1 + 1e-12):
            raise ValueError(
                f"torque_motor_gain = {self.torque_motor_gain!r}: GM/KFS·CorMax = {spool_reach} m "
                f"must not exceed spool_limit {self.spool_limit} m (the spool stops are not modelled)"
            )

    @property
    def friction_static(self) -> float:
        """FSJ × (1 + static growth) [N]."""
        return self.static_force * (1 + self.static_friction_growth)

    @property
    def friction_dynamic(self) -> float:
        """FDJ × (1 + dynamic growth) [N]."""
        return self.dynamic_force * (1 + self.dynamic_friction_growth)

    @property
    def supply_effective(self) -> float:
        """PS × (1 − supply drop) [Pa]."""
        return self.supply_pressure * (1 - self.supply_pressure_drop)

    @property
    def orifice_coefficient(self) -> float:
        """KV = Qr·(1 − f)/(XSM·√(Δpr/2)) [m²/(s·√Pa)]."""
        rated = self.rated_flow * (1 - self.flow_gain_loss)
        return rated / (self.spool_limit * math.sqrt(self.rated_pressure_drop / 2))

    @property
    def spool_gain(self) -> float:
        """GM·(1 − ℓ)/KFS [m/A]: the spool position per ampere of torque-motor current."""
        return self.torque_motor_gain * (1 - self.torque_motor_loss) / self.feedback_spring


@dataclass(frozen=True)
class PiecewiseLinear:
    """A signal linear between its points ``(times[k], values[k])`` and held beyond
    them. Two points at the same time make a jump: the signal is right-continuous, its
    value at that time the second point's."""

    times: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self):
        times, values = np.asarray(self.times, float), np.asarray(self.values, float)
        if times.ndim != 1 or times.shape != values.shape or times.size == 0:
            raise ValueError(
                f"times, values: need two equal, non-empty lists, got {times.shape} and {values.shape}"
            )
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise ValueError("times, values: must be finite")
        steps = np.diff(times)
        if np.any(steps < 0) or np.any((steps[:-1] == 0) & (steps[1:] == 0)):
            raise ValueError("times: must not decrease, and at most two points may share a time (a jump)")
        object.__setattr__(self, "times", tuple(times.tolist()))
        object.__setattr__(self, "values", tuple(values.tolist()))

    @classmethod
    def constant(cls, value: float) -> PiecewiseLinear:
        return cls((0.0,), (value,))

    def __call__(self, t):
        """The value at ``t`` (scalar or array)."""
        times, values = np.asarray(self.times), np.asarray(self.values)
        t = np.asarray(t, float)
        last = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 1)
        following = np.minimum(last + 1, times.size - 1)
        span = times[following] - times[last]
        fraction = np.where(span > 0, (t - times[last]) / np.where(span > 0, span, 1.0), 0.0)
        fraction = np.clip(fraction, 0.0, 1.0)
        return values[last] + fraction * (values[following] - values[last])

    def breakpoints(self) -> list[float]:
        """The times where the signal jumps or its slope changes."""
        return sorted(set(self.times))

    def piece(self, start: float) -> tuple[float, float]:
        """The value at ``start`` and the slope [unit/s] of the piece that begins there."""
        times = self.times
        last = int(np.searchsorted(times, start, side="right")) - 1
        if last < 0 or last >= len(times) - 1:
            return float(self(start)), 0.0
        slope = (self.values[last + 1] - self.values[last]) / (times[last + 1] - times[last])
        return float(self(start)), slope

    def ehsa_table(self, dt: float | None = None) -> tuple[list[float], list[float]]:
        """The signal as a linearly interpolated table (ehsa's ``kind = "table"``): each
        jump made one rounding step long, the new value at its time ``T`` and the old one
        at ``nextafter(T, −∞)``.

        A model sampling the table on the grid ``t[i] = i·dt`` sees a jump at the first
        ``t[i] ≥ T``, which is one step late where ``round(T/dt)·dt`` rounds below ``T``
        (``450000·1e-6 = 0.44999999999999996``). Given ``dt`` [s], each jump is placed at
        that grid time instead, ulps from ``T``, so the grid sees it at ``T``."""
        times = list(self.times)
        for k in range(1, len(times)):
            if times[k] == times[k - 1]:
                jump = times[k]
                if dt is not None:
                    jump = round(jump / dt) * dt
                    if abs(jump - times[k]) > 1e-6 * dt:
                        raise ValueError(f"dt = {dt!r}: the jump at {times[k]} s is not on its grid")
                times[k - 1], times[k] = math.nextafter(jump, -math.inf), jump
        return times, list(self.values)


#: The test profile's length [s].
PROFILE_DURATION = 0.6


def profile() -> tuple[PiecewiseLinear, PiecewiseLinear]:
    """The 0.6 s test profile: the command [m] and the load [N].

    Command: 0 until 20 ms, a step to +1 mm, a step to −0.5 mm at 150 ms, held until a
    ramp from 280 ms to 360 ms up to +0.5 mm (12.5 mm/s, through stick-slip), held to the
    end. Load: 0 until 450 ms, then a 5 kN step. The rests (20–150 ms after the first step,
    360–600 ms) are long enough for the jack to stick and break away again as the valve
    builds the pressure up (creep).
    """
    command = PiecewiseLinear(
        (0.0, 0.02, 0.02, 0.15, 0.15, 0.28, 0.36),
        (0.0, 0.0, 1e-3, 1e-3, -0.5e-3, -0.5e-3, 0.5e-3),
    )
    load = PiecewiseLinear((0.0, 0.45, 0.45), (0.0, 0.0, 5e3))
    return command, load


#: The state vector's slots, by the names :meth:`Trajectory.states` gives them.
STATES = ("xs", "xj", "dxj", "p1", "p2", "z", "friction_work")
XS, XJ, V, P1, P2, Z, WORK = range(len(STATES))


@dataclass(frozen=True)
class _Mode:
    """The jack's mode: ``motion`` −1/+1 sliding that way (stick-slip) or 1 moving
    (smooth friction: LuGre, or none), 0 at rest, held by friction or by the stop
    ``stop`` (−1, +1; 0: none)."""

    motion: int
    stop: int = 0


@dataclass(frozen=True)
class _Segment:
    start: float
    end: float
    solution: Callable
    mode: _Mode
    held_position: float


@dataclass
class Trajectory:
    """The solution: dense between events, with the event log ``events`` as
    ``(time [s], name)``, names ``stick``, ``breakaway``, ``reversal``, ``stop``."""

    parameters: ServoParameters
    command: PiecewiseLinear
    load: PiecewiseLinear
    duration: float
    segments: list[_Segment]
    events: list[tuple[float, str]]

    def states(self, times) -> dict[str, np.ndarray]:
        """The state at ``times`` [s] (within the run): ``xs``, ``xj``, ``dxj``, ``p1``,
        ``p2``, ``z`` (LuGre's bristles) and ``friction_work`` (∫FF·v dt) [SI]."""
        times = np.atleast_1d(np.asarray(times, float))
        if np.any(times < 0) or np.any(times > self.duration):
            raise ValueError(f"times: must lie within [0, {self.duration}] s")
        starts = np.array([segment.start for segment in self.segments])
        owner = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(starts) - 1)
        values = np.empty((len(STATES), times.size))
        for index in np.unique(owner):
            mask = owner == index
            segment = self.segments[index]
            values[:, mask] = segment.solution(times[mask])
            if segment.mode.motion == 0:
                values[XJ, mask] = segment.held_position
                values[V, mask] = 0.0
        return dict(zip(STATES, values, strict=True))

    def channels(self, times) -> dict[str, np.ndarray]:
        """The states and ``com`` [m], ``fr`` [N], ``p12`` [Pa] and ``fatt`` [N] at ``times``."""
        channels = self.states(times)
        channels["com"] = self.command(times)
        channels["fr"] = self.load(times)
        channels["p12"] = channels["p1"] - channels["p2"]
        p = self.parameters
        channels["fatt"] = (
            p.piston_area * channels["p12"] - p.viscous_coefficient * channels["dxj"] - channels["fr"]
        )
        return channels


class _Equations:
    """The right-hand side and the events of one mode, over one input piece on which
    ``Com = com0 + com_slope·(t − t0)`` and ``FR = fr0 + fr_slope·(t − t0)``."""

    def __init__(self, parameters: ServoParameters, mode: _Mode, t0: float, command: tuple, load: tuple):
        p = parameters
        self.parameters, self.mode = p, mode
        self.t0 = t0
        self.com0, self.com_slope = command
        self.fr0, self.fr_slope = load
        self.lugre = p.friction_model == "lugre"
        # Friction that is a function of the state (LuGre, or none at all): no stick modes.
        self.smooth = self.lugre or p.friction_static == 0
        self.kv = p.orifice_coefficient
        self.ps = p.supply_effective

    def load_at(self, t: float) -> float:
        return self.fr0 + self.fr_slope * (t - self.t0)

    def active_force(self, t: float, y) -> float:
        """Fatt = AJ·(P1 − P2) − CJ·v − FR [N]."""
        p = self.parameters
        return p.piston_area * (y[P1] - y[P2]) - p.viscous_coefficient * y[V] - self.load_at(t)

    def right_hand_side(self) -> Callable:
        p, mode = self.parameters, self.mode
        gap, cor_max, threshold, spool_gain = p.proportional_gain, p.current_limit, p.threshold, p.spool_gain
        ts, kv, cn, ps, pr = p.time_constant, self.kv, p.null_leakage, self.ps, p.return_pressure
        aj, mj, cl, beta, v0 = p.piston_area, p.mass, p.leakage_coefficient, p.bulk_modulus, p.chamber_volume
        viscous, fs, fd = p.viscous_coefficient, p.friction_static, p.friction_dynamic
        sigma0, sigma1, sigma2, vs = p.sigma0, p.sigma1, p.sigma2, p.stribeck_velocity
        t0, com0, com_slope, fr0, fr_slope = self.t0, self.com0, self.com_slope, self.fr0, self.fr_slope
        lugre, motion, moving = self.lugre, mode.motion, mode.motion != 0
        sqrt, copysign, exp = math.sqrt, math.copysign, math.exp

        def signed_root(drop: float) -> float:
            return copysign(sqrt(abs(drop)), drop)

        def rhs(t, y):
            xs, xj, v, p1, p2, z = y[XS], y[XJ], y[V], y[P1], y[P2], y[Z]
            demand = gap * (com0 + com_slope * (t - t0) - xj)
            current = min(max(demand, -cor_max), cor_max)
            effective = copysign(max(abs(current) - threshold, 0.0), current)
            dxs = (spool_gain * effective - xs) / ts
            opening_a, opening_b = max(xs, 0.0), max(-xs, 0.0)  # supply→1 and 2→return; the others
            p12 = p1 - p2
            into_1 = kv * (opening_a * signed_root(ps - p1) - opening_b * signed_root(p1 - pr)) - cn * p12
            out_of_2 = kv * (opening_a * signed_root(p2 - pr) - opening_b * signed_root(ps - p2)) - cn * p12
            piston = aj * v + cl * p12
            dp1 = beta / (v0 + aj * xj) * (into_1 - piston)
            dp2 = beta / (v0 - aj * xj) * (piston - out_of_2)
            if not moving:
                return [dxs, 0.0, 0.0, dp1, dp2, 0.0, 0.0]
            active = aj * p12 - viscous * v - (fr0 + fr_slope * (t - t0))
            if lugre:
                stribeck = fd + (fs - fd) * exp(-((v / vs) ** 2))
                dz = v - sigma0 * abs(v) * z / stribeck
                friction = sigma0 * z + sigma1 * dz + sigma2 * v
            else:
                dz = 0.0
                friction = fd * motion
            return [dxs, v, (active - friction) / mj, dp1, dp2, dz, friction * v]  # WORK: FF·v

        return rhs


def _rest_motion(parameters: ServoParameters, smooth: bool, active: float, stop: int, bristles: float) -> int:
    """The motion a jack at rest takes: stick-slip leaves rest when ``|Fatt| > FSJ``, in
    ``sgn(Fatt)`` and not into a stop it rests on; smooth friction (LuGre, none) rests
    only on a stop, which it leaves when ``Fatt − σ0·z`` points away from it."""
    if smooth:
        net = active - parameters.sigma0 * bristles
        return 1 if (stop == 0 or net * stop < 0) else 0
    direction = 1 if active > 0 else -1
    if abs(active) > parameters.friction_static and direction != stop:
        return direction
    return 0


def _events(equations: _Equations) -> list[tuple[Callable, str]]:
    """The mode's terminal events, each with the name of what it marks."""
    p, mode = equations.parameters, equations.mode
    stroke = p.stroke_limit

    def event(function: Callable, direction: int, name: str):
        function.terminal, function.direction = True, direction
        return function, name

    if mode.motion == 0 and mode.stop == 0:
        return [event(lambda t, y: abs(equations.active_force(t, y)) - p.friction_static, 1, "breakaway")]
    if mode.motion == 0:
        away = -mode.stop
        if equations.smooth:
            return [
                event(lambda t, y: away * (equations.active_force(t, y) - p.sigma0 * y[Z]), 1, "breakaway")
            ]
        return [event(lambda t, y: away * equations.active_force(t, y) - p.friction_static, 1, "breakaway")]
    if equations.smooth:
        return [event(lambda t, y: abs(y[XJ]) - stroke, 1, "stop")]
    d = mode.motion
    return [
        event(lambda t, y: d * y[V], -1, "stick"),
        event(lambda t, y: d * y[XJ] - stroke, 1, "stop"),
    ]


def simulate(
    parameters: ServoParameters | None = None,
    command: PiecewiseLinear | None = None,
    load: PiecewiseLinear | None = None,
    duration: float = PROFILE_DURATION,
    *,
    initial_position: float = 0.0,
    rtol: float = 1e-10,
    method: str = "LSODA",
) -> Trajectory:
    """Solve the servo from rest (``v = 0``, ``XS = 0``, both chambers at
    ``(PS + PR)/2``, ``XJ = initial_position`` [m]) under ``command`` [m] and ``load``
    [N] (default: :func:`profile`) for ``duration`` [s].

    Each mode is integrated by ``scipy.integrate.solve_ivp`` (``method``, relative
    tolerance ``rtol``, absolute tolerances ``rtol`` × 10⁻³ of each state's scale) up to
    its first event or the next input breakpoint; the state at an event is taken from the
    integrator's dense output and the mode decided again (module docstring).
    """
    parameters = parameters or ServoParameters()
    default_command, default_load = profile()
    command = default_command if command is None else command
    load = default_load if load is None else load
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration = {duration!r}: must be a finite number > 0")
    if abs(initial_position) > parameters.stroke_limit:
        raise ValueError(
            f"initial_position = {initial_position!r}: must lie within ±{parameters.stroke_limit} m"
        )
    smooth = parameters.friction_model == "lugre" or parameters.friction_static == 0
    middle = (parameters.supply_effective + parameters.return_pressure) / 2
    y = np.array([0.0, initial_position, 0.0, middle, middle, 0.0, 0.0])
    # Each state's scale: the spool's travel, 1 mm, the valve's rated speed, the supply,
    # the bristles' presliding deflection and the work of the static friction over 1 mm.
    force = max(parameters.friction_static, 1.0)
    speed = parameters.rated_flow / parameters.piston_area
    pressure = parameters.supply_pressure
    scale = np.array(
        [parameters.spool_limit, 1e-3, speed, pressure, pressure, force / parameters.sigma0, force * 1e-3]
    )
    atol = rtol * 1e-3 * scale
    stop = 0
    if abs(initial_position) == parameters.stroke_limit:
        stop = 1 if initial_position > 0 else -1
    mode = _Mode(1 if smooth and stop == 0 else 0, stop)
    breaks = sorted(
        {0.0, duration, *(t for t in command.breakpoints() + load.breakpoints() if 0 < t < duration)}
    )
    segments, log = [], []
    for start, end in itertools.pairwise(breaks):
        inputs = command.piece(start), load.piece(start)
        t = start
        if mode.motion == 0:
            equations = _Equations(parameters, mode, start, *inputs)
            mode = _Mode(
                _rest_motion(parameters, smooth, equations.active_force(t, y), mode.stop, y[Z]), mode.stop
            )
            if mode.motion != 0:
                mode = _Mode(mode.motion, 0)
                log.append((t, "breakaway"))
        stalled = 0
        while t < end:
            equations = _Equations(parameters, mode, start, *inputs)
            events = _events(equations)
            solution = solve_ivp(
                equations.right_hand_side(),
                (t, end),
                y,
                method=method,
                rtol=rtol,
                atol=atol,
                dense_output=True,
                events=[function for function, _ in events],
            )
            if not solution.success:
                raise RuntimeError(f"the integrator failed at t = {t} s: {solution.message}")
            finish = float(solution.t[-1])
            if finish > t:
                segments.append(_Segment(t, finish, solution.sol, mode, float(y[XJ])))
            stalled = stalled + 1 if finish - t <= 1e-15 * max(1.0, t) else 0
            if stalled > 100:
                raise RuntimeError(f"the modes switch without the time advancing at t = {t} s (Zeno)")
            if solution.status != 1:
                t, y = end, solution.y[:, -1].copy()
                continue
            fired = next(k for k, times in enumerate(solution.t_events) if len(times))
            t, y = float(solution.t_events[fired][0]), solution.y_events[fired][0].copy()
            mode, name = _after_event(parameters, equations, events[fired][1], t, y)
            log.append((t, name))
    return Trajectory(parameters, command, load, duration, segments, log)


def _after_event(
    parameters: ServoParameters, equations: _Equations, name: str, t: float, y
) -> tuple[_Mode, str]:
    """Set the state ``y`` exactly at the event (rest: ``v = 0``; a stop: ``XJ = ±XJM``)
    and return the next mode with the event's name."""
    mode, smooth = equations.mode, equations.smooth
    if name == "breakaway":
        return _Mode(1 if smooth else (1 if equations.active_force(t, y) > 0 else -1)), name
    if name == "stop":
        stop = 1 if y[XJ] > 0 else -1
        y[XJ], y[V] = stop * parameters.stroke_limit, 0.0
        return _Mode(0, stop), name
    y[V] = 0.0
    motion = _rest_motion(parameters, smooth, equations.active_force(t, y), 0, y[Z])
    if motion == 0:
        return _Mode(0), "stick"
    return _Mode(motion), "reversal" if motion == -mode.motion else "breakaway"


#: The channels :func:`record` can write, with their units.
RECORD_CHANNELS = {
    "com": "m",
    "fr": "N",
    "xj": "m",
    "dxj": "m/s",
    "xs": "m",
    "p12": "Pa",
    "p1": "Pa",
    "p2": "Pa",
}


def record(
    trajectory: Trajectory,
    *,
    sample_interval: float = 1e-4,
    channels: Sequence[str] = ("com", "fr", "xj", "p12"),
    noise: Mapping[str, float] | None = None,
    bias: Mapping[str, float] | None = None,
    delay: Mapping[str, float] | None = None,
    quantum: Mapping[str, float] | None = None,
    seed: int = 0,
    name: str = "independent",
) -> Measurement:
    """A record of ``trajectory`` at ``t = k·sample_interval`` [s] (10 kHz by default),
    from the dense solution. Each option maps a channel to its value, in the channel's
    unit: ``noise`` the σ of seeded white Gaussian noise, ``bias`` a sensor offset,
    ``delay`` [s] a sensor lag (the channel reads the value of ``t − delay``, the initial
    one before ``delay``), ``quantum`` a resolution (``q·round(x/q)``); applied in that
    order: lag, offset, noise, rounding. Channel ``k`` of :data:`RECORD_CHANNELS` draws its
    noise from ``numpy.random.default_rng([seed, k])``."""
    options = {"noise": noise or {}, "bias": bias or {}, "delay": delay or {}, "quantum": quantum or {}}
    unknown = sorted(set(channels) - set(RECORD_CHANNELS))
    if unknown:
        raise ValueError(f"channels: {unknown} unknown; the channels are {list(RECORD_CHANNELS)}")
    if not sample_interval > 0:
        raise ValueError(f"sample_interval = {sample_interval!r}: must be > 0")
    for option, values in options.items():
        stray = sorted(set(values) - set(channels))
        if stray:
            raise ValueError(f"{option}: {stray} not among the recorded channels {list(channels)}")
        wrong = {
            key: value
            for key, value in values.items()
            if not math.isfinite(value) or (option != "bias" and value < 0)
        }
        if wrong:
            raise ValueError(f"{option}: {wrong} must be finite" + ("" if option == "bias" else " and >= 0"))
    count = math.floor(trajectory.duration / sample_interval * (1 + 1e-12))
    times = np.minimum(np.arange(count + 1) * sample_interval, trajectory.duration)
    recorded = {}
    exact = trajectory.channels(times)
    for channel in channels:
        lag = options["delay"].get(channel, 0.0)
        values = exact[channel] if lag == 0 else trajectory.channels(np.maximum(times - lag, 0.0))[channel]
        values = values + options["bias"].get(channel, 0.0)
        sigma = options["noise"].get(channel, 0.0)
        if sigma > 0:
            stream = np.random.default_rng([seed, list(RECORD_CHANNELS).index(channel)])
            values = values + sigma * stream.standard_normal(times.size)
        resolution = options["quantum"].get(channel, 0.0)
        if resolution > 0:
            values = resolution * np.round(values / resolution)
        recorded[channel] = values
    return Measurement(name, times, recorded, {channel: channel for channel in recorded})


def write_csv(measurement: Measurement, path: str | os.PathLike) -> Path:
    """Write ``measurement`` as a CSV (a header ``t,<channels>``, then rows of 17
    significant digits), whole or not at all."""
    path = Path(path)
    names = ["t", *measurement.channels]
    table = np.column_stack([measurement.t, *measurement.channels.values()])
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w") as file:
            np.savetxt(file, table, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


# Comparing with ehsa (no import of it: the overrides are data, the results arrays).

#: ehsa's options for this servo: the orifice valve and compressible oil on preset pcomg2.
EHSA_OPTIONS = {"servovalve.characteristic": "orifice", "actuator.fluid": "compressible"}


def ehsa_overrides(dt: float, method: str = "fixed-step", output_dt: float = 1e-4) -> dict:
    """The overrides of ehsa's preset ``pcomg2`` for the same servo under :func:`profile`:
    :data:`EHSA_OPTIONS`, the solver's step ``dt`` [s], ``method`` and ``output_dt`` [s],
    and the profile as tables with each jump at its grid index
    (:meth:`PiecewiseLinear.ehsa_table`)."""
    command, load = profile()
    command_times, command_values = command.ehsa_table(dt)
    load_times, load_values = load.ehsa_table(dt)
    return {
        **EHSA_OPTIONS,
        "solver.duration": PROFILE_DURATION,
        "solver.dt": dt,
        "solver.output_dt": output_dt,
        "solver.method": method,
        "command.kind": "table",
        "command.times": command_times,
        "command.values": command_values,
        "load.kind": "table",
        "load.times": load_times,
        "load.values": load_values,
    }


def largest_differences(
    times, xj, p12, exact: Mapping[str, np.ndarray], until: float = math.inf
) -> tuple[float, float]:
    """The largest |Δxj| [m] and |Δp12| [Pa] of a run's traces (rows ``times`` [s]) from
    ``exact`` (:meth:`Trajectory.channels` with ``exact["t"]``, a subset of ``times``)
    at the samples of ``exact`` before ``until`` [s]."""
    rows = np.searchsorted(times, exact["t"] - 1e-12)
    if not np.allclose(times[rows], exact["t"], rtol=0, atol=1e-12):
        raise ValueError("times: must hold every sample time of exact")
    kept = exact["t"] < until
    gaps_xj = np.abs(np.asarray(xj)[rows] - exact["xj"])[kept]
    gaps_p12 = np.abs(np.asarray(p12)[rows] - exact["p12"])[kept]
    return float(gaps_xj.max()), float(gaps_p12.max())


def switch_times(times, dxj) -> np.ndarray:
    """The rows' times where a run's velocity becomes exactly 0 (the jack sticks) or
    leaves 0 (breaks away)."""
    stuck = np.asarray(dxj) == 0.0
    return np.asarray(times)[1:][np.diff(stuck.astype(int)) != 0]
