"""The compiled loop as a resumable stepper, for a caller that closes a loop around the
actuator (a flight-control law, a co-simulation master, an FMU).

``Stepper(scenario).advance(until, com=…, fr=…)`` runs the servomechanism from where it
stands to ``until`` [s], the inputs given held over the call (zero-order hold) or taken
from the scenario's own signals, and returns the outputs at ``until``. It holds the
whole memory of the loop between calls (:data:`ehsa.core.stepping.LOOP_MEMORY`: the
states, the controller's and sensor's memories, the friction state, the table cursors,
the metrics' accumulators), so that a run cut into calls steps exactly as
:func:`ehsa.simulate` does, bit for bit.
"""

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import metrics
from ._memory import require_memory
from .coefficients import signal_coefficients
from .core import stepping as kernel
from .errors import ScenarioError, argument_error
from .scenario import Scenario, load_scenario
from .scenario.tables import MAX_STEPS, STEPPED_METHODS
from .simulation import _as_scenario, block_arguments, divergence_error, servo_channels, signal_arguments


@dataclass(slots=True)
class Outputs:
    """The outputs at the end of a call at ``t`` [s]: ``out["xj"]``, or ``values`` by
    channel name (SI, those of :data:`ehsa.core.stepping.TRACE_CHANNELS` the scenario
    has), and with ``traces = True`` the rows within the call (``t`` and each channel;
    every ``solver.output_dt`` and the call's last step). A plain record (not frozen, to
    keep a call cheap): the stepper keeps no reference to it."""

    t: float
    row: list  # the kernel's trace row at t, every channel
    columns: dict  # the scenario's channels and their columns in the row
    traces: dict | None = None

    def __getitem__(self, name: str) -> float:
        return self.row[self.columns[name]]

    @property
    def values(self) -> dict:
        return {name: self.row[column] for name, column in self.columns.items()}


class Stepper:
    """A servomechanism scenario stepped call by call (fixed-step or trapezoidal).

    Parameters
    ----------
    scenario : Scenario, str or pathlib.Path
        From :func:`ehsa.load_scenario`, or a preset name or TOML path; its
        ``solver.dt`` is the step, its signals the inputs not given to a call.
    overrides : dict, optional
        Dotted-key overrides, as for :func:`ehsa.load_scenario`.
    """

    def __init__(self, scenario: Scenario | str | Path, overrides: dict | None = None):
        if isinstance(scenario, (str, Path)):
            scenario = load_scenario(scenario, overrides)
        else:
            scenario = _as_scenario(scenario, "Stepper(scenario)")
            if overrides:
                scenario = scenario.updated(overrides)
        if not scenario.servo:
            raise ScenarioError(
                f"kind = {scenario.kind!r}: the stepper steps the servomechanism ('ehsa')", "kind"
            )
        if not scenario.solver.chosen.stepped:
            raise ScenarioError(
                f"solver.method = {scenario.solver.method!r}: the stepper steps the fixed-step "
                f"methods ({', '.join(map(repr, STEPPED_METHODS))})",
                "solver.method",
            )
        self.scenario, self._dt = scenario, scenario.solver.dt
        acting = scenario.effective()
        self._signals = signal_arguments(acting)
        for name, signal in (("command", acting.command), ("load_signal", acting.load)):
            # a step signal switching after the scenario's end still switches for the stepper
            self._signals[name] = signal_coefficients(signal, int(MAX_STEPS) - 1, self._dt)
        self._blocks = blocks = block_arguments(acting)._asdict()
        self._channels = servo_channels(scenario)
        self._columns = [kernel.TRACE_CHANNELS.index(name) for name in self._channels]
        self._column_of = dict(zip(self._channels, self._columns))
        self._every = scenario.solver.output_every
        constants = kernel.stepper_constants(
            self._signals["command"],
            self._signals["load_signal"],
            blocks["ctrl"],
            blocks["valve"],
            blocks["fric"],
            blocks["jack"],
            self._dt,
            metrics.SETTLING_BAND,
            self._every,
            MAX_STEPS,
        )
        memory, sensed, outputs = self._initial_memory()
        self._workspace = kernel.stepper_workspace(memory, sensed, outputs, constants)
        # views of the workspace, which the core lays out; a call's last row, without traces
        parts = kernel.workspace_parts(self._workspace, sensed.size, outputs.size)
        self._memory, self._sensed, self._outputs, last_row = parts[:4]
        self._last_values = last_row[0]
        self._step = 0
        entry = kernel.stepper_entry(*(blocks[name] for name in kernel.LITERAL_ARGUMENTS))
        fixed = (self._workspace, blocks["digital"], blocks["noise"])
        keeping = without = entry  # the compiled forms of a call with traces and without
        if hasattr(entry, "py_func"):
            names = ("workspace", "digital", "noise", "traces", "first", "until", "com", "fr")
            rows = np.empty((1, len(kernel.TRACE_CHANNELS)))
            keeping, _ = kernel.specialised(entry, dict(zip(names, (*fixed, rows, 0, 0.0, 0.0, 0.0))))
            without, _ = kernel.specialised(entry, dict(zip(names, (*fixed, None, 0, 0.0, 0.0, 0.0))))
        # each with what stays the same bound: (traces, first, until, com, fr) and (first, until, com, fr)
        self._call = functools.partial(keeping, *fixed)
        self._call_without_traces = functools.partial(without, *fixed, None)

    def __reduce__(self):
        """A copy (``copy``, ``deepcopy``, ``pickle``) is a new stepper of the same
        scenario set to this one's state: the compiled call is bound to its own memory."""
        return _restored, (self.scenario, self.state)

    # ------------------------------------------------------------------ state
    @property
    def dt(self) -> float:
        """The step [s]."""
        return self._dt

    @property
    def step(self) -> int:
        """The step the stepper stands at."""
        return self._step

    @property
    def t(self) -> float:
        """The time it stands at [s], ``step·dt``."""
        return self._step * self.dt

    def reset(self) -> None:
        """Back to the scenario's initial state at t = 0."""
        self._hold(*self._initial_memory(), step=0)

    def _initial_memory(self):
        blocks = self._blocks
        return kernel.loop_memory(
            self._signals["command"],
            self._signals["steps"],
            self.dt,
            blocks["method"],
            blocks["digital"],
            blocks["initial"],
        )

    def _hold(self, memory, sensed, outputs, step: int) -> None:
        """Write the loop's memory and ring buffers into the workspace, in place: the
        bound compiled call keeps it."""
        self._memory[:], self._sensed[:], self._outputs[:] = memory, sensed, outputs
        self._step = step

    @property
    def state(self) -> dict:
        """The whole memory, by name (:data:`ehsa.core.stepping.LOOP_MEMORY`, the ring
        buffers ``sensed`` and ``outputs``, and ``step``): a copy, to set back later."""
        state = dict(zip(kernel.LOOP_MEMORY, self._memory.tolist()))
        return {**state, "sensed": self._sensed.copy(), "outputs": self._outputs.copy(), "step": self._step}

    @state.setter
    def state(self, state: dict) -> None:
        names = {*kernel.LOOP_MEMORY, "sensed", "outputs", "step"}
        if not isinstance(state, dict):
            kind = type(state).__name__
            raise ScenarioError(f"state = {kind}: must be a dict as Stepper.state gives", "state")
        if set(state) != names:
            missing, unknown = sorted(names - set(state)), sorted(set(state) - names)
            listed = "; ".join(
                f"{what} {', '.join(keys[:4])}{', …' if len(keys) > 4 else ''}"
                for what, keys in (("missing", missing), ("unknown", unknown))
                if keys
            )
            raise ScenarioError(f"state: {listed}: must be a dict as Stepper.state gives", "state")
        for name in kernel.LOOP_MEMORY:
            value = state[name]
            if not _is_finite_real(value):
                raise argument_error(f"state[{name!r}]", value, "must be a finite number")
        for name, (limit, allowed) in self._position_limits().items():
            if not abs(state[name]) <= limit:
                raise argument_error(f"state[{name!r}]", state[name], allowed)
        memory = np.array([float(state[name]) for name in kernel.LOOP_MEMORY])
        sizes = {"sensed": self._sensed.size, "outputs": self._outputs.size}
        rings = {}
        for name, size in sizes.items():
            ring = np.asarray(state[name])
            if ring.shape != (size,) or ring.dtype.kind not in "iuf" or not np.all(np.isfinite(ring)):
                allowed = f"must be {size} finite numbers (this scenario's delays)"
                raise argument_error(f"state[{name!r}]", state[name], allowed)
            rings[name] = ring.astype(float)
        step = state["step"]
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or not 0 <= step < MAX_STEPS:
            raise argument_error(
                "state['step']", step, f"must be a whole number from 0 to under {MAX_STEPS:.4g}"
            )
        step = int(step)
        for name, limit in self._index_limits(sizes["sensed"], sizes["outputs"]).items():
            value = state[name]
            if not (float(value).is_integer() and 0 <= value < limit):
                allowed = f"must be a whole number from 0 to {limit - 1}"
                raise argument_error(f"state[{name!r}]", value, allowed)
        if state["mode"] not in (-1, 0, 1):
            raise argument_error("state['mode']", state["mode"], "must be -1, 0 or 1")
        next_row = -(-step // self._every) * self._every  # what every call leaves
        if state["next_row"] != next_row:
            allowed = f"must be {next_row}, the first trace row at or after step {step} (solver.output_dt)"
            raise argument_error("state['next_row']", state["next_row"], allowed)
        diverged = state["diverged"]
        if not (diverged == -1 or (float(diverged).is_integer() and 0 <= diverged < MAX_STEPS)):
            raise argument_error("state['diverged']", diverged, "must be -1 (no divergence) or a step")
        sensed, outputs = rings["sensed"], rings["outputs"]
        self._hold(memory, sensed, outputs, step)

    def _position_limits(self) -> dict:
        """The jack's and the spool's positions ``|XJ|``, ``|XS|`` [m] as the scenario
        bounds them at t = 0 (``actuator.initial_position``,
        ``servovalve.initial_position``), and what is allowed: the spool within its
        stops, the jack within its stroke, or pressed into elastic end stops (which the
        loop lets it do, by micrometres) by less than a stroke more."""
        jack, valve = self.scenario.actuator, self.scenario.servovalve
        if self.scenario.blocks.stops.elastic:
            reach = 2 * jack.stroke_limit
            position = (
                reach,
                f"must lie within ±2·actuator.stroke_limit = {reach!r} (pressed into an elastic stop)",
            )
        else:
            position = (jack.stroke_limit, f"must lie within ±actuator.stroke_limit = {jack.stroke_limit!r}")
        spool = (valve.spool_limit, f"must lie within ±servovalve.spool_limit = {valve.spool_limit!r}")
        return {"xj": position, "xs": spool}

    def _index_limits(self, sensed: int, outputs: int) -> dict:
        """The memory's counters and indices (the controller's countdown to its next
        sample, the ring buffers' slots, the tables' cursors) and their bounds."""
        command, load = self._signals["command"], self._signals["load_signal"]
        digital = self._blocks["digital"]
        return {
            "countdown": 1 if digital is None else digital.sample_every,
            "sensor_slot": sensed,
            "output_slot": outputs,
            "command_cursor": max(command.times.size, 1),
            "command_before": max(command.times.size, 1),
            "load_cursor": max(load.times.size, 1),
            "load_before": max(load.times.size, 1),
        }

    # ------------------------------------------------------------------ stepping
    def advance(
        self, until: float, com: float | None = None, fr: float | None = None, traces: bool = False
    ) -> Outputs:
        """Step to ``until`` [s] (a whole number of steps from t = 0, not before
        :attr:`t`), with the command ``com`` [m] and the load ``fr`` [N] held over the
        call where given, the scenario's signals where not; return the outputs at
        ``until`` (and the traces within the call with ``traces = True``)."""
        seconds = until if type(until) is float else _seconds(until)
        com = math.nan if com is None else _input(com, "com")  # NaN: the scenario's own signal
        fr = math.nan if fr is None else _input(fr, "fr")
        if traces:
            return self._advance_keeping_traces(until, seconds, com, fr)
        step = self._call_without_traces(self._step, seconds, com, fr)  # the compiled call checks it
        if step < 0:
            raise self._refusal(step, until, seconds)
        self._step = step
        return Outputs(step * self._dt, self._last_values.tolist(), self._column_of)

    def _advance_keeping_traces(self, until, seconds: float, com: float, fr: float) -> Outputs:
        if self._memory[kernel.Memory.DIVERGED] >= 0:
            raise self._refusal(kernel.HAD_DIVERGED, until, seconds)
        first, last = self._step, kernel.grid_step(seconds, self._dt, self._step, MAX_STEPS)
        if last < 0:
            raise self._refusal(kernel.OFF_GRID, until, seconds)
        steps = _row_steps(int(self._memory[kernel.Memory.NEXT_ROW]), first, last, self._every)
        n_channels = len(kernel.TRACE_CHANNELS)
        require_memory(
            8 * steps.size * n_channels, f"a call of {last - first} steps", "advance in shorter calls"
        )
        rows = np.empty((steps.size, n_channels))
        step = self._call(rows, first, seconds, com, fr)
        if step < 0:
            raise self._refusal(step, until, seconds)
        self._step = step
        kept = {
            "t": steps * self._dt,
            **{name: rows[:, column].copy() for name, column in zip(self._channels, self._columns)},
        }
        return Outputs(step * self._dt, rows[-1].tolist(), self._column_of, kept)

    def _refusal(self, code: int, until, seconds: float) -> ScenarioError:
        """Why the compiled call refused (``code``, :data:`ehsa.core.stepping.OFF_GRID`
        and the divergences) to step to ``until`` (``seconds`` [s])."""
        diverged = int(self._memory[kernel.Memory.DIVERGED])
        if code == kernel.HAD_DIVERGED:
            return ScenarioError(
                f"the run diverged at step {diverged}: reset() or set a state before advancing again"
            )
        if code == kernel.DIVERGES:
            return divergence_error(self.scenario, diverged)
        if not math.isfinite(seconds):
            return argument_error("until", until, "must be finite")
        if not abs(seconds / self._dt) < MAX_STEPS or round(seconds / self._dt) >= MAX_STEPS:
            return argument_error("until", until, f"must be under {MAX_STEPS:.4g} steps of solver.dt")
        if seconds < 0.0 or round(seconds / self._dt) < self._step:
            return argument_error("until", until, f"must not be before the stepper's t = {self.t!r} s")
        return argument_error("until", until, f"must be a whole multiple of solver.dt = {self._dt!r}")


def _is_real(value) -> bool:
    """Whether ``value`` is a real number (Python's or numpy's, not a bool)."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(
        value, (int, float, np.floating, np.integer)
    )


def _seconds(until) -> float:
    """A time [s] given as an int, a float or a numpy number, as a float."""
    if not _is_real(until):
        raise argument_error("until", until, "must be a time in seconds")
    try:
        return float(until)
    except OverflowError:
        raise argument_error("until", until, f"must be under {MAX_STEPS:.4g} steps of solver.dt") from None


def _is_finite_real(value) -> bool:
    """Whether ``value`` is a real number that is finite as a float."""
    try:
        return _is_real(value) and math.isfinite(float(value))
    except OverflowError:
        return False


def _input(value, name: str) -> float:
    """An input held over a call (``com``, ``fr``), checked."""
    if not _is_real(value):
        raise argument_error(name, value, "must be one number (held over the call)")
    if not _is_finite_real(value):
        raise argument_error(name, value, "must be finite")
    return float(value)


def _row_steps(next_row: int, first: int, last: int, every: int) -> np.ndarray:
    """The steps :func:`ehsa.core.stepping.advance_steps` keeps rows of in a call of
    the steps ``first … last`` (:func:`ehsa.core.stepping.call_rows` of them)."""
    steps = np.arange(max(next_row, first), last + 1, every)
    return steps if steps.size and steps[-1] == last else np.append(steps, last)


def _restored(scenario: Scenario, state: dict) -> "Stepper":
    stepper = Stepper(scenario)
    stepper.state = state
    return stepper
