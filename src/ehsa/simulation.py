"""``simulate()``: a validated scenario in, a :class:`~ehsa.result.Result` out; and
``simulate_many()``: many runs through the batch core."""

import math
import operator
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ._memory import require_memory
from .blocks import CONTROLLERS, END_STOPS, FLUIDS, FRICTION_LAWS, SPOOL_DYNAMICS, VALVE_CHARACTERISTICS
from .core import stepping as kernel
from .errors import ScenarioError, StabilityWarning, argument_error
from .result import Result, trace_steps
from .scenario import MechanismScenario, Scenario, _Scenario, load_scenario, reference_scenario
from .trim import initial_state


def simulate(scenario: Scenario | MechanismScenario | str | Path) -> Result:
    """Run ``scenario``: the reference stepping (SPEC §4), or the event-located exact
    solution when ``solver.method = "event"`` (:mod:`ehsa.reference`).

    ``scenario`` comes from :func:`load_scenario`, or is a preset name or TOML path to
    load. Warns with :class:`~ehsa.errors.StabilityWarning` when the step makes the
    hyperviscous law chatter. Raises :class:`~ehsa.errors.ScenarioError` before
    running when the run would need more memory than the machine has, and when its
    state becomes non-finite (naming the step and the likely cause).
    """
    scenario = _as_scenario(scenario, "simulate(scenario)")
    acting = scenario.effective()  # degradations folded in; the result keeps the original
    if scenario.solver.method == "event":
        from .reference import solve_events

        return replace(solve_events(acting), scenario=scenario)
    _warn_if_chattering(acting)
    require_memory(*run_memory(acting))
    if isinstance(scenario, MechanismScenario):
        traces, summary = kernel.run_mechanism(*kernel_arguments(scenario))
        check_finite(scenario, summary[kernel.MECHANISM_SUMMARY.index("diverged_step")])
        return Result.from_traces(scenario, kernel.MECHANISM_CHANNELS, traces,
                                  mechanism_metrics(scenario, summary, traces))
    traces, summary = kernel.run_steps(*kernel_arguments(acting))
    check_finite(scenario, summary[kernel.SERVO_SUMMARY.index("diverged_step")])
    return Result.from_traces(scenario, servo_channels(scenario), traces,
                              servo_metrics(scenario, summary))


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
    if scenario.actuator.fluid == "compressible":
        return kernel.TRACE_CHANNELS
    return tuple(c for c in kernel.TRACE_CHANNELS if c not in ("p1", "p2"))


def servo_metrics(scenario: Scenario, summary) -> dict:
    """The metrics of a servomechanism run (:data:`ehsa.result.METRICS`) from the
    kernel's summary (:data:`ehsa.core.stepping.SERVO_SUMMARY`): step indices to times."""
    dt = scenario.solver.dt
    s = dict(zip(kernel.SERVO_SUMMARY, (float(x) for x in summary)))

    def time_of(step: float) -> float | None:
        return int(step) * dt if step >= 0 else None

    response = s["rise_start_step"] >= 0  # the jack had a way to go
    rise = (s["rise_end_step"] - s["rise_start_step"]) * dt if response and s["rise_end_step"] >= 0 else None
    settled = s["settling_step"] <= scenario.solver.steps
    return {
        "final_error": s["final_error"],
        "error_sign_change_time": time_of(s["sign_change_step"]),
        "rest_time": time_of(s["rest_step"]),
        "velocity_reversals": int(s["reversals"]),
        "friction_work": s["friction_work"],
        "rise_time": rise,
        "overshoot": s["overshoot"] if response else None,
        "settling_time": time_of(s["settling_step"]) if response and settled else None,
        "peak_velocity": s["peak_velocity"],
        "steps": scenario.solver.steps,
    }


def mechanism_metrics(scenario: MechanismScenario, summary, traces) -> dict:
    """The metrics of a friction-bench run from the kernel's summary and traces."""
    s = dict(zip(kernel.MECHANISM_SUMMARY, (float(x) for x in summary)))
    return {
        "final_position": float(traces[-1, kernel.MECHANISM_CHANNELS.index("x")]),
        "rest_time": int(s["rest_step"]) * scenario.solver.dt if s["rest_step"] >= 0 else None,
        "velocity_reversals": int(s["reversals"]),
        "friction_work": s["friction_work"],
        "steps": scenario.solver.steps,
    }


# -------------------------------------------------------- non-finite states
def check_finite(scenario: _Scenario, diverged_step: float) -> None:
    """Raise the error of a run whose state became non-finite at ``diverged_step``."""
    if diverged_step >= 0:
        raise divergence_error(scenario, int(diverged_step))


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
            ratios[key] = abs(math.log10(abs(value) / abs(base)))
        elif value and not base:
            unreferenced.append(key)
    if ratios and max(ratios.values()) >= 1:
        key = max(ratios, key=ratios.get)
        return f"{key} = {values[key]!r}, far from the reference {reference[key]!r}"
    if unreferenced:
        return ", ".join(f"{key} = {values[key]!r} (0 in the reference set)" for key in unreferenced)
    return "a combination of options the stepping cannot follow at this step; lower solver.dt"


def _flat(tables: dict) -> dict:
    return {f"{t}.{k}": v for t, table in tables.items() if isinstance(table, dict)
            for k, v in table.items()}


# ------------------------------------------------------------------ memory
def run_memory(scenario: _Scenario, runs: int = 1, kept_rows: int | None = None,
               kept_channels: int | None = None) -> tuple[int, str, str]:
    """The bytes ``runs`` fixed-step runs of ``scenario`` would hold at once, what
    they are and the key to change: the per-step inputs and delay lines, the traces
    (``kept_rows`` of ``kept_channels`` each; by default every output row and channel)
    and their copies in the results."""
    solver = scenario.solver
    steps = solver.steps
    channels = len(kernel.TRACE_CHANNELS if scenario.kind == "ehsa" else kernel.MECHANISM_CHANNELS)
    rows = trace_steps_count(steps, solver.output_every) if kept_rows is None else kept_rows
    kept = channels if kept_channels is None else kept_channels
    parts = {
        "solver.duration (or a coarser solver.dt)": 8 * (steps + 1) * (2 if scenario.kind == "ehsa" else 1),
        "solver.output_dt (a coarser trace sampling)": 8 * rows * runs * (channels + 2 * kept + 1),
    }
    if scenario.kind == "ehsa":
        parts["sensor.noise (noise needs one draw a step)"] = 8 * (steps + 1) if scenario.sensor.noise else 0
        parts["controller.delay or sensor.delay"] = 8 * (scenario.steps_of("controller.delay")
                                                         + scenario.steps_of("sensor.delay") + 2)
    key = max(parts, key=parts.get)
    what = f"{'a run' if runs == 1 else f'{runs} runs'} of {steps} steps with {rows} trace rows"
    return sum(parts.values()), what, f"lower {key}"


def trace_steps_count(steps: int, stride: int) -> int:
    """How many rows :func:`~ehsa.result.trace_steps` keeps, without making them."""
    return steps // stride + 1 + (1 if steps % stride else 0)


# ------------------------------------------------------------------ many runs
def simulate_many(scenarios: Sequence, traces: Sequence[str] = (), every: int = 1,
                  errors: str = "raise") -> list:
    """Run many scenarios; one :class:`~ehsa.result.Result` each, with the metrics of
    :func:`simulate` and only the traces named in ``traces`` that the run's kind has (and
    ``t``; none without ``traces``), at every ``every``-th row of its
    ``solver.output_dt`` sampling and always the last step.

    ``scenarios`` holds scenarios, preset names or TOML paths. A run that cannot be made
    (no trim, a state that becomes non-finite) raises its
    :class:`~ehsa.errors.ScenarioError`, or with ``errors = "keep"`` takes its place in
    the list. Servomechanism runs at a fixed step that share their signals (by
    content) and their blocks go to the batch core, many runs per compiled call, in
    parallel over the runs; the others (the bench, the event solver, sensor noise) run
    one by one.
    """
    from .result import TRACES

    if isinstance(scenarios, (str, Path)) or not isinstance(scenarios, Sequence):
        raise TypeError("simulate_many(scenarios): expected a list of scenarios, preset names "
                        f"or TOML paths, got {type(scenarios).__name__}")
    if isinstance(traces, str):
        traces = [traces]
    for name in traces:
        if name not in TRACES or name == "t":
            raise ScenarioError(f"traces: {name!r} is not a trace (allowed: "
                                f"{', '.join(n for n in TRACES if n != 't')})", "traces")
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise argument_error("every", every, "must be a whole number ≥ 1 (output rows)")
    if errors not in ("raise", "keep"):
        raise argument_error("errors", errors, "must be 'raise' or 'keep'")
    scenarios = [_as_scenario(s, "simulate_many(scenarios)") for s in scenarios]
    results: list = [None] * len(scenarios)

    def fail(index: int, error: ScenarioError) -> None:
        if errors == "raise":
            raise error
        results[index] = error

    groups: dict = {}
    for index, scenario in enumerate(scenarios):
        acting = scenario.effective()
        if scenario.kind != "ehsa" or scenario.solver.method != "fixed-step" or acting.sensor.noise:
            try:
                results[index] = _decimated(simulate(scenario), traces, every)
            except ScenarioError as error:
                fail(index, error)
            continue
        _warn_if_chattering(acting)
        try:
            blocks = servo_blocks(acting)
        except ScenarioError as error:  # no trim, say
            fail(index, error)
            continue
        shared = (acting.solver.dt, acting.solver.steps, acting.solver.output_every,
                  acting.command.content_key, acting.load.content_key, _shared_blocks(blocks))
        groups.setdefault(shared, []).append((index, acting, blocks))
    for members in groups.values():
        _run_group(scenarios, members, traces, every, results, fail)
    return results


def _run_group(scenarios, members, traces, every, results, fail) -> None:
    """One batch-core call for runs that share their signals and blocks."""
    _, acting, first = members[0]
    solver = acting.solver
    stride = min(solver.output_every * every, solver.steps) if traces else 0
    kept = [name for name in traces if name in servo_channels(acting)]
    rows = trace_steps_count(solver.steps, stride) if traces else 0
    require_memory(*run_memory(acting, len(members), rows, len(kept)))
    channels = np.array([kernel.TRACE_CHANNELS.index(name) for name in kept], dtype=np.int64)
    per_run = {j: np.array([blocks[j] for *_, blocks in members], dtype=float)
               for j in _PER_RUN_BLOCKS}
    arguments = [per_run[j] if j in per_run else first[j] for j in range(len(first))]
    summaries, kept_traces = kernel.run_batch(
        acting.command.sample(solver.steps, solver.dt), acting.load.sample(solver.steps, solver.dt),
        solver.dt, stride, channels, *arguments)
    diverged = kernel.SERVO_SUMMARY.index("diverged_step")
    for k, (index, *_) in enumerate(members):
        scenario = scenarios[index]
        if summaries[k, diverged] >= 0:
            fail(index, divergence_error(scenario, int(summaries[k, diverged])))
            continue
        metrics = servo_metrics(scenario, summaries[k])
        results[index] = (Result.from_traces(scenario, kept, kept_traces[k], metrics, stride)
                          if traces else Result(scenario, {}, metrics))


def _decimated(result: Result, traces: Sequence[str], every: int) -> Result:
    """``result`` with only ``t`` and the named traces it has (none without ``traces``),
    at every ``every``-th output row and the last step."""
    solver = result.scenario.solver
    output = trace_steps(solver.steps, solver.output_every)
    rows = np.isin(output, trace_steps(solver.steps, solver.output_every * every))
    names = ["t", *traces] if traces else []
    channels = {name: result.channels[name][rows] for name in names if name in result.channels}
    return replace(result, channels=channels)


#: Positions in :func:`servo_blocks` of what a batch's runs share (the kernel ids and
#: the digital loop; the sensor noise, 3, is empty for all of them) and of the
#: coefficient tuples each run has its own row of.
_shared_blocks = operator.itemgetter(0, 2, 4, 5, 7, 8, 10, 11)
_PER_RUN_BLOCKS = (1, 6, 9, 12, 13)


# ------------------------------------------------------- kernel arguments
def friction_arguments(scenario: _Scenario) -> tuple[int, bool, kernel.FrictionCoeffs]:
    """The friction law's kernel id, its stop-on-reversal flag and its coefficients."""
    f = scenario.friction
    law = FRICTION_LAWS[f.model]
    coeffs = kernel.FrictionCoeffs(
        FSJ=f.static_force,
        FDJ=f.dynamic_force,
        CHV=f.viscous_gain,
        eta_opp=f.opposing_efficiency,
        eta_aid=f.aiding_efficiency,
        DV=f.velocity_band(scenario.solver.dt, scenario.moving_mass),
        VS=f.stribeck_velocity,
        sigma0=f.sigma0,
        sigma1=f.sigma1,
        alpha=f.dahl_exponent,
    )
    return law.kernel_id, law.stops_on_reversal, coeffs


def kernel_arguments(scenario: _Scenario) -> tuple:
    """The arguments of :func:`ehsa.core.stepping.run_steps` (servomechanism) or
    :func:`~ehsa.core.stepping.run_mechanism` (bench) for ``scenario``: signals sampled
    on the grid, kernel ids and coefficient tuples."""
    solver = scenario.solver
    steps, dt = solver.steps, solver.dt
    if isinstance(scenario, MechanismScenario):
        friction, stop_rule, fric = friction_arguments(scenario)
        m = scenario.mechanism
        mech = kernel.MechanismCoeffs(
            m=m.mass, k=m.stiffness, c=m.damping, va=m.anchor_velocity,
            vb=m.belt_velocity, x0=m.initial_position, v0=m.initial_velocity,
        )
        return scenario.force.sample(steps, dt), dt, solver.output_every, mech, friction, stop_rule, fric
    signals = scenario.command.sample(steps, dt), scenario.load.sample(steps, dt)
    return (*signals, dt, solver.output_every, *servo_blocks(scenario))


def servo_blocks(scenario: Scenario) -> tuple:
    """The servomechanism's kernel ids, coefficients and start: the arguments of
    :func:`ehsa.core.stepping.run_steps` after the signals, the step and the sampling."""
    control, valve, jack = scenario.controller, scenario.servovalve, scenario.actuator
    friction, stop_rule, fric = friction_arguments(scenario)
    return (
        CONTROLLERS[control.kind],
        kernel.ControllerCoeffs(
            GAP=control.proportional_gain,
            GI=control.integral_gain,
            GD=control.derivative_gain,
            TF=control.derivative_filter_time,
            GDJ=control.speed_gain,
            CorMax=control.current_limit,
        ),
        digital_loop(scenario),
        sensor_noise(scenario),
        SPOOL_DYNAMICS[valve.dynamics],
        VALVE_CHARACTERISTICS[valve.characteristic],
        servovalve_coefficients(valve),
        friction,
        stop_rule,
        fric,
        FLUIDS[jack.fluid],
        END_STOPS[jack.end_stops],
        kernel.ActuatorCoeffs(
            AJ=jack.piston_area,
            MJ=jack.mass,
            CJ=jack.viscous_coefficient,
            CL=jack.leakage_coefficient,
            KA=jack.aerodynamic_stiffness,
            XJM=jack.stroke_limit,
            BETA=jack.bulk_modulus,
            V0=jack.chamber_volume,
            KS=jack.stop_stiffness,
            CS=jack.stop_damping,
        ),
        initial_state(scenario),
    )


def servovalve_coefficients(valve) -> kernel.ServovalveCoeffs:
    """The kernel's servovalve coefficients of a ``[servovalve]`` table."""
    return kernel.ServovalveCoeffs(
        GM=valve.torque_motor_gain,
        KFS=valve.feedback_spring,
        TS=valve.time_constant,
        WS=valve.natural_frequency,
        ZS=valve.damping_ratio,
        XSM=valve.spool_limit,
        GP=valve.pressure_gain,
        GQ=valve.flow_gain,
        PS=valve.supply_pressure,
        PR=valve.return_pressure,
        KV=valve.orifice_coefficient,
        CN=valve.null_leakage,
        ITH=valve.threshold,
        IHY=valve.hysteresis,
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


def sensor_noise(scenario) -> np.ndarray:
    """The sensor's white noise [m] at every step, from its seed (empty: no noise)."""
    sensor = scenario.sensor
    if sensor.noise == 0:
        return np.empty(0)
    rng = np.random.default_rng(sensor.seed)
    return rng.normal(0.0, sensor.noise, scenario.solver.steps + 1)


def _warn_if_chattering(scenario: _Scenario) -> None:
    if scenario.friction.model != "hyperviscous":
        return
    limit = scenario.hyperviscous_dt_limit
    if scenario.solver.dt >= limit:
        warnings.warn(
            f"solver.dt = {scenario.solver.dt!r}: at or above {limit:.4g} s, the step "
            "limit with CHV added to the damping (2·MJ/(AJ²·GP/GQ + CJ + CHV) for the "
            f"servomechanism), so the hyperviscous law (friction.viscous_gain = "
            f"{scenario.friction.viscous_gain!r}) chatters; lower solver.dt or the gain",
            StabilityWarning,
            stacklevel=3,
        )
