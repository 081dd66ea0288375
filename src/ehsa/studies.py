"""Studies across friction models: convergence against the exact reference, side-by-side
comparison, and friction maps (steady curve and hysteresis loops)."""

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._memory import require_memory
from .blocks import FRICTION_LAWS, VALVE_CHARACTERISTICS
from .coefficients import friction_arguments, servovalve_coefficients
from .core import stepping as kernel
from .errors import ScenarioError, argument_error, finite_positive
from .result import Result
from .scenario.tables import SOLVER_METHODS, STEPPED_METHODS
from .simulation import simulate

#: The fixed-step models that have an exact reference, in the order they are reported.
REFERENCED_MODELS = [name for name, law in FRICTION_LAWS.items() if law.reference]


def position_channel(result: Result) -> str:
    """The position trace of a result: ``xj`` (servomechanism) or ``x`` (bench)."""
    return result.scenario.position_channel


def final_value(metrics: dict) -> float:
    """``final_error`` (servomechanism) or ``final_position`` (bench) [m]."""
    return metrics.get("final_error", metrics.get("final_position"))


def check_models(models: Sequence[str]) -> list[str]:
    """The model names, each checked against the registry."""
    if isinstance(models, str) or not all(isinstance(m, str) for m in models):
        raise argument_error("models", models, "must be a list of friction model names")
    unknown = [m for m in models if m not in FRICTION_LAWS]
    if unknown or not models:
        raise argument_error("models", ",".join(models), f"each must be one of {', '.join(FRICTION_LAWS)}")
    return list(models)


def timed_run(scenario) -> tuple[Result, float]:
    """A run and its CPU time [s], the core compiled or loaded beforehand by a run of
    one step (so the first model timed is not charged for it)."""
    simulate(scenario.updated({"solver.duration": scenario.solver.dt}))
    start = time.process_time()
    result = simulate(scenario)
    return result, time.process_time() - start


class References:
    """Event-located references of a scenario, one per exact model, computed once."""

    def __init__(self, scenario):
        self.scenario = scenario
        self._results: dict[str, Result] = {}

    def of(self, model: str) -> Result | None:
        """The exact solution of the physics ``model`` approximates (None: none exists)."""
        reference = FRICTION_LAWS[model].reference
        if reference is None:
            return None
        if reference not in self._results:
            self._results[reference] = simulate(
                self.scenario.updated({"solver.method": EXACT, "friction.model": reference})
            )
        return self._results[reference]


@dataclass(frozen=True)
class Deviation:
    """A fixed-step run against its reference: the largest position error on the output grid
    [m] and the errors of ``rest_time`` [s] and of the final error/position [m]
    (``inf`` where one rests and the other does not, None where neither rests)."""

    position: float
    rest_time: float | None
    final: float

    @classmethod
    def between(cls, result: Result, reference: Result) -> "Deviation":
        channel = position_channel(result)
        rest, rest_ref = result.metrics["rest_time"], reference.metrics["rest_time"]
        if rest is None and rest_ref is None:
            rest_error = None
        elif rest is None or rest_ref is None:
            rest_error = math.inf
        else:
            rest_error = abs(rest - rest_ref)
        return cls(
            position=float(np.max(np.abs(result.channels[channel] - reference.channels[channel]))),
            rest_time=rest_error,
            final=abs(final_value(result.metrics) - final_value(reference.metrics)),
        )


@dataclass(frozen=True)
class ConvergenceRow:
    model: str
    method: str
    dt: float
    cpu_time: float
    deviation: Deviation


#: The fixed-step methods :func:`convergence` compares, and those that step a law
#: without an event form (a method with in-step events needs one).
METHODS = STEPPED_METHODS
FIRST_ORDER = tuple(name for name in METHODS if not SOLVER_METHODS[name].in_step_events)
#: The event-located method, the exact reference.
EXACT = next(name for name, method in SOLVER_METHODS.items() if method.exact)


def convergence(scenario, models: Sequence[str] | None = None, levels: int = 5) -> list[ConvergenceRow]:
    """Each fixed-step friction model at ``dt, dt/2, … dt/2^(levels−1)`` against the
    exact, event-located reference of the physics it approximates
    (the ``reference`` of its :class:`ehsa.blocks.FrictionLaw`), by the reference stepping and, for
    the servomechanism's laws with an event form, by the second-order trapezoidal
    method as well.

    Parameters
    ----------
    scenario : Scenario or MechanismScenario
        The case; its ``solver.dt`` is the coarsest step.
    models : sequence of str, optional
        Friction models with a reference (default: all of them).
    levels : int, optional
        Step halvings, 1 to 12.

    Returns
    -------
    list of ConvergenceRow
        Per model, method and step: the step [s], the CPU time [s] and the
        :class:`Deviation` from the reference.
    """
    models = check_models(models or REFERENCED_MODELS)
    lacking = [m for m in models if FRICTION_LAWS[m].reference is None]
    if lacking:
        raise ScenarioError(
            f"models: {', '.join(lacking)} has no exact reference (models with one: "
            f"{', '.join(REFERENCED_MODELS)})",
            "models",
        )
    if isinstance(levels, bool) or not isinstance(levels, int) or not 1 <= levels <= 12:
        raise argument_error("levels", levels, "must be a whole number from 1 to 12")
    references = References(scenario)
    rows = []
    for model in models:
        reference = references.of(model)
        methods = METHODS if scenario.servo and FRICTION_LAWS[model].exact else FIRST_ORDER
        for method in methods:
            for level in range(levels):
                dt = scenario.solver.dt / 2**level
                case = scenario.updated({"friction.model": model, "solver.dt": dt, "solver.method": method})
                result, cpu = timed_run(case)
                rows.append(ConvergenceRow(model, method, dt, cpu, Deviation.between(result, reference)))
    return rows


@dataclass(frozen=True)
class Comparison:
    model: str
    result: Result
    cpu_time: float
    deviation: Deviation | None


def compare(scenario, models: Sequence[str]) -> list[Comparison]:
    """Run ``scenario`` with each friction model; time it and, where an exact reference
    exists, measure it against that reference.

    Parameters
    ----------
    scenario : Scenario or MechanismScenario
    models : sequence of str
        Friction models (:data:`ehsa.blocks.FRICTION_LAWS`).

    Returns
    -------
    list of Comparison
        Per model: its :class:`~ehsa.result.Result`, CPU time [s] and :class:`Deviation`
        from its reference (None where it has none).
    """
    models = check_models(models)
    references = References(scenario)
    rows = []
    for model in models:
        result, cpu = timed_run(scenario.updated({"friction.model": model}))
        reference = references.of(model)
        rows.append(
            Comparison(model, result, cpu, Deviation.between(result, reference) if reference else None)
        )
    return rows


@dataclass(frozen=True)
class FrictionMap:
    """A law's steady friction–velocity curve, its static band at rest and its
    hysteresis loops under sinusoidal motion ``x = A·sin(2π·f·t)``."""

    model: str
    velocity: np.ndarray  # [m/s]
    steady_force: np.ndarray  # [N]
    static_force: float  # [N], the band held at v = 0 (0: none)
    loops: dict  # amplitude [m] → (x, v, ff) over the last period

    def loop_energy(self, amplitude: float) -> float:
        """``∮ FF dx`` over the loop [J]: the energy one cycle dissipates."""
        x, _, ff = self.loops[amplitude]
        return self.energy(x, ff)

    @staticmethod
    def energy(x: np.ndarray, ff: np.ndarray) -> float:
        """``∮ FF dx`` [J] along positions ``x`` [m] and forces ``ff`` [N] (trapezoids)."""
        return float(np.sum(0.5 * (ff[1:] + ff[:-1]) * np.diff(x)))


def friction_map(scenario, amplitudes: Sequence[float], frequency: float, periods: int = 4) -> FrictionMap:
    """The friction law of ``scenario`` alone, under prescribed motion: ``periods``
    periods of ``x = A·sin(2π·f·t)`` for each amplitude ``A`` at ``frequency`` f,
    stepped at the scenario's ``dt`` (refused up front where that would not fit in
    memory); and its steady friction–velocity curve and static band.

    Parameters
    ----------
    scenario : Scenario or MechanismScenario
        Its ``[friction]`` law and its step.
    amplitudes : sequence of float
        Loop amplitudes [m].
    frequency : float
        Loop frequency [Hz].
    periods : int, optional
        Periods stepped; the last is the loop.

    Returns
    -------
    FrictionMap

    References
    ----------
    .. [1] C. Canudas de Wit, H. Olsson, K. J. Åström, P. Lischinsky, "A new model for
       control of systems with friction", IEEE Trans. Autom. Control 40 (1995) 419-425,
       doi:10.1109/9.376053 (friction maps and hysteresis loops of the LuGre law)
    """
    frequency = finite_positive("frequency", frequency, "Hz")
    amplitudes = [finite_positive("amplitude", a, "m") for a in amplitudes]
    steps = periods / frequency / scenario.solver.dt
    require_memory(
        8 * 6 * (steps + 1),
        f"a friction map of {steps:.4g} steps a loop",
        "raise the frequency (or the scenario's solver.dt)",
        "frequency",
    )
    kind, _, coeffs = friction_arguments(scenario)
    f = scenario.friction
    v_max = 10 * max(f.stribeck_velocity, f.velocity_band(scenario.solver.dt, scenario.moving_mass))
    velocity = np.linspace(-v_max, v_max, 801)
    # each state update is exact for a held velocity: one long step reaches steady state
    steady = np.array(
        [
            kernel.friction_under_motion(kind, np.array([v, v]), np.zeros(2), 0.0, 1e6, coeffs)[1]
            for v in velocity
        ]
    )
    static = kernel.friction_under_motion(kind, np.zeros(1), np.array([1e300]), 0.0, 1.0, coeffs)[0]
    dt = scenario.solver.dt
    loops = {}
    for amplitude in amplitudes:
        t = np.arange(round(periods / frequency / dt) + 1) * dt
        omega = 2 * math.pi * frequency
        with np.errstate(all="ignore"):  # a loop beyond the floats is refused below, in one line
            x, v = amplitude * np.sin(omega * t), amplitude * omega * np.cos(omega * t)
            ff = kernel.friction_under_motion(kind, v, np.zeros_like(v), 0.0, dt, coeffs)
            last = t >= t[-1] - 1 / frequency
            finite = np.all(np.isfinite(ff)) and np.isfinite(FrictionMap.energy(x[last], ff[last]))
        if not finite:
            raise argument_error("amplitude", amplitude, "makes the friction loop non-finite: lower it")
        loops[amplitude] = (x[last], v[last], ff[last])
    return FrictionMap(f.model, velocity, steady, float(static), loops)


@dataclass(frozen=True)
class ValveCurves:
    """The servovalve's characteristic over the spool stroke (paper Fig. 4): the
    blocked-load pressure ``DePC`` (zero load flow) [Pa] and the no-load flow ``QJ``
    (zero load pressure) [m³/s] against ``XS`` [m], orifice and linearised."""

    xs: np.ndarray
    orifice_pressure: np.ndarray
    orifice_flow: np.ndarray
    linear_pressure: np.ndarray
    linear_flow: np.ndarray
    null_pressure_gain: float
    null_flow_gain: float


def valve_curves(scenario, points: int = 801) -> ValveCurves:
    """The orifice characteristic of ``scenario``'s valve beside its linear gains (the
    paper's Fig. 4).

    Parameters
    ----------
    scenario : Scenario
        Its ``[servovalve]`` table.
    points : int, optional
        Spool positions over ``±XSM``.

    Returns
    -------
    ValveCurves
        Blocked-load pressure [Pa] and no-load flow [m³/s] against the spool position
        [m], orifice and linear, and the gains at null the orifice implies.
    """
    if not scenario.servo:
        raise ScenarioError(
            f"scenario {scenario.source!r}: the valve curves need a servomechanism "
            f"(kind = 'ehsa'), not kind = {scenario.kind!r}"
        )
    v = scenario.servovalve
    coeffs = servovalve_coefficients(v)
    xs = np.linspace(-v.spool_limit, v.spool_limit, points)
    pressure = np.array([kernel.orifice_pressure(x, 0.0, 0.0, coeffs) for x in xs])
    flow = np.array([kernel.orifice_load_flow(x, 0.0, coeffs) for x in xs])
    gp, gq = VALVE_CHARACTERISTICS["orifice"].null_gains(v)
    span = v.supply_pressure - v.return_pressure
    return ValveCurves(
        xs, pressure, flow, np.clip(v.pressure_gain * xs, -span, span), v.flow_gain * xs, gp, gq
    )


@dataclass(frozen=True)
class Bode:
    """Frequency response of ``XJ/Com``: the nonlinear model from sine sweeps at one
    amplitude (the first harmonic of XJ), and the linearised model, exactly."""

    frequency: np.ndarray  # the sweep's frequencies [Hz], refinement points included
    amplitude: float  # [m]
    gain: np.ndarray  # nonlinear, |XJ₁|/A
    phase: np.ndarray  # nonlinear [deg]
    linear_gain: np.ndarray  # the linearised model at the sweep's frequencies
    linear_phase: np.ndarray  # [deg]
    dense_frequency: np.ndarray  # a dense log grid for drawing the linearised model [Hz]
    dense_gain: np.ndarray
    dense_phase: np.ndarray  # [deg]
    nonlinear_bandwidth: float | None  # [Hz], located by refining around the crossing
    linear_bandwidth: float | None  # [Hz], the root of the LTI gain
    system: object  # the linearised model (scipy.signal.StateSpace)

    @staticmethod
    def db(gain: np.ndarray) -> np.ndarray:
        return 20 * np.log10(gain)

    def bandwidth(self, linear: bool = False) -> float | None:
        """The first frequency where the gain falls 3 dB below its low-frequency value
        [Hz]: the nonlinear sweep's lowest frequency, the linearised model's DC gain;
        None if the nonlinear gain never falls that far within the sweep."""
        return self.linear_bandwidth if linear else self.nonlinear_bandwidth

    def phase_at(self, frequency: float, linear: bool = False) -> float:
        """The phase [deg] at ``frequency`` [Hz]: the linearised model's exactly (its
        branch continued from low frequency), the nonlinear one log-interpolated
        between the sweep's points."""
        frequency = finite_positive("frequency", frequency, "Hz")
        if linear:
            from .linear import frequency_response

            grid = np.union1d(self.dense_frequency[self.dense_frequency < frequency], [frequency])
            return float(np.degrees(np.unwrap(np.angle(frequency_response(self.system, grid)))[-1]))
        phase = np.unwrap(np.radians(self.phase))
        return float(np.degrees(np.interp(np.log10(frequency), np.log10(self.frequency), phase)))


def bode(
    scenario,
    amplitude: float,
    frequencies: Sequence[float],
    settle: float = 0.05,
    measure: int = 3,
    refine: int = 8,
) -> Bode:
    """Frequency response ``XJ/Com`` of the nonlinear model from sine sweeps of the
    command, beside the linearised model (:func:`ehsa.linear.linear_system`).

    At each frequency the first ``settle`` seconds (at least four periods) are
    discarded and the first harmonic of XJ over the next ``measure`` periods is fitted by
    least squares. Where the gain falls 3 dB below its value at the lowest frequency, up
    to ``refine`` more sweeps locate the crossing (regula falsi on log f, to 0.1 %).

    Parameters
    ----------
    scenario : Scenario
        The servomechanism; the sine is about its initial command.
    amplitude : float
        Command amplitude [m].
    frequencies : sequence of float
        Sweep frequencies [Hz], below a tenth of the step's Nyquist frequency.
    settle, measure, refine : optional
        Settling time [s], measured periods, refinement sweeps.

    Returns
    -------
    Bode
        Gains and phases [deg] at the sweep's frequencies, the linearised model drawn
        densely, and both −3 dB bandwidths [Hz].
    """
    from .linear import bandwidth, frequency_response, linear_system

    if not scenario.servo:
        raise ScenarioError(
            f"scenario {scenario.source!r}: a Bode diagram needs a servomechanism "
            f"(kind = 'ehsa'), not kind = {scenario.kind!r}"
        )
    amplitude = finite_positive("amplitude", amplitude, "m")
    if isinstance(frequencies, (str, bytes)) or not len(frequencies):
        raise argument_error("frequencies", frequencies, "must be a list of frequencies [Hz]")
    grid = sorted({finite_positive("frequencies", f, "Hz") for f in frequencies})
    nyquist = 1 / (2 * scenario.solver.dt)
    if grid[-1] >= nyquist / 10:
        raise argument_error(
            "frequencies",
            grid[-1],
            f"must be below a tenth of the step's Nyquist "
            f"frequency 1/(2·dt) = {nyquist:.4g} Hz, where a sine is drawn by ten or more steps",
        )
    measured = {f: _first_harmonic(scenario, amplitude, f, settle, measure) for f in grid}
    crossing = _crossing(measured)
    for _ in range(refine if crossing else 0):
        (f0, g0), (f1, g1) = crossing
        target = abs(measured[grid[0]]) * 10 ** (-3 / 20)
        x0, x1 = np.log10(f0), np.log10(f1)
        if x1 - x0 < 4.3e-4:  # 0.1 % in frequency
            break
        y0, y1 = np.log(abs(g0) / target), np.log(abs(g1) / target)
        x = x0 + (x1 - x0) * y0 / (y0 - y1)
        x = min(max(x, x0 + 0.05 * (x1 - x0)), x1 - 0.05 * (x1 - x0))  # keep bracketing
        f = float(10**x)
        measured[f] = _first_harmonic(scenario, amplitude, f, settle, measure)
        crossing = _crossing(measured)
    frequency = np.array(sorted(measured))
    response = np.array([measured[f] for f in frequency]) / amplitude
    system = linear_system(scenario)
    linear = frequency_response(system, frequency)
    dense = np.logspace(np.log10(frequency[0]) - 1, np.log10(frequency[-1]) + 0.5, 400)
    dense_response = frequency_response(system, dense)
    return Bode(
        frequency,
        amplitude,
        np.abs(response),
        np.degrees(np.unwrap(np.angle(response))),
        np.abs(linear),
        np.degrees(np.unwrap(np.angle(linear))),
        dense,
        np.abs(dense_response),
        np.degrees(np.unwrap(np.angle(dense_response))),
        _interpolated_crossing(measured) if crossing else None,
        bandwidth(system),
        system,
    )


def _first_harmonic(scenario, amplitude: float, f: float, settle: float, measure: int) -> complex:
    """XJ's first harmonic [m] under a sine command of ``amplitude`` at ``f`` [Hz], as
    ``s + j·c`` of ``s·sin + c·cos``: its modulus and phase against the command."""
    dt = scenario.solver.dt
    every = max(1, int(1 / (f * 400 * dt)))
    start = max(settle, 4 / f)
    steps = every * int(np.ceil((start + measure / f) / dt / every))
    result = simulate(
        scenario.updated(
            {
                "command.kind": "sine",
                "command.offset": scenario.command.value(0.0),
                "command.amplitude": amplitude,
                "command.frequency": float(f),
                "command.phase": 0.0,
                "command.time": 0.0,
                "solver.duration": steps * dt,
                "solver.output_dt": every * dt,
            }
        )
    )
    keep = result.t >= start
    t, xj = result.t[keep], result.xj[keep]
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    (sine, cosine, _), *_ = np.linalg.lstsq(basis, xj, rcond=None)
    return complex(sine, cosine)


def _crossing(measured: dict) -> tuple | None:
    """The first pair of neighbouring sweep points across which the gain falls below 3 dB
    under the lowest frequency's: ((f0, XJ₁(f0)), (f1, XJ₁(f1))), or None."""
    points = sorted(measured.items())
    target = abs(points[0][1]) * 10 ** (-3 / 20)
    for (f0, g0), (f1, g1) in itertools.pairwise(points):
        if abs(g0) >= target > abs(g1):
            return (f0, g0), (f1, g1)
    return None


def _interpolated_crossing(measured: dict) -> float:
    """The −3 dB frequency [Hz], log-interpolated between the (refined) bracketing points."""
    (f0, g0), (f1, g1) = _crossing(measured)
    target = 20 * np.log10(abs(min(measured.items())[1])) - 3
    d0, d1 = 20 * np.log10(abs(g0)), 20 * np.log10(abs(g1))
    x0, x1 = np.log10(f0), np.log10(f1)
    return float(10 ** (x0 + (target - d0) / (d1 - d0) * (x1 - x0)))
