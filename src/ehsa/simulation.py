"""``simulate()``: a validated scenario in, a :class:`~ehsa.result.Result` out."""

import operator
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from .blocks import CONTROLLERS, END_STOPS, FLUIDS, FRICTION_LAWS, SPOOL_DYNAMICS, VALVE_CHARACTERISTICS
from .core import stepping as kernel
from .errors import ScenarioError, StabilityWarning
from .result import Result, trace_steps
from .scenario import MechanismScenario, Scenario, _Scenario, load_scenario
from .trim import initial_state


def simulate(scenario: Scenario | MechanismScenario | str | Path) -> Result:
    """Run ``scenario``: the reference stepping (SPEC §4), or the event-located exact
    solution when ``solver.method = "event"`` (:mod:`ehsa.reference`).

    ``scenario`` comes from :func:`load_scenario`, or is a preset name or TOML path to
    load. Warns with :class:`~ehsa.errors.StabilityWarning` when the step makes the
    hyperviscous law chatter.
    """
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    if not isinstance(scenario, _Scenario):
        raise TypeError(
            "simulate(scenario): expected a Scenario from ehsa.load_scenario(), a preset "
            f"name or a TOML path, got {type(scenario).__name__}"
        )
    acting = scenario.effective()  # degradations folded in; the result keeps the original
    if scenario.solver.method == "event":
        from .reference import solve_events

        return replace(solve_events(acting), scenario=scenario)
    _warn_if_chattering(acting)
    if isinstance(scenario, MechanismScenario):
        return _simulate_mechanism(scenario)
    return _simulate_servo(scenario, acting)


def _simulate_servo(scenario: Scenario, acting: Scenario) -> Result:
    traces, final_error, sign_change, rest_index, reversals, work = kernel.run_steps(
        *kernel_arguments(acting)
    )
    metrics = servo_metrics(scenario, final_error, sign_change, rest_index, reversals, work)
    return Result.from_traces(scenario, kernel.TRACE_CHANNELS, traces, metrics)


def servo_metrics(scenario, final_error, sign_change, rest_index, reversals, work) -> dict:
    """SPEC §5's metrics from what the loop returns (step indices to times)."""
    dt = scenario.solver.dt
    return {
        "final_error": float(final_error),
        "error_sign_change_time": int(sign_change) * dt if sign_change >= 0 else None,
        "rest_time": int(rest_index) * dt if rest_index >= 0 else None,
        "velocity_reversals": int(reversals),
        "friction_work": float(work),
        "steps": scenario.solver.steps,
    }


def simulate_many(scenarios: Sequence, traces: Sequence[str] = (), every: int = 1) -> list[Result]:
    """Run many scenarios; one :class:`~ehsa.result.Result` each, with the metrics of
    :func:`simulate` and only the traces named in ``traces`` that the run's kind has (and
    ``t``; none without ``traces``), at every ``every``-th row of its
    ``solver.output_dt`` sampling and always the last step.

    Servomechanism runs at a fixed step that share their signals and their blocks go to
    the batch core, many runs per compiled call, in parallel over the runs; the others
    (the bench, the event solver, sensor noise) run one by one.
    """
    from .result import TRACES

    for name in traces:
        if name not in TRACES or name == "t":
            raise ScenarioError(f"traces: {name!r} is not a trace (allowed: "
                                f"{', '.join(n for n in TRACES if n != 't')})")
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise ScenarioError(f"every = {every!r}: must be a whole number ≥ 1 (output rows)")
    results: list = [None] * len(scenarios)
    groups: dict = {}
    for index, scenario in enumerate(scenarios):
        acting = scenario.effective()
        if scenario.kind != "ehsa" or scenario.solver.method != "fixed-step" or acting.sensor.noise:
            results[index] = _decimated(simulate(scenario), traces, every)
            continue
        _warn_if_chattering(acting)
        blocks = servo_blocks(acting)
        shared = (acting.solver.dt, acting.solver.steps, acting.solver.output_every,
                  acting.command.model_dump_json(), acting.load.model_dump_json(),
                  _shared_blocks(blocks))
        groups.setdefault(shared, []).append((index, acting, blocks))
    kept = [name for name in traces if name in kernel.TRACE_CHANNELS]
    channels = np.array([kernel.TRACE_CHANNELS.index(name) for name in kept], dtype=np.int64)
    for members in groups.values():
        _, acting, first = members[0]
        solver = acting.solver
        stride = solver.output_every * every if traces else 0
        per_run = {j: np.array([blocks[j] for *_, blocks in members], dtype=float)
                   for j in _PER_RUN_BLOCKS}
        arguments = [per_run[j] if j in per_run else first[j] for j in range(len(first))]
        *metrics, kept_traces = kernel.run_batch(
            acting.command.sample(solver.steps, solver.dt), acting.load.sample(solver.steps, solver.dt),
            solver.dt, stride, channels, *arguments)
        for k, ((index, *_), values) in enumerate(zip(members, zip(*(m.tolist() for m in metrics)))):
            scenario = scenarios[index]
            run_metrics = servo_metrics(scenario, *values)
            results[index] = (Result.from_traces(scenario, kept, kept_traces[k], run_metrics, stride)
                              if traces else Result(scenario, {}, run_metrics))
    return results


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


def _simulate_mechanism(scenario: MechanismScenario) -> Result:
    traces, rest_index, reversals, work = kernel.run_mechanism(*kernel_arguments(scenario))
    metrics = {
        "final_position": float(traces[-1, kernel.MECHANISM_CHANNELS.index("x")]),
        "rest_time": rest_index * scenario.solver.dt if rest_index >= 0 else None,
        "velocity_reversals": reversals,
        "friction_work": work,
        "steps": scenario.solver.steps,
    }
    return Result.from_traces(scenario, kernel.MECHANISM_CHANNELS, traces, metrics)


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
