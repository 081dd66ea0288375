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
from .scenario.tables import MAX_STEPS
from .simulation import _as_scenario, block_arguments, divergence_error, servo_channels, signal_arguments

_DIVERGED, _NEXT_ROW = kernel.LOOP_MEMORY.index("diverged"), kernel.LOOP_MEMORY.index("next_row")


@dataclass(frozen=True, slots=True)
class Outputs:
    """The outputs at the end of a call at ``t`` [s]: ``out["xj"]``, or ``values`` by
    channel name (SI, those of :data:`ehsa.core.stepping.TRACE_CHANNELS` the scenario
    has), and with ``traces = True`` the rows within the call (``t`` and each channel;
    every ``solver.output_dt`` and the call's last step)."""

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
        if scenario.kind != "ehsa":
            raise ScenarioError(
                f"kind = {scenario.kind!r}: the stepper steps the servomechanism ('ehsa')", "kind"
            )
        if scenario.solver.method == "event":
            raise ScenarioError(
                "solver.method = 'event': the stepper steps the fixed-step methods "
                "('fixed-step', 'trapezoidal')",
                "solver.method",
            )
        self.scenario, self._dt = scenario, scenario.solver.dt
        acting = scenario.effective()
        self._signals = signal_arguments(acting)
        for name, signal in (("command", acting.command), ("load_signal", acting.load)):
            # a step signal switching after the scenario's end still switches for the stepper
            self._signals[name] = signal_coefficients(signal, int(MAX_STEPS) - 1, self._dt)
        self._blocks = block_arguments(acting)._asdict()
        self._channels = servo_channels(scenario)
        self._columns = [kernel.TRACE_CHANNELS.index(name) for name in self._channels]
        self._column_of = dict(zip(self._channels, self._columns))
        self._held_signals: dict = {}
        self.reset()
        named = {
            **self._signals,
            **self._blocks,
            "memory": self._memory,
            "sensed": self._sensed,
            "outputs": self._outputs,
            "first": 0,
            "last": 0,
            "dt": self.dt,
            "every": scenario.solver.output_every,
            "settling_band": metrics.SETTLING_BAND,
        }
        if hasattr(kernel.advance_steps, "py_func"):
            self._loop, names = kernel.specialised(kernel.advance_steps, named)
        else:  # numba disabled: the plain function
            self._loop = kernel.advance_steps
            names = kernel.advance_steps.__code__.co_varnames[: kernel.advance_steps.__code__.co_argcount]
        self._arguments = [named[name] for name in names]
        self._command, self._load = names.index("command"), names.index("load_signal")
        self._first, self._last, self._every = names.index("first"), names.index("last"), names.index("every")
        self._memory_at, self._sensed_at = names.index("memory"), names.index("sensed")
        self._outputs_at = names.index("outputs")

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
        blocks = self._blocks
        self._memory, self._sensed, self._outputs = kernel.loop_memory(
            self._signals["command"],
            self._signals["steps"],
            self.dt,
            blocks["method"],
            blocks["digital"],
            blocks["initial"],
        )
        self._step = 0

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
        memory = np.array([state[name] for name in kernel.LOOP_MEMORY], dtype=float)
        sensed, outputs = (np.array(state[name], dtype=float) for name in ("sensed", "outputs"))
        if sensed.shape != self._sensed.shape or outputs.shape != self._outputs.shape:
            raise argument_error("state", "ring buffers", "must have the sizes this scenario's delays give")
        if not (np.all(np.isfinite(memory)) and np.all(np.isfinite(sensed)) and np.all(np.isfinite(outputs))):
            raise argument_error("state", "non-finite values", "must be finite")
        step = state["step"]
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
            raise argument_error("state['step']", step, "must be a whole number ≥ 0")
        for name, limit in self._index_limits(sensed.size, outputs.size).items():
            value = state[name]
            if not (float(value).is_integer() and 0 <= value < limit):
                allowed = f"must be a whole number from 0 to {limit - 1}"
                raise argument_error(f"state[{name!r}]", value, allowed)
        if state["mode"] not in (-1, 0, 1):
            raise argument_error("state['mode']", state["mode"], "must be -1, 0 or 1")
        self._memory, self._sensed, self._outputs, self._step = memory, sensed, outputs, int(step)

    def _index_limits(self, sensed: int, outputs: int) -> dict:
        """The memory's indices into the ring buffers and the tables, and their bounds."""
        command, load = self._signals["command"], self._signals["load_signal"]
        return {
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
        if self._memory[_DIVERGED] >= 0:
            raise ScenarioError(
                f"the run diverged at step {int(self._memory[_DIVERGED])}: reset() or set a state before "
                "advancing again"
            )
        first, last = self._step, self._target_step(until)
        if traces:
            rows = (last - first) // self.scenario.solver.output_every + 2
            require_memory(
                8 * rows * len(kernel.TRACE_CHANNELS),
                f"a call of {last - first} steps",
                "advance in shorter calls",
            )
        arguments = self._arguments
        arguments[self._command] = self._held(com, "com", self._signals["command"])
        arguments[self._load] = self._held(fr, "fr", self._signals["load_signal"])
        arguments[self._first], arguments[self._last] = first, last
        every = self.scenario.solver.output_every
        arguments[self._every] = every if traces else max(last - first, 1)  # no rows kept: two at most
        arguments[self._memory_at] = self._memory
        arguments[self._sensed_at], arguments[self._outputs_at] = self._sensed, self._outputs
        rows = self._loop(*arguments)
        diverged = self._memory[_DIVERGED]
        if diverged >= 0:
            raise divergence_error(self.scenario, int(diverged))
        if not traces:  # back on the output grid: the first row at or after last, not yet kept
            self._memory[_NEXT_ROW] = -(-last // every) * every
        self._step = last
        kept = None
        if traces:
            steps = _row_steps(first, last, self.scenario.solver.output_every)
            columns = zip(self._channels, self._columns)
            kept = {"t": steps * self.dt, **{name: rows[:, column].copy() for name, column in columns}}
        return Outputs(last * self.dt, rows[-1].tolist(), self._column_of, kept)

    def _target_step(self, until) -> int:
        if isinstance(until, bool) or not isinstance(until, (int, float, np.floating, np.integer)):
            raise argument_error("until", until, "must be a time in seconds")
        until = float(until)
        if not math.isfinite(until):
            raise argument_error("until", until, "must be finite")
        if not abs(until / self.dt) < MAX_STEPS:
            raise argument_error("until", until, f"must be under {MAX_STEPS:.4g} steps of solver.dt")
        steps = round(until / self.dt)
        if not math.isclose(steps * self.dt, until, rel_tol=1e-9, abs_tol=1e-9 * self.dt):
            raise argument_error("until", until, f"must be a whole multiple of solver.dt = {self.dt!r}")
        if steps < self._step:
            raise argument_error("until", until, f"must not be before the stepper's t = {self.t!r} s")
        if steps >= MAX_STEPS:
            raise argument_error(
                "until", until, f"must be fewer than {MAX_STEPS:.4g} steps of solver.dt from 0"
            )
        return steps

    def _held(self, value, name: str, own):
        if value is None:
            return own
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise argument_error(name, value, "must be one number (held over the call)")
        if not math.isfinite(float(value)):
            raise argument_error(name, value, "must be finite")
        held = self._held_signals.get(name)
        if held is None or held.offset != value:  # the last call's, where it held the same value
            value = float(value)
            held = own._replace(kind=kernel.SIGNAL_STEP, offset=value, amplitude=value, switch_step=0)
            self._held_signals[name] = held
        return held


def _row_steps(first: int, last: int, every: int) -> np.ndarray:
    """The steps :func:`ehsa.core.stepping.advance_steps` keeps rows of in a call."""
    below = first + (-first) % every
    steps = np.arange(below, last + 1, every)
    return steps if steps.size and steps[-1] == last else np.append(steps, last)
