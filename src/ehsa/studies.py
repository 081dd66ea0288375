"""Studies across friction models: convergence against the exact reference, side-by-side
comparison, and friction maps (steady curve and hysteresis loops)."""

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .blocks import FRICTION_LAWS
from .core import stepping as kernel
from .errors import ScenarioError
from .result import Result
from .simulation import friction_arguments, simulate

#: The fixed-step models that have an exact reference, in the order they are reported.
REFERENCED_MODELS = [name for name, law in FRICTION_LAWS.items() if law.reference]


def position_channel(result: Result) -> str:
    """The position trace of a result: ``xj`` (servomechanism) or ``x`` (bench)."""
    return "x" if result.scenario.kind == "mechanism" else "xj"


def final_value(metrics: dict) -> float:
    """``final_error`` (servomechanism) or ``final_position`` (bench) [m]."""
    return metrics.get("final_error", metrics.get("final_position"))


def check_models(models: Sequence[str]) -> list[str]:
    """The model names, each checked against the registry."""
    unknown = [m for m in models if m not in FRICTION_LAWS]
    if unknown or not models:
        raise ScenarioError(
            f"--models = {','.join(models)!r}: each must be one of {', '.join(FRICTION_LAWS)}"
        )
    return list(models)


def timed_run(scenario) -> tuple[Result, float]:
    """A run and its CPU time [s] (the core compiled or loaded beforehand)."""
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
                self.scenario.updated({"solver.method": "event", "friction.model": reference})
            )
        return self._results[reference]


@dataclass(frozen=True)
class Deviation:
    """A fixed-step run against its reference: max |position error| on the output grid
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
    dt: float
    cpu_time: float
    deviation: Deviation


def convergence(scenario, models: Sequence[str] | None = None, levels: int = 5) -> list[ConvergenceRow]:
    """Run each fixed-step ``model`` at ``dt, dt/2, … dt/2^(levels−1)`` against the exact
    reference of the physics it approximates (see ``FrictionLaw.reference``)."""
    models = check_models(models or REFERENCED_MODELS)
    lacking = [m for m in models if FRICTION_LAWS[m].reference is None]
    if lacking:
        raise ScenarioError(
            f"--models: {', '.join(lacking)} has no exact reference (models with one: "
            f"{', '.join(REFERENCED_MODELS)})"
        )
    if not 1 <= levels <= 12:
        raise ScenarioError(f"--levels = {levels}: must be from 1 to 12")
    references = References(scenario)
    simulate(scenario.updated({"solver.duration": scenario.solver.dt}))  # compile first
    rows = []
    for model in models:
        reference = references.of(model)
        for level in range(levels):
            dt = scenario.solver.dt / 2**level
            result, cpu = timed_run(scenario.updated({"friction.model": model, "solver.dt": dt}))
            rows.append(ConvergenceRow(model, dt, cpu, Deviation.between(result, reference)))
    return rows


@dataclass(frozen=True)
class Comparison:
    model: str
    result: Result
    cpu_time: float
    deviation: Deviation | None


def compare(scenario, models: Sequence[str]) -> list[Comparison]:
    """Run ``scenario`` with each friction model; time it and, where an exact reference
    exists, measure it against that reference."""
    models = check_models(models)
    references = References(scenario)
    simulate(scenario.updated({"solver.duration": scenario.solver.dt}))  # compile first
    rows = []
    for model in models:
        result, cpu = timed_run(scenario.updated({"friction.model": model}))
        reference = references.of(model)
        rows.append(Comparison(model, result, cpu,
                               Deviation.between(result, reference) if reference else None))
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
        return float(np.sum(0.5 * (ff[1:] + ff[:-1]) * np.diff(x)))


def friction_map(scenario, amplitudes: Sequence[float], frequency: float, periods: int = 4) -> FrictionMap:
    """The friction law of ``scenario`` alone, under prescribed motion."""
    kind, _, coeffs = friction_arguments(scenario)
    f = scenario.friction
    v_max = 10 * max(f.stribeck_velocity, f.velocity_band(scenario.solver.dt, scenario.moving_mass))
    velocity = np.linspace(-v_max, v_max, 801)
    # each state update is exact for a held velocity: one long step reaches steady state
    steady = np.array([
        kernel.friction_under_motion(kind, np.array([v, v]), np.zeros(2), 0.0, 1e6, coeffs)[1]
        for v in velocity
    ])
    static = kernel.friction_under_motion(kind, np.zeros(1), np.array([1e300]), 0.0, 1.0, coeffs)[0]
    dt = scenario.solver.dt
    loops = {}
    for amplitude in amplitudes:
        if not amplitude > 0:
            raise ScenarioError(f"--amplitude = {amplitude!r}: must be > 0 [m]")
        t = np.arange(round(periods / frequency / dt) + 1) * dt
        omega = 2 * math.pi * frequency
        x, v = amplitude * np.sin(omega * t), amplitude * omega * np.cos(omega * t)
        ff = kernel.friction_under_motion(kind, v, np.zeros_like(v), 0.0, dt, coeffs)
        last = t >= t[-1] - 1 / frequency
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
    """The orifice characteristic of ``scenario``'s valve beside its linear gains."""
    from .simulation import servovalve_coefficients

    v = scenario.servovalve
    coeffs = servovalve_coefficients(v)
    xs = np.linspace(-v.spool_limit, v.spool_limit, points)
    pressure = np.array([kernel.orifice_pressure(x, 0.0, 0.0, coeffs) for x in xs])
    flow = np.array([kernel.orifice_load_flow(x, 0.0, coeffs) for x in xs])
    gp, gq = v.model_copy(update={"characteristic": "orifice"}).null_gains
    span = v.supply_pressure - v.return_pressure
    return ValveCurves(xs, pressure, flow, np.clip(v.pressure_gain * xs, -span, span),
                       v.flow_gain * xs, gp, gq)


@dataclass(frozen=True)
class Bode:
    """Frequency response of ``XJ/Com``: the nonlinear model from sine sweeps at one
    amplitude, and the linearised model."""

    frequency: np.ndarray  # [Hz]
    amplitude: float  # [m]
    gain: np.ndarray  # nonlinear, |XJ₁|/A (first harmonic)
    phase: np.ndarray  # nonlinear [deg]
    linear_gain: np.ndarray
    linear_phase: np.ndarray  # [deg]

    @staticmethod
    def db(gain: np.ndarray) -> np.ndarray:
        return 20 * np.log10(gain)

    def bandwidth(self, linear: bool = False) -> float | None:
        """The first frequency where the gain falls 3 dB below its low-frequency value
        [Hz] (log-interpolated); None if it never does within the sweep."""
        db = self.db(self.linear_gain if linear else self.gain)
        below = np.flatnonzero(db < db[0] - 3)
        if not below.size:
            return None
        j = below[0]
        if j == 0:
            return float(self.frequency[0])
        f0, f1 = np.log10(self.frequency[j - 1]), np.log10(self.frequency[j])
        fraction = (db[0] - 3 - db[j - 1]) / (db[j] - db[j - 1])
        return float(10 ** (f0 + fraction * (f1 - f0)))

    def phase_at(self, frequency: float, linear: bool = False) -> float:
        """The phase [deg] at ``frequency`` [Hz], log-interpolated."""
        phase = np.unwrap(np.radians(self.linear_phase if linear else self.phase))
        return float(np.degrees(np.interp(np.log10(frequency), np.log10(self.frequency), phase)))


def bode(scenario, amplitude: float, frequencies: Sequence[float], settle: float = 0.05,
         measure: int = 3) -> Bode:
    """Sine sweeps of the command (``offset`` = the scenario's initial command) at each
    frequency: the first ``settle`` seconds (at least four periods) are discarded, the
    first harmonic of XJ over the next ``measure`` periods is fitted by least squares."""
    from .linear import command_response

    if not amplitude > 0:
        raise ScenarioError(f"--amplitude = {amplitude!r}: must be > 0 [m]")
    frequencies = np.asarray(sorted(frequencies), float)
    if not frequencies.size or np.any(frequencies <= 0):
        raise ScenarioError(f"--frequencies: must be positive [Hz], got {frequencies.tolist()}")
    dt = scenario.solver.dt
    offset = scenario.command.value(0.0)
    gains, phases = [], []
    for f in frequencies:
        every = max(1, int(1 / (f * 400 * dt)))
        start = max(settle, 4 / f)
        steps = every * int(np.ceil((start + measure / f) / dt / every))
        result = simulate(scenario.updated({
            "command.kind": "sine", "command.offset": offset, "command.amplitude": amplitude,
            "command.frequency": float(f), "command.phase": 0.0, "command.time": 0.0,
            "solver.duration": steps * dt, "solver.output_dt": every * dt,
        }))
        keep = result.t >= start
        t, xj = result.t[keep], result.xj[keep]
        basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
        (s, c, _), *_ = np.linalg.lstsq(basis, xj, rcond=None)
        gains.append(np.hypot(s, c) / amplitude)
        phases.append(np.degrees(np.arctan2(c, s)))
    linear = command_response(scenario, frequencies)
    return Bode(frequencies, amplitude, np.array(gains), np.degrees(np.unwrap(np.radians(phases))),
                np.abs(linear), np.degrees(np.unwrap(np.angle(linear))))
