"""The event-located exact reference (``solver.method = "event"``).

The piecewise-smooth models are solved mode by mode: within a mode (sliding one way,
stuck, on an end stop, spool on its limit) the equations are smooth and scipy's
``solve_ivp`` (Radau, tight tolerances) integrates them; the mode ends at a located
event, where the next mode is decided exactly:

- sliding in direction ``d``: the (relative) velocity reaches zero → stuck if
  ``|Fatt| ≤ FS``, else sliding the other way (a reversal);
- stuck: ``|Fatt|`` reaches the static threshold ``FS`` → breakaway in ``sgn(Fatt)``;
- the jack reaches an end stop → stuck on it; it leaves only when ``Fatt`` points away
  with more than ``FS``; the spool reaches its limit → held until the torque motor's
  target comes back inside;
- the current and pressure saturations are kinks: the integration restarts there;
- the command, load and force signals' jumps and kinks are restarts too.

The laws' event forms: ``stick-slip`` (FS = FSJ, FD = FDJ), ``load-sensitive`` (both
raised by ΔF of Eq. 6-7 for the direction of motion), ``discontinuous`` with the
sliding-mode (Filippov) convention at rest (FS = FD = FDJ: it stays at rest while
``|Fatt| ≤ FDJ``), and ``none``. The traces are the solution on the fixed-step output
grid, so they compare row by row with a fixed-step run; ``steps`` counts the
integrator's accepted steps.
"""

import itertools
import warnings
from dataclasses import dataclass, replace

import numpy as np
from scipy.integrate import solve_ivp

from ._memory import require_memory
from .errors import ScenarioError
from .metrics import ordered, step_response
from .result import Result, trace_steps
from .scenario import MechanismScenario, Scenario
from .trim import initial_state

RTOL = 1e-10
MAX_TRANSITIONS = 100_000
#: Memory an output row of the event solution takes while its traces are made [B]:
#: the state, the mode and a row of ten Python floats.
EVENT_ROW_BYTES = 600


def _sign(x: float) -> int:
    return int(x > 0) - int(x < 0)


@dataclass(frozen=True)
class Coulomb:
    """The event form of a piecewise law: static and dynamic thresholds [N] for motion
    in direction ``d`` under load ``fr`` [N] (positive towards negative motion)."""

    FSJ: float
    FDJ: float
    eta_opp: float | None = None
    eta_aid: float | None = None

    @classmethod
    def of(cls, scenario) -> "Coulomb":
        """The event form its friction law's record gives (its thresholds' keys)."""
        law, f = scenario.blocks.friction, scenario.friction
        if law.event_thresholds is None:
            return cls(0.0, 0.0)
        static, dynamic = (getattr(f, key) for key in law.event_thresholds)
        if law.load_sensitive:
            return cls(static, dynamic, f.opposing_efficiency, f.aiding_efficiency)
        return cls(static, dynamic)

    @property
    def frictionless(self) -> bool:
        """``none``: no stick, no events; the velocity is free to cross zero."""
        return self.FSJ == 0.0 and self.FDJ == 0.0 and self.eta_opp is None

    def _increment(self, d: int, fr: float) -> float:
        if self.eta_opp is None:
            return 0.0
        if fr * d > 0:
            return (1 / self.eta_opp - 1) * abs(fr)
        return (1 - self.eta_aid) * abs(fr)

    def static(self, d: int, fr: float) -> float:
        return self.FSJ + self._increment(d, fr)

    def dynamic(self, d: int, fr: float) -> float:
        return self.FDJ + self._increment(d, fr)


@dataclass(frozen=True)
class Mode:
    """``slip``: sliding direction (0: stuck); ``stop``: the end stop the jack rests
    on (0: none); ``spool``: the spool limit it is held on (0: none); ``sides``: the side
    of each kink the state is on."""

    slip: int
    stop: int = 0
    spool: int = 0
    sides: tuple = ()


class _Plant:
    """The smooth dynamics of each mode, their events and the traces."""

    velocity_index: int
    work_index: int

    def __init__(self, scenario, law: Coulomb):
        self.scenario, self.law = scenario, law
        self.v_tolerance = 1e-12 * self.velocity_scale

    # what each plant defines
    velocity_scale: float

    def initial_state(self) -> np.ndarray:
        raise NotImplementedError

    def derivatives(self, t, y, mode: Mode) -> np.ndarray:
        raise NotImplementedError

    def relative_velocity(self, y) -> float:
        raise NotImplementedError

    def active_force(self, t, y, mode: Mode) -> float:
        raise NotImplementedError

    def load(self, t, y) -> float:
        """The load the load-sensitive law sees [N]."""
        raise NotImplementedError

    def kinks(self, mode: Mode) -> list:
        """Restart-only switching functions ``g(t, y)`` (saturations)."""
        return []

    def limit_events(self, mode: Mode) -> list:
        """Events that change ``stop`` or ``spool``: (function, direction, handler)."""
        return []

    def hold(self, y, mode: Mode) -> np.ndarray:
        """The state set exactly at rest (relative velocity exactly zero)."""
        y = y.copy()
        y[self.velocity_index] = self._rest_velocity()
        return y

    def _rest_velocity(self) -> float:
        return 0.0

    def on_stop(self, y) -> int:
        return 0

    def traces(self, t, Y, modes) -> dict:
        raise NotImplementedError

    # shared: friction modes
    def friction_force(self, t, y, mode: Mode) -> float:
        if mode.slip:
            return mode.slip * self.law.dynamic(mode.slip, self.load(t, y))
        if mode.stop and _sign(self.active_force(t, y, mode)) == mode.stop:
            return 0.0
        return self.active_force(t, y, mode)

    def settle(self, t, y, mode: Mode) -> Mode:
        """The friction mode at a state with zero relative velocity (Eq. 4 at rest)."""
        if self.law.frictionless:
            return replace(mode, slip=1)
        velocity = self.relative_velocity(y)
        if velocity != 0.0:
            return replace(mode, slip=_sign(velocity))
        stop = self.on_stop(y)
        fatt = self.active_force(t, y, replace(mode, slip=0))
        d = _sign(fatt)
        if d == 0 or (stop and d == stop) or abs(fatt) <= self.law.static(d, self.load(t, y)):
            return replace(mode, slip=0, stop=stop)
        return replace(mode, slip=d, stop=0)

    def friction_events(self, mode: Mode) -> list:
        if self.law.frictionless:
            return []
        if mode.slip:
            d = mode.slip

            def stops(t, y):
                return d * self.relative_velocity(y) + self.v_tolerance

            return [(stops, -1, "stop")]
        events = []
        for d in (1, -1):
            if mode.stop == d:
                continue

            def breaks(t, y, d=d):
                fatt = self.active_force(t, y, mode)
                return d * fatt - self.law.static(d, self.load(t, y))

            events.append((breaks, 1, "breakaway"))
        return events


class _ServoPlant(_Plant):
    """The servomechanism (docs: theory/servomechanism): state ``[XS,] XJ, V, W`` (W: friction work)."""

    def __init__(self, scenario: Scenario, law: Coulomb):
        self.first_order = scenario.blocks.spool.order == 1
        offset = 1 if self.first_order else 0
        self.xj_index, self.velocity_index, self.work_index = offset, offset + 1, offset + 2
        v, a = scenario.servovalve, scenario.actuator
        self.velocity_scale = v.flow_gain * v.spool_limit / a.piston_area
        super().__init__(scenario, law)
        self.atol = np.array(
            ([1e-12 * v.spool_limit] if self.first_order else [])
            + [1e-12 * a.stroke_limit, self.v_tolerance, 1e-12]
        )
        self.com, self.fr = scenario.command.value, scenario.load.value
        self.kink_scale = max(scenario.controller.current_limit, v.supply_pressure, v.spool_limit)

    def initial_state(self):
        start = initial_state(self.scenario)
        state = [start.xj, start.v, 0.0]
        return np.array([start.xs, *state] if self.first_order else state)

    def load(self, t, y):
        """``FR = FR_signal + KA·XJ`` [N]."""
        return self.fr(t) + self.scenario.actuator.aerodynamic_stiffness * y[self.xj_index]

    def relative_velocity(self, y):
        return y[self.velocity_index]

    def on_stop(self, y):
        xjm = self.scenario.actuator.stroke_limit
        xj = y[self.xj_index]
        return 1 if xj >= xjm else -1 if xj <= -xjm else 0

    def error(self, t, y):
        return self.com(t) - y[self.xj_index]

    def demand(self, t, y):
        """The controller's output before saturation [A]: ``GAP·Err`` (``− GDJ·DXJ``)."""
        c = self.scenario.controller
        speed = c.speed_gain * y[self.velocity_index] if self.scenario.blocks.controller.speed_loop else 0.0
        return c.proportional_gain * self.error(t, y) - speed

    def current(self, t, y):
        limit = self.scenario.controller.current_limit
        return min(max(self.demand(t, y), -limit), limit)

    def spool_target(self, t, y):
        v = self.scenario.servovalve
        return v.torque_motor_gain / v.feedback_spring * self.current(t, y)

    def spool(self, t, y):
        xsm = self.scenario.servovalve.spool_limit
        if self.first_order:
            return y[0]
        return min(max(self.spool_target(t, y), -xsm), xsm)

    def unsaturated_pressure(self, t, y):
        """``GP·(XS − AJ·DXJ/GQ)/(1 + GP·CL/GQ)`` [Pa]."""
        v, a = self.scenario.servovalve, self.scenario.actuator
        opening = self.spool(t, y) - a.piston_area * y[self.velocity_index] / v.flow_gain
        return v.pressure_gain * opening / (1 + v.pressure_gain * a.leakage_coefficient / v.flow_gain)

    def pressure(self, t, y):
        ps = self.scenario.servovalve.supply_pressure
        return min(max(self.unsaturated_pressure(t, y), -ps), ps)

    def active_force(self, t, y, mode):
        a = self.scenario.actuator
        return (
            a.piston_area * self.pressure(t, y)
            - self.load(t, y)
            - a.viscous_coefficient * y[self.velocity_index]
        )

    def derivatives(self, t, y, mode):
        dy = np.zeros_like(y)
        if self.first_order and not mode.spool:
            dy[0] = (self.spool_target(t, y) - y[0]) / self.scenario.servovalve.time_constant
        if mode.slip:
            v = y[self.velocity_index]
            ff = self.friction_force(t, y, mode)
            dy[self.xj_index] = v
            dy[self.velocity_index] = (self.active_force(t, y, mode) - ff) / self.scenario.actuator.mass
            dy[self.work_index] = ff * v
        return dy

    def kinks(self, mode):
        c, v = self.scenario.controller, self.scenario.servovalve
        kinks = []
        for bound in (c.current_limit, -c.current_limit):
            kinks.append(lambda t, y, b=bound: self.demand(t, y) - b)
        for bound in (v.supply_pressure, -v.supply_pressure):
            kinks.append(lambda t, y, b=bound: self.unsaturated_pressure(t, y) - b)
        if not self.first_order:
            for bound in (v.spool_limit, -v.spool_limit):
                kinks.append(lambda t, y, b=bound: self.spool_target(t, y) - b)
        return kinks

    def limit_events(self, mode):
        xjm, xsm = self.scenario.actuator.stroke_limit, self.scenario.servovalve.spool_limit
        events = []
        if mode.slip:
            d = mode.slip

            def reaches_stop(t, y):
                return y[self.xj_index] - d * xjm

            def lands(t, y, mode):
                y = y.copy()
                y[self.xj_index] = d * xjm
                y[self.velocity_index] = 0.0
                return y, replace(mode, slip=0, stop=d)

            events.append((reaches_stop, d, lands))
        if self.first_order:
            if mode.spool:
                s = mode.spool

                def target_returns(t, y):
                    return self.spool_target(t, y) - s * xsm

                events.append((target_returns, -s, lambda t, y, mode: (y, replace(mode, spool=0))))
            else:
                for s in (1, -1):

                    def reaches_limit(t, y, s=s):
                        return y[0] - s * xsm

                    def holds(t, y, mode, s=s):
                        y = y.copy()
                        y[0] = s * xsm
                        return y, replace(mode, spool=s)

                    events.append((reaches_limit, s, holds))
        return events

    def traces(self, t, Y, modes):
        a = self.scenario.actuator
        rows = []
        for ti, y, mode in zip(t, Y, modes):
            fatt, p12 = self.active_force(ti, y, mode), self.pressure(ti, y)
            rows.append(
                (
                    self.com(ti),
                    y[self.xj_index],
                    y[self.velocity_index],
                    self.spool(ti, y),
                    p12,
                    a.piston_area * y[self.velocity_index] + a.leakage_coefficient * p12,
                    self.current(ti, y),
                    self.load(ti, y),
                    fatt,
                    self.friction_force(ti, y, mode),
                )
            )
        names = ("com", "xj", "dxj", "xs", "p12", "qj", "cor", "fr", "fatt", "ff")
        return dict(zip(names, np.array(rows).T))


class _MechanismPlant(_Plant):
    """The friction bench: state ``x, v, W``; friction on ``v − vb``."""

    xj_index, velocity_index, work_index = 0, 1, 2
    kink_scale = 1.0

    def __init__(self, scenario: MechanismScenario, law: Coulomb):
        m = scenario.mechanism
        self.m = m
        self.velocity_scale = max(abs(m.belt_velocity), abs(m.initial_velocity), abs(m.anchor_velocity), 1e-3)
        super().__init__(scenario, law)
        position_scale = max(abs(m.initial_position), law.FSJ / max(m.stiffness, 1.0), 1e-3)
        self.atol = np.array([1e-12 * position_scale, self.v_tolerance, 1e-12])
        self.force = scenario.force.value

    def initial_state(self):
        return np.array([self.m.initial_position, self.m.initial_velocity, 0.0])

    def load(self, t, y):
        return -self.force(t)

    def relative_velocity(self, y):
        return y[1] - self.m.belt_velocity

    def _rest_velocity(self):
        return self.m.belt_velocity

    def active_force(self, t, y, mode):
        m = self.m
        velocity = y[1] if mode.slip else m.belt_velocity
        return -m.stiffness * (y[0] - m.anchor_velocity * t) - m.damping * velocity + self.force(t)

    def derivatives(self, t, y, mode):
        if not mode.slip:
            return np.array([self.m.belt_velocity, 0.0, 0.0])
        ff = self.friction_force(t, y, mode)
        return np.array(
            [y[1], (self.active_force(t, y, mode) - ff) / self.m.mass, ff * self.relative_velocity(y)]
        )

    def traces(self, t, Y, modes):
        rows = [
            (y[0], y[1], self.force(ti), self.active_force(ti, y, mode), self.friction_force(ti, y, mode))
            for ti, y, mode in zip(t, Y, modes)
        ]
        return dict(zip(("x", "v", "force", "fatt", "ff"), np.array(rows).T))


@dataclass
class _Segment:
    start: float
    end: float
    solution: object  # OdeSolution
    mode: Mode


def solve_events(scenario) -> Result:
    """The event-located solution of ``scenario`` on its output grid (see the module);
    ``ScenarioError`` where it cannot follow the scenario (too many signal edges, an
    integration that fails, a state that is not finite)."""
    end = scenario.solver.steps * scenario.solver.dt
    signals = [
        getattr(scenario, name)
        for name in ("command", "load", "force")
        if name in type(scenario).model_fields
    ]
    edges = sum(signal.breakpoint_count(end) for signal in signals)
    if edges > MAX_TRANSITIONS:
        raise ScenarioError(
            f"solver.method = 'event': the signals switch {edges:.4g} times in the run, more "
            f"than the {MAX_TRANSITIONS} restarts the event solver makes; use the fixed-step method"
        )
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():  # one line, not the solver's warnings
            warnings.simplefilter("ignore", RuntimeWarning)
            result = _solve_events(scenario)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as error:
        if isinstance(error, ScenarioError):
            raise
        raise ScenarioError(
            f"solver.method = 'event': the exact solution cannot follow this scenario "
            f"({type(error).__name__}: {' '.join(str(error).split())[:120]}); a parameter is "
            "beyond its range, or use the fixed-step method"
        ) from None
    if not all(np.all(np.isfinite(values)) for values in result.channels.values()):
        raise ScenarioError(
            "solver.method = 'event': the exact solution is not finite; a parameter is "
            "beyond its range, or use the fixed-step method"
        )
    return result


def _solve_events(scenario) -> Result:
    law = Coulomb.of(scenario)
    plant = (_MechanismPlant if isinstance(scenario, MechanismScenario) else _ServoPlant)(scenario, law)
    solver = scenario.solver
    rows = solver.steps // solver.output_every + 2
    require_memory(
        rows * EVENT_ROW_BYTES, f"the event solution's {rows} output rows", "raise solver.output_dt"
    )
    end = solver.steps * solver.dt
    signals = (
        [scenario.force] if isinstance(scenario, MechanismScenario) else [scenario.command, scenario.load]
    )
    breaks = sorted({b for s in signals for b in s.breakpoints(end) if 0 < b < end} | {end})

    t, y = 0.0, plant.initial_state()
    mode = plant.settle(t, y, Mode(slip=0, sides=(1,) * len(plant.kinks(Mode(0)))))
    if not mode.slip:
        y = plant.hold(y, mode)
    segments, error_zeros, steps = [], [], 0
    for _ in range(MAX_TRANSITIONS):
        if t >= end:
            break
        horizon = next(b for b in breaks if b > t)
        mode = replace(mode, sides=_sides(plant, t, y, mode))
        events, actions = _armed_events(plant, mode)
        if isinstance(plant, _ServoPlant):
            events.append(_event(plant.error, 0, terminal=False))
        solution = solve_ivp(
            plant.derivatives,
            (t, horizon),
            y,
            method="Radau",
            args=(mode,),
            events=events,
            dense_output=True,
            rtol=RTOL,
            atol=plant.atol,
            max_step=10 * solver.output_dt,
        )
        if solution.status < 0:
            raise ScenarioError(
                f"solver.method = 'event': the integration failed at t = {t:.6g} s "
                f"({solution.message}); the exact solution cannot follow this scenario"
            )
        steps += solution.t.size - 1
        if isinstance(plant, _ServoPlant):
            error_zeros += list(solution.t_events[-1])
        fired = [(te[0], i) for i, te in enumerate(solution.t_events[: len(actions)]) if te.size]
        if solution.status == 1 and fired:
            t_event, index = min(fired)
            y_event = solution.y_events[index][0]
            segments.append(_Segment(t, t_event, solution.sol, mode))
            t, (y, mode) = t_event, actions[index](t_event, y_event, mode)
        else:
            segments.append(_Segment(t, horizon, solution.sol, mode))
            t, y = horizon, solution.y[:, -1]
            if not mode.slip:
                y = plant.hold(y, mode)
            mode = plant.settle(t, y, mode)  # a signal jumped: a breakaway, perhaps
    else:
        raise ScenarioError(
            f"solver.method = 'event': more than {MAX_TRANSITIONS} mode changes before "
            f"t = {t:.6g} s (stick-slip faster than the integrator can locate: a "
            "Zeno-like chatter); use the fixed-step method"
        )

    return _result(scenario, plant, segments, y, mode, error_zeros, steps)


def _sides(plant: _Plant, t, y, mode: Mode) -> tuple:
    """The side of each kink the state is on; right on a kink (just crossed), the side
    the crossing recorded."""
    sides = []
    for g, known in zip(plant.kinks(mode), mode.sides):
        value = g(t, y)
        sides.append(_sign(value) if abs(value) > 1e-9 * plant.kink_scale else known)
    return tuple(sides)


def _armed_events(plant: _Plant, mode: Mode):
    """The terminal events of ``mode`` and what each does: (events, actions)."""
    events, actions = [], []

    def add(function, direction, action):
        function = _event(function, direction)
        events.append(function)
        actions.append(action)

    for function, direction, kind in plant.friction_events(mode):
        add(function, direction, lambda t, y, m, kind=kind: _friction_transition(plant, t, y, m, kind))
    for function, direction, handler in plant.limit_events(mode):

        def limit(t, y, m, handler=handler):
            y, m = handler(t, y, m)
            return y, plant.settle(t, y, m) if not m.slip else m

        add(function, direction, limit)
    for k, (function, side) in enumerate(zip(plant.kinks(mode), mode.sides)):

        def crossed(t, y, m, k=k):
            sides = list(m.sides)
            sides[k] = -sides[k]
            return y, replace(m, sides=tuple(sides))

        add(function, -side, crossed)
    return events, actions


def _event(function, direction, terminal=True):
    def event(t, y, mode):
        return function(t, y)

    event.terminal, event.direction = terminal, direction
    return event


def _friction_transition(plant: _Plant, t, y, mode: Mode, kind: str):
    """At a located stop or breakaway: the state held or released, and the next mode."""
    if kind == "stop":
        held = plant.hold(y, mode)
        return held, plant.settle(t, held, replace(mode, slip=0))
    fatt = plant.active_force(t, y, mode)
    return y, replace(mode, slip=_sign(fatt), stop=0)


def _reversals(segments) -> int:
    """The velocity reversals of the solution: sliding against the direction of the
    last sliding segment, straight on or after a rest (as the fixed-step loops count)."""
    directions = [segment.mode.slip for segment in segments if segment.mode.slip]
    return sum(1 for before, after in itertools.pairwise(directions) if before * after < 0)


def _result(scenario, plant, segments, y_end, mode_end, error_zeros, steps) -> Result:
    solver = scenario.solver
    grid = trace_steps(solver.steps, solver.output_every) * solver.dt
    states, modes = np.empty((grid.size, y_end.size)), [None] * grid.size
    for segment in segments:
        inside = np.flatnonzero((grid >= segment.start) & (grid <= segment.end))
        if inside.size:
            states[inside] = segment.solution(grid[inside]).T
            if not segment.mode.slip:  # held exactly at rest
                states[inside, plant.velocity_index] = plant._rest_velocity()
            for i in inside:
                modes[i] = segment.mode
    channels = {"t": grid, **plant.traces(grid, states, modes)}

    rest_time = None
    if not mode_end.slip:
        rest_time = 0.0
        for segment in reversed(segments):
            if segment.mode.slip:
                rest_time = float(segment.end)
                break
    metrics = {}
    if isinstance(scenario, MechanismScenario):
        metrics["final_position"] = float(y_end[0])
    else:
        metrics["final_error"] = float(scenario.command.value(grid[-1]) - y_end[plant.xj_index])
        metrics["error_sign_change_time"] = _first_sign_change(plant, segments, error_zeros)
    metrics.update(
        rest_time=rest_time,
        velocity_reversals=_reversals(segments),
        friction_work=float(y_end[plant.work_index]),
        steps=steps,
    )
    if not isinstance(scenario, MechanismScenario):
        final_command = scenario.command.value(channels["t"][-1])
        metrics.update(
            step_response(
                final_command, channels["t"], channels["xj"], channels["dxj"], scenario.command.one_move
            )
        )
    return Result(scenario=scenario, channels=channels, metrics=ordered(scenario.kind, metrics))


def _first_sign_change(plant: _ServoPlant, segments, zeros) -> float | None:
    """The first zero of the error where its sign really changes."""

    def error_at(t):
        for segment in segments:
            if segment.start <= t <= segment.end:
                return plant.error(t, segment.solution(t))
        return 0.0

    for t in sorted(zeros):
        delta = 1e-9 * max(t, 1e-6)
        if error_at(max(t - delta, 0.0)) * error_at(t + delta) < 0:
            return float(t)
    return None
