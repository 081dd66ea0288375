"""The reference stepping of the servomechanism (docs: theory/stepping), compiled with numba.

Blocks appear in signal-flow order: controller → servovalve (spool, then fluid
dynamics) → friction → actuator and its end stops; then the loop that chains them.
Every jitted function of the core lives in this one module on purpose: numba's on-disk
cache only notices edits to the file that defines the cached function, so a law kept in
another file could be served stale.

Symbols are the paper's (Alimhillaj, Lamani, Dalla Vedova, J. Phys.: Conf. Ser. 2716
(2024) 012052, doi:10.1088/1742-6596/2716/1/012052); all quantities are SI:

=======  ==================================================  ========
symbol   meaning                                             unit
=======  ==================================================  ========
Com      commanded jack position                              [m]
Err      position error ``Com - XJ``                          [m]
Cor      servovalve current                                   [A]
XS       spool position                                       [m]
P12      differential pressure across the piston              [Pa]
QJ       flow to the jack ``AJ*DXJ``                          [m³/s]
XJ, DXJ  jack position and velocity (``V``)                   [m], [m/s]
FR       external load, positive towards negative ``XJ``      [N]
Fatt     active force on the rod, everything but friction     [N]
FF       friction force                                       [N]
=======  ==================================================  ========
"""

from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import literally, njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic, overload
from numba.np.unsafe.ndarray import to_fixed_tuple

# Kernel ids of the interchangeable blocks. Users never see these numbers: the
# registries of ``ehsa.blocks`` map configuration names to them.
CONTROLLER_P = 0
CONTROLLER_PI = 1
CONTROLLER_PD = 2
CONTROLLER_PID = 3
CONTROLLER_P_SPEED = 4

SPOOL_INSTANTANEOUS = 0
SPOOL_FIRST_ORDER = 1
SPOOL_SECOND_ORDER = 2

VALVE_LINEAR = 0
VALVE_ORIFICE = 1

FLUID_INCOMPRESSIBLE = 0
FLUID_COMPRESSIBLE = 1

STOPS_INELASTIC = 0
STOPS_ELASTIC = 1

FRICTION_NONE = 0
FRICTION_STICK_SLIP = 1
FRICTION_LOAD_SENSITIVE = 2
FRICTION_DISCONTINUOUS = 3
FRICTION_HYPERVISCOUS = 4
FRICTION_KARNOPP = 5
FRICTION_STRIBECK = 6
FRICTION_LUGRE = 7
FRICTION_DAHL = 8

METHOD_REFERENCE = 0
METHOD_TRAPEZOIDAL = 1

SIGNAL_STEP = 0
SIGNAL_RAMP = 1
SIGNAL_SINE = 2
SIGNAL_CHIRP = 3
SIGNAL_SQUARE = 4
SIGNAL_TABLE = 5

#: Columns of the trace array filled by :func:`run_steps`, in order (``p1``, ``p2``:
#: the chamber pressures of a compressible fluid).
TRACE_CHANNELS = ("com", "xj", "dxj", "xs", "p12", "qj", "cor", "fr", "fatt", "ff", "p1", "p2")
#: Columns of the trace array filled by :func:`run_mechanism`, in order.
MECHANISM_CHANNELS = ("x", "v", "force", "fatt", "ff")

#: What :func:`run_steps` reports besides its traces, computed on every step, in order:
#: the metrics (docs: theory/stepping; step indices, -1 where the event never happens), the step
#: where the state first became non-finite (-1: never), and the step response towards
#: the final command ``Com[N]`` from ``XJ[0]``: the steps where the jack first covers
#: 10 % and 90 % of the way, the largest overshoot beyond ``Com[N]`` as a fraction of
#: the way, the step after which it stays within ``settling_band`` of the way around
#: ``Com[N]``, and the largest speed ``|DXJ|`` [m/s].
SERVO_SUMMARY = (
    "final_error",
    "sign_change_step",
    "rest_step",
    "reversals",
    "friction_work",
    "diverged_step",
    "rise_start_step",
    "rise_end_step",
    "overshoot",
    "settling_step",
    "peak_velocity",
)
#: What :func:`run_mechanism` reports besides its traces, as :data:`SERVO_SUMMARY`.
MECHANISM_SUMMARY = ("rest_step", "reversals", "friction_work", "diverged_step")

#: The columns of the traces and the entries of the summaries by name
#: (``traces[row, Trace.XJ]``, ``summary[Summary.REST_STEP]``): the loops index them by
#: these, declared from the tuples above, never by number.
Trace = IntEnum("Trace", [name.upper() for name in TRACE_CHANNELS], start=0)
BenchTrace = IntEnum("BenchTrace", [name.upper() for name in MECHANISM_CHANNELS], start=0)
Summary = IntEnum("Summary", [name.upper() for name in SERVO_SUMMARY], start=0)
BenchSummary = IntEnum("BenchSummary", [name.upper() for name in MECHANISM_SUMMARY], start=0)


class SignalCoeffs(NamedTuple):
    """A signal the loops evaluate at ``t = i·dt`` themselves, so that no run holds an
    array of its values at every step: shape ``kind`` (a ``SIGNAL_*`` id), ``offset``
    (the value before a step, a ramp or a wave starts), ``amplitude`` (a step's or a
    ramp's final value; a wave's amplitude), ``start`` [s], ``duration`` [s] (a ramp's
    or a chirp's length), ``frequency`` and ``end_frequency`` [Hz], ``phase`` [rad],
    ``duty`` [-] (a square wave's high fraction), ``switch_step`` (the grid index from
    which a step holds its final value); a table's sample ``times`` [s] and ``values``
    (empty arrays for the other shapes)."""

    kind: int
    offset: float
    amplitude: float
    start: float
    duration: float
    frequency: float
    end_frequency: float
    phase: float
    duty: float
    switch_step: int
    times: np.ndarray
    values: np.ndarray


class ControllerCoeffs(NamedTuple):
    """Position controller: proportional ``GAP`` [A/m], integral ``GI`` [A/(m·s)],
    derivative ``GD`` [A·s/m] with filter time constant ``TF`` [s], speed-loop ``GDJ``
    [A·s/m] gains and the current limit ``CorMax`` [A]."""

    GAP: float
    GI: float
    GD: float
    TF: float
    GDJ: float
    CorMax: float


class ServovalveCoeffs(NamedTuple):
    """Servovalve: torque-motor gain ``GM`` [N/A], feedback spring ``KFS`` [N/m], spool
    time constant ``TS`` [s], natural frequency ``WS`` [rad/s] and damping ratio ``ZS``
    [-] (second order), spool end stop ``XSM`` [m], pressure gain ``GP`` [Pa/m], flow
    gain ``GQ`` [m²/s], supply ``PS`` and return ``PR`` pressures [Pa], orifice
    coefficient ``KV`` [m²/(s·√Pa)] and laminar null leakage ``CN`` [m³/(s·Pa)] (orifice
    characteristic), the torque motor's threshold ``ITH`` [A] and hysteresis ``IHY`` [A]."""

    GM: float
    KFS: float
    TS: float
    WS: float
    ZS: float
    XSM: float
    GP: float
    GQ: float
    PS: float
    PR: float
    KV: float
    CN: float
    ITH: float
    IHY: float


class ActuatorCoeffs(NamedTuple):
    """Jack: piston area ``AJ`` [m²], moving mass ``MJ`` [kg], viscous coefficient
    ``CJ`` [N·s/m], leakage across the piston ``CL`` [m³/(s·Pa)], aerodynamic
    stiffness ``KA`` [N/m] (the load grows by ``KA·XJ``), end-stop position ``XJM`` [m],
    fluid bulk modulus ``BETA`` [Pa] and chamber volume ``V0`` [m³] (jack centred,
    lines included; compressible fluid), end-stop stiffness ``KS`` [N/m] and damping
    ``CS`` [N·s/m] (elastic stops), play ``BL`` [m] of the linkage from the jack to its
    position transducer."""

    AJ: float
    MJ: float
    CJ: float
    CL: float
    KA: float
    XJM: float
    BETA: float
    V0: float
    KS: float
    CS: float
    BL: float


class DigitalCoeffs(NamedTuple):
    """Sampled control and sensing: the controller runs every ``sample_every`` steps
    and holds its output (zero-order hold), which reaches the valve ``delay`` steps
    later; the position sensor reads ``sensor_delay`` steps late, adds noise
    (:class:`SensorNoise`) and rounds to ``quantum`` [m] (0: no rounding). The loop takes
    ``None`` for the ideal, continuous loop, and numba compiles that case without it."""

    sample_every: int
    delay: int
    sensor_delay: int
    quantum: float


class SensorNoise(NamedTuple):
    """The position sensor's white noise: standard deviation ``sigma`` [m] (0: none),
    the draw of step ``i`` a function of ``seed`` and ``i`` (:func:`gaussian`)."""

    sigma: float
    seed: int


class InitialState(NamedTuple):
    """State at t = 0: spool position ``xs`` [m] and velocity ``dxs`` [m/s], jack
    position ``xj`` [m] and velocity ``v`` [m/s], controller integral ``integral`` [A],
    chamber pressures ``p1``, ``p2`` [Pa] (compressible fluid)."""

    xs: float
    dxs: float
    xj: float
    v: float
    integral: float
    p1: float
    p2: float


class FrictionCoeffs(NamedTuple):
    """Friction: static ``FSJ`` [N] and dynamic ``FDJ`` [N] forces, hyperviscous gain
    ``CHV`` [N·s/m], efficiencies ``eta_opp`` (load opposing) and ``eta_aid`` (load
    aiding) [-], Karnopp's velocity band ``DV`` [m/s], Stribeck velocity ``VS`` [m/s],
    bristle stiffness ``sigma0`` [N/m] and damping ``sigma1`` [N·s/m], Dahl exponent
    ``alpha`` [-]."""

    FSJ: float
    FDJ: float
    CHV: float
    eta_opp: float
    eta_aid: float
    DV: float
    VS: float
    sigma0: float
    sigma1: float
    alpha: float


class MechanismCoeffs(NamedTuple):
    """Friction test bench: mass ``m`` [kg], spring ``k`` [N/m] to an anchor moving at
    ``va`` [m/s], damper ``c`` [N·s/m] to ground, belt velocity ``vb`` [m/s], initial
    position ``x0`` [m] and velocity ``v0`` [m/s]."""

    m: float
    k: float
    c: float
    va: float
    vb: float
    x0: float
    v0: float


@njit(cache=True)
def _clamp(x, lower, upper):
    return min(max(x, lower), upper)


@njit(cache=True)
def step_scale(target, x0):
    """``1/(Com[N] − XJ[0])`` [1/m], the step response's scale; 0 (no way to go) where
    the way is 0, or so short (subnormal) that its reciprocal overflows."""
    way = target - x0
    return 1.0 / way if abs(way) * 1.7976931348623157e308 > 1.0 else 0.0


@njit(cache=True)
def _sign(x):
    """``sgn(x)`` with ``sgn(0) = 0``."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def fixed_tuple(array, n):
    """The first ``n`` values of a 1-D ``array`` as a tuple (``n`` a constant where
    compiled): a record's fields from a row of numbers."""
    return tuple(array[:n].tolist())


@overload(fixed_tuple)
def _fixed_tuple_compiled(array, n):
    return lambda array, n: to_fixed_tuple(array, n)


# ------------------------------------------------------------------- input signals
@njit(cache=True)
def signal_value(s, i, dt, cursor):
    """The value of signal ``s`` at ``t = i·dt`` and the table cursor for the next,
    later time: the formulas of ``ehsa.signals``, evaluated as they are there (so the
    values equal the sampled ones); a table is interpolated linearly from the sample
    at ``times[cursor]`` on, held at its ends, and ``cursor`` only moves forward."""
    return _signal_at(s, i * dt, i >= s.switch_step, cursor)


@njit(cache=True)
def signal_before(s, i, dt, cursor):
    """The value of signal ``s`` just before ``t = i·dt`` (its left limit: a step that
    switches at ``i`` has not yet), for the second-order stepping's inputs over a step,
    and the table cursor for the next, later time."""
    return _signal_at(s, np.nextafter(i * dt, -np.inf), i > s.switch_step, cursor)


#: Steps of a signal a loop evaluates at once into a buffer it reuses (bounded memory).
SIGNAL_CHUNK = 4096


@njit(cache=True)
def signal_chunk(s, first, buffer, dt, cursor):
    """Fill ``buffer`` with signal ``s`` at the steps ``first, first + 1, …`` (as
    :func:`signal_value`) and return the table cursor after them: the loops read their
    inputs from it, so a step costs an array read, not a call, and a run holds
    :data:`SIGNAL_CHUNK` values of each signal, not one per step."""
    if s.kind == SIGNAL_STEP:
        for j in range(buffer.size):
            buffer[j] = s.amplitude if first + j >= s.switch_step else s.offset
        return cursor
    for j in range(buffer.size):
        buffer[j], cursor = signal_value(s, first + j, dt, cursor)
    return cursor


@njit(cache=True)
def _signal_at(s, t, switched, cursor):
    if s.kind == SIGNAL_STEP:
        return (s.amplitude if switched else s.offset), cursor
    if s.kind == SIGNAL_RAMP:
        fraction = _clamp((t - s.start) / s.duration, 0.0, 1.0)
        return s.offset + (s.amplitude - s.offset) * fraction, cursor
    if s.kind == SIGNAL_SINE:
        if t < s.start:
            return s.offset, cursor
        return s.offset + s.amplitude * np.sin(2.0 * np.pi * s.frequency * (t - s.start) + s.phase), cursor
    if s.kind == SIGNAL_CHIRP:
        tau = t - s.start
        if not 0.0 <= tau <= s.duration:
            return s.offset, cursor
        rate = (s.end_frequency - s.frequency) / (2.0 * s.duration)
        return s.offset + s.amplitude * np.sin(2.0 * np.pi * (s.frequency * tau + rate * tau**2)), cursor
    if s.kind == SIGNAL_SQUARE:
        if t < s.start:
            return s.offset, cursor
        high = ((t - s.start) * s.frequency) % 1.0 < s.duty
        return s.offset + (s.amplitude if high else -s.amplitude), cursor
    if s.kind == SIGNAL_TABLE:
        times, values = s.times, s.values
        last = times.size - 1
        if t >= times[last]:
            return values[last], cursor
        if t <= times[cursor]:  # at the cursor's sample, or before the first
            return values[cursor], cursor
        while times[cursor + 1] <= t:
            cursor += 1
        if t == times[cursor]:
            return values[cursor], cursor
        slope = (values[cursor + 1] - values[cursor]) / (times[cursor + 1] - times[cursor])
        return slope * (t - times[cursor]) + values[cursor], cursor
    raise ValueError("_signal_at: unknown signal kernel id")


# ---------------------------------------------------------------- controller (§2.1)
@njit(cache=True)
def controller_current(kind, err, err_prev, dxj, integral, derivative, dt, c):
    """Servovalve current ``Cor`` [A], and the next integral [A] and filtered
    derivative [A] states, for the position error ``Err`` [m], one step of ``dt``.

    The derivative is filtered, ``D = GD·s/(1 + TF·s)·Err``, discretised backwards
    (stable at any step); the integral ``I' = I + dt·GI·Err`` is integrated only where
    :func:`controller_law` says so (the anti-windup).
    """
    if kind == CONTROLLER_PD or kind == CONTROLLER_PID:
        derivative = (c.TF * derivative + c.GD * (err - err_prev)) / (c.TF + dt)
    elif not (kind == CONTROLLER_P or kind == CONTROLLER_PI or kind == CONTROLLER_P_SPEED):
        raise ValueError("controller_current: unknown controller kernel id")
    cor, integrating = controller_law(kind, err, dxj, integral, derivative, c)
    if integrating:
        integral += dt * c.GI * err
    return cor, integral, derivative


@njit(cache=True)
def controller_law(kind, err, dxj, integral, derivative, c):
    """Servovalve current ``Cor`` [A] for the error ``Err`` [m], velocity ``DXJ``
    [m/s], integral ``I`` [A] and derivative ``D`` [A] terms, and whether the integral
    integrates now.

    ``Cor = GAP·Err + I + D`` (P, PI, PD, PID), or ``GAP·Err − GDJ·DXJ`` (P with a
    speed loop), saturated to ``±CorMax``; the integral integrates only while the
    output is unsaturated or the error drives it back (conditional integration).
    """
    if not (
        kind == CONTROLLER_P
        or kind == CONTROLLER_PI
        or kind == CONTROLLER_PD
        or kind == CONTROLLER_PID
        or kind == CONTROLLER_P_SPEED
    ):
        raise ValueError("controller_law: unknown controller kernel id")
    u = c.GAP * err
    if kind == CONTROLLER_P_SPEED:
        u -= c.GDJ * dxj
    if kind == CONTROLLER_PD or kind == CONTROLLER_PID:
        u += derivative
    if kind == CONTROLLER_PI or kind == CONTROLLER_PID:
        u += integral
    cor = _clamp(u, -c.CorMax, c.CorMax)
    integrating = (kind == CONTROLLER_PI or kind == CONTROLLER_PID) and (cor == u or err * u < 0.0)
    return cor, integrating


# ---------------------------------------------------------- position transducer
@njit(cache=True)
def transducer_position(xj, xf, half_play):
    """The position the transducer reads [m] through a linkage with a play of
    ``2·half_play`` [m] (a backlash operator): it holds at ``xf`` while the jack ``xj``
    moves within the play and follows it at either end, ``xf = xj ∓ half_play``."""
    if xj - xf > half_play:
        return xj - half_play
    if xj - xf < -half_play:
        return xj + half_play
    return xf


# ---------------------------------------------------- position sensor (digital loop)
@njit(cache=True)
def sensed_position(xj, i, sensed, slot, noise, digital):
    """The position the controller reads at step ``i`` [m], and the ring buffer's next
    slot: ``XJ`` from ``sensor_delay`` steps ago (``sensed`` holds them), plus noise,
    rounded to ``quantum``."""
    sensed[slot] = xj
    slot = slot + 1 if slot + 1 < sensed.size else 0
    measured = sensed[slot]
    if noise.sigma > 0.0:
        measured += noise.sigma * gaussian(noise.seed, i)
    if digital.quantum > 0.0:
        measured = digital.quantum * np.round(measured / digital.quantum)
    return measured, slot


@njit(cache=True)
def _mixed(x):
    """SplitMix64's output function (Steele, Lea, Flood, OOPSLA 2014): 64 well-mixed bits."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(cache=True)
def gaussian(seed, i):
    """A standard normal draw for step ``i`` of the noise seeded ``seed``: Box–Muller
    on two uniforms hashed from ``(seed, i)``. A function of the step, not a generator's
    state, so a run split into calls draws the same noise as one run."""
    # SplitMix64's increment (2^64 over the golden ratio) spreads the seeds; 2·i + 1 and
    # 2·i + 2 number the step's two draws
    key = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(2 * i)
    first, second = _mixed(key + np.uint64(1)), _mixed(key + np.uint64(2))
    u1 = (float(first >> np.uint64(11)) + 0.5) * 2.0**-53  # in (0, 1)
    u2 = float(second >> np.uint64(11)) * 2.0**-53
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


# ------------------------------------------------------ torque motor imperfections
@njit(cache=True)
def torque_motor_current(cor, magnet, c):
    """The current the torque motor acts on [A], and its hysteresis state [A]: a play
    of width ``IHY`` (the state follows ``cor`` within ±IHY/2), then a threshold dead
    band ``±ITH`` (the paper names both as assumptions it leaves out)."""
    if c.IHY == 0.0 and c.ITH == 0.0:
        return cor, cor
    magnet = _clamp(magnet, cor - 0.5 * c.IHY, cor + 0.5 * c.IHY)
    return _sign(magnet) * max(abs(magnet) - c.ITH, 0.0), magnet


# ------------------------------------------------- servovalve, spool (§2.2.1, Eq. 1)
@njit(cache=True)
def spool_position(kind, xs, dxs, cor, dt, c):
    """Spool position [m] and velocity [m/s] one step after ``(xs, dxs)`` under ``cor``.

    The torque motor balances the feedback spring at ``XS∞ = GM/KFS·Cor``;
    ``instantaneous`` (Eq. 1) jumps there, ``first-order`` follows
    ``dXS/dt = (XS∞ - XS)/TS`` by one explicit step, ``second-order`` follows
    ``d²XS/dt² = WS²·(XS∞ - XS) - 2·ZS·WS·dXS/dt``, velocity first (the velocity is a
    state of that order only). The spool end stops hold ``|XS| ≤ XSM`` and zero a
    velocity pointing into them.
    """
    xs_target = c.GM / c.KFS * cor
    if kind == SPOOL_FIRST_ORDER:
        xs, dxs = xs + dt * (xs_target - xs) / c.TS, 0.0
    elif kind == SPOOL_SECOND_ORDER:
        dxs = dxs + dt * (c.WS**2 * (xs_target - xs) - 2.0 * c.ZS * c.WS * dxs)
        xs = xs + dt * dxs
    elif kind == SPOOL_INSTANTANEOUS:
        xs, dxs = xs_target, 0.0
    else:
        raise ValueError("spool_position: unknown spool kernel id")
    if xs > c.XSM:
        return c.XSM, min(dxs, 0.0)
    if xs < -c.XSM:
        return -c.XSM, max(dxs, 0.0)
    return xs, dxs


# ---------------------------------------------- servovalve, fluid dynamics (§2.2.2)
@njit(cache=True)
def orifice_load_flow(xs, p12, c):
    """Load flow [m³/s] of a critically centred four-way valve with matched orifices:
    ``KV·XS·√((PS − PR − sgn(XS)·P12)/2) − CN·P12`` (each metering edge passes a flow
    proportional to its opening and to the square root of its pressure drop; the
    laminar null leakage ``CN`` keeps the pressure gain at null finite)."""
    drop = 0.5 * (c.PS - c.PR - _sign(xs) * p12)
    return c.KV * xs * np.sqrt(max(drop, 0.0)) - c.CN * p12


@njit(cache=True)
def orifice_pressure(xs, flow, CL, c):
    """The load pressure [Pa] at which the orifice valve passes ``flow + CL·P12``
    (safeguarded Newton on the decreasing balance; saturated at ±(PS − PR))."""
    limit = c.PS - c.PR
    lo, hi = -limit, limit
    if orifice_load_flow(xs, hi, c) - flow - CL * hi >= 0.0:
        return hi
    if orifice_load_flow(xs, lo, c) - flow - CL * lo <= 0.0:
        return lo
    p = 0.0
    for _ in range(100):
        balance = orifice_load_flow(xs, p, c) - flow - CL * p
        if balance > 0.0:
            lo = p
        else:
            hi = p
        drop = max(0.5 * (c.PS - c.PR - _sign(xs) * p), 1e-300)
        slope = -0.25 * c.KV * abs(xs) / np.sqrt(drop) - c.CN - CL
        step = p - balance / slope
        if not lo < step < hi:
            step = 0.5 * (lo + hi)
        if abs(step - p) <= 1e-13 * limit:
            return step
        p = step
    return p


@njit(cache=True)
def differential_pressure(characteristic, xs, dxj, AJ, CL, c):
    """Load pressure ``P12`` [Pa] at which the valve feeds the piston, ``AJ·DXJ``, and
    the leakage across it, ``CL·P12``. Linear: the flow ``GQ·(XS − P12/GP)`` gives
    ``P12 = GP·(XS − AJ·DXJ/GQ)/(1 + GP·CL/GQ)``, saturated to ``±PS``; orifice: the
    root of :func:`orifice_load_flow`."""
    if characteristic == VALVE_ORIFICE:
        return orifice_pressure(xs, AJ * dxj, CL, c)
    if characteristic != VALVE_LINEAR:
        raise ValueError("differential_pressure: unknown valve characteristic kernel id")
    p12 = c.GP * (xs - AJ * dxj / c.GQ)
    if CL != 0.0:
        p12 /= 1.0 + c.GP * CL / c.GQ
    return _clamp(p12, -c.PS, c.PS)


@njit(cache=True)
def chamber_flows(characteristic, xs, p1, p2, c):
    """Flows [m³/s] into chamber 1 and out of chamber 2 at chamber pressures ``p1``,
    ``p2`` [Pa] (compressible fluid). Linear: both ``GQ·XS − (GQ/GP)·(P1 − P2)``.
    Orifice: each metering edge ``KV·|XS|·√Δp`` (supply → 1 and 2 → return for
    ``XS > 0``, the other pair for ``XS < 0``), less the null leakage ``CN·(P1 − P2)``."""
    if characteristic == VALVE_LINEAR:
        flow = c.GQ * xs - c.GQ / c.GP * (p1 - p2)
        return flow, flow
    if characteristic != VALVE_ORIFICE:
        raise ValueError("chamber_flows: unknown valve characteristic kernel id")
    leak = c.CN * (p1 - p2)
    opening = c.KV * abs(xs)
    if xs >= 0.0:
        return (opening * np.sqrt(max(c.PS - p1, 0.0)) - leak, opening * np.sqrt(max(p2 - c.PR, 0.0)) - leak)
    return (-opening * np.sqrt(max(p1 - c.PR, 0.0)) - leak, -opening * np.sqrt(max(c.PS - p2, 0.0)) - leak)


# --------------------------------------------------------------- friction (§2.4-2.5)
@njit(cache=True)
def coulomb_stick_slip(v, fatt, FSJ, FDJ):
    """The paper's proposed Coulomb law (Eq. 4), friction force ``FF`` [N].

    At rest (``v = 0``) friction balances the active force while ``|Fatt| ≤ FSJ`` and
    is ``FSJ·sgn(Fatt)`` at breakaway; in motion it is ``FDJ·sgn(v)``.
    """
    if v != 0.0:
        return FDJ * _sign(v)
    if abs(fatt) <= FSJ:
        return fatt
    return FSJ * _sign(fatt)


@njit(cache=True)
def load_sensitive_increment(v, fatt, fr, eta_opp, eta_aid):
    """Load-dependent friction ``ΔF`` [N] added to both ``FSJ`` and ``FDJ`` (Eq. 6-7).

    The motion's direction is ``d = sgn(v)``, at rest ``sgn(Fatt)``. A load opposing it
    (``FR·d > 0``) adds ``(1/ηopp - 1)·|FR|``, an aiding one ``(1 - ηaid)·|FR|``.
    """
    direction = _sign(v) if v != 0.0 else _sign(fatt)
    if fr * direction > 0.0:
        return (1.0 / eta_opp - 1.0) * abs(fr)
    return (1.0 - eta_aid) * abs(fr)


@njit(cache=True)
def stribeck_curve(v, FSJ, FDJ, VS):
    """Sliding friction magnitude ``g(v) = FDJ + (FSJ - FDJ)·exp(-(v/VS)²)`` [N]."""
    return FDJ + (FSJ - FDJ) * np.exp(-((v / VS) ** 2))


@njit(cache=True)
def karnopp(v, fatt, FSJ, FDJ, DV):
    """Karnopp (1985): inside the band ``|v| < DV`` the contact sticks and friction
    balances ``Fatt`` up to ``FSJ`` (the velocity is frozen, not zeroed); outside it
    slides with ``FDJ·sgn(v)``."""
    if abs(v) < DV:
        return _clamp(fatt, -FSJ, FSJ)
    return FDJ * _sign(v)


@njit(cache=True)
def lugre_force(v, z, c):
    """LuGre (Canudas de Wit et al. 1995): ``FF = σ0·z + σ1·dz/dt`` with
    ``dz/dt = v - σ0·|v|·z/g(v)``; the viscous term σ2·v is the mechanism's own
    viscous coefficient."""
    g = stribeck_curve(v, c.FSJ, c.FDJ, c.VS)
    return c.sigma0 * z + c.sigma1 * (v - c.sigma0 * abs(v) * z / g)


@njit(cache=True)
def lugre_bristles(z, v, dt, c):
    """Bristle deflection ``z`` [m] after ``dt`` at velocity ``v``: the exact solution
    of ``dz/dt = v - σ0·|v|·z/g(v)`` for ``v`` held, an exponential relaxation to
    ``g(v)·sgn(v)/σ0`` that is stable at any step."""
    if v == 0.0:
        return z
    g = stribeck_curve(v, c.FSJ, c.FDJ, c.VS)
    z_steady = g * _sign(v) / c.sigma0
    return z_steady + (z - z_steady) * np.exp(-c.sigma0 * abs(v) * dt / g)


@njit(cache=True)
def dahl_force(F, dx, c):
    """Dahl (1968) friction force [N] after a displacement ``dx`` [m] from ``F``.

    ``dF/dx = σ0·|1 - F/FDJ·sgn(dx)|^α·sgn(1 - F/FDJ·sgn(dx))`` solved exactly for the
    step: with ``s = 1 - F·sgn(dx)/FDJ`` and the distance ``u = |dx|``,
    ``ds/du = -(σ0/FDJ)·s^α``, so the update is stable at any step.
    """
    if dx == 0.0:
        return F
    d = _sign(dx)
    s = max(1.0 - F * d / c.FDJ, 0.0)
    k = c.sigma0 * abs(dx) / c.FDJ
    if c.alpha == 1.0:
        s = s * np.exp(-k)
    elif s > 0.0:
        s = max(s ** (1.0 - c.alpha) - (1.0 - c.alpha) * k, 0.0) ** (1.0 / (1.0 - c.alpha))
    return d * c.FDJ * (1.0 - s)


@njit(cache=True)
def friction_force(kind, v, fatt, fr, z, c):
    """Friction force ``FF`` [N] of law ``kind`` at the (relative) velocity ``v``
    [m/s], active force ``fatt`` [N], load ``fr`` [N] and friction state ``z``; the
    laws are documented in ``ehsa.blocks``."""
    if kind == FRICTION_STICK_SLIP:
        return coulomb_stick_slip(v, fatt, c.FSJ, c.FDJ)
    if kind == FRICTION_LOAD_SENSITIVE:
        dF = load_sensitive_increment(v, fatt, fr, c.eta_opp, c.eta_aid)
        return coulomb_stick_slip(v, fatt, c.FSJ + dF, c.FDJ + dF)
    if kind == FRICTION_DISCONTINUOUS:
        return c.FDJ * _sign(v)
    if kind == FRICTION_HYPERVISCOUS:
        return _clamp(c.CHV * v, -c.FDJ, c.FDJ)
    if kind == FRICTION_KARNOPP:
        return karnopp(v, fatt, c.FSJ, c.FDJ, c.DV)
    if kind == FRICTION_STRIBECK:
        if v != 0.0:
            return stribeck_curve(v, c.FSJ, c.FDJ, c.VS) * _sign(v)
        return coulomb_stick_slip(v, fatt, c.FSJ, c.FDJ)
    if kind == FRICTION_LUGRE:
        return lugre_force(v, z, c)
    if kind == FRICTION_DAHL:
        return z
    if kind == FRICTION_NONE:
        return 0.0
    raise ValueError("friction_force: unknown friction kernel id")


@njit(cache=True)
def friction_state(kind, z, v, dt, c):
    """The friction state after a step that ends at the (relative) velocity ``v``:
    LuGre's bristle deflection [m], Dahl's force [N]; the other laws have none."""
    if kind == FRICTION_LUGRE:
        return lugre_bristles(z, v, dt, c)
    if kind == FRICTION_DAHL:
        return dahl_force(z, v * dt, c)
    if (
        kind == FRICTION_NONE
        or kind == FRICTION_STICK_SLIP
        or kind == FRICTION_LOAD_SENSITIVE
        or kind == FRICTION_DISCONTINUOUS
        or kind == FRICTION_HYPERVISCOUS
        or kind == FRICTION_KARNOPP
        or kind == FRICTION_STRIBECK
    ):
        return z
    raise ValueError("friction_state: unknown friction kernel id")


# --------------------------------------------------------------- actuator (§2.3)
@njit(cache=True)
def pressed_on_stop(xj, v, fatt, XJM):
    """A jack at rest on an end stop with ``Fatt`` pointing into it: the stop carries
    ``Fatt`` and friction is zero."""
    return v == 0.0 and ((xj >= XJM and fatt > 0.0) or (xj <= -XJM and fatt < 0.0))


@njit(cache=True)
def elastic_stop_force(xj, v, c):
    """Contact force of elastic end stops [N]: ``−KS·δ − CS·DXJ`` beyond ``±XJM`` (``δ``
    the penetration), pushing only, never pulling."""
    if xj > c.XJM:
        return min(-c.KS * (xj - c.XJM) - c.CS * v, 0.0)
    if xj < -c.XJM:
        return max(-c.KS * (xj + c.XJM) - c.CS * v, 0.0)
    return 0.0


@njit(cache=True)
def inelastic_end_stops(xj, v, XJM):
    """Clamp ``XJ`` to ``±XJM`` [m]; a velocity pointing into the stop is zeroed."""
    if xj > XJM:
        return XJM, min(v, 0.0)
    if xj < -XJM:
        return -XJM, max(v, 0.0)
    return xj, v


# ------------------------------------------------ the fluid between valve and piston
@njit(cache=True)
def load_pressure(fluid, characteristic, xs, v, p1, p2, AJ, CL, c):
    """The load pressure ``P12`` [Pa] acting on the piston this step, and the flows
    into chamber 1 and out of chamber 2 [m³/s]. Incompressible: the valve's flow meets
    the piston's and the leakage's (:func:`differential_pressure`), both flows
    ``AJ·V + CL·P12``; compressible: ``P1 − P2`` of the chamber states, the flows
    :func:`chamber_flows`."""
    if fluid == FLUID_COMPRESSIBLE:
        q1, q2 = chamber_flows(characteristic, xs, p1, p2, c)
        return p1 - p2, q1, q2
    if fluid == FLUID_INCOMPRESSIBLE:
        p12 = differential_pressure(characteristic, xs, v, AJ, CL, c)
        flow = AJ * v + CL * p12
        return p12, flow, flow
    raise ValueError("load_pressure: unknown fluid kernel id")


@njit(cache=True)
def chamber_pressures(fluid, p1, p2, q1, q2, p12, v_next, xj, dt, jack, valve):
    """The chamber pressures [Pa] after a step. Compressible:
    ``dP1/dt = β/V1·(Q1 − AJ·V − CL·P12)``, ``dP2/dt = β/V2·(AJ·V + CL·P12 − Q2)`` with
    the step's new velocity, ``V1,2 = V0 ± AJ·XJ``, held within [PR, PS];
    incompressible: unchanged (they are not states)."""
    if fluid == FLUID_COMPRESSIBLE:
        piston = jack.AJ * v_next + jack.CL * p12
        p1 = _clamp(p1 + dt * jack.BETA / (jack.V0 + jack.AJ * xj) * (q1 - piston), valve.PR, valve.PS)
        p2 = _clamp(p2 + dt * jack.BETA / (jack.V0 - jack.AJ * xj) * (piston - q2), valve.PR, valve.PS)
        return p1, p2
    if fluid == FLUID_INCOMPRESSIBLE:
        return p1, p2
    raise ValueError("chamber_pressures: unknown fluid kernel id")


# ------------------------------------------------------------ the end stops (§4)
@njit(cache=True)
def stop_contact(stops, xj, v, fatt, jack):
    """The active force with the stops' contact [N], and whether the stop holds the
    jack (friction then zero, the stop carries ``Fatt``). Elastic: the contact force
    :func:`elastic_stop_force` joins ``Fatt``; inelastic: :func:`pressed_on_stop`."""
    if stops == STOPS_ELASTIC:
        return fatt + elastic_stop_force(xj, v, jack), False
    if stops == STOPS_INELASTIC:
        return fatt, pressed_on_stop(xj, v, fatt, jack.XJM)
    raise ValueError("stop_contact: unknown end-stops kernel id")


@njit(cache=True)
def stop_motion(stops, xj, v, XJM):
    """Position [m] and velocity [m/s] after the stops: inelastic ones clamp
    (:func:`inelastic_end_stops`), elastic ones act through their force only."""
    if stops == STOPS_INELASTIC:
        return inelastic_end_stops(xj, v, XJM)
    if stops == STOPS_ELASTIC:
        return xj, v
    raise ValueError("stop_motion: unknown end-stops kernel id")


# ---------------------------------------- the second-order stepping (trapezoidal)
#: Events (a stop at zero velocity, a reversal, a breakaway, an end stop) one step of
#: the trapezoidal method locates at most; a step with more ends in its last mode.
MAX_EVENTS_PER_STEP = 8
EVENT_NONE = 0
EVENT_REST = 1
EVENT_END_STOP = 2
EVENT_BREAKAWAY = 3


@njit(cache=True)
def spool_rates(kind, xs, dxs, cor, c):
    """The spool position the valve sees [m] and the rates of the spool's states,
    ``dXS/dt`` [m/s] and ``d²XS/dt²`` [m/s²]: instantaneous, ``XS = GM/KFS·Cor`` within
    ``±XSM`` (no state); first order, ``(XS∞ − XS)/TS``; second order,
    ``WS²·(XS∞ − XS) − 2·ZS·WS·dXS/dt`` (as :func:`spool_position`)."""
    xs_target = c.GM / c.KFS * cor
    if kind == SPOOL_INSTANTANEOUS:
        return _clamp(xs_target, -c.XSM, c.XSM), 0.0, 0.0
    if kind == SPOOL_FIRST_ORDER:
        return xs, (xs_target - xs) / c.TS, 0.0
    if kind == SPOOL_SECOND_ORDER:
        return xs, dxs, c.WS**2 * (xs_target - xs) - 2.0 * c.ZS * c.WS * dxs
    raise ValueError("spool_rates: unknown spool kernel id")


@njit(cache=True)
def chamber_rates(fluid, q1, q2, p12, v, xj, jack):
    """``dP1/dt``, ``dP2/dt`` [Pa/s] of a compressible fluid,
    ``β/V1·(Q1 − AJ·V − CL·P12)`` and ``β/V2·(AJ·V + CL·P12 − Q2)`` with
    ``V1,2 = V0 ± AJ·XJ`` (as :func:`chamber_pressures`); 0 for an incompressible one."""
    if fluid == FLUID_COMPRESSIBLE:
        piston = jack.AJ * v + jack.CL * p12
        return (
            jack.BETA / (jack.V0 + jack.AJ * xj) * (q1 - piston),
            jack.BETA / (jack.V0 - jack.AJ * xj) * (piston - q2),
        )
    if fluid == FLUID_INCOMPRESSIBLE:
        return 0.0, 0.0
    raise ValueError("chamber_rates: unknown fluid kernel id")


@njit(cache=True)
def breakaway_force(friction, direction, load, fric):
    """The static force ``FS`` [N] the active force must exceed in ``direction`` (±1)
    to move a jack at rest: the law's own at-rest branch, which returns ``FS·sgn(Fatt)``
    once ``|Fatt|`` exceeds it (0 without friction, and for no direction)."""
    if direction == 0.0:
        return 0.0
    return direction * friction_force(friction, 0.0, direction * np.inf, load, 0.0, fric)


@njit(cache=True)
def valve_side(y, xj, v, com, blocks):
    """The controller and the servovalve of the continuous servomechanism at the state
    ``y`` with the jack at ``xj`` [m] moving at ``v`` [m/s]: the derivative's lag
    ``(Err − W)/TF`` [m/s], ``Cor`` [A] and whether the integral integrates, the spool
    position the valve sees [m] and its rates, the load pressure ``P12`` [Pa] and the
    flows ``Q1``, ``Q2`` [m³/s] (``blocks`` as for :func:`servo_rates`)."""
    controller, ctrl, spool, characteristic, valve = blocks[:5]
    fluid, jack = blocks[7], blocks[9]
    err = com - xj
    lag = (err - y[5]) / ctrl.TF if ctrl.TF > 0.0 else 0.0
    cor, integrating = controller_law(controller, err, v, y[4], ctrl.GD * lag, ctrl)
    xs_seen, rate_xs, rate_dxs = spool_rates(spool, y[0], y[1], cor, valve)
    p12, q1, q2 = load_pressure(fluid, characteristic, xs_seen, v, y[6], y[7], jack.AJ, jack.CL, valve)
    return lag, cor, integrating, xs_seen, rate_xs, rate_dxs, p12, q1, q2


@njit(cache=True)
def servo_rates(y, mode, com, fr, blocks):
    """The continuous servomechanism (the blocks of :func:`run_steps` without their
    stepping): the rates of the state ``y = (XS, dXS, XJ, V, I, W, P1, P2)`` in
    ``mode`` (the direction of sliding, ±1, or 0: held by friction or a stop), and
    what it shows: the spool position the valve sees, ``Cor``, ``P12``, ``Q1``,
    ``FR``, ``Fatt``, ``FF`` and whether a stop holds the jack.

    ``W`` is the error filtered by the derivative's lag, ``dW/dt = (Err − W)/TF``, so
    that ``D = GD·(Err − W)/TF = GD·s/(1 + TF·s)·Err``; sliding, friction is the law's
    for a velocity of sign ``mode`` (its dynamic force); held, ``XJ`` and ``V`` stay and
    friction balances ``Fatt`` (zero where a stop carries it). ``blocks`` holds the ids
    and coefficients ``(controller, ctrl, spool, characteristic, valve, friction, fric,
    fluid, stops, jack)``, as :func:`run_steps` takes them."""
    friction, fric, fluid, stops, jack = blocks[5], blocks[6], blocks[7], blocks[8], blocks[9]
    ctrl = blocks[1]
    xj, v = y[2], y[3]
    lag, cor, integrating, xs_seen, rate_xs, rate_dxs, p12, q1, q2 = valve_side(y, xj, v, com, blocks)
    load = fr + jack.KA * xj
    fatt, on_stop = stop_contact(stops, xj, v, jack.AJ * p12 - load - jack.CJ * v, jack)
    if mode == 0:
        ff = 0.0 if on_stop else friction_force(friction, 0.0, fatt, load, 0.0, fric)
        rate_x, rate_v = 0.0, 0.0
    else:
        ff = friction_force(friction, float(mode), fatt, load, 0.0, fric)
        rate_x, rate_v = v, (fatt - ff) / jack.MJ
    rate_p1, rate_p2 = chamber_rates(fluid, q1, q2, p12, v, xj, jack)
    rate_integral = ctrl.GI * (com - xj) if integrating else 0.0
    rates = (rate_xs, rate_dxs, rate_x, rate_v, rate_integral, lag, rate_p1, rate_p2)
    return rates, (xs_seen, cor, p12, q1, load, fatt, ff, on_stop)


@njit(cache=True)
def _advanced(y, h, k):
    """The state ``y + h·k`` (tuples of the eight states and their rates)."""
    return (
        y[0] + h * k[0],
        y[1] + h * k[1],
        y[2] + h * k[2],
        y[3] + h * k[3],
        y[4] + h * k[4],
        y[5] + h * k[5],
        y[6] + h * k[6],
        y[7] + h * k[7],
    )


@njit(cache=True)
def _blended(k1, k2, w):
    """The rates ``w·k1 + (1 − w)·k2``."""
    return (
        w * k1[0] + (1.0 - w) * k2[0],
        w * k1[1] + (1.0 - w) * k2[1],
        w * k1[2] + (1.0 - w) * k2[2],
        w * k1[3] + (1.0 - w) * k2[3],
        w * k1[4] + (1.0 - w) * k2[4],
        w * k1[5] + (1.0 - w) * k2[5],
        w * k1[6] + (1.0 - w) * k2[6],
        w * k1[7] + (1.0 - w) * k2[7],
    )


@njit(cache=True)
def _bounded(y, pressures_move, valve):
    """A state after a stage: the spool within its stops (a velocity into them
    zeroed), moving chamber pressures within [PR, PS]."""
    xs, dxs, xj, v, integral, filtered, p1, p2 = y
    if xs > valve.XSM:
        xs, dxs = valve.XSM, min(dxs, 0.0)
    elif xs < -valve.XSM:
        xs, dxs = -valve.XSM, max(dxs, 0.0)
    if pressures_move:
        p1, p2 = _clamp(p1, valve.PR, valve.PS), _clamp(p2, valve.PR, valve.PS)
    return (xs, dxs, xj, v, integral, filtered, p1, p2)


@njit(cache=True)
def algebraic_pressure(fluid):
    """Whether the load pressure follows from the jack's velocity at once
    (incompressible: the second-order method takes its push on the jack implicitly),
    not from the chamber pressures' states (compressible)."""
    if fluid == FLUID_INCOMPRESSIBLE:
        return True
    if fluid == FLUID_COMPRESSIBLE:
        return False
    raise ValueError("algebraic_pressure: unknown fluid kernel id")


@njit(cache=True)
def valve_damping_rate(fluid, characteristic, xs, p12, valve, jack):
    """``λ = −AJ/MJ·∂P12/∂V`` [1/s] at the spool position ``xs`` and load pressure
    ``p12``: the rate at which the valve damps the jack through an incompressible
    fluid, the stiff term the trapezoidal method takes implicitly. Linear
    characteristic ``AJ²·GP/(GQ + GP·CL)/MJ``; orifice ``AJ²/(KV·|XS|/(4·√Δp) + CN +
    CL)/MJ`` (``Δp`` the metering edges' drop); 0 where ``P12`` is saturated, and for
    a compressible fluid, whose pressures are states."""
    if fluid == FLUID_COMPRESSIBLE:
        return 0.0
    if fluid != FLUID_INCOMPRESSIBLE:
        raise ValueError("valve_damping_rate: unknown fluid kernel id")
    if characteristic == VALVE_LINEAR:
        if abs(p12) >= valve.PS:
            return 0.0
        return jack.AJ**2 * valve.GP / (valve.GQ + valve.GP * jack.CL) / jack.MJ
    if characteristic == VALVE_ORIFICE:
        if abs(p12) >= valve.PS - valve.PR:
            return 0.0
        drop = max(0.5 * (valve.PS - valve.PR - _sign(xs) * p12), 1e-300)
        return jack.AJ**2 / (0.25 * valve.KV * abs(xs) / np.sqrt(drop) + valve.CN + jack.CL) / jack.MJ
    raise ValueError("valve_damping_rate: unknown valve characteristic kernel id")


#: The second-order IMEX Runge–Kutta pair ARS(2,2,2) (U. M. Ascher, S. J. Ruuth,
#: R. J. Spiteri, Appl. Numer. Math. 25 (1997) 151–167, §2.6): its implicit part is
#: L-stable and stiffly accurate (the step ends on its last stage), its explicit part
#: has Heun's amplification factor ``1 + z + z²/2``.
IMEX_GAMMA = 1.0 - np.sqrt(0.5)
IMEX_DELTA = 1.0 - 0.5 / IMEX_GAMMA
#: Newton iterations an implicit stage's velocity takes at most (the linear
#: characteristic needs two or three, the orifice a few more).
STAGE_ITERATIONS = 60


@njit(cache=True)
def stage_velocity(y, base, hg, x_base, com, blocks):
    """The velocity [m/s] of an implicit stage: the root ``V`` of
    ``V = base + hg·AJ·P12(V)/MJ``, with the valve's load pressure (saturated) at the
    stage's state ``y``, the jack at ``XJ = x_base + hg·V`` moving at ``V`` (an
    instantaneous spool follows the current there). The balance rises with ``V`` (the
    valve's pressure falls as the jack takes its flow) and ``|P12| ≤ PS`` brackets the
    root, so a Newton iteration kept in the bracket (slope ``1 + hg·λ``,
    :func:`valve_damping_rate`) finds it; on a linear piece of the characteristic it
    lands on it at once."""
    valve, fluid, jack = blocks[4], blocks[7], blocks[9]
    characteristic = blocks[3]
    reach = hg * jack.AJ * valve.PS / jack.MJ
    lo, hi = base - reach, base + reach
    scale = abs(base) + reach
    v = base
    for _ in range(STAGE_ITERATIONS):
        shown = valve_side(y, x_base + hg * v, v, com, blocks)
        xs_seen, p12 = shown[3], shown[6]
        balance = v - base - hg * jack.AJ * p12 / jack.MJ
        if balance == 0.0:
            return v
        if balance > 0.0:
            hi = v
        else:
            lo = v
        slope = 1.0 + hg * valve_damping_rate(fluid, characteristic, xs_seen, p12, valve, jack)
        step = v - balance / slope
        if not lo < step < hi:
            step = 0.5 * (lo + hi)
        if abs(step - v) <= 4e-16 * scale:
            return step
        v = step
    return v


@njit(cache=True)
def imex_step(y, mode, h, k1, shown, com0, com1, fr0, fr1, blocks):
    """One step ``h`` [s] of the second-order method from ``y`` in ``mode``, its rates
    ``k1`` and what it shows, ``shown``, given; the inputs linear from ``com0``, ``fr0``
    to ``com1``, ``fr1`` over the step.

    ARS(2,2,2) with ``γ = 1 − 1/√2``, ``δ = 1 − 1/(2γ)``: the valve's pressure on the
    sliding jack through an incompressible fluid, ``AJ·P12(V)/MJ``, and the position's
    rate ``V`` are the implicit part (stiff: the valve damps at ``λ``, up to 10⁶ s⁻¹);
    everything else (spool, controller, chamber pressures, the other forces) is
    explicit::

        Y2 = y + γh·fE(y) + γh·fI(Y2)                     (at t + γh)
        y' = y + h·(δ·fE(y) + (1 − δ)·fE(Y2)) + h·((1 − γ)·fI(Y2) + γ·fI(y'))

    each implicit stage's velocity from :func:`stage_velocity` (exact through the
    valve's saturation), the spool and pressure limits applied to each stage. Held
    (``mode`` 0) or with a compressible fluid every part is explicit. Returns the state
    at the step's end and what it shows there (held: for a breakaway)."""
    valve, fluid, jack = blocks[4], blocks[7], blocks[9]
    g, d = IMEX_GAMMA, IMEX_DELTA
    implicit = algebraic_pressure(fluid) and mode != 0
    moving = k1[6] != 0.0 or k1[7] != 0.0
    push1 = jack.AJ * shown[2] / jack.MJ if implicit else 0.0  # fI's velocity rate at y

    com, fr = com0 + g * (com1 - com0), fr0 + g * (fr1 - fr0)
    stage = _bounded(_advanced(y, g * h, k1), moving, valve)
    x2, v2 = stage[2], stage[3]
    if implicit:
        v2 = stage_velocity(stage, y[3] + g * h * (k1[3] - push1), g * h, y[2], com, blocks)
        x2 = y[2] + g * h * v2
    stage = (stage[0], stage[1], x2, v2, stage[4], stage[5], stage[6], stage[7])
    k2, shown2 = servo_rates(stage, mode, com, fr, blocks)
    push2 = jack.AJ * shown2[2] / jack.MJ if implicit else 0.0

    moving = moving or k2[6] != 0.0 or k2[7] != 0.0
    end = _bounded(_advanced(y, h, _blended(k1, k2, d)), moving, valve)
    x3, v3 = end[2], end[3]
    if implicit:
        explicit_v = d * (k1[3] - push1) + (1.0 - d) * (k2[3] - push2)
        x_base = y[2] + (1.0 - g) * h * v2
        v3 = stage_velocity(end, y[3] + h * explicit_v + (1.0 - g) * h * push2, g * h, x_base, com1, blocks)
        x3 = x_base + g * h * v3
    end = (end[0], end[1], x3, v3, end[4], end[5], end[6], end[7])
    if mode == 0:
        _, shown2 = servo_rates(end, 0, com1, fr1, blocks)
    return end, shown2


@njit(cache=True)
def trapezoidal_step(y, mode, k1, shown, dt, com0, com1, fr0, fr1, blocks):
    """One step of the second-order method from ``y`` in ``mode`` (its rates ``k1``
    and what it shows, ``shown``, at the step's start), the inputs linear from
    ``com0``, ``fr0`` to ``com1``, ``fr1`` over the step: :func:`imex_step` mode by
    mode, each event located inside the step (linear interpolation of the step's
    velocity, position or excess force, second-order accurate) and the step redone up
    to it, where the next mode is decided as the reference does:

    - sliding, the velocity reaches zero: held if ``|Fatt| ≤ FS`` (or a stop carries
      it), else sliding the other way (a reversal);
    - sliding, the jack reaches an inelastic end stop: held on it at rest;
    - held, ``|Fatt|`` exceeds the breakaway force ``FS`` (pointing away from a stop
      that holds it): sliding in ``sgn(Fatt)``.

    Returns the state at the step's end and its mode (``blocks`` as for
    :func:`servo_rates`)."""
    friction, fric, stops, jack = blocks[5], blocks[6], blocks[8], blocks[9]
    done = 0.0  # the fraction of the step made
    com_start, fr_start = com0, fr0  # the inputs where the rest of the step starts
    for _ in range(MAX_EVENTS_PER_STEP):
        h = (1.0 - done) * dt
        ahead, shown_ahead = imex_step(y, mode, h, k1, shown, com_start, com1, fr_start, fr1, blocks)
        event, fraction, direction, x_stop = EVENT_NONE, 1.0, 0.0, 0.0
        if mode != 0:
            v0, v1 = y[3], ahead[3]
            if mode * v1 <= 0.0:
                event = EVENT_REST
                fraction = v0 / (v0 - v1) if mode * v0 > 0.0 else 1.0
            x_stop, _ = stop_motion(stops, ahead[2], v1, jack.XJM)
            if x_stop != ahead[2]:
                reached = (x_stop - y[2]) / (ahead[2] - y[2])
                if event == EVENT_NONE or reached < fraction:
                    event, fraction = EVENT_END_STOP, reached
        elif not shown_ahead[7]:
            force, load = shown_ahead[5], shown_ahead[4]
            direction = _sign(force)
            excess = direction * force - breakaway_force(friction, direction, load, fric)
            if direction != 0.0 and excess > 0.0:
                event = EVENT_BREAKAWAY
                start = direction * shown[5] - breakaway_force(friction, direction, shown[4], fric)
                fraction = 0.0 if start >= 0.0 else start / (start - excess)
        if event == EVENT_NONE:
            return ahead, mode
        fraction = _clamp(fraction, 0.0, 1.0)
        at = done + fraction * (1.0 - done)
        com, fr = com0 + at * (com1 - com0), fr0 + at * (fr1 - fr0)
        if fraction > 0.0:
            y, _ = imex_step(y, mode, fraction * h, k1, shown, com_start, com, fr_start, fr, blocks)
        xj = x_stop if event == EVENT_END_STOP else y[2]
        y = (y[0], y[1], xj, 0.0, y[4], y[5], y[6], y[7])
        if event == EVENT_BREAKAWAY:
            mode = int(direction)
        else:
            _, held = servo_rates(y, 0, com, fr, blocks)
            direction = _sign(held[5])
            away = direction * held[5] > breakaway_force(friction, direction, held[4], fric)
            mode = int(direction) if away and not held[7] else 0
        done, com_start, fr_start = at, com, fr
        k1, shown = servo_rates(y, mode, com, fr, blocks)
    ahead, _ = imex_step(y, mode, (1.0 - done) * dt, k1, shown, com_start, com1, fr_start, fr1, blocks)
    return ahead, mode


# ------------------------------------------------------------------- the loop (§4)
@njit(cache=True)
def direction_changes(reversals, direction, v_next):
    """The velocity reversals counted so far and the direction of motion (±1, or 0
    before the first motion) after a step to the velocity ``v_next`` [m/s]: a reversal
    is a motion against the last non-zero velocity's sign, straight across zero (the
    chatter of the sign-function law) or through a stop at rest (the stick-slip laws
    stop on each reversal)."""
    if v_next == 0.0:
        return reversals, direction
    if direction * v_next < 0.0:
        reversals += 1
    return reversals, _sign(v_next)


@njit(cache=True)
def trace_rows(n_steps, every):
    """Rows of a trace kept at steps ``0, every, 2·every, …`` and always ``N``."""
    return n_steps // every + 1 + (1 if n_steps % every else 0)


@njit(cache=True)
def call_rows(next_row, first, last, every):
    """Rows :func:`advance_steps` keeps in a call of the steps ``first … last``: those
    of ``next_row, next_row + every, …`` among them, and ``last``."""
    below = max(next_row, first)  # the first row's step
    if below > last:
        return 1
    return (last - below) // every + 1 + (1 if (last - below) % every else 0)


#: The loop's memory between calls of :func:`advance_steps`, by name, as floats (the
#: counters, the mode and the cursors are whole numbers): the continuous states, the
#: blocks' memories, the signals' table cursors, the next trace row and the metrics'
#: accumulators, with the step response's start and final command.
LOOP_MEMORY = (
    "xs",
    "dxs",
    "xj",
    "v",
    "integral",
    "p1",
    "p2",
    "xf",
    "z",
    "derivative",
    "err_prev",
    "mode",
    "held",
    "magnet",
    "sensor_slot",
    "output_slot",
    "countdown",
    "command_cursor",
    "load_cursor",
    "command_before",
    "load_before",
    "next_row",
    "last_nonzero_err",
    "sign_change",
    "rest_start",
    "reversals",
    "power_sum",
    "diverged",
    "rise_start",
    "rise_end",
    "overshoot",
    "settled",
    "peak_speed",
    "x0",
    "target",
    "direction",
)
#: The memory's slots by name (``memory[Memory.XJ]``), declared from :data:`LOOP_MEMORY`.
Memory = IntEnum("Memory", [name.upper() for name in LOOP_MEMORY], start=0)


@njit(cache=True)
def run_steps(
    command,
    load_signal,
    steps,
    dt,
    every,
    settling_band,
    method,
    controller,
    ctrl,
    digital,
    noise,
    spool,
    characteristic,
    valve,
    friction,
    stop_rule,
    fric,
    fluid,
    stops,
    jack,
    initial,
):
    """Step the servomechanism from ``initial`` over the grid ``t[i] = i·dt``, ``i = 0…N``
    (``N = steps``), by the reference stepping (``method = METHOD_REFERENCE``) or the
    second-order one (``METHOD_TRAPEZOIDAL``: :func:`trapezoidal_step`, for the ideal
    loop and the friction laws' event forms).

    ``command`` [m] and ``load_signal`` [N] are :class:`SignalCoeffs`, evaluated a chunk
    of steps at a time (:func:`signal_chunk`); ``stop_rule`` says whether the friction law stops the
    jack on a velocity reversal (the paper's Eq. 5). Each reference step, from the state
    ``(XS[i], XJ[i], V[i])`` and the controller's:

    1. ``Err = Com - XF``, the position ``XF`` the transducer reads through the play of
       its linkage (``XF = XJ`` without play); the controller sees it (delayed, noisy,
       quantised) at its sample instants; its held, delayed ``Cor`` goes through the
       torque motor's hysteresis and threshold; ``FR = FR_signal + KA·XJ``;
    2. ``XS[i+1]`` from the spool dynamics and the spool end stops;
    3. ``P12`` from ``XS[i+1]`` and ``V[i]`` (incompressible), or ``P1[i] − P2[i]``;
    4. ``Fatt = AJ·P12 - FR - CJ·V[i]`` (+ the elastic stops' contact force); ``FF``
       from the friction law;
    5. ``V' = V[i] + dt·(Fatt - FF)/MJ``, zeroed on a reversal where the law says so;
    6. ``XJ[i+1] = XJ[i] + dt·V[i+1]``;
    7. inelastic end stops (elastic ones act in step 4); the friction state (LuGre,
       Dahl) follows ``V[i+1]``;
       a compressible fluid's chamber pressures follow
       ``dP1/dt = β/V1·(Q1 − AJ·V − CL·P12)``, ``dP2/dt = β/V2·(AJ·V + CL·P12 − Q2)``
       with ``V[i+1]``, ``V1,2 = V0 ± AJ·XJ[i]``, held within [PR, PS].

    Returns the traces (rows ``0, every, 2·every, …`` and always ``N``; columns
    :data:`TRACE_CHANNELS`) and the summary :data:`SERVO_SUMMARY`, computed on every
    step. A state that becomes non-finite ends the run at that step (its summary says
    where; the traces after it are undefined). The method and the block ids are
    compiled in (numba literals): each combination has its own loop, without dispatch.
    """
    literally(method)
    literally(controller)
    literally(spool)
    literally(characteristic)
    literally(friction)
    literally(stop_rule)
    literally(fluid)
    literally(stops)
    memory, sensed, outputs = loop_memory(command, steps, dt, method, digital, initial)
    traces = np.empty((trace_rows(steps, every), len(TRACE_CHANNELS)))
    samples = np.empty((2, min(SIGNAL_CHUNK, steps + 1)))
    rows = advance_steps(
        memory,
        sensed,
        outputs,
        samples,
        traces,
        0,
        steps,
        command,
        load_signal,
        dt,
        every,
        settling_band,
        method,
        controller,
        ctrl,
        digital,
        noise,
        spool,
        characteristic,
        valve,
        friction,
        stop_rule,
        fric,
        fluid,
        stops,
        jack,
    )
    return traces[:rows], loop_summary(memory, dt)


@njit(cache=True)
def loop_memory(command, steps, dt, method, digital, initial):
    """The loop's memory at step 0 (:data:`LOOP_MEMORY`) from the initial state, and its
    ring buffers: the sensor's last ``sensor_delay + 1`` readings, the controller's
    last ``delay + 1`` outputs. The step response runs towards the command at ``steps``."""
    memory = np.zeros(len(LOOP_MEMORY))
    xs, dxs, xj, v, integral, p1, p2 = initial
    com, _ = signal_value(command, 0, dt, 0)
    target, _ = signal_value(command, steps, dt, 0)
    memory[Memory.XS], memory[Memory.DXS], memory[Memory.XJ], memory[Memory.V] = xs, dxs, xj, v
    memory[Memory.INTEGRAL], memory[Memory.P1], memory[Memory.P2] = integral, p1, p2
    memory[Memory.XF] = xj  # the transducer starts centred in the play
    # the derivative's filtered error: D(0) = 0
    memory[Memory.DERIVATIVE] = com - xj if method == METHOD_TRAPEZOIDAL else 0.0
    memory[Memory.ERR_PREV] = com - xj
    memory[Memory.MODE] = _sign(v)  # the trapezoidal method's mode: sliding direction, or 0 (held)
    (
        memory[Memory.SIGN_CHANGE],
        memory[Memory.DIVERGED],
        memory[Memory.RISE_START],
        memory[Memory.RISE_END],
    ) = -1.0, -1.0, -1.0, -1.0
    memory[Memory.X0], memory[Memory.TARGET], memory[Memory.DIRECTION] = xj, target, _sign(v)
    sensed = np.full(1 if digital is None else digital.sensor_delay + 1, xj)
    outputs = np.zeros(1 if digital is None else digital.delay + 1)
    return memory, sensed, outputs


@njit(cache=True)
def loop_summary(memory, dt):
    """The summary :data:`SERVO_SUMMARY` of the steps the memory has seen."""
    xj, v, x0, target = memory[Memory.XJ], memory[Memory.V], memory[Memory.X0], memory[Memory.TARGET]
    summary = np.empty(len(SERVO_SUMMARY))
    summary[Summary.FINAL_ERROR] = target - xj
    summary[Summary.SIGN_CHANGE_STEP] = memory[Memory.SIGN_CHANGE]
    summary[Summary.REST_STEP] = memory[Memory.REST_START] if v == 0.0 else -1
    summary[Summary.REVERSALS] = memory[Memory.REVERSALS]
    summary[Summary.FRICTION_WORK] = memory[Memory.POWER_SUM] * dt
    summary[Summary.DIVERGED_STEP] = memory[Memory.DIVERGED]
    summary[Summary.RISE_START_STEP] = memory[Memory.RISE_START]
    summary[Summary.RISE_END_STEP] = memory[Memory.RISE_END]
    summary[Summary.OVERSHOOT] = memory[Memory.OVERSHOOT] if step_scale(target, x0) != 0.0 else 0.0
    summary[Summary.SETTLING_STEP] = memory[Memory.SETTLED]
    summary[Summary.PEAK_VELOCITY] = memory[Memory.PEAK_SPEED]
    return summary


@njit(cache=True)
def advance_steps(
    memory,
    sensed,
    outputs,
    samples,
    traces,
    first,
    last,
    command,
    load_signal,
    dt,
    every,
    settling_band,
    method,
    controller,
    ctrl,
    digital,
    noise,
    spool,
    characteristic,
    valve,
    friction,
    stop_rule,
    fric,
    fluid,
    stops,
    jack,
):
    """The steps ``first … last`` of :func:`run_steps` from the loop's ``memory``
    (:data:`LOOP_MEMORY`, and the ring buffers ``sensed`` and ``outputs``), which it
    leaves at step ``last``: each step is evaluated, and all but the last advanced, so
    the next call starts where this one ends and a run split into calls steps as one
    run does. Writes the trace rows of steps ``next_row, next_row + every, …`` (the
    memory's next row) among them and always ``last`` (columns
    :data:`TRACE_CHANNELS`) into ``traces`` from its first row on, and returns how many
    (:func:`call_rows`: ``traces`` must hold them); a state that becomes non-finite
    ends the call there (``memory`` says where). ``samples`` is the buffer of two rows
    the signals are evaluated into, a chunk of steps at a time (:func:`signal_chunk`)."""
    literally(method)
    literally(controller)
    literally(spool)
    literally(characteristic)
    literally(friction)
    literally(stop_rule)
    literally(fluid)
    literally(stops)
    AJ, MJ, CJ, CL, KA, XJM = jack.AJ, jack.MJ, jack.CJ, jack.CL, jack.KA, jack.XJM
    half_play = 0.5 * jack.BL
    blocks = (controller, ctrl, spool, characteristic, valve, friction, fric, fluid, stops, jack)
    xs = memory[Memory.XS]
    dxs = memory[Memory.DXS]
    xj = memory[Memory.XJ]
    v = memory[Memory.V]
    integral = memory[Memory.INTEGRAL]
    p1 = memory[Memory.P1]
    p2 = memory[Memory.P2]
    xf = memory[Memory.XF]
    z = memory[Memory.Z]
    derivative = memory[Memory.DERIVATIVE]
    err_prev = memory[Memory.ERR_PREV]
    mode = int(memory[Memory.MODE])
    held = memory[Memory.HELD]
    magnet = memory[Memory.MAGNET]
    sensor_slot = int(memory[Memory.SENSOR_SLOT])
    output_slot = int(memory[Memory.OUTPUT_SLOT])
    countdown = int(memory[Memory.COUNTDOWN])
    command_cursor = int(memory[Memory.COMMAND_CURSOR])
    load_cursor = int(memory[Memory.LOAD_CURSOR])
    command_before = int(memory[Memory.COMMAND_BEFORE])
    load_before = int(memory[Memory.LOAD_BEFORE])
    next_row = int(memory[Memory.NEXT_ROW])
    last_nonzero_err = memory[Memory.LAST_NONZERO_ERR]
    sign_change = int(memory[Memory.SIGN_CHANGE])
    rest_start = int(memory[Memory.REST_START])
    reversals = int(memory[Memory.REVERSALS])
    power_sum = memory[Memory.POWER_SUM]
    diverged = int(memory[Memory.DIVERGED])
    rise_start = int(memory[Memory.RISE_START])
    rise_end = int(memory[Memory.RISE_END])
    overshoot = memory[Memory.OVERSHOOT]
    settled = int(memory[Memory.SETTLED])
    peak_speed = memory[Memory.PEAK_SPEED]
    x0 = memory[Memory.X0]
    target = memory[Memory.TARGET]
    direction = memory[Memory.DIRECTION]  # the sign of the last non-zero velocity: a reversal changes it
    way = step_scale(target, x0)  # the step response's scale [1/m]
    band = settling_band * abs(target - x0)

    if traces.shape[0] < call_rows(next_row, first, last, every) or traces.shape[1] != len(TRACE_CHANNELS):
        raise ValueError("advance_steps: the traces buffer cannot hold the call's rows")
    row = 0
    chunk = min(samples.shape[1], last - first + 1)
    commands, loads = samples[0], samples[1]
    chunk_start = first - chunk
    for i in range(first, last + 1):
        if i - chunk_start == chunk:  # the next chunk, not beyond last: the cursors stay at last
            ahead = min(chunk, last + 1 - i)
            command_cursor = signal_chunk(command, i, commands[:ahead], dt, command_cursor)
            load_cursor = signal_chunk(load_signal, i, loads[:ahead], dt, load_cursor)
            chunk_start = i
        com, fr = commands[i - chunk_start], loads[i - chunk_start]
        err = com - xj
        if sign_change < 0 and err * last_nonzero_err < 0.0:
            sign_change = i
        if err != 0.0:
            last_nonzero_err = err
        if v != 0.0:
            rest_start = i + 1
        covered = (xj - x0) * way
        if rise_start < 0 and covered >= 0.1:
            rise_start = i
        if rise_end < 0 and covered >= 0.9:
            rise_end = i
        overshoot = max(overshoot, covered - 1.0)
        if abs(xj - target) > band:
            settled = i + 1
        peak_speed = max(peak_speed, abs(v))
        if i == last:  # the memory the next call starts from: this step with its metrics
            # seen (seeing them twice changes nothing), not yet evaluated
            memory[Memory.XS] = xs
            memory[Memory.DXS] = dxs
            memory[Memory.XJ] = xj
            memory[Memory.V] = v
            memory[Memory.INTEGRAL] = integral
            memory[Memory.P1] = p1
            memory[Memory.P2] = p2
            memory[Memory.XF] = xf
            memory[Memory.Z] = z
            memory[Memory.DERIVATIVE] = derivative
            memory[Memory.ERR_PREV] = err_prev
            memory[Memory.MODE] = mode
            memory[Memory.HELD] = held
            memory[Memory.MAGNET] = magnet
            memory[Memory.SENSOR_SLOT] = sensor_slot
            memory[Memory.OUTPUT_SLOT] = output_slot
            memory[Memory.COUNTDOWN] = countdown
            memory[Memory.COMMAND_CURSOR] = command_cursor
            memory[Memory.LOAD_CURSOR] = load_cursor
            memory[Memory.COMMAND_BEFORE] = command_before
            memory[Memory.LOAD_BEFORE] = load_before
            memory[Memory.NEXT_ROW] = next_row
            memory[Memory.LAST_NONZERO_ERR] = last_nonzero_err
            memory[Memory.SIGN_CHANGE] = sign_change
            memory[Memory.REST_START] = rest_start
            memory[Memory.REVERSALS] = reversals
            memory[Memory.POWER_SUM] = power_sum
            memory[Memory.DIVERGED] = diverged
            memory[Memory.RISE_START] = rise_start
            memory[Memory.RISE_END] = rise_end
            memory[Memory.OVERSHOOT] = overshoot
            memory[Memory.SETTLED] = settled
            memory[Memory.PEAK_SPEED] = peak_speed
            memory[Memory.DIRECTION] = direction

        if method == METHOD_TRAPEZOIDAL:
            state = (xs, dxs, xj, v, integral, derivative, p1, p2)
            rates, shown = servo_rates(state, mode, com, fr, blocks)
            xs_shown, cor, p12, q1, load, fatt, ff = shown[:7]
        else:
            xf = transducer_position(xj, xf, half_play)
            # ring buffers: write at the slot, read the oldest value, which comes next
            if digital is None:  # the ideal loop: numba prunes the other branch
                cor, integral, derivative = controller_current(
                    controller, com - xf, err_prev, v, integral, derivative, dt, ctrl
                )
                err_prev = com - xf
            else:
                measured, sensor_slot = sensed_position(xf, i, sensed, sensor_slot, noise, digital)
                if countdown == 0:
                    held, integral, derivative = controller_current(
                        controller,
                        com - measured,
                        err_prev,
                        v,
                        integral,
                        derivative,
                        dt * digital.sample_every,
                        ctrl,
                    )
                    err_prev = com - measured
                    countdown = digital.sample_every
                countdown -= 1
                if i == 0:
                    outputs[:] = held
                outputs[output_slot] = held
                output_slot = output_slot + 1 if output_slot + 1 < outputs.size else 0
                cor = outputs[output_slot]
            if i == 0:
                magnet = cor
            acting, magnet = torque_motor_current(cor, magnet, valve)
            load = fr + KA * xj if KA != 0.0 else fr
            xs_next, dxs_next = spool_position(spool, xs, dxs, acting, dt, valve)
            p12, q1, q2 = load_pressure(fluid, characteristic, xs_next, v, p1, p2, AJ, CL, valve)
            fatt, on_stop = stop_contact(stops, xj, v, AJ * p12 - load - CJ * v, jack)
            ff = 0.0 if on_stop else friction_force(friction, v, fatt, load, z, fric)
            xs_shown = xs

        if i == next_row or i == last:
            traces[row, Trace.COM] = com
            traces[row, Trace.XJ] = xj
            traces[row, Trace.DXJ] = v
            traces[row, Trace.XS] = xs_shown
            traces[row, Trace.P12] = p12
            traces[row, Trace.QJ] = q1
            traces[row, Trace.COR] = cor
            traces[row, Trace.FR] = load
            traces[row, Trace.FATT] = fatt
            traces[row, Trace.FF] = ff
            traces[row, Trace.P1] = p1
            traces[row, Trace.P2] = p2
            row += 1
            if i == next_row:
                next_row += every
        if i == last:
            break

        if method == METHOD_TRAPEZOIDAL:
            com_end, command_before = signal_before(command, i + 1, dt, command_before)
            fr_end, load_before = signal_before(load_signal, i + 1, dt, load_before)
            state, mode = trapezoidal_step(state, mode, rates, shown, dt, com, com_end, fr, fr_end, blocks)
            if not np.isfinite(state[3]):
                memory[Memory.DIVERGED] = i
                break
            reversals, direction = direction_changes(reversals, direction, state[3])
            power_sum += ff * v
            xs, dxs, xj, v, integral, derivative, p1, p2 = state
            continue

        v_next = v + dt * (fatt - ff) / MJ
        if not np.isfinite(v_next):
            memory[Memory.DIVERGED] = i
            break
        if stop_rule and v != 0.0 and v_next * v <= 0.0:
            v_next = 0.0
        xj_next, v_next = stop_motion(stops, xj + dt * v_next, v_next, XJM)

        reversals, direction = direction_changes(reversals, direction, v_next)
        power_sum += ff * v
        z = friction_state(friction, z, v_next, dt, fric)
        p1, p2 = chamber_pressures(fluid, p1, p2, q1, q2, p12, v_next, xj, dt, jack, valve)
        xs, dxs, xj, v = xs_next, dxs_next, xj_next, v_next

    return row


# ------------------------------------------------- the friction test bench's loop
@njit(cache=True)
def run_mechanism(force_signal, steps, dt, every, mech, friction, stop_rule, fric):
    """Step the one-degree-of-freedom friction bench over ``t[i] = i·dt``.

    A mass ``m`` on a belt moving at ``vb``, tied by a spring ``k`` to an anchor at
    ``va·t`` and by a damper ``c`` to ground, pushed by ``force_signal`` [N] (a
    :class:`SignalCoeffs`). Friction acts on the velocity relative to the belt, ``vr = v - vb``; the load
    the load-sensitive law sees is ``FR = -force``. Each step, as in :func:`run_steps`:
    ``Fatt = -k·(x - va·t) - c·v + force``; ``FF`` from the law; ``v' = v + dt·(Fatt -
    FF)/m``, set to ``vb`` on a reversal of ``vr`` where the law says so;
    ``x' = x + dt·v'``; then the friction state.

    Returns the traces (columns :data:`MECHANISM_CHANNELS`) and the summary
    :data:`MECHANISM_SUMMARY`: the step index where the final run of ``vr == 0`` begins
    (-1: none), the reversals of ``vr``, the friction work ``Σ FF·vr·dt`` [J] and the
    step where the state became non-finite (-1: never), which ends the run.
    """
    n_steps = steps
    traces = np.empty((trace_rows(n_steps, every), len(MECHANISM_CHANNELS)))
    x, v, z = mech.x0, mech.v0, 0.0
    forces = np.empty(SIGNAL_CHUNK)
    cursor, chunk_start = signal_chunk(force_signal, 0, forces, dt, 0), 0
    row, next_row, rest_start, reversals, power_sum, diverged = 0, 0, 0, 0, 0.0, -1
    direction = _sign(v - mech.vb)
    for i in range(n_steps + 1):
        if i - chunk_start == SIGNAL_CHUNK:
            cursor, chunk_start = signal_chunk(force_signal, i, forces, dt, cursor), i
        force = forces[i - chunk_start]
        vr = v - mech.vb
        if vr != 0.0:
            rest_start = i + 1
        fatt = -mech.k * (x - mech.va * (i * dt)) - mech.c * v + force
        ff = friction_force(friction, vr, fatt, -force, z, fric)
        if i == next_row or i == n_steps:
            traces[row, BenchTrace.X] = x
            traces[row, BenchTrace.V] = v
            traces[row, BenchTrace.FORCE] = force
            traces[row, BenchTrace.FATT] = fatt
            traces[row, BenchTrace.FF] = ff
            row += 1
            next_row += every
        if i == n_steps:
            break

        v_next = v + dt * (fatt - ff) / mech.m
        if not np.isfinite(v_next):
            diverged = i
            break
        vr_next = v_next - mech.vb
        if stop_rule and vr != 0.0 and vr_next * vr <= 0.0:
            v_next, vr_next = mech.vb, 0.0
        x = x + dt * v_next
        reversals, direction = direction_changes(reversals, direction, vr_next)
        power_sum += ff * vr
        z = friction_state(friction, z, vr_next, dt, fric)
        v = v_next
    summary = np.empty(len(MECHANISM_SUMMARY))
    summary[BenchSummary.REST_STEP] = rest_start if v - mech.vb == 0.0 else -1
    summary[BenchSummary.REVERSALS] = reversals
    summary[BenchSummary.FRICTION_WORK] = power_sum * dt
    summary[BenchSummary.DIVERGED_STEP] = diverged
    return traces, summary


@njit(cache=True)
def friction_under_motion(kind, v, fatt, fr, dt, fric):
    """Friction force [N] along a prescribed velocity history ``v[i]`` [m/s] (active
    force ``fatt[i]`` [N], constant load ``fr`` [N]), its state evolving as in the loops:
    the view behind friction maps and hysteresis loops."""
    ff = np.empty(v.size)
    z = 0.0
    for i in range(v.size):
        ff[i] = friction_force(kind, v[i], fatt[i], fr, z, fric)
        if i + 1 < v.size:
            z = friction_state(kind, z, v[i + 1], dt, fric)
    return ff


# ------------------------------------------------- calling a specialised loop
#: The arguments of :func:`run_steps` and :func:`run_batch` compiled in as literals.
LITERAL_ARGUMENTS = (
    "method",
    "controller",
    "spool",
    "characteristic",
    "friction",
    "stop_rule",
    "fluid",
    "stops",
)
_SPECIALISED: dict = {}


def call_specialised(loop, arguments: dict):
    """``loop(**arguments)`` (:func:`run_steps` or :func:`run_batch`) through its
    specialisation for the arguments' method and block ids (:func:`specialised`). With
    numba disabled (``NUMBA_DISABLE_JIT=1``) the loop is a plain function, called as is."""
    if not hasattr(loop, "py_func"):
        return loop(**arguments)
    entry, names = specialised(loop, arguments)
    return entry(*(arguments[name] for name in names))


def specialised(loop, arguments: dict):
    """The compiled entry point of ``loop`` for ``arguments`` and the names of its
    parameters, in order.

    Called with the ids as plain integers, numba's dispatcher would first type the
    whole loop for integers, to be told by ``literally`` to start again with literals:
    a tenth of a second at every call. This looks the loop up by its literal signature
    instead, compiling it, or loading it from the on-disk cache, on first use; later
    calls find it by the literal values and the other arguments' Python types (the
    arrays the callers build are C-contiguous float64, ``channels`` int64)."""
    code = loop.py_func.__code__
    names = code.co_varnames[: code.co_argcount]
    literal = [name in LITERAL_ARGUMENTS for name in names]
    values = [arguments[name] for name in names]
    key = (loop, *(value if fixed else type(value) for fixed, value in zip(literal, values)))
    if key not in _SPECIALISED:
        signature = tuple(
            types.literal(value) if fixed else loop.typeof_pyval(value)
            for fixed, value in zip(literal, values)
        )
        loop.compile(signature)
        _SPECIALISED[key] = loop.overloads[signature].entry_point
    return _SPECIALISED[key], names


# ------------------------------------------------------------ many runs per call
#: Fields of the per-run coefficient tuples: the columns of :func:`run_batch`'s arrays.
N_CONTROLLER = len(ControllerCoeffs._fields)
N_SERVOVALVE = len(ServovalveCoeffs._fields)
N_FRICTION = len(FrictionCoeffs._fields)
N_ACTUATOR = len(ActuatorCoeffs._fields)
N_INITIAL = len(InitialState._fields)


@njit(cache=True, parallel=True)
def run_batch(
    command,
    load_signal,
    steps,
    dt,
    every,
    settling_band,
    channels,
    method,
    controller,
    ctrls,
    digital,
    noise,
    spool,
    characteristic,
    valves,
    friction,
    stop_rule,
    frics,
    fluid,
    stops,
    jacks,
    initials,
):
    """Many servomechanism runs in one call, in parallel over the runs: they share the
    signals and the choice of blocks; row ``r`` of the 2-D float arrays ``ctrls``,
    ``valves``, ``frics``, ``jacks`` and ``initials`` holds run ``r``'s
    :class:`ControllerCoeffs`, :class:`ServovalveCoeffs`, :class:`FrictionCoeffs`,
    :class:`ActuatorCoeffs` and :class:`InitialState`, field by field in their order.

    Returns the summaries of :func:`run_steps`, one row per run (columns
    :data:`SERVO_SUMMARY`), and the traces kept: ``traces[r, j, c]`` is run ``r``'s
    :data:`TRACE_CHANNELS` column ``channels[c]`` at row ``j`` (steps ``0, every,
    2·every, …`` and always ``N``); ``every = 0`` keeps none (``traces`` has no rows).
    Compiled per method and choice of blocks, as :func:`run_steps`."""
    literally(method)
    literally(controller)
    literally(spool)
    literally(characteristic)
    literally(friction)
    literally(stop_rule)
    literally(fluid)
    literally(stops)
    runs = ctrls.shape[0]
    n_steps = steps
    stride = every if every > 0 else n_steps
    n_rows = trace_rows(n_steps, stride) if every > 0 else 0
    traces = np.empty((runs, n_rows, channels.size))
    summaries = np.empty((runs, len(SERVO_SUMMARY)))
    for r in prange(runs):
        run_traces, summary = run_steps(
            command,
            load_signal,
            steps,
            dt,
            stride,
            settling_band,
            method,
            controller,
            ControllerCoeffs(*fixed_tuple(ctrls[r], N_CONTROLLER)),
            digital,
            noise,
            spool,
            characteristic,
            ServovalveCoeffs(*fixed_tuple(valves[r], N_SERVOVALVE)),
            friction,
            stop_rule,
            FrictionCoeffs(*fixed_tuple(frics[r], N_FRICTION)),
            fluid,
            stops,
            ActuatorCoeffs(*fixed_tuple(jacks[r], N_ACTUATOR)),
            InitialState(*fixed_tuple(initials[r], N_INITIAL)),
        )
        summaries[r, :] = summary
        for c in range(channels.size):
            traces[r, :, c] = run_traces[:n_rows, channels[c]]
    return summaries, traces


# ------------------------------------------------------- one run over many calls
#: The stepper's constants as floats (:func:`stepper_constants`, the tail of its
#: :func:`stepper_workspace`), so that its calls unbox one array, not six records: the
#: fields of the coefficient records, each signal's numbers (:class:`SignalCoeffs` but
#: its table), ``dt``, the settling band, the trace grid's ``every``, the most steps a run
#: counts, the tables' sizes, then the command's table times and values and the load's.
N_SIGNAL = len(SignalCoeffs._fields) - 2
_CTRL_AT = 0
_VALVE_AT = _CTRL_AT + N_CONTROLLER
_FRIC_AT = _VALVE_AT + N_SERVOVALVE
_JACK_AT = _FRIC_AT + N_FRICTION
_COMMAND_AT = _JACK_AT + N_ACTUATOR
_LOAD_AT = _COMMAND_AT + N_SIGNAL
_DT_AT = _LOAD_AT + N_SIGNAL
_BAND_AT, _EVERY_AT, _MAX_STEPS_AT, _SIZES_AT = _DT_AT + 1, _DT_AT + 2, _DT_AT + 3, _DT_AT + 4
_TABLES_AT = _SIZES_AT + 2

#: What :func:`advance_call` returns instead of the step it reached: the memory had
#: diverged before the call (nothing is stepped), it diverges in the call, or the call's
#: end is not a step of the grid after the first (:func:`grid_step`).
HAD_DIVERGED, DIVERGES, OFF_GRID = -1, -2, -3


def unowned(array):
    """``array`` without its reference count, for the duration of a call whose caller
    holds the array: the views of it the call makes and passes on then cost no atomic
    counting, which would be the largest part of a short call's cost (plain Python:
    the array itself)."""
    return array


@intrinsic
def _unowned_compiled(typingctx, array):
    def codegen(context, builder, signature, args):
        view = context.make_array(array)(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return array(array), codegen


@overload(unowned)
def _unowned_overload(array):
    return lambda array: _unowned_compiled(array)


def stepper_workspace(memory, sensed, outputs, constants):
    """The one array :func:`advance_call` takes: the loop's memory, its ring buffers, a
    trace row for a call's last, room for two rows of :data:`SIGNAL_CHUNK` samples, and
    the constants (:func:`stepper_constants`)."""
    room = np.zeros(len(TRACE_CHANNELS) + 2 * SIGNAL_CHUNK)
    return np.concatenate([memory, sensed, outputs, room, constants])


@njit(cache=True)
def workspace_parts(workspace, n_sensed, n_outputs):
    """The memory, ring buffers, last row, samples and constants in a
    :func:`stepper_workspace`."""
    sensed_at = len(LOOP_MEMORY)
    outputs_at = sensed_at + n_sensed
    row_at = outputs_at + n_outputs
    samples_at = row_at + len(TRACE_CHANNELS)
    constants_at = samples_at + 2 * SIGNAL_CHUNK
    return (
        workspace[:sensed_at],
        workspace[sensed_at:outputs_at],
        workspace[outputs_at:row_at],
        workspace[row_at:samples_at].reshape((1, len(TRACE_CHANNELS))),
        workspace[samples_at:constants_at].reshape((2, SIGNAL_CHUNK)),
        workspace[constants_at:],
    )


def stepper_constants(command, load_signal, ctrl, valve, fric, jack, dt, settling_band, every, max_steps):
    """The constants :func:`advance_call` takes, packed in the layout above."""
    numbers = [*ctrl, *valve, *fric, *jack, *command[:N_SIGNAL], *load_signal[:N_SIGNAL]]
    numbers += [dt, settling_band, every, max_steps, command.times.size, load_signal.times.size]
    tables = (command.times, command.values, load_signal.times, load_signal.values)
    return np.concatenate([np.array(numbers, dtype=float), *tables])


@njit(cache=True)
def _packed_signal(constants, at, table_at, size):
    """The :class:`SignalCoeffs` packed at ``constants[at:]``, its table's ``size``
    times and values at ``constants[table_at:]``."""
    c = constants
    times, values = c[table_at : table_at + size], c[table_at + size : table_at + 2 * size]
    return SignalCoeffs(
        int(c[at]), c[at + 1], c[at + 2], c[at + 3], c[at + 4], c[at + 5], c[at + 6], c[at + 7], c[at + 8],
        int(c[at + 9]), times, values,
    )  # fmt: skip


@njit(cache=True)
def _held_signal(s, value):
    """Signal ``s`` replaced by ``value`` at every step (zero-order hold), or ``s`` where
    ``value`` is NaN."""
    if np.isnan(value):
        return s
    return SignalCoeffs(
        SIGNAL_STEP, value, value, s.start, s.duration, s.frequency, s.end_frequency, s.phase, s.duty, 0,
        s.times, s.values,
    )  # fmt: skip


@njit(cache=True)
def advance_call(
    workspace,
    digital,
    noise,
    method,
    controller,
    spool,
    characteristic,
    friction,
    stop_rule,
    fluid,
    stops,
    traces,
    first,
    until,
    com,
    fr,
):
    """One call of the stepper (``ehsa.Stepper.advance``): :func:`advance_steps` from
    step ``first`` to the step at ``until`` [s] (:func:`grid_step`), from the memory in
    ``workspace`` (:func:`stepper_workspace`), with the coefficients and signals
    unpacked from its constants, and the command ``com`` [m] and the load ``fr`` [N]
    held over the call where they are not NaN.

    The call's trace rows are written to ``traces``; with ``traces = None`` only its
    last row is kept, in the workspace, and the memory's next row stays on the trace
    grid. Returns the step reached, or :data:`HAD_DIVERGED`, :data:`DIVERGES`,
    :data:`OFF_GRID`. Its arguments are arrays and numbers, which is what makes a call
    cheap to enter (:func:`stepper_entry` compiles the ids in)."""
    literally(method)
    literally(controller)
    literally(spool)
    literally(characteristic)
    literally(friction)
    literally(stop_rule)
    literally(fluid)
    literally(stops)
    n_sensed = 1 if digital is None else digital.sensor_delay + 1
    n_outputs = 1 if digital is None else digital.delay + 1
    memory, sensed, outputs, last_row, samples, c = workspace_parts(unowned(workspace), n_sensed, n_outputs)
    if memory[Memory.DIVERGED] >= 0:
        return HAD_DIVERGED
    last = grid_step(until, c[_DT_AT], first, c[_MAX_STEPS_AT])
    if last < 0:
        return OFF_GRID
    every = int(c[_EVERY_AT])
    command_size, load_size = int(c[_SIZES_AT]), int(c[_SIZES_AT + 1])
    command = _packed_signal(c, _COMMAND_AT, _TABLES_AT, command_size)
    load_signal = _packed_signal(c, _LOAD_AT, _TABLES_AT + 2 * command_size, load_size)
    next_row = memory[Memory.NEXT_ROW]
    if traces is None:
        rows_kept = last_row
        memory[Memory.NEXT_ROW] = last + 1  # no row before the last
    else:
        rows_kept = unowned(traces)
    advance_steps(
        memory,
        sensed,
        outputs,
        samples,
        rows_kept,
        first,
        last,
        _held_signal(command, com),
        _held_signal(load_signal, fr),
        c[_DT_AT],
        every,
        c[_BAND_AT],
        method,
        controller,
        ControllerCoeffs(*fixed_tuple(c[_CTRL_AT:_VALVE_AT], N_CONTROLLER)),
        digital,
        noise,
        spool,
        characteristic,
        ServovalveCoeffs(*fixed_tuple(c[_VALVE_AT:_FRIC_AT], N_SERVOVALVE)),
        friction,
        stop_rule,
        FrictionCoeffs(*fixed_tuple(c[_FRIC_AT:_JACK_AT], N_FRICTION)),
        fluid,
        stops,
        ActuatorCoeffs(*fixed_tuple(c[_JACK_AT:_COMMAND_AT], N_ACTUATOR)),
    )
    if memory[Memory.DIVERGED] >= 0:  # the memory stays at the call's start
        memory[Memory.NEXT_ROW] = next_row
        return DIVERGES
    if traces is None:  # back on the grid: the first row at or after last, not yet kept
        memory[Memory.NEXT_ROW] = -(-last // every) * every
    return last


@njit(cache=True)
def grid_step(until, dt, first, max_steps):
    """The step ``round(until/dt)`` at ``until`` [s], where it is a step of the grid
    ``i·dt`` (to ``1e-9·(until + dt)``) from ``first`` on and fewer than ``max_steps``;
    otherwise -1."""
    if not (until >= 0.0 and until / dt < max_steps):  # and not NaN
        return -1
    steps = round(until / dt)
    if steps < first or steps >= max_steps or abs(steps * dt - until) > 1e-9 * (until + dt):
        return -1
    return steps


_STEPPER_ENTRIES: dict = {}


def stepper_entry(method, controller, spool, characteristic, friction, stop_rule, fluid, stops):
    """:func:`advance_call` with the method and the block ids compiled in, as
    ``entry(workspace, digital, noise, traces, first, until, com, fr)``: a call then
    unboxes eight arguments, not sixteen. One per combination of ids, made on first
    use; numba caches it on disk by the ids it closes over."""
    ids = (method, controller, spool, characteristic, friction, stop_rule, fluid, stops)
    if ids not in _STEPPER_ENTRIES:

        @njit(cache=True)
        def entry(workspace, digital, noise, traces, first, until, com, fr):
            return advance_call(
                workspace, digital, noise,
                method, controller, spool, characteristic, friction, stop_rule, fluid, stops,
                traces, first, until, com, fr,
            )  # fmt: skip

        _STEPPER_ENTRIES[ids] = entry
    return _STEPPER_ENTRIES[ids]
