"""``simulate()``: a validated scenario in, a :class:`~ehsa.result.Result` out; and
``simulate_many()``: many runs through the batch core."""

import math
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import metrics
from ._memory import require_memory
from .coefficients import (
    actuator_coefficients,
    controller_coefficients,
    friction_arguments,
    kernel_id,
    servovalve_coefficients,
    signal_coefficients,
)
from .core import stepping as kernel
from .errors import ScenarioError, StabilityWarning, argument_error
from .result import Result, trace_steps
from .scenario import MechanismScenario, Scenario, _Scenario, load_scenario, reference_scenario
from .trim import initial_state


def simulate(scenario: Scenario | MechanismScenario | str | Path) -> Result:
    """Run ``scenario``: the reference stepping (docs: theory/stepping) of the servomechanism of [1]_
    or of the friction bench, or the event-located exact solution when
    ``solver.method = "event"`` (:mod:`ehsa.reference`).

    Parameters
    ----------
    scenario : Scenario, MechanismScenario, str or pathlib.Path
        From :func:`load_scenario`, or a preset name or TOML path to load.

    Returns
    -------
    Result
        The traces every ``solver.output_dt`` and the metrics of every step
        (:data:`ehsa.metrics.METRICS`), SI units.

    Raises
    ------
    ScenarioError
        Before running, when the run would need more memory than the machine has; when
        the state becomes non-finite (naming the step and the likely cause).

    Warns
    -----
    StabilityWarning
        When the step makes the hyperviscous law chatter.

    References
    ----------
    .. [1] P. Alimhillaj, L. Lamani, M. D. L. Dalla Vedova, "Simulation of an Aerospace
       Electrohydraulic Servomechanism, with different Coulomb Friction models",
       J. Phys.: Conf. Ser. 2716 (2024) 012052, doi:10.1088/1742-6596/2716/1/012052
    """
    scenario = _as_scenario(scenario, "simulate(scenario)")
    acting = scenario.effective()  # degradations folded in; the result keeps the original
    if scenario.solver.chosen.exact:
        from .reference import solve_events

        return finite_outputs(replace(solve_events(acting), scenario=scenario))
    _warn_if_chattering(acting)
    require_memory(*run_memory(acting))
    if isinstance(scenario, MechanismScenario):
        traces, summary = kernel.run_mechanism(**bench_arguments(scenario))
        check_finite(scenario, summary[kernel.BenchSummary.DIVERGED_STEP])
        return finite_outputs(
            Result.from_traces(
                scenario, kernel.MECHANISM_CHANNELS, traces, mechanism_metrics(scenario, summary, traces)
            )
        )
    traces, summary = kernel.call_specialised(kernel.run_steps, servo_arguments(acting))
    check_finite(scenario, summary[kernel.Summary.DIVERGED_STEP])
    return finite_outputs(
        Result.from_traces(scenario, servo_channels(scenario), traces, servo_metrics(scenario, summary))
    )


def _as_scenario(scenario, where: str) -> _Scenario:
    if isinstance(scenario, (str, Path)):
        return load_scenario(scenario)
    if not isinstance(scenario, _Scenario):
        raise TypeError(
            f"{where}: expected a Scenario from ehsa.load_scenario(), a preset name or a "
            f"TOML path, got {type(scenario).__name__}"
        )
    return scenario


# ------------------------------------------------------------------ metrics
def servo_channels(scenario: Scenario) -> tuple[str, ...]:
    """The servomechanism's traces: the chamber pressures only for a compressible fluid."""
    if scenario.blocks.fluid.compressible:
        return kernel.TRACE_CHANNELS
    return tuple(c for c in kernel.TRACE_CHANNELS if c not in ("p1", "p2"))


def servo_metrics(scenario: Scenario, summary) -> dict:
    """The metrics of a servomechanism run (:data:`ehsa.metrics.METRICS`) from the
    kernel's summary (:data:`ehsa.core.stepping.SERVO_SUMMARY`)."""
    solver = scenario.solver
    return metrics.from_summary(
        "ehsa", kernel.SERVO_SUMMARY, summary, solver.dt, solver.steps, one_move=scenario.command.one_move
    )


def mechanism_metrics(scenario: MechanismScenario, summary, traces) -> dict:
    """The metrics of a friction-bench run from the kernel's summary and traces."""
    solver = scenario.solver
    final = {"final_position": float(traces[-1, kernel.BenchTrace.X])}
    return metrics.from_summary(
        "mechanism", kernel.MECHANISM_SUMMARY, summary, solver.dt, solver.steps, final
    )


# -------------------------------------------------------- non-finite states
def check_finite(scenario: _Scenario, diverged_step: float) -> None:
    """Raise the error of a run whose state became non-finite at ``diverged_step``."""
    if diverged_step >= 0:
        raise divergence_error(scenario, int(diverged_step))


def finite_outputs(result: Result) -> Result:
    """``result``, or the error naming its first non-finite trace or metric: a state can
    stay finite while an input or an accumulated metric overflows (a command near the
    float limit, a belt at 1e308 m/s)."""
    for name, values in result.channels.items():
        if not np.all(np.isfinite(values)):
            raise ScenarioError(
                f"the run's {name} trace is not finite: an input or parameter beyond what the "
                "model can compute in double precision"
            )
    for name, value in result.metrics.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ScenarioError(
                f"the run's {name} = {value}: not finite, an input or parameter beyond what the "
                "model can compute in double precision"
            )
    return result


def divergence_error(scenario: _Scenario, step: int) -> ScenarioError:
    """What to tell about a run whose state became non-finite at ``step``: where, and
    the likely cause (the step near its limit, or the parameter farthest from the
    reference set)."""
    dt, limit = scenario.solver.dt, scenario.effective().dt_limit
    if dt > 0.5 * limit:
        cause = f"solver.dt = {dt!r} is {dt / limit:.0%} of the stability limit {limit:.4g} s"
    else:
        cause = _farthest_from_reference(scenario)
    return ScenarioError(
        f"the state became non-finite at step {step} (t = {step * dt:.6g} s): the stepping "
        f"diverged; likely cause: {cause}"
    )


def _farthest_from_reference(scenario: _Scenario) -> str:
    """The parameter most likely at the edge of its range: the one farthest (by orders
    of magnitude, at least one) from the reference set, else one set where the
    reference has none (0)."""
    reference, values = _flat(reference_scenario(scenario.kind).to_dict()), _flat(scenario.to_dict())
    ratios, unreferenced = {}, []
    for key, value in values.items():
        if key.partition(".")[0] in ("solver", "command", "load", "force"):  # inputs, not parameters
            continue
        base = reference.get(key)
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (value, base)):
            continue
        if value and base:
            ratios[key] = abs(math.log10(abs(value)) - math.log10(abs(base)))
        elif value and not base:
            unreferenced.append(key)
    if ratios and max(ratios.values()) >= 1:
        key = max(ratios, key=ratios.get)
        return f"{key} = {values[key]!r}, far from the reference {reference[key]!r}"
    if unreferenced:
        return ", ".join(f"{key} = {values[key]!r} (0 in the reference set)" for key in unreferenced)
    return "a combination of options the stepping cannot follow at this step; lower solver.dt"


def _flat(tables: dict) -> dict:
    return {f"{t}.{k}": v for t, table in tables.items() if isinstance(table, dict) for k, v in table.items()}


# ------------------------------------------------------------------ memory
def run_memory(
    scenario: _Scenario, runs: int = 1, kept_rows: int | None = None, kept_channels: int | None = None
) -> tuple[int, str, str]:
    """The bytes ``runs`` fixed-step runs of ``scenario`` would hold at once, what
    they are and the key to change: the delay lines, the traces (``kept_rows`` of
    ``kept_channels`` each; by default every output row and channel) and their copies
    in the results; the signals are evaluated step by step, so the steps themselves
    cost no memory."""
    solver = scenario.solver
    steps = solver.steps
    channels = len(kernel.TRACE_CHANNELS if scenario.servo else kernel.MECHANISM_CHANNELS)
    rows = trace_steps_count(steps, solver.output_every) if kept_rows is None else kept_rows
    kept = channels if kept_channels is None else kept_channels
    parts = {
        "solver.output_dt (a coarser trace sampling)": 8 * rows * runs * (channels + 2 * kept + 1),
    }
    if scenario.servo:
        parts["controller.delay or sensor.delay"] = 8 * (
            scenario.steps_of("controller.delay") + scenario.steps_of("sensor.delay") + 2
        )
    key = max(parts, key=parts.get)
    what = f"{'a run' if runs == 1 else f'{runs} runs'} of {steps} steps with {rows} trace rows"
    return sum(parts.values()), what, f"lower {key}"


def trace_steps_count(steps: int, stride: int) -> int:
    """How many rows :func:`~ehsa.result.trace_steps` keeps, without making them."""
    return steps // stride + 1 + (1 if steps % stride else 0)


# ------------------------------------------------------------------ many runs
def simulate_many(
    scenarios: Sequence, traces: Sequence[str] = (), every: int = 1, errors: str = "raise"
) -> list:
    """Run many scenarios, the fixed-step servomechanism runs through the batch core:
    those that share their signals (by content) and their blocks go to it together,
    many runs per compiled call, in parallel over the runs; the others (the bench, the
    event solver, sensor noise) run one by one.

    Parameters
    ----------
    scenarios : sequence of Scenario, MechanismScenario, str or pathlib.Path
        The runs, as for :func:`simulate`.
    traces : sequence of str, optional
        The traces to keep (and ``t``); none by default, only the metrics.
    every : int, optional
        Keep every ``every``-th row of each run's ``solver.output_dt`` sampling (and
        always the last step).
    errors : {"raise", "keep"}, optional
        A run that cannot be made (no trim, a state that becomes non-finite) raises
        its :class:`~ehsa.errors.ScenarioError`, or with ``"keep"`` takes its place
        in the list.

    Returns
    -------
    list of Result (or of ScenarioError, with ``errors = "keep"``)
        One per scenario, in order, with the metrics of :func:`simulate`.
    """

    from .result import TRACES

    if isinstance(scenarios, (str, Path)) or not isinstance(scenarios, Sequence):
        raise TypeError(
            "simulate_many(scenarios): expected a list of scenarios, preset names "
            f"or TOML paths, got {type(scenarios).__name__}"
        )
    if isinstance(traces, str):
        traces = [traces]
    for name in traces:
        if name not in TRACES or name == "t":
            raise ScenarioError(
                f"traces: {name!r} is not a trace (allowed: {', '.join(n for n in TRACES if n != 't')})",
                "traces",
            )
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise argument_error("every", every, "must be a whole number ≥ 1 (output rows)")
    if errors not in ("raise", "keep"):
        raise argument_error("errors", errors, "must be 'raise' or 'keep'")
    scenarios = [_as_scenario(s, "simulate_many(scenarios)") for s in scenarios]
    results: list = [None] * len(scenarios)

    def fail(index: int, error: Exception) -> None:
        if errors == "raise":
            raise error
        results[index] = error if isinstance(error, ScenarioError) else run_failure(error)

    groups: dict = {}
    for index, scenario in enumerate(scenarios):
        try:
            acting = scenario.effective()
            if not scenario.servo or not scenario.solver.chosen.stepped or acting.sensor.noise:
                results[index] = _decimated(simulate(scenario), traces, every)
                continue
            _warn_if_chattering(acting)
            blocks = block_arguments(acting)  # trims: may have no equilibrium
        except Exception as error:  # kept as the run's result with errors = "keep"
            fail(index, error)
            continue
        shared = (
            acting.solver.dt,
            acting.solver.steps,
            acting.solver.output_every,
            acting.command.content_key,
            acting.load.content_key,
            tuple(getattr(blocks, name) for name in SHARED_BLOCKS),
        )
        groups.setdefault(shared, []).append((index, acting, blocks))
    for members in groups.values():
        _run_group(scenarios, members, traces, every, results, fail)
    return results


def run_failure(error: Exception) -> ScenarioError:
    """The error a run that failed for a reason ehsa did not foresee is kept as."""
    text = " ".join(str(error).split())[:200]
    return ScenarioError(
        f"the run failed ({type(error).__name__}: {text}); a parameter is likely beyond "
        "the range the model can follow"
    )


def _run_group(scenarios, members, traces, every, results, fail) -> None:
    """One batch-core call for runs that share their signals and blocks."""
    _, acting, first = members[0]
    solver = acting.solver
    stride = min(solver.output_every * every, solver.steps) if traces else 0
    kept = [name for name in traces if name in servo_channels(acting)]
    rows = trace_steps_count(solver.steps, stride) if traces else 0
    require_memory(*run_memory(acting, len(members), rows, len(kept)))
    channels = np.array([kernel.TRACE_CHANNELS.index(name) for name in kept], dtype=np.int64)
    per_run = {
        BATCH_NAMES[name]: np.array([getattr(blocks, name) for *_, blocks in members], dtype=float)
        for name in PER_RUN_BLOCKS
    }
    summaries, kept_traces = kernel.call_specialised(
        kernel.run_batch,
        {
            **signal_arguments(acting),
            "dt": solver.dt,
            "every": stride,
            "settling_band": metrics.SETTLING_BAND,
            "channels": channels,
            **{name: value for name, value in first._asdict().items() if name not in PER_RUN_BLOCKS},
            **per_run,
        },
    )
    for k, (index, *_) in enumerate(members):
        scenario = scenarios[index]
        if summaries[k, kernel.Summary.DIVERGED_STEP] >= 0:
            fail(index, divergence_error(scenario, int(summaries[k, kernel.Summary.DIVERGED_STEP])))
            continue
        run_metrics = servo_metrics(scenario, summaries[k])
        result = (
            Result.from_traces(scenario, kept, kept_traces[k], run_metrics, stride)
            if traces
            else Result(scenario, {}, run_metrics)
        )
        try:
            results[index] = finite_outputs(result)
        except ScenarioError as error:
            fail(index, error)


def _decimated(result: Result, traces: Sequence[str], every: int) -> Result:
    """``result`` with only ``t`` and the named traces it has (none without ``traces``),
    at every ``every``-th output row and the last step."""
    solver = result.scenario.solver
    output = trace_steps(solver.steps, solver.output_every)
    rows = np.isin(output, trace_steps(solver.steps, solver.output_every * every))
    names = ["t", *traces] if traces else []
    channels = {name: result.channels[name][rows] for name in names if name in result.channels}
    return replace(result, channels=channels)


# ------------------------------------------------------- kernel arguments
class BlockArguments(NamedTuple):
    """The arguments of :func:`ehsa.core.stepping.run_steps` after the signals, the step,
    the sampling and the settling band, by name: the stepping method, each block's
    kernel id and coefficients, the digital loop, the sensor noise and the initial
    state."""

    method: int
    controller: int
    ctrl: kernel.ControllerCoeffs
    digital: kernel.DigitalCoeffs | None
    noise: kernel.SensorNoise
    spool: int
    characteristic: int
    valve: kernel.ServovalveCoeffs
    friction: int
    stop_rule: bool
    fric: kernel.FrictionCoeffs
    fluid: int
    stops: int
    jack: kernel.ActuatorCoeffs
    initial: kernel.InitialState


#: What the runs of one batch-core call share (the kernel ids and the digital loop; the
#: sensor noise is zero for all of them), and what each run has its own row of, with
#: the names :func:`ehsa.core.stepping.run_batch` takes those rows by.
SHARED_BLOCKS = (
    "method",
    "controller",
    "digital",
    "spool",
    "characteristic",
    "friction",
    "stop_rule",
    "fluid",
    "stops",
)
PER_RUN_BLOCKS = ("ctrl", "valve", "fric", "jack", "initial")
BATCH_NAMES = {"ctrl": "ctrls", "valve": "valves", "fric": "frics", "jack": "jacks", "initial": "initials"}


def kernel_call(scenario: _Scenario) -> tuple:
    """The compiled loop of ``scenario``'s kind and its keyword arguments:
    ``run(**arguments)`` steps it as :func:`simulate` does (degradations folded in)."""
    if isinstance(scenario, MechanismScenario):
        return kernel.run_mechanism, bench_arguments(scenario)
    return kernel.run_steps, servo_arguments(scenario.effective())


def servo_arguments(scenario: Scenario) -> dict:
    """The keyword arguments of :func:`ehsa.core.stepping.run_steps` for ``scenario``:
    the signals sampled on the grid, the step, the sampling and the blocks."""
    solver = scenario.solver
    return {
        **signal_arguments(scenario),
        "dt": solver.dt,
        "every": solver.output_every,
        "settling_band": metrics.SETTLING_BAND,
        **block_arguments(scenario)._asdict(),
    }


def signal_arguments(scenario: Scenario) -> dict:
    """The command, the load signal and the steps of ``scenario``, as the loops take them."""
    steps, dt = scenario.solver.steps, scenario.solver.dt
    return {
        "command": signal_coefficients(scenario.command, steps, dt),
        "load_signal": signal_coefficients(scenario.load, steps, dt),
        "steps": steps,
    }


def bench_arguments(scenario: MechanismScenario) -> dict:
    """The keyword arguments of :func:`ehsa.core.stepping.run_mechanism` for ``scenario``."""
    solver, m = scenario.solver, scenario.mechanism
    law, stop_rule, coefficients = friction_arguments(scenario)
    return {
        "force_signal": signal_coefficients(scenario.force, solver.steps, solver.dt),
        "steps": solver.steps,
        "dt": solver.dt,
        "every": solver.output_every,
        "mech": kernel.MechanismCoeffs(
            m=m.mass,
            k=m.stiffness,
            c=m.damping,
            va=m.anchor_velocity,
            vb=m.belt_velocity,
            x0=m.initial_position,
            v0=m.initial_velocity,
        ),
        "friction": law,
        "stop_rule": stop_rule,
        "fric": coefficients,
    }


def block_arguments(scenario: Scenario) -> BlockArguments:
    """Each block's kernel id (its record's) and coefficients (its family's), the
    digital loop, the sensor noise and the initial state of ``scenario``."""
    blocks = scenario.blocks
    law, stop_rule, coefficients = friction_arguments(scenario)
    return BlockArguments(
        method=getattr(kernel, scenario.solver.chosen.kernel),
        controller=kernel_id(blocks.controller),
        ctrl=controller_coefficients(scenario.controller),
        digital=digital_loop(scenario),
        noise=sensor_noise(scenario),
        spool=kernel_id(blocks.spool),
        characteristic=kernel_id(blocks.characteristic),
        valve=servovalve_coefficients(scenario.servovalve),
        friction=law,
        stop_rule=stop_rule,
        fric=coefficients,
        fluid=kernel_id(blocks.fluid),
        stops=kernel_id(blocks.stops),
        jack=actuator_coefficients(scenario.actuator),
        initial=initial_state(scenario),
    )


def digital_loop(scenario) -> kernel.DigitalCoeffs | None:
    """The sampling, delays and quantisation of the loop; None for the ideal loop."""
    digital = kernel.DigitalCoeffs(
        sample_every=max(scenario.steps_of("controller.sample_time"), 1),
        delay=scenario.steps_of("controller.delay"),
        sensor_delay=scenario.steps_of("sensor.delay"),
        quantum=scenario.sensor.quantum,
    )
    ideal = digital == (1, 0, 0, 0.0) and scenario.sensor.noise == 0
    return None if ideal else digital


def sensor_noise(scenario) -> kernel.SensorNoise:
    """The sensor's white noise [m], drawn by the loop step by step from its seed."""
    return kernel.SensorNoise(sigma=scenario.sensor.noise, seed=scenario.sensor.seed)


def chattering(scenario: _Scenario) -> str | None:
    """Why the step makes the hyperviscous law chatter, or None
    (docs: theory/stepping, the hyperviscous law)."""
    if not scenario.blocks.friction.chatters:
        return None
    limit = scenario.hyperviscous_dt_limit
    if scenario.solver.dt < limit:
        return None
    return (
        f"solver.dt = {scenario.solver.dt!r}: at or above {limit:.4g} s, the step "
        "limit with CHV added to the damping (2·MJ/(AJ²·GP/GQ + CJ + CHV) for the "
        f"servomechanism), so the hyperviscous law (friction.viscous_gain = "
        f"{scenario.friction.viscous_gain!r}) chatters; lower solver.dt or the gain"
    )


def _warn_if_chattering(scenario: _Scenario) -> None:
    why = chattering(scenario)
    if why:
        warnings.warn(why, StabilityWarning, stacklevel=3)
